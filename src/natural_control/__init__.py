"""natural-control: optimal control with natural images (Loxley's tracking benchmark).

The package is in rooms by job; each imports only from the rooms listed before it:

- ``infra``: input errors, safe files, the disk cache, limits and resource estimates, progress;
- ``model``: the tracking task and its exact solvers;
- ``learning``: least squares and fitted value iteration;
- ``images`` and ``representations``: image sources and the codes of their patches;
- ``reporting``: claims, figures, result files and the reproduction report;
- ``env``: the Gymnasium environment;
- ``experiments``: the paper's experiments, their settings, runner and executors;
- ``cli``: the command line.
"""

__version__ = "0.1.0"  # pyproject.toml reads it from here (importlib.metadata takes a quarter of NumPy's import time)
