"""Control on untrained states: does storage capacity bring optimal control on states
the network was not trained on?

Fitted value iteration is trained on a fraction of the states, either SPEC's ordered set (the
partial-training rule: states with ``a_x >= 0 or a_y >= 0`` first, in state order) or a uniformly
random set drawn with the seed, and its policy is evaluated exactly from every feasible start
(optimal value below 1e6). Rows per (representation, training set, fraction) and subset of starts
(``trained``, ``untrained``, ``all``): the share of starts where the fitted policy is optimal
(relative 1e-6), the median and worst ratio of its expected cost to the optimal one, and the share
where greedy is optimal. The manifest adds, per unit, how many greedy-suboptimal starts the fitted
policy gets right and on how many other starts it is worse than optimal.
"""

from __future__ import annotations

import numpy as np

from ..engine.compound import ListOf
from ..engine.contract import Experiment
from ..engine.kinds import Choice
from ..engine.schema import REPRESENTATION_PARAMS, Setting
from ..infra.errors import unknown
from ..learning.fvi import check_fraction, partial_training_set
from ..model.task import OUTSIDE_PENALTY, TrackingTask, n_states_for_radius, radius_for_states, validate_parameters
from ..reporting.claims import Claim
from ..reporting.plotting import figure, legend_outside
from .shared.fitted import (
    FIT_SCHEMA,
    FITTED_RTOL,
    INTERPOLATES,
    check_units,
    costs,
    fit_request,
    is_optimal,
    subset_row,
)
from .shared.needs import Request, needs_from
from .shared.settings import (
    DTYPE,
    FRACTION,
    HORIZON,
    IMAGES,
    LASSO_PENALTY,
    NONZEROS,
    RADIUS,
    REPRESENTATION_LIST,
    P,
    representation_for,
)
from .shared.task import fitting_cost

NAME = "generalisation"
TITLE = "Fitted value iteration on untrained states"
PAPER = "Beyond the paper"
COLUMNS = [
    "representation",
    "training_set",
    "fraction",
    "subset",
    "starts",
    "fitted_optimal_share",
    "median_ratio",
    "worst_ratio",
    "greedy_optimal_share",
]
TRAINING_SETS = ("ordered", "random")
SUBSETS = ("trained", "untrained", "all")

SCHEMA = {
    "representations": REPRESENTATION_LIST.at(
        ["raw", "whitened", "sparse-x4", "sparse-x16", "omp-x4", "random-relu-x4"]
    ),
    "training_sets": Setting(
        ListOf(Choice(TRAINING_SETS)), "kinds of training set: ordered (SPEC's) and/or random (seeded)"
    ).at(["ordered", "random"]),
    "fractions": FRACTION.many("shares of the states in the training set").at([0.5, 0.6, 0.7, 0.78, 0.9, 1.0]),
    "p": P.at(0.4),
    **FIT_SCHEMA,
    "dtype": DTYPE.at("float64"),
    "nonzeros": NONZEROS.at(36),
    "lasso_penalty": LASSO_PENALTY.at(0.02),
    "radius": RADIUS.at(7, 10),
    "horizon": HORIZON.at(100, 400),
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
}


def validate(settings: dict) -> None:
    validate_parameters(settings["radius"], settings["p"], settings["boundary"])
    n = n_states_for_radius(settings["radius"])
    check_units(
        settings, [(settings["images"], name, n) for name in settings["representations"]], requests, units(settings)
    )
    for name in settings["representations"]:
        representation_for(name, settings)


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: fitted value iteration with its code, trained on its ``fraction`` of the states."""
    n = n_states_for_radius(settings["radius"])
    return [fit_request(settings, settings["images"], unit["representation"], n, sources, unit["fraction"])]


def units(settings: dict) -> list[dict]:
    return [
        {"representation": name, "training_set": kind, "fraction": fraction}
        for name in settings["representations"]
        for kind in settings["training_sets"]
        for fraction in settings["fractions"]
    ]


def choose_training_set(task: TrackingTask, kind: str, fraction: float, seed: int = 0) -> np.ndarray:
    """Sorted indices of ``floor(fraction n)`` training states: SPEC's ordered set, or uniformly
    random without replacement from ``numpy.random.default_rng(seed)``.
    """
    check_fraction(fraction)
    if kind == "ordered":
        return partial_training_set(task, fraction)
    if kind == "random":
        size = int(np.floor(fraction * task.n_states))
        return np.sort(np.random.default_rng(seed).choice(task.n_states, size, replace=False))
    raise unknown("training set", kind, TRAINING_SETS)


def run_unit(settings: dict, representation: str, training_set: str, fraction: float) -> list[dict]:
    task = TrackingTask(settings["radius"], settings["p"], settings["boundary"])
    training = choose_training_set(task, training_set, fraction, settings["seed"])
    rep = representation_for(representation, settings)
    optimal, greedy, fitted, _ = costs(settings, task, rep, training)
    feasible = optimal < OUTSIDE_PENALTY
    trained = np.zeros(task.n_states, dtype=bool)
    trained[training] = True
    greedy_bad = feasible & ~is_optimal(greedy, optimal)
    fitted_ok = is_optimal(fitted, optimal)
    extra = {
        "training_states": int(trained.sum()),
        "states": task.n_states,
        "features": (rep.scale * settings["patch"]) ** 2,
        "greedy_suboptimal_starts": int(greedy_bad.sum()),
        "fitted_optimal_on_greedy_suboptimal": int((greedy_bad & fitted_ok).sum()),
        "fitted_worse_on_other_starts": int((feasible & ~greedy_bad & (fitted > optimal) & ~fitted_ok).sum()),
    }
    masks = {"trained": feasible & trained, "untrained": feasible & ~trained, "all": feasible}
    return [
        {
            "representation": representation,
            "training_set": training_set,
            "fraction": fraction,
            "subset": subset,
            **subset_row(optimal, greedy, fitted, masks[subset]),
            **extra,
        }
        for subset in SUBSETS
    ]


def summary(rows: list[dict], settings: dict) -> dict:
    """Which codes are optimal from every untrained start, and the greedy-suboptimal count per unit."""
    untrained = [r for r in rows if r["subset"] == "untrained" and r["starts"] > 0]
    always = sorted(
        {
            f"{r['representation']} ({r['training_set']}, {r['fraction']:g})"
            for r in untrained
            if r["fitted_optimal_share"] == 1.0
        }
    )
    units = [
        {
            k: r[k]
            for k in (
                "representation",
                "training_set",
                "fraction",
                "training_states",
                "greedy_suboptimal_starts",
                "fitted_optimal_on_greedy_suboptimal",
                "fitted_worse_on_other_starts",
            )
        }
        for r in rows
        if r["subset"] == "all"
    ]
    best = {}
    for r in untrained:
        key = r["representation"]
        best[key] = max(best.get(key, 0.0), r["fitted_optimal_share"])
    return {
        "optimal_rtol": FITTED_RTOL,
        "optimal_on_every_untrained_start": always,
        "best_untrained_optimal_share": best,
        "units": units,
        "code_params": {k: settings[k] for k in REPRESENTATION_PARAMS},
    }


def _best_untrained_share(tables) -> float | None:
    """The largest share of untrained starts where fitted VI is optimal, over every code, training
    set and fraction that leaves some feasible start untrained.
    """
    found = [r["fitted_optimal_share"] for r in tables["rows"] if r["subset"] == "untrained" and r["starts"] > 0]
    return max(found) if found else None


def _least_share_all_trained(tables) -> float | None:
    """The least share of feasible starts where fitted VI is optimal, over the codes with at least
    as many features as states, each trained on every state.
    """
    found = [
        r["fitted_optimal_share"]
        for r in tables["rows"]
        if r["subset"] == "all" and r["training_states"] == r["states"] and r["features"] >= r["states"]
    ]
    return min(found) if found else None


def _partition_share(representation: str):
    """Reader: over the ordered training sets of ``representation`` that leave out part of the
    relevant partition (the states with a non-negative coordinate of c - t, which the ordered set
    takes first), the greatest share of greedy-suboptimal starts where fitted VI is optimal.
    """

    def read(tables) -> float | None:
        shares = [
            r["fitted_optimal_on_greedy_suboptimal"] / r["greedy_suboptimal_starts"]
            for r in tables["rows"]
            if (r["representation"], r["training_set"], r["subset"]) == (representation, "ordered", "all")
            and r["greedy_suboptimal_starts"] > 0
            and r["training_states"] < r["states"] - 3 * radius_for_states(r["states"]) ** 2
        ]
        return max(shares) if shares else None

    return read


_REMAINS = (
    'the paper, on Figure 9: "Figure 9 shows these policies remain optimal under the proposed training strategy. '
    "However, further decreasing the size of the training set rapidly degrades performance as states from the "
    'relevant partition start to be left out of the training set."'
)
_STORES = (
    'the paper, on Figure 7: "a x4 sparse code can solve the benchmark optimally for 1323 states, but not for 1587 '
    '(>1444) states"'
)
CLAIMS = [
    Claim(
        "Figure 9: a smaller training set degrades the fitted policy: once the ordered set leaves out states with a "
        "non-negative coordinate, the share of greedy-suboptimal starts where fitted VI (sparse-x4) is optimal",
        1,
        _partition_share("sparse-x4"),
        compare="<",
        requires={"representations": ["sparse-x4"], "training_sets": ["ordered"]},
        fitted=True,
        note="read at this experiment's settings, Figure 9's own (R = 10, N = 400) at paper scale only; 'rapidly' is "
        f"not defined: the claim checks that the greatest share over such fractions is below 1; {_REMAINS}",
    ),
    Claim(
        "fitted VI does not carry optimal control to untrained states: over every code, training set and fraction "
        "below 1 it is optimal from fewer than half of the untrained starts (the largest share)",
        0.5,
        _best_untrained_share,
        compare="<",
        fitted=True,
        ours=True,
        note=f"storage capacity is no generalisation: the untrained states' values are never fitted; {_REMAINS}",
    ),
    Claim(
        "with every state trained, fitted VI with a code of at least as many features as states is optimal from "
        "every feasible start (the least share)",
        1,
        _least_share_all_trained,
        fitted=True,
        ours=True,
        kind="by-rank",
        note=f"the contrast to the untrained starts; {INTERPOLATES}; {_STORES}",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    return (
        f"Share of starts from which the fitted policy is optimal (relative {FITTED_RTOL:g}) against the "
        f"fraction of states it was trained on, one line per code, trained and untrained starts apart "
        f"(R = {settings['radius']}, N = {settings['horizon']}, p = {settings['p']}); the ordered training "
        "set is SPEC's, the random one is drawn with the seed. The question is whether any code gives "
        "optimal control on states it was not trained on."
    )


def plot(rows: list[dict], settings: dict):
    fig, axes = figure(ncols=2, width=5.2, height=4.4)
    names = list(dict.fromkeys(r["representation"] for r in rows))
    colours = dict(zip(names, [f"C{i}" for i in range(len(names))]))
    styles = {"ordered": ("-", "o"), "random": ("--", "s")}
    for ax, subset in zip(axes, ("trained", "untrained")):
        for name in names:
            for kind in dict.fromkeys(r["training_set"] for r in rows):
                mine = sorted(
                    (
                        r
                        for r in rows
                        if r["representation"] == name
                        and r["training_set"] == kind
                        and r["subset"] == subset
                        and r["starts"] > 0
                    ),
                    key=lambda r: r["fraction"],
                )
                if mine:
                    line, marker = styles.get(kind, ("-", "o"))
                    ax.plot(
                        [r["fraction"] for r in mine],
                        [r["fitted_optimal_share"] for r in mine],
                        line,
                        marker=marker,
                        markersize=4,
                        color=colours[name],
                        label=f"{name}, {kind}",
                    )
        greedy = [r for r in rows if r["subset"] == subset and r["starts"] > 0]
        if greedy:
            ax.plot(
                *zip(
                    *sorted(
                        {(r["fraction"], r["greedy_optimal_share"]) for r in greedy if r["training_set"] == "ordered"}
                        or {(r["fraction"], r["greedy_optimal_share"]) for r in greedy}
                    )
                ),
                ":",
                color="0.4",
                lw=1,
                label="greedy (ordered set's starts)",
            )
        ax.set(xlabel="training fraction", title=f"{subset} starts", ylim=(-0.03, 1.03))
    # one label for both panels, shorter than the axes: a label per panel, longer, reaches into the left panel
    axes[0].set_ylabel("share of starts where fitted VI is optimal")
    legend_outside(fig, axes[0], fontsize=8)  # below the axes: inside, it covered the untrained curves near 0
    fig.suptitle(
        f"{TITLE}: R = {settings['radius']}, N = {settings['horizon']}, p = {settings['p']:g}, {settings['images']}",
        fontsize=10,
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
    validate=validate,
    summary=summary,
)
