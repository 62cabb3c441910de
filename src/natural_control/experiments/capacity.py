"""Figure 'result2' (Figure 4) and table t1 (Table 1): storage capacity of each code (361-pixel patches)."""

from __future__ import annotations

import math

from ..engine.contract import Experiment
from ..model.task import radius_for_states
from ..reporting.claims import Claim, value_at
from ..representations import feature_count
from .shared import storage_report
from .shared.settings import IMAGES, PATCH, RADIUS, REPRESENTATION_LIST
from .shared.storage import (
    COLUMNS,
    CRITERIA,
    LARGEST_NOTES,
    STORAGE_SCHEMA,
    feasible_tolerance,
    needs,
    recipe,
    run_unit,
    table1_rows,
    units,
    validate,
)
from .shared.storage_report import ITERATIONS_BAND, at_count, criterion_changes_claim, iterations_ratio, largest_count
from .shared.task import fitting_cost

NAME = "capacity"
PAPER = "Figure 4, Table 1"
TITLE = "Iterations to store cost-to-go values, 361-pixel patches"
SCHEMA = {
    "patch": PATCH.at(19),
    **STORAGE_SCHEMA,
    "representations": REPRESENTATION_LIST.at(
        ["whitened", "sparse-x4", "sparse-x16"], ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"]
    ),
    "images": IMAGES.many("image sources, one trial each").at(["builtin"], ["dead-leaves:2844"]),
    "radius": RADIUS.many().at([1, 2, 3, 4, 5, 7, 10, 11], list(range(1, 43))),
}
MAX_RADIUS = max(SCHEMA["radius"].paper)
TABLE_COLUMNS = [
    "representation",
    "states",
    "criterion",
    "images",
    *storage_report.SPREAD,
]


def plot(rows: list[dict], settings: dict):
    return storage_report.plot(rows, settings, TITLE)


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """table1.csv: per representation and criterion (the paper's, then the uniform one over the
    feasible targets) the largest count stored by every image, and the mean, least and most
    iterations there over the images (none stored: states 0, no iterations).
    """
    curves = {criterion: storage_report.mean_curves(rows, criterion) for criterion in CRITERIA}
    table = []
    for name in curves["paper"]:
        for criterion, by_name in curves.items():
            states, _, stored = by_name[name]
            best = int(states[stored].max()) if stored.any() else 0
            iterations = CRITERIA[criterion][0]
            trials = [r for r in rows if (r["representation"], r["states"]) == (name, best)]
            table.append(
                {
                    "representation": name,
                    "states": best,
                    "criterion": criterion,
                    "images": len(trials),
                    **storage_report.spread([r[iterations] for r in trials if r[iterations] is not None]),
                }
            )
    return {"table1": (table, TABLE_COLUMNS)}


UNIFORM = "relres <= 1e-6 over the feasible targets"


def _table1(name: str, states: int, iterations: int, largest: bool = True, note: str = "") -> list[Claim]:
    """Table 1's row for a code: it stores ``states`` cost-to-go values, in ``iterations``, and (for
    the code's last row) that is the largest count it stores: checked only where the sweep holds the
    next count, or ``states`` is the sweep's end; and ours: whether it stores them under the uniform
    criterion, and in how many more iterations.
    """
    radius = radius_for_states(states)
    end = radius == MAX_RADIUS  # the sweep's end: no next count to judge
    last = largest_count(
        name,
        states,
        feature_count(name, SCHEMA["patch"].quick),
        f"Table 1: the largest count {name} stores is {states} (361-pixel patches)",
        value_at("states", "table1", representation=name, criterion="paper"),
        None,  # "Table 1: NAME stores STATES" below
        end=end,
        prefix="Table 1: ",
        requires={"radius": [radius] if end else [radius, radius + 1]},
        fitted=True,
        note=note,
    )
    return [
        *(last if largest else []),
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
            why=ITERATIONS_BAND,
            fitted=True,
        ),
        Claim(
            f"Table 1: {name} stores {states} cost-to-go values under the uniform criterion too ({UNIFORM})",
            True,
            at_count(name, states, "stored", "feasible"),
            fitted=True,
            ours=True,
        ),
        Claim(
            f"Table 1: storing {name}'s {states} values to the uniform criterion takes more LSQR iterations "
            "than to the paper's (ratio)",
            1,
            iterations_ratio(name, states),
            compare=">",
            fitted=True,
            ours=True,
        ),
    ]


def _allowed(radius: int, paper: float) -> Claim:
    """Ours: the relative residual on the feasible targets that the paper's criterion allows at
    ``radius``, to one significant figure.
    """
    return Claim(
        f"the paper's criterion (relres <= 1e-6 over all targets, one of them the 1e6 leaving-D penalty) allows "
        f"relres {paper:g} on the feasible targets at R = {radius} (N = 1, p = 0)",
        paper,
        lambda tables: feasible_tolerance(radius),
        tolerance=0.5 * 10 ** math.floor(math.log10(paper)),
        why="the value is stated to one significant figure: half a unit of that figure",
        kind="calculated",
        ours=True,
        note="tol |beta| / |beta_feasible| of the N = 1 targets, computed from the task alone",
    )


def _largest_counts(tables) -> dict[str, int]:
    """Each code's largest stored count by the paper's criterion (``table1``; 0 where it stores none)."""
    return {r["representation"]: r["states"] for r in tables.get("table1", []) if r["criterion"] == "paper"}


def _closest_to_limit(by: str):
    """Reader: the code whose largest stored count is closest to its number of features, ``by``
    ``"ratio"`` (count over features, highest) or ``"difference"`` (features less count, least);
    None without a code that stores a count.
    """

    def read(tables):
        gaps = {
            name: (states / features if by == "ratio" else states - features)
            for name, states in _largest_counts(tables).items()
            if states
            for features in [feature_count(name, SCHEMA["patch"].quick)]
        }
        return max(gaps, key=gaps.get) if gaps else None

    return read


def _increases_with_overcompleteness(tables) -> bool | None:
    """Reader: whether the largest stored count rises from sparse-x4 to sparse-x16 to sparse-x64
    (None without all three).
    """
    largest = _largest_counts(tables)
    counts = [largest.get(name) for name in ("sparse-x4", "sparse-x16", "sparse-x64")]
    return None if None in counts else counts[0] < counts[1] < counts[2]


def _orders_in_base_4(tables) -> float | None:
    """Reader: log base 4 of sparse-x64's largest stored count over whitened's (None without both,
    or where either stores none).
    """
    largest = _largest_counts(tables)
    x64, complete = largest.get("sparse-x64"), largest.get("whitened")
    return math.log(x64 / complete, 4) if x64 and complete else None


_CLOSER = (
    'the paper, after Table 1: "the best result for the x4 sparse code is the data point at 1323 stored cost-to-go '
    "values, which is closer to its limiting value of 1444 than any other image representation is to its limiting "
    "value\"; 'closer' read as the count over the features and as the features less the count"
)
CLAIMS = [
    *(
        claim
        for name, states, iterations, largest in table1_rows()
        for claim in _table1(
            name,
            states,
            iterations,
            largest=largest,
            note=LARGEST_NOTES.get(name, ""),
        )
    ),
    Claim(
        "whitened (361 features) cannot store 363 cost-to-go values under the uniform criterion either",
        False,
        at_count("whitened", 363, "stored", "feasible"),
        kind="by-rank",
        ours=True,
        note="361 features give a design matrix of rank at most 361 < 363",
    ),
    *[
        Claim(
            f"sparse-x4's largest count, 1323, is closer to its 1444 features than any other code's is to its own "
            f"(the closest code, by {by})",
            "sparse-x4",
            _closest_to_limit(by),
            requires={"representations": SCHEMA["representations"].paper},
            fitted=True,
            kind="derived",
            note=_CLOSER,
        )
        for by in ("ratio", "difference")
    ],
    Claim(
        "the number of stored cost-to-go values increases as the overcompleteness increases: x4 < x16 < x64 "
        "(largest counts stored)",
        True,
        _increases_with_overcompleteness,
        requires={"representations": ["sparse-x4", "sparse-x16", "sparse-x64"]},
        fitted=True,
    ),
    Claim(
        "the task solved is about three orders of magnitude larger, in base 4, than with a complete code (Sec. 5): "
        "log4 of sparse-x64's largest stored count over whitened's",
        3,
        _orders_in_base_4,
        tolerance=0.5,
        why="'about three orders of magnitude' read as a logarithm that rounds to 3",
        requires={"representations": ["whitened", "sparse-x64"]},
        fitted=True,
        kind="derived",
        note="the paper names ICA and PCA; whitened is the complete code its runs use (the scorecard's "
        "--references measure pca-complete and ica-complete); the paper's own Table 1 gives log4(19683/243) = 3.17",
    ),
    Claim(
        "the x4, x16 and x64 sparse codes of 361-pixel patches have 4 x 361 = 1444, 16 x 361 = 5776 and "
        "64 x 361 = 23104 features, the limits Figure 4 draws",
        "1444, 5776, 23104",
        lambda tables: ", ".join(str(feature_count(f"sparse-x{k}", SCHEMA["patch"].paper)) for k in (4, 16, 64)),
        kind="calculated",
        note="the codes' feature counts, which every largest-count claim compares with",
    ),
    criterion_changes_claim(f"table1.csv lists both criteria; uniform: {UNIFORM}"),
    *[_allowed(radius, paper) for radius, paper in ((4, 4e-3), (10, 3e-4), (21, 4e-5), (42, 5e-6))],
]


def caption(tables: dict, settings: dict) -> str:
    return storage_report.caption(
        tables, settings, "Table 1 lists the largest count each code stores, by each criterion."
    )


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
    tables=tables,
    validate=validate,
    recipe=recipe,
)
