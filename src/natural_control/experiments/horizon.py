"""Figure 'result5' (Figure 5) and tables t2, t3: optimal versus greedy expected total cost as
the horizon grows, and the stationary policies on their three-state cycles.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..engine.contract import Experiment
from ..model.solvers import dynamic_programming, greedy_scores
from ..model.task import CONTROLS, TrackingTask
from ..reporting.claims import Claim, format_number, state_label, value_at
from ..reporting.plotting import FITTED, GREEDY, OPTIMAL, figure, legend_outside
from .shared.horizons import (
    FITTED_SCHEMA,
    GREEDY_CYCLE,
    OPTIMAL_CYCLE,
    check_fitted,
    curve_requests,
    fitted_claim,
    fitted_curves,
    greedy_suboptimal_shares,
    horizon_curves,
    horizon_values,
)
from .shared.needs import needs_from
from .shared.settings import APPENDIX_P, GREEDY_START, HORIZON, OPTIMAL_START, RADIUS, P
from .shared.task import check_task, fitting_cost

NAME = "horizon"
PAPER = "Figure 5, Tables 2 and 3"
TITLE = "Optimal and greedy expected total cost versus horizon"
COLUMNS = [
    "p",
    "horizon",
    "optimal",
    "greedy",
    "optimal_at_greedy_start",
    "fitted",
    "greedy_suboptimal_share",
    "optimal_at_sequence_start",
    "greedy_at_sequence_start",
]
SEQUENCE_START = ((0, 0), (0, 1))
"""Figure 1's start: the tracker on the target, whose last move was r, so that at p = 0 it stays (s)
and then moves diagonally (d)."""
PAPER_CONTROLS = ("(1,0)", "(0,1)", "(0,1)")
"""The controls Tables 2 and 3 list on their cycles (the same three in both)."""
SCHEMA = {
    "radius": RADIUS.at(4),
    "p": P.many("target chain parameters p").at([0.0, 0.25, 0.5, 0.75, 1.0]),
    "horizon": HORIZON.at(30),
    "optimal_start": OPTIMAL_START,
    "greedy_start": GREEDY_START,
    "policy_p": P.many("p of the stationary policies of tables 2 and 3").at(APPENDIX_P),
    **FITTED_SCHEMA,
}
TABLE_COLUMNS = ["p", "state", "control", "cost"]


def validate(settings: dict) -> None:
    check_task(
        settings,
        [*settings["p"], *settings["policy_p"]],
        settings["horizon"],
        [settings["optimal_start"], settings["greedy_start"]],
    )
    check_fitted(settings, settings["p"][0], units(settings))


def units(settings: dict) -> list[dict]:
    return [{"p": p} for p in settings["p"]]


def run_unit(settings: dict, p: float) -> list[dict]:
    task = TrackingTask(settings["radius"], p, settings["boundary"])
    values = horizon_values(task, settings["horizon"])
    starts = settings["optimal_start"], settings["greedy_start"], settings["greedy_start"]
    curves = horizon_curves(task, settings["horizon"], *starts, SEQUENCE_START, SEQUENCE_START, values=values)
    shares = greedy_suboptimal_shares(values, settings["horizon"])
    fits = fitted_curves(settings, task, settings["optimal_start"])
    return [
        {"p": p, "horizon": h, "optimal": o, "greedy": g, "optimal_at_greedy_start": og, "fitted": f}
        | {"greedy_suboptimal_share": share, "optimal_at_sequence_start": os, "greedy_at_sequence_start": gs}
        for h, ((o, g, og, gs, os), (f,), share) in enumerate(zip(curves, fits, shares), start=1)
    ]


def control_label(u: int) -> str:
    return "({},{})".format(*CONTROLS[u])


def policy_table(task: TrackingTask, scores: np.ndarray, cycle) -> list[dict]:
    """State, every control attaining the minimum of ``scores`` (ties joined by ' or ') and g."""
    table = []
    for state in cycle:
        i = task.index(*state)
        best = np.flatnonzero(np.isclose(scores[i], scores[i].min(), rtol=1e-12, atol=1e-12))
        table.append(
            {
                "state": state_label(state),
                "control": " or ".join(control_label(u) for u in best),
                "cost": float(task.cost[i]),
            }
        )
    return table


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """table2.csv and table3.csv: the optimal (period 0 of an N-period problem) and greedy
    policy on their cycles, with every tied control, for each p of ``policy_p``.
    """
    optimal, greedy = [], []
    for p in settings["policy_p"]:
        task = TrackingTask(settings["radius"], p, settings["boundary"])
        values = dynamic_programming(task, settings["horizon"]).values
        optimal += [{"p": p, **row} for row in policy_table(task, task.expected_next(values[1]), OPTIMAL_CYCLE)]
        greedy += [{"p": p, **row} for row in policy_table(task, greedy_scores(task), GREEDY_CYCLE)]
    return {"table2": (optimal, TABLE_COLUMNS), "table3": (greedy, TABLE_COLUMNS)}


def _ratio_gap(tables) -> float | None:
    """Largest |greedy - (N - 1) optimal| over the horizons at p = 1 (None without p = 1)."""
    mine = [r for r in tables["rows"] if r["p"] == 1.0]
    return max(abs(r["greedy"] - (r["horizon"] - 1) * r["optimal"]) for r in mine) if mine else None


def _complete_cycles_gap(tables) -> float | None:
    """Largest |greedy - 2 optimal| at p = 0 over the horizons N = 3k of the sweep (None without them)."""
    mine = [r for r in tables["rows"] if r["p"] == 0.0 and r["horizon"] % 3 == 0]
    return max(abs(r["greedy"] - 2 * r["optimal"]) for r in mine) if mine else None


def _greedy_optimal_from_sequence_start(tables) -> str | None:
    """The horizons N >= 2 at p = 0 at which greedy costs no more than optimal from Figure 1's start,
    joined by ', ' ('none' where greedy is suboptimal at every one; None without p = 0).
    """
    mine = [r for r in tables["rows"] if r["p"] == 0.0 and r["horizon"] >= 2]
    if not mine:
        return None
    ties = [str(r["horizon"]) for r in mine if r["greedy_at_sequence_start"] <= r["optimal_at_sequence_start"]]
    return ", ".join(ties) or "none"


def _excess_at_sequence_start(tables) -> float | None:
    """Greedy's cost less optimal's from Figure 1's start at p = 0 over its four grids (N = 4)."""
    row = [r for r in tables["rows"] if r["p"] == 0.0 and r["horizon"] == 4]
    return row[0]["greedy_at_sequence_start"] - row[0]["optimal_at_sequence_start"] if row else None


def _tables_hold_at_every_p(table: str, cycle, controls) -> Callable[[dict], bool | None]:
    """Reader: whether the paper's control at every state of ``cycle`` is among ``table``'s minimisers
    at every p of ``APPENDIX_P`` (None where the run's ``policy_p`` lacks one).
    """

    def read(tables) -> bool | None:
        found = {(r["p"], r["state"]): r["control"].split(" or ") for r in tables.get(table, [])}
        keys = [(p, state_label(s)) for p in APPENDIX_P for s in cycle]
        if not all(k in found for k in keys):
            return None
        return all(u in found[(p, label)] for (p, label), u in zip(keys, controls * len(APPENDIX_P)))

    return read


def _step(column: str, p: float, n: int):
    """Reader: increase of ``column`` over the last three periods up to horizon n."""

    def read(tables):
        now, before = value_at(column, p=p, horizon=n)(tables), value_at(column, p=p, horizon=n - 3)(tables)
        return None if now is None or before is None else now - before

    return read


def band(rows: list[dict], column: str) -> dict[int, tuple[float, float]]:
    """Per horizon N, the least and greatest of ``column`` at p = 0 and p = 1: the band in which the
    paper says the curves for 0 < p < 1 lie (empty without both curves).
    """
    ends = [{r["horizon"]: r[column] for r in rows if r["p"] == q} for q in (0.0, 1.0)]
    return {n: (min(ends[0][n], ends[1][n]), max(ends[0][n], ends[1][n])) for n in ends[0] if n in ends[1]}


def _outside_band(column: str, p: float):
    """Reader: the horizons N at which ``column`` at ``p`` lies outside ``band``, joined by ', '
    ('none' if it never leaves; None without the three curves).
    """

    def read(tables):
        limits = band(tables["rows"], column)
        mid = {r["horizon"]: r[column] for r in tables["rows"] if r["p"] == p}
        if not limits or not mid:
            return None
        outside = [n for n, v in mid.items() if not limits[n][0] - 1e-9 <= v <= limits[n][1] + 1e-9]
        return ", ".join(map(str, outside)) or "none"

    return read


def _control_and_cost(table: str, p: float, state: str):
    """Reader: ``'CONTROL, cost G'`` of one state of a policy table at ``p``."""

    def read(tables):
        control, cost = (
            value_at("control", table, p=p, state=state)(tables),
            value_at("cost", table, p=p, state=state)(tables),
        )
        return None if control is None else f"{control}, cost {format_number(cost)}"

    return read


CLAIMS = [
    fitted_claim("Figure 5", "and p"),
    Claim("optimal cost 10 at N=30, p=0 (R=4, from ((0,1),(0,0)))", 10, value_at("optimal", p=0.0, horizon=30)),
    Claim("greedy cost 20 at N=30, p=0 (R=4, from ((0,0),(0,0)))", 20, value_at("greedy", p=0.0, horizon=30)),
    Claim("optimal cost 1 at N=30, p=1 (R=4, from ((0,1),(0,0)))", 1, value_at("optimal", p=1.0, horizon=30)),
    Claim("greedy cost 29 at N=30, p=1 (R=4, from ((0,0),(0,0)))", 29, value_at("greedy", p=1.0, horizon=30)),
    Claim("at p=0 the optimal cost grows by one every three periods (N=27 to 30)", 1, _step("optimal", 0.0, 30)),
    Claim("at p=0 the greedy cost grows by two every three periods (N=27 to 30)", 2, _step("greedy", 0.0, 30)),
    Claim("at p=1 greedy costs N-1 times optimal for N=1..30 (largest gap)", 0, _ratio_gap),
    Claim(
        "at p=0 greedy costs twice the optimal cost over any number of complete cycles: at every N = 3k of the "
        "sweep (largest |greedy - 2 optimal|)",
        0,
        _complete_cycles_gap,
        note="each from the paper's start: greedy from ((0,0),(0,0)), optimal from ((0,1),(0,0))",
    ),
    *[
        Claim(
            f"for 0 < p < 1 the {policy} cost lies between its curves for p = 0 and p = 1 "
            f"(p = {p:g}: the horizons N where it does not)",
            "none",
            _outside_band(policy, p),
            requires={"p": [0.0, p, 1.0]},
            note=note,
        )
        for policy, note in (
            ("optimal", "the paper's curves are 'not shown'; the optimal cost leaves the band"),
            ("greedy", "the paper's curves are 'not shown'"),
        )
        for p in (0.25, 0.5, 0.75)
    ],
    *[
        Claim(
            f"greedy policies should be suboptimal (Sec. 3): at p = {p:g} greedy is suboptimal from some feasible "
            "start (the share of them, N=30, R=4)",
            0,
            value_at("greedy_suboptimal_share", p=p, horizon=30),
            compare=">",
            requires={"p": [p], "horizon": 30},
            note="the paper: 'greedy policies should be suboptimal', due to the form chosen for p (Appendix A1); "
            "at p = 0.4 all-initial-states and partial-training count such starts",
        )
        for p in (0.0, 0.25, 0.5, 0.75, 1.0)
    ],
    Claim(
        "from ((0,0),(0,0)) greedy is optimal: 20 at N=30, p=0",
        20,
        value_at("optimal_at_greedy_start", p=0.0, horizon=30),
        ours=True,
        note="the figure's gap compares two different starts",
    ),
    Claim(
        "from ((0,0),(0,0)) greedy is optimal: 29 at N=30, p=1",
        29,
        value_at("optimal_at_greedy_start", p=1.0, horizon=30),
        ours=True,
        note="the figure's gap compares two different starts",
    ),
    *[
        Claim(
            f"Table 2: the optimal control at {state_label(s)} is {u}, cost {g}",
            u,
            value_at("control", "table2", p=0.0, state=state_label(s)),
            requires={"policy_p": [0.0]},
        )
        for s, u, g in zip(OPTIMAL_CYCLE, PAPER_CONTROLS, (1, 0, 0))
    ],
    *[
        Claim(
            f"Table 2: the cost per period at {state_label(s)} is {g}",
            g,
            value_at("cost", "table2", p=0.0, state=state_label(s)),
            requires={"policy_p": [0.0]},
        )
        for s, g in zip(OPTIMAL_CYCLE, (1, 0, 0))
    ],
    Claim(
        "Table 2: at ((0,0),(0,1)) the controls (1,0) and (0,1) tie exactly; the first minimiser is (1,0)",
        "(1,0) or (0,1)",
        value_at("control", "table2", p=0.0, state="((0,0),(0,1))"),
        requires={"policy_p": [0.0]},
        ours=True,
        note="the paper lists (0,1); both attain the minimum",
    ),
    *[
        Claim(
            f"Table 3: the greedy control at {state_label(s)} is {u}",
            u,
            value_at("control", "table3", p=0.0, state=state_label(s)),
            requires={"policy_p": [0.0]},
        )
        for s, u in zip(GREEDY_CYCLE, PAPER_CONTROLS)
    ],
    Claim(
        "Table 3: at ((0,0),(0,0)) the greedy controls (1,0) and (0,1) tie exactly; the first minimiser is (1,0)",
        "(1,0) or (0,1)",
        value_at("control", "table3", p=0.0, state="((0,0),(0,0))"),
        requires={"policy_p": [0.0]},
        ours=True,
        note="both reach distance 1 after the diagonal move",
    ),
    *[
        Claim(
            f"Table 3: the cost per period at {state_label(s)} is {g}",
            g,
            value_at("cost", "table3", p=0.0, state=state_label(s)),
            requires={"policy_p": [0.0]},
        )
        for s, g in zip(GREEDY_CYCLE, (0, 1, 1))
    ],
    *[
        Claim(
            f"Tables 2 and 3 are stationary for all values of p (Sec. 4.4): the {policy} control of Table "
            f"{table[-1]} at each state of its cycle is a minimiser at every p of "
            f"{', '.join(format_number(p) for p in APPENDIX_P)} (period 0 of N=30, R=4)",
            True,
            _tables_hold_at_every_p(table, cycle, PAPER_CONTROLS),
            requires={"policy_p": APPENDIX_P},
            note="discounted's p, at which the paper says Appendix A3 confirms the tables",
        )
        for table, policy, cycle in (("table2", "optimal", OPTIMAL_CYCLE), ("table3", "greedy", GREEDY_CYCLE))
    ],
    Claim(
        "A greedy tracker will always be suboptimal for this sequence (Sec. 4.3, Figure 1: p = 0, from "
        f"{state_label(SEQUENCE_START)}, the tracker on the target before its s and d moves): the horizons "
        "N >= 2 of the sweep at which greedy costs no more than optimal",
        "none",
        _greedy_optimal_from_sequence_start,
        requires={"p": [0.0]},
        note="N = 1 is left out: over one period greedy is optimal by definition",
    ),
    Claim(
        f"over Figure 1's four grids (N = 4, p = 0, from {state_label(SEQUENCE_START)}) greedy costs more than "
        "optimal (greedy less optimal)",
        0,
        _excess_at_sequence_start,
        compare=">",
        requires={"p": [0.0]},
    ),
    *[
        Claim(
            f"Table {table[-1]} at p=1: the {policy} control at {state} is (0,1), cost {g}",
            f"(0,1), cost {g}",
            _control_and_cost(table, 1.0, state),
            requires={"policy_p": [1.0]},
        )
        for table, policy, state, g in (
            ("table2", "optimal", "((0,0),(0,1))", 0),
            ("table3", "greedy", "((0,-1),(0,1))", 1),
        )
    ],
]


def caption(tables: dict, settings: dict) -> str:
    o, g = state_label(settings["optimal_start"]), state_label(settings["greedy_start"])
    return (
        f"Expected total cost over N = 1..{settings['horizon']} periods (R = {settings['radius']}): the optimal "
        f"policy from {o} (circles) and the fitted-VI policy of {settings['representation']} on "
        f"{settings['images']} from the same start (crosses), the greedy policy from {g} (pluses), as in the "
        "paper, and the optimal "
        f"policy from the greedy start {g} (line). The two starts are the first states of the stationary "
        f"cycles of Tables 2 and 3; from {g} greedy is optimal at p = 0 and p = 1, so the gap between circles "
        "and pluses is a difference of starts, not of policies. Shaded, where 0 < p < 1: the band between the "
        "optimal costs at p = 0 and p = 1, inside which the paper says the curve lies. Tables 2 and 3 list every "
        "tied control."
    )


def plot(rows: list[dict], settings: dict):
    ps = settings["p"]
    o, g = state_label(settings["optimal_start"]), state_label(settings["greedy_start"])
    fig, axes = figure(len(ps), width=4.2 if len(ps) < 3 else 3.6)
    limits = band(rows, "optimal")
    banded = []
    for ax, p in zip(axes, ps):
        mine = [row for row in rows if row["p"] == p]
        h = [r["horizon"] for r in mine]
        if 0 < p < 1 and all(n in limits for n in h):
            low, high = zip(*(limits[n] for n in h))
            ax.fill_between(h, low, high, color="tab:blue", alpha=0.15, lw=0, label="optimal cost between p = 0 and 1")
            banded.append(ax)
        ax.plot(
            h,
            [r["optimal_at_greedy_start"] for r in mine],
            "-",
            color="0.6",
            lw=1.5,
            zorder=0,
            label=f"optimal from {g}",
        )
        ax.plot(h, [r["optimal"] for r in mine], **{**OPTIMAL, "label": f"optimal from {o}"})
        ax.plot(
            h, [r["fitted"] for r in mine], **{**FITTED, "label": f"fitted VI ({settings['representation']}) from {o}"}
        )
        ax.plot(h, [r["greedy"] for r in mine], **{**GREEDY, "label": f"greedy from {g}"})
        ax.set(title=f"p = {p:g}", xlabel="horizon N (time periods)", ylabel="expected total cost")
    legend_outside(fig, (banded or axes)[0], title=f"R = {settings['radius']}")
    fig.suptitle(TITLE)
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
    needs=needs_from(curve_requests),
    claims=CLAIMS,
    tables=tables,
    validate=validate,
)
