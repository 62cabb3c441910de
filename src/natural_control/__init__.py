"""natural-control: optimal control with natural images (Loxley's tracking benchmark)."""

__version__ = "0.1.0"  # pyproject.toml reads it from here (importlib.metadata takes a quarter of NumPy's import time)

from .registration import register_when_imported as _register_env

_register_env()  # gymnasium.make("natural_control/Tracking-v0", ...) works once the package is imported
