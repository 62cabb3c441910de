"""The cost over the horizon that Figures 5 and 6 share: the optimal, greedy and fitted policies'
curves from given starts, the fitted network they use, and the claim that fitted VI gives the
optimal curves.
"""

from __future__ import annotations

import numpy as np

from ...model.solvers import dynamic_programming, evaluate_policy, greedy_controls
from ...model.task import OUTSIDE_PENALTY, TrackingTask, n_states_for_radius
from ...reporting.claims import Claim, format_number
from . import fitted
from .needs import Request
from .settings import DTYPE, IMAGES, REPRESENTATION
from .task import exact_request

FITTED_SCHEMA = {
    "representation": REPRESENTATION.at("sparse-x4"),
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
    **fitted.FIT_SCHEMA,
    "dtype": DTYPE.at("float64"),
}
"""The network of the paper's check that fitted value iteration gives the exact optimal curves."""


OPTIMAL_CYCLE = (((0, 1), (0, 0)), ((0, 0), (1, 1)), ((0, 0), (0, 1)))


GREEDY_CYCLE = (((0, 0), (0, 0)), ((0, -1), (1, 1)), ((0, -1), (0, 1)))


def curve_requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's steps (``needs.Requests``): the exact solvers' curves, then the fitted network's on
    the task at ``radius`` (any unit: ``p`` changes neither's memory).
    """
    n = n_states_for_radius(settings["radius"])
    return [
        exact_request(settings["radius"], settings["horizon"]),
        fitted.fit_request(settings, settings["images"], settings["representation"], n, sources),
    ]


def check_fitted(settings: dict, p: float, units: list[dict]) -> None:
    """The fitted network's settings and each of ``units``' steps (``fitted.check_units`` with
    ``curve_requests``); ``p`` is one of the unit's, as the task's parameters are checked for it.
    """
    n = n_states_for_radius(settings["radius"])
    fitted.check_units(
        {**settings, "p": p}, [(settings["images"], settings["representation"], n)], curve_requests, units
    )


def horizon_values(task: TrackingTask, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """The optimal and the greedy policy's values of every state at every period of an N-period
    problem, from one backward pass each: the task is time-invariant, so the cost-to-go at period
    k of an N-period problem is the value of an (N - k)-period one (row ``N - h``: ``h`` periods).
    """
    return dynamic_programming(task, horizon).values, evaluate_policy(task, greedy_controls(task), horizon)


def horizon_curves(task: TrackingTask, horizon: int, *starts, values=None) -> list[tuple[float, ...]]:
    """(optimal from ``starts[0]``, greedy from ``starts[1]``, optimal from ``starts[2]``, ...)
    total cost for every horizon 1..N (``values``: ``horizon_values``' pair, computed if not given).
    """
    values = values or horizon_values(task, horizon)
    columns = [values[j % 2][:, task.index(*start)] for j, start in enumerate(starts)]
    return [tuple(float(c[horizon - h]) for c in columns) for h in range(1, horizon + 1)]


def greedy_suboptimal_shares(values: tuple[np.ndarray, np.ndarray], horizon: int) -> list[float]:
    """For every horizon 1..N, the share of feasible starts from which the greedy policy costs
    more than the optimal one (``values``: ``horizon_values``' pair).
    """
    optimal, greedy = (v[horizon - 1 :: -1] for v in values)  # row h - 1: the h-period problem
    shares = fitted.greedy_suboptimal_mask(optimal, greedy).sum(axis=1) / (optimal < OUTSIDE_PENALTY).sum(axis=1)
    return [float(share) for share in shares]


def fitted_curves(settings: dict, task: TrackingTask, *starts) -> list[tuple[float, ...]]:
    """The fitted-VI policy's expected total cost from each of ``starts`` for every horizon 1..N,
    from one fit over N periods: as in ``horizon_curves``, its last h periods are an h-period fit.
    """
    horizon = settings["horizon"]
    fit = fitted.fit_policy(settings, task, settings["representation"])
    values = evaluate_policy(task, fit.controls, horizon)
    return [tuple(float(values[horizon - h, task.index(*start)]) for start in starts) for h in range(1, horizon + 1)]


def fitted_differs(tables) -> str | None:
    """Reader: the curves (``p`` or ``start``, then N) at which the fitted policy's cost differs from
    the optimal one (relative ``fitted.FITTED_RTOL``), joined by ', '; 'none' where it never does.
    """
    rows = tables["rows"]
    if not rows:
        return None
    curve = "p" if "p" in rows[0] else "start"
    differs = [
        f"{curve} {format_number(r[curve])} N={r['horizon']}"
        for r in rows
        if not fitted.is_optimal(r["fitted"], r["optimal"])
    ]
    shown = differs[:5] + ([f"{len(differs) - 5} more"] if len(differs) > 5 else [])
    return ", ".join(shown) or "none"


def fitted_claim(figure: str, curves: str) -> Claim:
    """The paper's statement that fitted VI and dynamic programming give identical curves on ``figure``
    (one curve per ``curves``), by-rank with sparse-x4: its 1444 features interpolate R = 4's 243 states.
    """
    return Claim(
        f"{figure}: fitted VI (sparse-x4) and dynamic programming give the same optimal cost at every N {curves} "
        "(where they differ)",
        "none",
        fitted_differs,
        requires={"representation": "sparse-x4", "radius": 4},
        fitted=True,
        kind="by-rank",
        note=f"the paper: 'found using both fitted value iteration and the dynamic programming algorithm, with both "
        f"approaches yielding identical results'; {fitted.INTERPOLATES}",
    )
