"""Shared by the experiments that compare fitted value iteration with the exact solvers."""

from __future__ import annotations

import numpy as np

from ..fvi import fitted_value_iteration
from ..images import check_source
from ..least_squares import check_solver
from ..progress import bar
from ..representations import check_representation, design_matrix
from ..solvers import dynamic_programming, evaluate_policy, greedy_controls
from ..task import TrackingTask, validate_parameters

FEASIBLE = 1e6
"""Starts whose optimal value reaches this leave D under reference semantics: infeasible."""


def check_fit_settings(images: list[str], representations: list[str], solver: str) -> None:
    """Image sources, representation names and the solver, checked before any work."""
    for image in images:
        check_source(image)
    for name in representations:
        check_representation(name)
    check_solver(solver)


def validate(settings: dict) -> None:
    validate_parameters(settings.get("radius", 1), settings["p"], settings["boundary"])
    check_fit_settings([settings["images"]], settings.get("representations", [settings.get("representation")]),
                       settings["solver"])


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
