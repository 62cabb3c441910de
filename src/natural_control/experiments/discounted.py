"""Appendix A3: discounted cost ratio of greedy to optimal, closed form versus policy evaluation."""

from __future__ import annotations

import numpy as np

from ..engine.compound import ListOf
from ..engine.contract import Experiment
from ..engine.kinds import Integer, Number
from ..engine.schema import Setting
from ..model.solvers import discounted_ratio, dynamic_programming, evaluate_discounted, greedy_controls
from ..model.task import TrackingTask, chain_matrix
from ..reporting.claims import Claim, state_label
from ..reporting.plotting import figure, legend_outside
from .shared.needs import Request, check_requests, needs_from
from .shared.settings import APPENDIX_P, BOUNDARY, GREEDY_START, OPTIMAL_START, RADIUS, P
from .shared.task import check_task, exact_request, fitting_cost

NAME = "discounted"
PAPER = "Appendix A3"
TITLE = "Discounted infinite horizon: greedy / optimal expected cost"
COLUMNS = ["p", "alpha", "optimal", "greedy", "ratio", "closed_form", "limit"]
SCHEMA = {
    "radius": RADIUS.at(4),
    "p": P.many("target chain parameters p").at(APPENDIX_P),
    "alpha": Setting(ListOf(Number(0, 1, open_low=True, open_high=True)), "discount factors alpha").at(
        [round(float(a), 2) for a in np.linspace(0.05, 0.95, 19)] + [0.99, 0.9999]
    ),
    "policy_horizon": Setting(Integer(1), "horizon whose period-0 DP policy is the stationary optimal policy").at(300),
    "optimal_start": OPTIMAL_START,
    "greedy_start": GREEDY_START,
    "boundary": BOUNDARY.at("reference"),
}


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: the long-horizon dynamic programme whose period-0 policy it evaluates."""
    return [exact_request(settings["radius"], settings["policy_horizon"])]


def validate(settings: dict) -> None:
    check_task(
        settings, settings["p"], settings["policy_horizon"], [settings["optimal_start"], settings["greedy_start"]]
    )
    check_requests(requests, settings, units(settings))


def units(settings: dict) -> list[dict]:
    return [{"p": p} for p in settings["p"]]


def run_unit(settings: dict, p: float) -> list[dict]:
    """The stationary optimal policy is the long-horizon DP policy at period 0 (Table t2)."""
    task = TrackingTask(settings["radius"], p, settings["boundary"])
    optimal_policy = dynamic_programming(task, settings["policy_horizon"]).controls[0]
    greedy_policy = greedy_controls(task)
    i_opt, i_greedy = task.index(*settings["optimal_start"]), task.index(*settings["greedy_start"])
    rows = []
    for alpha in settings["alpha"]:
        optimal = evaluate_discounted(task, optimal_policy, alpha)[i_opt]
        greedy = evaluate_discounted(task, greedy_policy, alpha)[i_greedy]
        rows.append(
            {
                "p": p,
                "alpha": alpha,
                "optimal": optimal,
                "greedy": greedy,
                "ratio": greedy / optimal,
                "closed_form": discounted_ratio(p, alpha),
                "limit": 1 + 1 / (1 - p) if p < 1 else np.inf,
            }
        )
    return rows


def plot(rows: list[dict], settings: dict):
    import matplotlib

    fig, (ax,) = figure(width=6.0, height=4.5)
    fine = np.linspace(min(settings["alpha"]), max(settings["alpha"]), 200)
    colours = matplotlib.colormaps["tab10"](np.arange(len(settings["p"])) % 10)
    for colour, p in zip(colours, settings["p"]):
        mine = [r for r in rows if r["p"] == p]
        ax.plot(fine, [discounted_ratio(p, a) for a in fine], "-", color=colour, lw=1.2)
        ax.plot(
            [r["alpha"] for r in mine], [r["ratio"] for r in mine], "o", color=colour, mfc="none", label=f"p = {p:g}"
        )
    ax.plot([], [], "k-", lw=1.2, label=r"closed form $\alpha + \alpha^2/(1-\alpha p)$")
    ax.plot([], [], "ko", mfc="none", label="policy evaluation")
    starts = (
        f"greedy from $i^G_1$ = {state_label(settings['greedy_start'])} / "
        f"optimal from $i^*_1$ = {state_label(settings['optimal_start'])}"
    )
    ax.set(
        title=f"{TITLE}\n{starts}",
        xlabel=r"discount factor $\alpha$",
        ylabel=r"$J^G(i^G_1)\,/\,J^*(i^*_1)$ (log scale)",
        yscale="log",
    )
    legend_outside(fig, ax)
    return fig


def _worst_gap(tables) -> float | None:
    """Largest relative gap between policy evaluation and the closed form over all p and alpha."""
    return max((abs(r["ratio"] / r["closed_form"] - 1) for r in tables["rows"]), default=None)


def _scaled(read, factor: float):
    """Reader: another reader's value times ``factor`` (None where it has none)."""

    def scaled(tables):
        value = read(tables)
        return None if value is None else value * factor

    return scaled


def _steady_state_gap(p: float) -> float:
    """Largest gap between the chain's stationary probabilities of s, d, r at ``p`` (the left
    eigenvector of eigenvalue 1) and the paper's 1/4, 1/4, 1/2.
    """
    values, vectors = np.linalg.eig(chain_matrix(p).T)
    stationary = np.real(vectors[:, np.argmin(abs(values - 1))])
    stationary /= stationary.sum()
    r, s, d = stationary  # MOVES order
    return float(np.max(abs(np.array([s, d, r]) - [0.25, 0.25, 0.5])))


def _aperiodic(ps: list[float]) -> bool:
    """Whether the chain is aperiodic (and irreducible) at every p of ``ps``: some power of its
    matrix is positive everywhere (Wielandt's bound: the power (3 - 1)^2 + 1 = 5 suffices).
    """
    return all((np.linalg.matrix_power(chain_matrix(p), 5) > 0).all() for p in ps)


def _near_one(p: float):
    """Reader: the evaluated ratio at p and the largest alpha."""

    def read(tables):
        mine = [r for r in tables["rows"] if r["p"] == p]
        return max(mine, key=lambda r: r["alpha"])["ratio"] if mine else None

    return read


CLAIMS = [
    Claim(
        "the discounted ratio greedy/optimal is alpha + alpha^2/(1 - alpha p) for every p and alpha "
        "(largest relative gap)",
        0,
        _worst_gap,
        tolerance=1e-9,
        why="exact costs against a closed form: floating-point rounding alone, orders of magnitude below 1e-9",
    ),
    Claim(
        "as alpha -> 1 the ratio tends to 1 + 1/(1-p) = 2 at p=0 (alpha = 0.9999)",
        2,
        _near_one(0.0),
        tolerance=1e-3,
        relative=True,
        why="alpha = 0.9999 stops short of the limit: the closed form is 1.5e-4 below it",
    ),
    Claim(
        "as alpha -> 1 the ratio tends to 1 + 1/(1-p) = 5 at p=0.75 (alpha = 0.9999)",
        5,
        _near_one(0.75),
        tolerance=1e-3,
        relative=True,
        why="alpha = 0.9999 stops short of the limit: the closed form is 4.2e-4 below it",
    ),
    Claim(
        "as p -> 1 the alpha -> 1 ratio tends to 1/(1-p): (1-p) x the ratio is 1 at p = 0.99 (alpha = 0.9999)",
        1,
        _scaled(_near_one(0.99), 1 - 0.99),
        tolerance=0.02,
        relative=True,
        why="1 + 1/(1-p) is 1/(1-p) to within 1 - p = 1% at p = 0.99, and alpha < 1 moves it by less",
    ),
    Claim(
        "at p = 1 the ratio diverges as 1/(1-alpha): (1-alpha) x the ratio is 1 at alpha = 0.9999",
        1,
        _scaled(_near_one(1.0), 1 - 0.9999),
        tolerance=1e-3,
        relative=True,
        requires={"alpha": [0.9999]},
        why="the closed form gives (1 - alpha) x the ratio = alpha, 1e-4 below 1 at alpha = 0.9999",
        note="the closed form at p = 1 is alpha/(1 - alpha)",
    ),
    Claim(
        "at p = 0.5 the chain's steady-state probabilities of s, d, r are 1/4, 1/4, 1/2 (Appendix A1; largest gap)",
        0,
        lambda tables: _steady_state_gap(0.5),
        tolerance=1e-12,
        why="an eigenvector of a 3 x 3 matrix: floating-point rounding alone, orders of magnitude below 1e-12",
        kind="calculated",
    ),
    Claim(
        f"the chain is aperiodic for 0 < p < 1 (Appendix A1): at every p = "
        f"{', '.join(f'{p:g}' for p in APPENDIX_P if 0 < p < 1)}",
        True,
        lambda tables: _aperiodic([p for p in APPENDIX_P if 0 < p < 1]),
        kind="calculated",
        note="some power of the chain's matrix is positive everywhere; at p = 0 the chain is the cycle r, s, d "
        "(period 3) and at p = 1 it never leaves r",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    return (
        f"Discounted infinite-horizon cost of the stationary greedy policy from "
        f"{state_label(settings['greedy_start'])} over that of the stationary optimal policy from "
        f"{state_label(settings['optimal_start'])} (R = {settings['radius']}), as in the appendix: circles by "
        "exact policy evaluation, lines the closed form. The circles should lie on the lines and approach "
        "1 + 1/(1-p) as alpha -> 1 for p < 1; at p = 1 the ratio is alpha/(1 - alpha), which diverges "
        "(log scale)."
    )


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
