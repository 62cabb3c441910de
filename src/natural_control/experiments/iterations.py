"""Figure 'result1': least-squares iterations to store n cost-to-go values (400-pixel patches)."""

from __future__ import annotations

from . import storage
from .storage import COLUMNS, run_unit, units, validate  # noqa: F401  (the experiment interface)

NAME = "iterations"
TITLE = "Iterations to store cost-to-go values, 400-pixel patches"
_COMMON = {
    "representations": ["raw", "raw-x4", "whitened", "sparse-x4"],
    "patch": 20, "horizon": 1, "p": 0.0, "boundary": "reference", "extraction": "mosaic",
    "solver": "lsqr", "operator": "auto", "tol": 1e-6, "maxit": 50000, "seed": 0,
}
SETTINGS = {
    "quick": {**_COMMON, "images": ["builtin"], "radius": [1, 2, 3, 4, 5, 7, 10]},
    "paper": {**_COMMON, "images": ["dead-leaves:2844"], "radius": list(range(1, 17))},
}


def plot(rows: list[dict], settings: dict):
    return storage.plot(rows, settings, TITLE)
