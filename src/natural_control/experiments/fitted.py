"""Shared by the experiments that compare fitted value iteration with the exact solvers."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..claims import state_label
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


FITTED_RTOL = 1e-6
"""The fitted policy counts as optimal from a start when its cost is within this of the optimum."""
COUNT_COLUMNS = ["group", "starts", "infeasible", "greedy_suboptimal", "greedy_optimal", "fitted_optimal",
                 "fitted_worse", "median_excess_percent", "max_ratio"]
EXTREME_COLUMNS = ["group", "extreme", "state", "optimal", "greedy", "fitted"]


def is_greedy_suboptimal(row: dict) -> bool:
    return row["optimal"] < FEASIBLE and not np.isclose(row["greedy"], row["optimal"], rtol=1e-9, atol=0)


def greedy_suboptimal(rows: list[dict]) -> list[dict]:
    """Feasible starts where the greedy policy costs more than the optimal one."""
    return [r for r in rows if is_greedy_suboptimal(r)]


def count_table(rows: list[dict], groups: dict[str, Callable[[dict], bool]]) -> list[dict]:
    """Per group of starts: how many, infeasible, greedy suboptimal or optimal (feasible), and
    where fitted values exist, how often the fitted policy is optimal and by how much it is worse."""
    table = []
    for name, member in groups.items():
        mine = [r for r in rows if member(r)]
        feasible = np.array([r["optimal"] < FEASIBLE for r in mine], dtype=bool)
        suboptimal = np.array([is_greedy_suboptimal(r) for r in mine], dtype=bool)
        optimal = np.array([r["optimal"] for r in mine])[feasible]
        fitted = np.array([r.get("fitted", np.nan) for r in mine], dtype=float)[feasible]
        worse = ~np.isclose(fitted, optimal, rtol=FITTED_RTOL, atol=0)
        ratio = fitted[worse] / optimal[worse]
        has_fit = bool(len(fitted)) and not np.isnan(fitted).all()
        table.append({
            "group": name, "starts": len(mine), "infeasible": int((~feasible).sum()),
            "greedy_suboptimal": int(suboptimal.sum()), "greedy_optimal": int((feasible & ~suboptimal).sum()),
            "fitted_optimal": int((~worse).sum()) if has_fit else math.nan,
            "fitted_worse": int(worse.sum()) if has_fit else math.nan,
            "median_excess_percent": float(np.median(ratio - 1) * 100) if has_fit and len(ratio) else math.nan,
            "max_ratio": float(ratio.max()) if has_fit and len(ratio) else math.nan,
        })
    return table


def extreme_table(rows: list[dict], group: str) -> list[dict]:
    """The lowest and highest optimal cost among greedy-suboptimal and among greedy-optimal
    feasible starts (the paper's Figure 8 discussion)."""
    table = []
    for kind, member in (("greedy suboptimal", is_greedy_suboptimal),
                         ("greedy optimal", lambda r: r["optimal"] < FEASIBLE and not is_greedy_suboptimal(r))):
        mine = [r for r in rows if member(r)]
        for extreme, pick in (("lowest", min), ("highest", max)):
            if mine:
                r = pick(mine, key=lambda r: r["optimal"])
                table.append({"group": group, "extreme": f"{extreme} optimal cost, {kind}",
                              "state": state_label(((r["ax"], r["ay"]), (r["bx"], r["by"]))),
                              **{k: r.get(k, math.nan) for k in ("optimal", "greedy", "fitted")}})
    return table


def plot_starts(rows: list[dict], title: str, window: tuple[int, int], every_start: bool = False):
    """Optimal, greedy and fitted cost for each start with a suboptimal greedy policy (the
    paper's view, with a close-up); with ``every_start``, a third panel of fitted over optimal
    cost from every feasible start, trained and untrained marked apart."""
    from matplotlib.ticker import FuncFormatter

    from ..plotting import FITTED, GREEDY, OPTIMAL, figure, legend_outside

    starts = greedy_suboptimal(rows)
    index = np.arange(1, len(starts) + 1)
    fig, axes = figure(ncols=3 if every_start else 2, width=4.6, height=4.2)
    ax, zoom = axes[:2]
    series = [("optimal", OPTIMAL), ("greedy", GREEDY), ("fitted", FITTED)]
    lo, hi = window if window[1] <= len(starts) else (max(1, len(starts) // 2 - 25), len(starts) // 2 + 25)
    part = slice(lo - 1, hi)
    for key, style in series:
        ax.plot(index, [r[key] for r in starts], **{**style, "markersize": 2})
        zoom.plot(index[part], [r[key] for r in starts[part]], **{**style, "markersize": 5})
    ax.axvspan(lo, hi, color="0.85", zorder=0)
    ax.set(yscale="log", xlabel="greedy-suboptimal start (state order)", ylabel="expected total cost",
           title=f"the {len(starts)} starts with a suboptimal greedy policy")
    zoom.set(xlabel="greedy-suboptimal start (state order)", ylabel="expected total cost",
             title=f"close-up: starts {lo}-{hi}")
    legend = legend_outside(fig, ax, markerscale=2)
    if every_start:
        every = axes[2]
        feasible = [r for r in rows if r["optimal"] < FEASIBLE]
        for trained, style in ((True, {"color": "tab:green", "marker": "o", "label": "trained start"}),
                               (False, {"color": "tab:purple", "marker": "s", "label": "untrained start"})):
            mine = [(i, r["fitted"] / r["optimal"]) for i, r in enumerate(feasible, start=1) if r["trained"] == trained]
            every.plot(*zip(*mine), linestyle="none", markersize=2.5, mfc="none", **style)
        every.axhline(1.0, color="black", lw=0.8)
        plain = FuncFormatter(lambda y, _: f"{y:g}")
        every.yaxis.set_major_formatter(plain)
        every.yaxis.set_minor_formatter(plain)
        every.set(yscale="log", xlabel="feasible start (state order)", ylabel="fitted / optimal expected cost",
                  title=f"every feasible start ({len(feasible)})")
        legend.remove()
        handles = [*ax.get_legend_handles_labels()[0], *every.get_legend_handles_labels()[0]]
        fig.legend(handles, [h.get_label() for h in handles], loc="outside lower center", ncols=5, markerscale=2)
    fig.suptitle(title)
    return fig
