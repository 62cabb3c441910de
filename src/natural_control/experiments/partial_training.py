"""Figure 'result9' (Figure 9): fitted value iteration trained on 78% of the states.

The figure is drawn on the first image source; every further source is a trial of the same fit,
so that the counts of Figure 9 can be compared across images (``partial-training-images.csv``).
"""

from __future__ import annotations

import numpy as np

from ..engine.contract import Experiment
from ..learning.fvi import partial_training_set
from ..model.solvers import crosses, dynamic_programming
from ..model.task import TrackingTask, n_states_for_radius
from ..reporting.claims import Claim, value_at
from ..reporting.results import STATE_COLUMNS, state_rows
from .shared.fitted import (
    COUNT_COLUMNS,
    FIT_SCHEMA,
    check_radius_units,
    costs,
    count_table,
    fit_request,
    is_greedy_suboptimal,
    plot_starts,
)
from .shared.needs import Request, needs_from
from .shared.settings import DTYPE, FRACTION, HORIZON, IMAGES, RADIUS, REPRESENTATION, P
from .shared.task import fitting_cost

NAME = "partial-training"
PAPER = "Figure 9"
TITLE = "Fitted value iteration trained on the partial training set"
COLUMNS = [*STATE_COLUMNS, "image", "optimal", "greedy", "fitted", "trained", "crosses", "relres_max"]
"""One row per state and image source. ``crosses``: whether the optimal policy can move the start, in
some period, across the border between the states with a non-negative coordinate of ``c - t`` and
those with both negative. ``relres_max``: the largest relative residual of the fit on the trained
states over the periods (the image's, on each of its rows)."""
SCHEMA = {
    "radius": RADIUS.at(10),
    "horizon": HORIZON.at(400),
    "p": P.at(0.4),
    **FIT_SCHEMA,
    "representation": REPRESENTATION.at("sparse-x4"),
    "images": IMAGES.many("image sources: the figure's first, each a trial of the same fit").at(
        ["builtin", "dead-leaves:800:1", "dead-leaves:800:2"],
        ["dead-leaves:2844", "builtin", *(f"dead-leaves:800:{seed}" for seed in range(1, 6))],
    ),  # 1323 states take the top-left 703 pixels of a source: 800 a side holds them, and draws in a second
    "dtype": DTYPE.at("float64"),
    "fraction": FRACTION.at(0.78),
}
COUNTS = f"{NAME}-counts"
IMAGES_TABLE = f"{NAME}-images"
IMAGE_COLUMNS = [
    "image",
    "figure",
    "feasible",
    "fitted_optimal",
    "greedy_suboptimal",
    "fitted_optimal_greedy_suboptimal",
    "relres_max",
]
"""``partial-training-images.csv``: per image source, whether the figure is drawn on it, its feasible
starts and those where the fitted policy is optimal, the greedy-suboptimal starts and those where it
is optimal, and the fit's largest relative residual on the trained states."""
GROUPS = {
    "every start": lambda r: True,
    "trained": lambda r: r["trained"],
    "untrained": lambda r: not r["trained"],
    "greedy suboptimal": is_greedy_suboptimal,
    "greedy suboptimal, trained": lambda r: r["trained"] and is_greedy_suboptimal(r),
    "greedy suboptimal, untrained": lambda r: not r["trained"] and is_greedy_suboptimal(r),
}


def units(settings: dict) -> list[dict]:
    return [{"image": image} for image in settings["images"]]


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: fitted value iteration on its image source, trained on ``fraction`` of the states."""
    n = n_states_for_radius(settings["radius"])
    return [fit_request(settings, unit["image"], settings["representation"], n, sources, settings["fraction"])]


def validate(settings: dict) -> None:
    check_radius_units(settings, settings["images"], requests, units(settings))


def run_unit(settings: dict, image: str) -> list[dict]:
    task = TrackingTask(settings["radius"], settings["p"], settings["boundary"])
    training = partial_training_set(task, settings["fraction"])
    program = dynamic_programming(task, settings["horizon"])
    optimal, greedy, fitted, fit = costs(
        {**settings, "images": image}, task, settings["representation"], training, program
    )
    trained = np.zeros(task.n_states, dtype=bool)
    trained[training] = True
    across = crosses(task, program.controls, (task.a >= 0).any(axis=1))
    return state_rows(
        task,
        image=[image] * task.n_states,
        optimal=optimal,
        greedy=greedy,
        fitted=fitted,
        trained=trained,
        crosses=across,
        relres_max=np.full(task.n_states, fit.relres.max()),
    )


def figure_rows(rows: list[dict], settings: dict) -> list[dict]:
    """The rows of the image source the figure is drawn on (the first)."""
    return [r for r in rows if r["image"] == settings["images"][0]]


def image_rows(rows: list[dict], settings: dict) -> list[dict]:
    """``IMAGE_COLUMNS`` per image source, in the settings' order (those with rows)."""
    table = []
    for image in settings["images"]:
        mine = [r for r in rows if r["image"] == image]
        if not mine:
            continue
        every, suboptimal = count_table(
            mine, {"every start": GROUPS["every start"], "greedy suboptimal": is_greedy_suboptimal}
        )
        table.append(
            {
                "image": image,
                "figure": image == settings["images"][0],
                "feasible": every["starts"] - every["infeasible"],
                "fitted_optimal": every["fitted_optimal"],
                "greedy_suboptimal": suboptimal["starts"],
                "fitted_optimal_greedy_suboptimal": suboptimal["fitted_optimal"],
                "relres_max": mine[0]["relres_max"],
            }
        )
    return table


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """How often the fitted policy is optimal on the figure's image, on every start and on the trained
    and untrained ones; and per image source.
    """
    return {
        COUNTS: (count_table(figure_rows(rows, settings), GROUPS), COUNT_COLUMNS),
        IMAGES_TABLE: (image_rows(rows, settings), IMAGE_COLUMNS),
    }


def _fitted_worse_outside(tables) -> int | None:
    """Feasible starts, not among the greedy-suboptimal ones, where the fitted policy is worse."""
    by = {r["group"]: r for r in tables.get(COUNTS, [])}
    return by["every start"]["fitted_worse"] - by["greedy suboptimal"]["fitted_worse"] if by else None


def _task_rows(tables) -> list[dict]:
    """The rows of one image source: the task's own columns are the same on every image's."""
    first = tables["rows"][0]["image"] if tables["rows"] else None
    return [r for r in tables["rows"] if r["image"] == first]


def _described(trained_too: bool):
    """Reader: the states the paper's words describe, at least one non-negative coordinate of
    c - t (of those, the ones in the trained set, with ``trained_too``).
    """

    def read(tables):
        rows = _task_rows(tables)
        return sum((r["ax"] >= 0 or r["ay"] >= 0) and (r["trained"] or not trained_too) for r in rows) if rows else None

    return read


def _crossing(ahead: bool):
    """Reader: the starts of one side of the paper's partition (a non-negative coordinate of
    c - t, or both negative) from which the optimal policy can cross to the other side.
    """

    def read(tables):
        rows = _task_rows(tables)
        return sum(bool(r["crosses"]) for r in rows if (r["ax"] >= 0 or r["ay"] >= 0) == ahead) if rows else None

    return read


def _over_images(count):
    """Reader: ``count(table)`` of the per-image table, None with fewer than two image sources."""

    def read(tables):
        table = tables.get(IMAGES_TABLE, [])
        return count(table) if len(table) >= 2 else None

    return read


def _missing(r: dict) -> int:
    return r["greedy_suboptimal"] - r["fitted_optimal_greedy_suboptimal"]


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
        value_at("starts", COUNTS, group="trained"),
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
    Claim(
        f"greedy is suboptimal from 672 starts {_SET}", 672, value_at("greedy_suboptimal", COUNTS, group="every start")
    ),
    Claim(
        f"fitted VI (sparse-x4, partial training) is optimal from all 672 greedy-suboptimal starts {_SET}",
        672,
        value_at("fitted_optimal", COUNTS, group="greedy suboptimal"),
        fitted=True,
        first_image=True,
    ),
    Claim(
        f"outside the 672 starts of the figure, fitted VI (partial training) is worse than optimal from some "
        f"feasible starts {_SET}",
        0,
        _fitted_worse_outside,
        compare=">",
        fitted=True,
        first_image=True,
        ours=True,
        note="counts by trained and untrained start in the partial-training section",
    ),
    Claim(
        f"Figure 9's result depends on the image: on some image sources fitted VI (sparse-x4, partial training) "
        f"is not optimal from every greedy-suboptimal start {_SET}",
        0,
        _over_images(lambda table: sum(_missing(r) > 0 for r in table)),
        compare=">",
        requires={"radius": 10, "horizon": 400, "p": 0.4},
        fitted=True,
        ours=True,
        note="the image sources where it is not; every source's counts in partial-training-images.csv",
    ),
    Claim(
        f"it is all or nothing: on each image source, fitted VI (partial training) is optimal from every "
        f"greedy-suboptimal start or from none {_SET}",
        0,
        _over_images(lambda table: sum(0 < _missing(r) < r["greedy_suboptimal"] for r in table)),
        requires={"radius": 10, "horizon": 400, "p": 0.4},
        fitted=True,
        ours=True,
        note="the image sources where it is optimal from some of those starts but not all",
    ),
    Claim(
        "on every image source the fit interpolates its trained targets (largest relative residual below 1e-9 "
        "in every period), where its policy is optimal and where it is not: what differs between the images "
        "is the values it extrapolates to the untrained states (R=10)",
        1e-9,
        _over_images(lambda table: max(r["relres_max"] for r in table)),
        compare="<",
        requires={"radius": 10},
        fitted=True,
        ours=True,
        note="the largest relres_max of partial-training-images.csv",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    by = {r["group"]: r for r in tables[COUNTS]}
    trials = tables[IMAGES_TABLE]

    def share(group: str) -> str:
        r = by[group]
        return f"{r['fitted_optimal']} of {r['starts'] - r['infeasible']} {group}"

    every = by["every start"]
    return (
        f"Expected total cost over N = {settings['horizon']} periods (p = {settings['p']:g}, R = "
        f"{settings['radius']}) of the optimal, greedy and fitted-VI ({settings['representation']}) policies, each "
        f"from the same start, with fitting on {by['trained']['starts']} of {every['starts']} states, on "
        f"{settings['images'][0]}. First and second panels, as in the paper: the {every['greedy_suboptimal']} starts "
        f"where greedy is suboptimal; third: fitted over optimal cost from every feasible start, trained and untrained "
        f"apart. Fitted VI is optimal from {share('trained')} and {share('untrained')} starts, and from "
        f"{share('greedy suboptimal')} starts; where it is worse, the median excess is "
        f"{every['median_excess_percent']:.0f}% and the largest ratio {every['max_ratio']:.2g}."
        + (
            f" Fourth: the same fit on each of the {len(trials)} image sources (partial-training-images.csv), the "
            f"share of its greedy-suboptimal starts where fitted VI is optimal: all of them on "
            f"{sum(_missing(r) == 0 for r in trials)}, none on {sum(r['fitted_optimal_greedy_suboptimal'] == 0 for r in trials)}."
            if len(trials) > 1
            else ""
        )
    )


def plot(rows: list[dict], settings: dict):
    figure_only = figure_rows(rows, settings)
    trained = sum(r["trained"] for r in figure_only)
    title = (
        f"{TITLE} ({trained} of {len(figure_only)} states)\n{settings['representation']}, "
        f"R = {settings['radius']}, N = {settings['horizon']}, p = {settings['p']:g}; drawn on {settings['images'][0]}"
    )
    trials = image_rows(rows, settings)
    fig = plot_starts(figure_only, title, (300, 350), every_start=True, panels=1 if len(trials) > 1 else 0)
    if len(trials) > 1:
        ax = fig.axes[3]
        share = [r["fitted_optimal_greedy_suboptimal"] / r["greedy_suboptimal"] for r in trials]
        at = np.arange(len(trials))[::-1]
        ax.barh(at, share, color=["tab:blue" if r["figure"] else "0.6" for r in trials])
        for y, r in zip(at, trials):
            ax.text(0.02, y, f"{r['fitted_optimal_greedy_suboptimal']} of {r['greedy_suboptimal']}", va="center")
        ax.set_yticks(at, [r["image"] for r in trials])
        ax.set(
            xlim=(0, 1),
            xlabel="share of greedy-suboptimal starts\nwhere fitted VI is optimal",
            title=f"every image source ({len(trials)}; blue: the figure's)",
        )
    return fig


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
    needs=needs_from(requests),
    claims=CLAIMS,
    tables=tables,
    validate=validate,
)
