"""Figure 'result9' (Figure 9): fitted value iteration trained on 78% of the states."""

from __future__ import annotations

import numpy as np

from ..learning.fvi import partial_training_set
from ..model.solvers import crosses, dynamic_programming
from ..model.task import TrackingTask
from ..reporting.claims import Claim, at
from ..reporting.results import STATE_COLUMNS, state_rows
from .fitted import COUNT_COLUMNS, FIT_SCHEMA, costs, count_table, is_greedy_suboptimal, plot_starts, validate  # noqa: F401
from .schema import CODE, DTYPE, FRACTION, HORIZON, IMAGES, RADIUS, P, scales

NAME = "partial-training"
PAPER = "Figure 9"
TITLE = "Fitted value iteration trained on the partial training set"
COLUMNS = [*STATE_COLUMNS, "optimal", "greedy", "fitted", "trained", "crosses"]
"""``crosses``: whether the optimal policy can move the start, in some period, across the border
between the states with a non-negative coordinate of ``c - t`` and those with both negative."""
SCHEMA = {
    "radius": RADIUS.at(10),
    "horizon": HORIZON.at(400),
    "p": P.at(0.4),
    **FIT_SCHEMA,
    "representation": CODE.at("sparse-x4"),
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
    "dtype": DTYPE.at("float64"),
    "fraction": FRACTION.at(0.78),
}
SETTINGS = scales(SCHEMA)
COUNTS = f"{NAME}-counts"
GROUPS = {
    "every start": lambda r: True,
    "trained": lambda r: r["trained"],
    "untrained": lambda r: not r["trained"],
    "greedy suboptimal": is_greedy_suboptimal,
    "greedy suboptimal, trained": lambda r: r["trained"] and is_greedy_suboptimal(r),
    "greedy suboptimal, untrained": lambda r: not r["trained"] and is_greedy_suboptimal(r),
}


def units(settings: dict) -> list[dict]:
    return [{"radius": settings["radius"]}]


def run_unit(settings: dict, radius: int) -> list[dict]:
    task = TrackingTask(radius, settings["p"], settings["boundary"])
    training = partial_training_set(task, settings["fraction"])
    program = dynamic_programming(task, settings["horizon"])
    optimal, greedy, fitted, _ = costs(settings, task, settings["representation"], training, program)
    trained = np.zeros(task.n_states, dtype=bool)
    trained[training] = True
    across = crosses(task, program.controls, (task.a >= 0).any(axis=1))
    return state_rows(task, optimal=optimal, greedy=greedy, fitted=fitted, trained=trained, crosses=across)


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """How often the fitted policy is optimal, on every start and on the trained and untrained ones."""
    return {COUNTS: (count_table(rows, GROUPS), COUNT_COLUMNS)}


def _fitted_worse_outside(tables) -> int | None:
    """Feasible starts, not among the greedy-suboptimal ones, where the fitted policy is worse."""
    by = {r["group"]: r for r in tables.get(COUNTS, [])}
    return by["every start"]["fitted_worse"] - by["greedy suboptimal"]["fitted_worse"] if by else None


def _described(trained_too: bool):
    """Reader: the states the paper's words describe, at least one non-negative coordinate of
    c - t (of those, the ones in the trained set, with ``trained_too``)."""

    def read(tables):
        rows = [r for r in tables["rows"] if (r["ax"] >= 0 or r["ay"] >= 0) and (r["trained"] or not trained_too)]
        return len(rows) if tables["rows"] else None

    return read


def _crossing(ahead: bool):
    """Reader: the starts of one side of the paper's partition (a non-negative coordinate of
    c - t, or both negative) from which the optimal policy can cross to the other side."""

    def read(tables):
        rows = [r for r in tables["rows"] if (r["ax"] >= 0 or r["ay"] >= 0) == ahead]
        return sum(bool(r["crosses"]) for r in rows) if tables["rows"] else None

    return read


_SET = "(R=10, N=400, p=0.4)"
_PARTITION = (
    "the exact optimal policy of every period, from every start (crosses in partial-training.csv); the paper's "
    "'independent' read as: no move of positive probability from one set into the other"
)
CLAIMS = [
    *(
        Claim(text, 0, _crossing(ahead), requires={"radius": 10, "horizon": 400, "p": 0.4}, note=_PARTITION)
        for text, ahead in (
            (
                "the states with at least one non-negative coordinate of c - t are independent of those where the "
                f"tracker is both behind and to the left of the target: the optimal policy never moves one into the "
                f"other {_SET}",
                True,
            ),
            (
                "where the tracker is both behind and to the left of the target it never reaches the other states "
                f"(the paper: it never reaches the target) {_SET}",
                False,
            ),
        )
    ),
    Claim(
        f"1031 of 1323 states form the 78% training set {_SET}",
        1031,
        at("starts", COUNTS, group="trained"),
        kind="by-construction",
        note="the training set is the published code's rule (SPEC), so its size is what the rule selects",
    ),
    Claim(
        "the paper's description of the training set, at least one non-negative coordinate of c - t, "
        "gives 1023 of 1323 states, not 1031 (R=10)",
        1023,
        _described(False),
        requires={"radius": 10},
        kind="by-construction",
        ours=True,
        note="3 x (21^2 - 10^2) states: a count of the task's states",
    ),
    Claim(
        "the published code's 1031-state training set holds those 1023 states and 8 more (R=10)",
        1023,
        _described(True),
        requires={"radius": 10},
        kind="by-construction",
        ours=True,
        note="the training set is the published code's rule (SPEC); the paper's words describe 1023 of its states",
    ),
    Claim(f"greedy is suboptimal from 672 starts {_SET}", 672, at("greedy_suboptimal", COUNTS, group="every start")),
    Claim(
        f"fitted VI (sparse-x4, partial training) is optimal from all 672 greedy-suboptimal starts {_SET}",
        672,
        at("fitted_optimal", COUNTS, group="greedy suboptimal"),
        fitted=True,
    ),
    Claim(
        f"outside the 672 starts of the figure, fitted VI (partial training) is worse than optimal from some "
        f"feasible starts {_SET}",
        0,
        _fitted_worse_outside,
        compare=">",
        fitted=True,
        ours=True,
        note="counts by trained and untrained start in the partial-training section",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    by = {r["group"]: r for r in tables[COUNTS]}

    def share(group: str) -> str:
        r = by[group]
        return f"{r['fitted_optimal']} of {r['starts'] - r['infeasible']} {group}"

    every = by["every start"]
    return (
        f"Expected total cost over N = {settings['horizon']} periods (p = {settings['p']:g}, R = "
        f"{settings['radius']}) of the optimal, greedy and fitted-VI ({settings['representation']}) policies, each "
        f"from the same start, with fitting on {by['trained']['starts']} of {every['starts']} states. Left and "
        f"middle, as in the paper: the {every['greedy_suboptimal']} starts where greedy is suboptimal; right: "
        f"fitted over optimal cost from every feasible start, trained and untrained apart. Fitted VI is optimal "
        f"from {share('trained')} and {share('untrained')} starts, and from {share('greedy suboptimal')} "
        f"starts; where it is worse, the median excess is {every['median_excess_percent']:.0f}% and the largest "
        f"ratio {every['max_ratio']:.2g}."
    )


def plot(rows: list[dict], settings: dict):
    trained = sum(r["trained"] for r in rows)
    title = (
        f"{TITLE} ({trained} of {len(rows)} states)\n{settings['representation']}, "
        f"R = {settings['radius']}, N = {settings['horizon']}, p = {settings['p']:g}"
    )
    return plot_starts(rows, title, (300, 350), every_start=True)
