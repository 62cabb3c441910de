"""Figures 7 and 9 with the paper's solver: fitted value iteration by LSQR at tolerance 1e-6, the
published code's, where `tracking-cost` and `partial-training` use the direct solver (one
factorisation, the exact minimum-norm fit).

LSQR stops at a relative residual of 1e-6, so its fit is not the exact one and its policy could
differ; each unit also fits by the direct solver on the same design matrix, so the two policies
are compared from every start.
"""

from __future__ import annotations

import numpy as np

from ..engine.contract import Experiment
from ..engine.kinds import Integer
from ..engine.schema import Setting
from ..learning.fvi import partial_training_set
from ..model.task import OUTSIDE_PENALTY, TrackingTask, n_states_for_radius, radius_for_states
from ..reporting.claims import Claim, state_label, value_at
from .shared import fitted
from .shared.fitted import FIGURE7, FIT_SCHEMA, costs, fit_policy, greedy_suboptimal_mask, is_optimal, subset_row
from .shared.needs import Request, needs_from
from .shared.settings import (
    DTYPE,
    FRACTION,
    HORIZON,
    IMAGES,
    OPTIMAL_START,
    RADIUS,
    REPRESENTATION,
    REPRESENTATION_LIST,
    SOLVER,
    STATE_GROUPS,
    P,
)
from .shared.task import fitting_cost

NAME = "paper-solver"
PAPER = "Figure 7, Figure 9"
TITLE = "Fitted value iteration with the paper's LSQR solver beside the direct solver"
COLUMNS = [
    "figure",
    "representation",
    "states",
    "trained",
    "horizon",
    "p",
    "start_optimal",
    "fitted_optimal_share",
    "suboptimal_optimal_share",
    "direct_optimal_share",
    "same_cost_share",
    "iterations_mean",
    "iterations_max",
    "periods_at_maxit",
]
"""A unit's row: over every feasible start, the share where the LSQR-fitted policy is optimal, over
the greedy-suboptimal ones too, the direct solver's share, and where the two cost the same; the
LSQR iterations per period (mean, most, and how many periods ran out of iterations)."""
SCHEMA = {
    **FIT_SCHEMA,
    "solver": SOLVER.at("lsqr"),
    "dtype": DTYPE.at("float64"),
    "images": IMAGES.at("dead-leaves:800:1", "dead-leaves:2844"),  # quick: few LSQR iterations a period
    "representations": REPRESENTATION_LIST.at(["whitened", "sparse-x4"]),
    "states": STATE_GROUPS.at([[243], [1323]]),
    "horizon": HORIZON.at(30),
    "p": P.at(0.75),
    "optimal_start": OPTIMAL_START,
    "partial_representation": REPRESENTATION.at("sparse-x4"),
    "partial_radius": RADIUS.at(10),
    "partial_horizon": Setting(Integer(1), "Figure 9's number of periods N").at(400),
    "partial_p": Setting(P.kind, "Figure 9's target chain parameter p").at(0.4),
    "fraction": FRACTION.at(0.78),
}


def _figure_settings(settings: dict, figure: str) -> dict:
    """The fit settings of one figure's units: Figure 9's horizon and p in place of Figure 7's."""
    if figure == "7":
        return settings
    return {**settings, "horizon": settings["partial_horizon"], "p": settings["partial_p"]}


def units(settings: dict) -> list[dict]:
    return [
        *(
            {"figure": "7", "representation": name, "states": n}
            for name, counts in zip(settings["representations"], settings["states"])
            for n in counts
        ),
        {
            "figure": "9",
            "representation": settings["partial_representation"],
            "states": n_states_for_radius(settings["partial_radius"]),
        },
    ]


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: fitted value iteration with its figure's settings (Figure 9's on ``fraction`` of the states)."""
    fraction = settings["fraction"] if unit["figure"] == "9" else 1.0
    figure_settings = _figure_settings(settings, unit["figure"])
    return [
        fitted.fit_request(
            figure_settings, settings["images"], unit["representation"], unit["states"], sources, fraction
        )
    ]


def validate(settings: dict) -> None:
    fitted.check_state_groups(settings)
    for unit in units(settings):
        if unit["figure"] == "7":
            TrackingTask(radius_for_states(unit["states"]), settings["p"], settings["boundary"]).index(
                *settings["optimal_start"]
            )
    for figure in ("7", "9"):
        mine = [unit for unit in units(settings) if unit["figure"] == figure]
        trials = [(settings["images"], unit["representation"], unit["states"]) for unit in mine]
        fitted.check_units(_figure_settings(settings, figure), trials, requests, mine)


def run_unit(settings: dict, figure: str, representation: str, states: int) -> list[dict]:
    figure_settings = _figure_settings(settings, figure)
    task = TrackingTask(radius_for_states(states), figure_settings["p"], settings["boundary"])
    training = partial_training_set(task, settings["fraction"]) if figure == "9" else None
    optimal, greedy, cost, fit = costs(figure_settings, task, representation, training)
    direct = fit_policy({**figure_settings, "solver": "direct"}, task, representation, training).policy_cost(task)
    feasible = optimal < OUTSIDE_PENALTY
    start = task.index(*settings["optimal_start"]) if figure == "7" else None

    def share(policy: np.ndarray, starts: np.ndarray) -> float:
        return subset_row(optimal, greedy, policy, starts)["fitted_optimal_share"]

    return [
        {
            "figure": figure,
            "representation": representation,
            "states": states,
            "trained": task.n_states if training is None else len(training),
            "horizon": figure_settings["horizon"],
            "p": figure_settings["p"],
            "start_optimal": None if start is None else bool(is_optimal(cost[start], optimal[start])),
            "fitted_optimal_share": share(cost, feasible),
            "suboptimal_optimal_share": share(cost, greedy_suboptimal_mask(optimal, greedy)),
            "direct_optimal_share": share(direct, feasible),
            "same_cost_share": float(is_optimal(cost[feasible], direct[feasible]).mean()),
            "iterations_mean": float(fit.iterations.mean()),
            "iterations_max": int(fit.iterations.max()),
            "periods_at_maxit": int((fit.iterations >= settings["maxit"]).sum()),
        }
    ]


def _lsqr_loses(tables) -> float | None:
    """Reader: the largest share of feasible starts where the direct solver's policy is optimal and
    LSQR's is not, over the units (None without rows).
    """
    rows = tables["rows"]
    return max((r["direct_optimal_share"] - r["fitted_optimal_share"] for r in rows), default=None)


CLAIMS = [
    *(
        Claim(
            f"Figure 7 with the paper's solver (LSQR, tol 1e-6): fitted VI with {name} is optimal at {n} states "
            f"from {state_label(SCHEMA['optimal_start'].quick)} (N=30, p=0.75)",
            True,
            value_at("start_optimal", figure="7", representation=name, states=n),
            requires={"representations": [name], **FIGURE7},
            fitted=True,
        )
        for name, n in (("whitened", 243), ("sparse-x4", 1323))
    ),
    *(
        Claim(
            f"Figure 7 with the paper's solver (LSQR, tol 1e-6): fitted VI with {name} is optimal from every "
            f"feasible start at {n} states (the share)",
            1,
            value_at("fitted_optimal_share", figure="7", representation=name, states=n),
            requires={"representations": [name], **FIGURE7},
            fitted=True,
        )
        for name, n in (("whitened", 243), ("sparse-x4", 1323))
    ),
    Claim(
        "Figure 9 with the paper's solver (LSQR, tol 1e-6): trained on 78% of the states, the fitted policy is "
        "optimal from every greedy-suboptimal start (the share; R=10, N=400, p=0.4)",
        1,
        value_at("suboptimal_optimal_share", figure="9"),
        requires={"partial_radius": 10, "partial_horizon": 400, "partial_p": 0.4, "fraction": 0.78},
        fitted=True,
        note="whether the 78% set suffices depends on the image even for the exact fit: direct_optimal_share in "
        "paper-solver.csv is the direct solver's share on the same design matrix",
    ),
    Claim(
        "LSQR at the paper's tolerance loses no start the direct solver's exact fit makes optimal (the largest "
        "share of feasible starts optimal by the direct fit only)",
        0,
        _lsqr_loses,
        fitted=True,
        ours=True,
        note="each unit fits both solvers on the same design matrix",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    rows = tables["rows"]
    t2 = "; ".join(
        f"Figure {r['figure']} {r['representation']} at {r['states']}: {r['iterations_mean']:.0f} mean, "
        f"{r['iterations_max']} most"
        for r in rows
    )
    return (
        f"Fitted value iteration by LSQR (tol {settings['tol']:g}, at most {settings['maxit']} iterations a period, "
        f"from zero each period as MATLAB's lsqr) on {settings['images']}, beside the direct solver on the same "
        "design matrix: the share of feasible starts where each fitted policy is optimal, and for Figure 9 (the "
        f"{settings['fraction']:.0%} training set) the share of greedy-suboptimal starts. Figure 7: N = "
        f"{settings['horizon']}, p = {settings['p']:g}, and whether each is optimal from "
        f"{state_label(settings['optimal_start'])}; Figure 9: R = {settings['partial_radius']}, N = "
        f"{settings['partial_horizon']}, p = {settings['partial_p']:g}. LSQR iterations per period: {t2}."
    )


def plot(rows: list[dict], settings: dict):
    from ..reporting.plotting import figure, legend_outside

    fig, (share, iterations) = figure(ncols=2, width=5.0, height=4.0)
    labels = [f"Fig. {r['figure']}\n{r['representation']}\n{r['states']}" for r in rows]
    x = np.arange(len(rows))
    width = 0.38
    share.bar(x - width / 2, [r["fitted_optimal_share"] for r in rows], width, color="tab:blue", label="LSQR")
    share.bar(x + width / 2, [r["direct_optimal_share"] for r in rows], width, color="tab:gray", label="direct")
    share.set_xticks(x, labels, fontsize=8)
    share.set(ylim=(0, 1.05), ylabel="share of feasible starts where fitted VI is optimal", title="optimal starts")
    iterations.bar(x, [r["iterations_mean"] for r in rows], 0.6, color="tab:blue", label="mean")
    iterations.plot(x, [r["iterations_max"] for r in rows], "_", color="black", ms=20, mew=2, label="most")
    iterations.set_xticks(x, labels, fontsize=8)
    iterations.set(yscale="log", ylabel="LSQR iterations per period", title="LSQR iterations per period")
    legend_outside(fig, share, fontsize=8)
    iterations.legend(fontsize=8)
    fig.suptitle(f"{TITLE}\n{settings['images']}")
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
    validate=validate,
)
