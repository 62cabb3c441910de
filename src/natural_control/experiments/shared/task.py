"""What the experiments share about the task: its checks before any work, the exact solvers' needs and the
cost of a unit.
"""

from __future__ import annotations

from ...infra.errors import echo
from ...infra.resources import ROW_BYTES, Needs, value_tables
from ...model.solvers import validate_horizon
from ...model.task import TrackingTask, n_states_for_radius
from ...representations import get_representation
from .needs import Request


def check_task(settings: dict, ps: list[float], horizon: int, starts: list) -> None:
    """The task at ``radius`` for every ``p``, the horizon and the starts (inside D), before any work
    (the exact solvers' memory: ``exact_request``).
    """
    validate_horizon(horizon)
    for p in ps:
        task = TrackingTask(settings["radius"], p, settings["boundary"])
    for start in starts:
        task.index(*start)


def exact_request(radius: int, horizon: int, per_state_rows: bool = False) -> Request:
    """The exact solvers on the task at ``radius`` over ``horizon`` periods as a step of a unit
    (``needs.Request``): an optimal and a greedy value table, and a result row per state where
    ``per_state_rows``.
    """
    n = n_states_for_radius(radius)
    return f"the exact solvers on {echo(n)} states over {horizon} periods", Needs(
        value_tables(n, horizon, 2) + (n * ROW_BYTES if per_state_rows else 0)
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
