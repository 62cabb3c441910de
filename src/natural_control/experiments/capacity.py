"""Figure 'result2' and table t1: storage capacity of each code (361-pixel patches)."""

from __future__ import annotations

from . import storage
from .storage import COLUMNS, run_unit, units, validate  # noqa: F401  (the experiment interface)

NAME = "capacity"
TITLE = "Iterations to store cost-to-go values, 361-pixel patches"
_COMMON = {
    "patch": 19, "horizon": 1, "p": 0.0, "boundary": "reference", "extraction": "mosaic",
    "solver": "lsqr", "operator": "auto", "tol": 1e-6, "maxit": 50000, "seed": 0,
}
SETTINGS = {
    "quick": {**_COMMON, "representations": ["whitened", "sparse-x4", "sparse-x16"], "images": ["builtin"],
              "radius": [1, 2, 3, 4, 5, 7, 10, 11]},
    "paper": {**_COMMON, "representations": ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"],
              "images": ["dead-leaves:2844"], "radius": list(range(1, 43))},
}
TABLE_COLUMNS = ["representation", "iterations", "states"]


def plot(rows: list[dict], settings: dict):
    return storage.plot(rows, settings, TITLE)


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """table1.csv: per representation the largest count stored by every image, and its mean
    iterations (none stored: states 0)."""
    table = []
    for name, (states, iters, stored) in storage.mean_curves(rows).items():
        best = states[stored].max() if stored.any() else 0
        table.append({"representation": name, "states": int(best),
                      "iterations": float(iters[states == best][0]) if stored.any() else float("nan")})
    return {"table1": (table, TABLE_COLUMNS)}
