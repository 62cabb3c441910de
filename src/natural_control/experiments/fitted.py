"""Shared by the experiments that compare fitted value iteration with the exact solvers."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..images import check_source
from ..fvi import fitted_value_iteration
from ..least_squares import SOLVER_KINDS
from ..progress import bar
from ..representations import REPRESENTATIONS, design_matrix
from ..solvers import dynamic_programming, evaluate_policy, greedy_controls
from ..task import TrackingTask, validate_parameters

FEASIBLE = 1e6
"""Starts whose optimal value reaches this leave D under reference semantics: infeasible."""


def validate(settings: dict) -> None:
    validate_parameters(settings.get("radius", 1), settings["p"], settings["boundary"])
    check_source(settings["images"])
    names = settings.get("representations", [settings.get("representation")])
    for name in names:
        if name not in REPRESENTATIONS:
            raise InputError(f"unknown representation {name!r}; choose from {', '.join(REPRESENTATIONS)}.")
    if settings["solver"] not in SOLVER_KINDS:
        raise InputError(f"unknown solver {settings['solver']!r}; choose one of {', '.join(SOLVER_KINDS)}.")


def costs(settings: dict, task: TrackingTask, representation: str, training: np.ndarray | None = None):
    """Expected total cost from every start of the optimal, greedy and fitted policies."""
    horizon = settings["horizon"]
    phi = design_matrix(settings["images"], representation, task.n_states, patch=settings["patch"],
                        extraction=settings["extraction"], seed=settings["seed"],
                        dtype=np.dtype(settings["dtype"]))
    with bar(total=horizon, desc=f"fitted value iteration ({settings['solver']})", unit="period",
             leave=False) as periods:
        fit = fitted_value_iteration(task, phi, horizon, solver=settings["solver"], training=training,
                                     tol=settings["tol"], maxit=settings["maxit"], progress=periods.update)
    del phi
    optimal = dynamic_programming(task, horizon).values[0]
    greedy = evaluate_policy(task, greedy_controls(task), horizon)[0]
    return optimal, greedy, fit.policy_cost(task), fit


def per_state_rows(task: TrackingTask, optimal, greedy, fitted, **extra) -> list[dict]:
    """One row per state in state order: ``ax,ay,bx,by,optimal,greedy,fitted`` (+ extras)."""
    a, b = task.a, task.b
    return [
        {"ax": int(a[i, 0]), "ay": int(a[i, 1]), "bx": int(b[i, 0]), "by": int(b[i, 1]),
         "optimal": float(optimal[i]), "greedy": float(greedy[i]), "fitted": float(fitted[i]),
         **{key: value[i] for key, value in extra.items()}}
        for i in range(task.n_states)
    ]


def greedy_suboptimal(rows: list[dict]) -> list[dict]:
    """Feasible starts where the greedy policy costs more than the optimal one."""
    return [r for r in rows if r["optimal"] < FEASIBLE and not np.isclose(r["greedy"], r["optimal"], rtol=1e-9, atol=0)]


def plot_starts(rows: list[dict], title: str, window: tuple[int, int]):
    """Optimal, greedy and fitted cost for each start with a suboptimal greedy policy."""
    from ..plotting import FITTED, GREEDY, OPTIMAL, figure

    starts = greedy_suboptimal(rows)
    index = np.arange(1, len(starts) + 1)
    fig, (ax, zoom) = figure(ncols=2, width=5.0, height=4.2)
    series = [("optimal", OPTIMAL), ("greedy", GREEDY), ("fitted", FITTED)]
    lo, hi = window if window[1] <= len(starts) else (max(1, len(starts) // 2 - 25), len(starts) // 2 + 25)
    part = slice(lo - 1, hi)
    for key, style in series:
        ax.plot(index, [r[key] for r in starts], **{**style, "markersize": 2})
        zoom.plot(index[part], [r[key] for r in starts[part]], **{**style, "markersize": 5})
    ax.axvspan(lo, hi, color="0.85", zorder=0)
    ax.set(yscale="log", xlabel="initial state index", ylabel="expected total cost",
           title=f"all {len(starts)} starts with a suboptimal greedy policy")
    zoom.set(xlabel="initial state index", ylabel="expected total cost", title=f"close-up: starts {lo}-{hi}")
    ax.legend(loc="lower right", markerscale=3)
    fig.suptitle(title)
    return fig
