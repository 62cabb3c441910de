"""natural-control: optimal control with natural images (Loxley's tracking benchmark)."""

__version__ = "0.1.0"  # pyproject.toml reads it from here (importlib.metadata takes a quarter of NumPy's import time)
