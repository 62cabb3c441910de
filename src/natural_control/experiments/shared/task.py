"""What the experiments share about the task: its checks before any work, and the cost of a unit."""

from __future__ import annotations

from ...infra.errors import echo
from ...infra.resources import Needs, value_tables
from ...model.solvers import validate_horizon
from ...model.task import TrackingTask, n_states_for_radius
from ...representations import get_representation


def check_task(settings: dict, ps: list[float], horizon: int, starts: list) -> None:
    """The task at ``radius`` for every ``p``, the horizon, the starts (inside D) and the memory
    of the exact solvers, before any work."""
    validate_horizon(horizon)
    for p in ps:
        task = TrackingTask(settings["radius"], p, settings["boundary"])
    for start in starts:
        task.index(*start)
    Needs(value_tables(task.n_states, horizon, 2)).check(
        f"the exact solvers on {echo(task.n_states)} states over {horizon} periods"
    )


def fitting_cost(settings: dict, unit: dict) -> float:
    """The cost of a unit that fits a code's features, or solves the task: ``states x horizon x
    features`` (the states from ``states`` or ``radius``, one feature without a fitted code),
    summed over the ``trials`` ``(image, states)`` of a unit that runs several together.

    Parameters
    ----------
    settings : dict
        The run's resolved settings.
    unit : dict
        One of the experiment's units, whose keys override the settings'.

    Returns
    -------
    float
        The unit's work relative to the experiment's other units.
    """
    if "trials" in unit:
        rest = {key: value for key, value in unit.items() if key != "trials"}
        return sum(fitting_cost(settings, {**rest, "image": image, "states": n}) for image, n in unit["trials"])
    merged = {**settings, **unit}
    states = merged.get("states")
    if not isinstance(states, int):
        states = n_states_for_radius(merged["radius"])
    name = merged.get("representation")
    features = 1
    if isinstance(name, str) and merged.get("fitted", True) and name != "pixels":
        features = (get_representation(name).scale * merged.get("patch", 19)) ** 2
    return states * merged.get("horizon", 1) * features
