"""Figure 'result5': optimal versus greedy expected total cost as the horizon grows."""

from __future__ import annotations

from ..plotting import GREEDY, OPTIMAL, figure
from ..errors import echo
from ..resources import Needs, value_tables
from ..solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ..task import GREEDY_START, OPTIMAL_START, TrackingTask

NAME = "horizon"
TITLE = "Optimal and greedy expected total cost versus horizon"
COLUMNS = ["p", "horizon", "optimal", "greedy"]
_PAPER = {
    "radius": 4,
    "p": [0.0, 1.0],
    "horizon": 30,
    "optimal_start": [list(OPTIMAL_START[0]), list(OPTIMAL_START[1])],
    "greedy_start": [list(GREEDY_START[0]), list(GREEDY_START[1])],
    "boundary": "reference",
}
SETTINGS = {"quick": _PAPER, "paper": _PAPER}


def check_task(settings: dict, ps: list[float], horizon: int, starts: list) -> None:
    """The task at ``radius`` for every ``p``, the horizon, the starts (inside D) and the memory
    of the exact solvers, before any work."""
    validate_horizon(horizon)
    for p in ps:
        task = TrackingTask(settings["radius"], p, settings["boundary"])
    for start in starts:
        task.index(*start)
    Needs(value_tables(task.n_states, horizon, 2)).check(f"the exact solvers on {echo(task.n_states)} states over {horizon} periods")


def validate(settings: dict) -> None:
    check_task(settings, settings["p"], settings["horizon"], [settings["optimal_start"], settings["greedy_start"]])


def units(settings: dict) -> list[dict]:
    return [{"p": p} for p in settings["p"]]


def horizon_curves(task: TrackingTask, horizon: int, optimal_start, greedy_start) -> list[tuple[float, float]]:
    """(optimal, greedy) total cost for every horizon 1..N from one backward pass each.

    The task is time-invariant, so the cost-to-go at period k of an N-period problem is the
    value of an (N - k)-period problem.
    """
    optimal = dynamic_programming(task, horizon).values[:, task.index(*optimal_start)]
    greedy = evaluate_policy(task, greedy_controls(task), horizon)[:, task.index(*greedy_start)]
    return [(optimal[horizon - h], greedy[horizon - h]) for h in range(1, horizon + 1)]


def run_unit(settings: dict, p: float) -> list[dict]:
    task = TrackingTask(settings["radius"], p, settings["boundary"])
    curves = horizon_curves(task, settings["horizon"], settings["optimal_start"], settings["greedy_start"])
    return [{"p": p, "horizon": h, "optimal": o, "greedy": g} for h, (o, g) in enumerate(curves, start=1)]


def plot(rows: list[dict], settings: dict):
    ps = settings["p"]
    fig, axes = figure(len(ps), width=4.5)
    for ax, p in zip(axes, ps):
        mine = [row for row in rows if row["p"] == p]
        ax.plot([r["horizon"] for r in mine], [r["optimal"] for r in mine], **OPTIMAL)
        ax.plot([r["horizon"] for r in mine], [r["greedy"] for r in mine], **GREEDY)
        ax.set(title=f"p = {p:g}", xlabel="horizon N (time periods)", ylabel="expected total cost")
        ax.legend(title=f"R = {settings['radius']}", loc="upper left")
    fig.suptitle(TITLE)
    return fig
