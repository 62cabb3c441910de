"""Figure 'result1' (Figure 3): least-squares iterations to store n cost-to-go values (400-pixel patches)."""

from __future__ import annotations

import math

from ..engine.contract import Experiment
from ..reporting.claims import Claim
from ..representations import feature_count
from .shared import storage_report
from .shared.settings import IMAGES, PATCH, RADIUS, REPRESENTATION_LIST
from .shared.storage import COLUMNS, STORAGE_SCHEMA, needs, recipe, run_unit, units, validate
from .shared.storage_report import (
    ITERATIONS_BAND,
    at_count,
    best_stored,
    criterion_changes_claim,
    iterations_ratio,
    largest_count,
)
from .shared.task import fitting_cost

NAME = "iterations"
PAPER = "Figure 3"
TITLE = "Iterations to store cost-to-go values, 400-pixel patches"
SCHEMA = {
    "representations": REPRESENTATION_LIST.at(["raw", "raw-x4", "whitened", "sparse-x4"]),
    "patch": PATCH.at(20),
    **STORAGE_SCHEMA,
    "images": IMAGES.many("image sources, one trial each").at(["builtin"], ["dead-leaves:2844"]),
    "radius": RADIUS.many().at([1, 2, 3, 4, 5, 7, 10], list(range(1, 17))),
    # its small dense operators gain nothing from lockstep and pay its bookkeeping
    "lockstep": STORAGE_SCHEMA["lockstep"].at(1),
}


def plot(rows: list[dict], settings: dict):
    return storage_report.plot(rows, settings, TITLE)


def _log_ratio(numerator, denominator):
    """Reader: log10 of one reader's value over another's (None where either is missing or not positive)."""

    def read(tables):
        a, b = numerator(tables), denominator(tables)
        return math.log10(a / b) if a and b and a > 0 and b > 0 else None

    return read


def _best_iterations(name: str):
    """Reader: the mean LSQR iterations of ``name``'s best result, the largest count it stores."""

    def read(tables):
        best = best_stored(name)(tables)
        return at_count(name, best, "iterations")(tables) if best else None

    return read


CLAIMS = [
    *[
        claim
        for name in ("raw", "whitened")
        for claim in largest_count(
            name,
            363,
            feature_count(name, SCHEMA["patch"].quick),
            f"{name} (400 features) gets close to 400 stored values: its largest stored count is 363",
            best_stored(name),
            Claim(
                f"{name} (400 features) gets close to 400 stored values: it stores 363",
                True,
                at_count(name, 363, "stored"),
                requires={"representations": [name], "radius": [5]},
                fitted=True,
                note="363 (R = 5) is the largest count of the grid 3(2R+1)^2 below 400; the next is 507",
            ),
            requires={"representations": [name], "radius": [5, 6]},
            fitted=True,
        )
    ],
    Claim(
        "whitened takes an order of magnitude fewer LSQR iterations than raw to store the same count "
        "(log10 of raw over whitened at 363)",
        1,
        _log_ratio(at_count("raw", 363, "iterations"), at_count("whitened", 363, "iterations")),
        tolerance=0.5,
        requires={"representations": ["raw", "whitened"], "radius": [5]},
        fitted=True,
        why="an order of magnitude: a ratio within a factor sqrt(10) of 10",
    ),
    Claim(
        "raw-x4's best result takes about as many LSQR iterations as sparse-x4's best "
        "(log10 of their iterations' ratio, within a factor 2)",
        0,
        _log_ratio(_best_iterations("raw-x4"), _best_iterations("sparse-x4")),
        tolerance=math.log10(2),
        why="about as many: within a factor 2 either way",
        requires={"representations": ["raw-x4", "sparse-x4"]},
        fitted=True,
        note="each code's best result is the largest count it stores",
    ),
    Claim(
        "sparse-x4's best result is 1323 stored values: 1587 is not stored (1600 features)",
        1323,
        best_stored("sparse-x4"),
        requires={"representations": ["sparse-x4"], "radius": [10, 11]},
        fitted=True,
    ),
    Claim(
        "sparse-x4 stores 1323 cost-to-go values with 400-pixel patches",
        True,
        at_count("sparse-x4", 1323, "stored"),
        fitted=True,
    ),
    Claim(
        "sparse-x4 stores them in 2701 least-squares iterations",
        2701,
        at_count("sparse-x4", 1323, "iterations"),
        tolerance=0.25,
        relative=True,
        why=ITERATIONS_BAND,
        fitted=True,
    ),
    Claim(
        "raw-x4 stores fewer than 400 cost-to-go values",
        400,
        best_stored("raw-x4"),
        compare="<",
        requires={"representations": ["raw-x4"], "radius": [5, 7]},
        fitted=True,
        kind="by-rank",
        note=(
            "raw-x4's mosaic design matrix has lower rank than every state count 3(2R+1)^2 from 400 up "
            "(R = 6: 507), so none of them can be stored whatever the solver"
        ),
    ),
    Claim(
        "sparse-x4 stores 1323 cost-to-go values with 400-pixel patches under the uniform criterion too "
        "(relres <= 1e-6 over the feasible targets)",
        True,
        at_count("sparse-x4", 1323, "stored", "feasible"),
        fitted=True,
        ours=True,
    ),
    Claim(
        "storing sparse-x4's 1323 values to the uniform criterion takes more LSQR iterations than to the paper's "
        "(ratio)",
        1,
        iterations_ratio("sparse-x4", 1323),
        compare=">",
        fitted=True,
        ours=True,
    ),
    Claim(
        "raw-x4 stores fewer than 400 cost-to-go values under the uniform criterion too",
        400,
        best_stored("raw-x4", "feasible"),
        compare="<",
        requires={"representations": ["raw-x4"], "radius": [5, 7]},
        fitted=True,
        kind="by-rank",
        ours=True,
    ),
    criterion_changes_claim(),
]


def caption(tables: dict, settings: dict) -> str:
    return storage_report.caption(tables, settings, "Figure 3 uses 400-pixel patches for legibility at small n.")


EXPERIMENT = Experiment(
    name=NAME,
    module=__name__,
    paper=PAPER,
    title=TITLE,
    columns=COLUMNS,
    schema=SCHEMA,
    units=units,
    run_unit=run_unit,
    plot=plot,
    caption=caption,
    cost=fitting_cost,
    needs=needs,
    claims=CLAIMS,
    validate=validate,
    recipe=recipe,
)
