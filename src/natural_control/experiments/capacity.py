"""Figure 'result2' (Figure 4) and table t1 (Table 1): storage capacity of each code (361-pixel patches)."""

from __future__ import annotations

from ..reporting.claims import Claim
from . import storage
from .schema import CODES, IMAGES, PATCH, RADIUS, scales
from .storage import COLUMNS, STORAGE_SCHEMA, at_count, run_unit, units, validate  # noqa: F401  (the experiment interface)

NAME = "capacity"
PAPER = "Figure 4, Table 1"
TITLE = "Iterations to store cost-to-go values, 361-pixel patches"
SCHEMA = {
    "patch": PATCH.at(19),
    **STORAGE_SCHEMA,
    "representations": CODES.at(
        ["whitened", "sparse-x4", "sparse-x16"], ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"]
    ),
    "images": IMAGES.many("image sources, one trial each").at(["builtin"], ["dead-leaves:2844"]),
    "radius": RADIUS.many().at([1, 2, 3, 4, 5, 7, 10, 11], list(range(1, 43))),
}
SETTINGS = scales(SCHEMA)
TABLE_COLUMNS = ["representation", "iterations", "states"]


def plot(rows: list[dict], settings: dict):
    return storage.plot(rows, settings, TITLE)


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """table1.csv: per representation the largest count stored by every image, and its mean
    iterations (none stored: states 0)."""
    table = []
    for name, (states, iters, stored) in storage.mean_curves(rows).items():
        best = states[stored].max() if stored.any() else 0
        table.append(
            {
                "representation": name,
                "states": int(best),
                "iterations": float(iters[states == best][0]) if stored.any() else float("nan"),
            }
        )
    return {"table1": (table, TABLE_COLUMNS)}


def _table1(name: str, states: int, iterations: int) -> list[Claim]:
    """Table 1's row for a code: it stores ``states`` cost-to-go values, in ``iterations``."""
    return [
        Claim(
            f"Table 1: {name} stores {states} cost-to-go values (361-pixel patches)",
            True,
            at_count(name, states, "stored"),
            fitted=True,
        ),
        Claim(
            f"Table 1: {name} stores {states} values in {iterations} least-squares iterations",
            iterations,
            at_count(name, states, "iterations"),
            tolerance=0.25,
            relative=True,
            fitted=True,
        ),
    ]


CLAIMS = [
    *_table1("whitened", 243, 177),
    Claim(
        "whitened (361 features) cannot store 363 cost-to-go values",
        False,
        at_count("whitened", 363, "stored"),
        kind="by-rank",
        note="361 features give a design matrix of rank at most 361 < 363",
    ),
    *_table1("sparse-x4", 1323, 2963),
    *_table1("sparse-x16", 5043, 4527),
    *_table1("sparse-x64", 19683, 9679),
    *_table1("sparse-x64", 21675, 20009),
]


def caption(tables: dict, settings: dict) -> str:
    return storage.caption(tables, settings, "Table 1 lists the largest count each code stores.")
