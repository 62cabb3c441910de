"""Figure 'result7' (Figure 8): optimal, greedy and fitted cost from every initial state.

Beside the fitted sweep, a sweep by dynamic programming alone at ``exact_radius`` (cheap:
a fraction of a second at R = 42) checks the paper's exact counts and extremes at any scale.
"""

from __future__ import annotations

import math

from ..engine.contract import Experiment
from ..engine.schema import Setting
from ..model.solvers import dynamic_programming, evaluate_policy, greedy_controls
from ..model.task import TrackingTask, n_states_for_radius
from ..reporting.claims import Claim, state_label, value_at
from ..reporting.results import STATE_COLUMNS, state_rows
from .shared.fitted import (
    COUNT_COLUMNS,
    EXTREME_COLUMNS,
    FIT_SCHEMA,
    INTERPOLATES,
    check_radius_units,
    costs,
    count_table,
    extreme_table,
    fit_request,
    is_greedy_suboptimal,
    plot_starts,
)
from .shared.horizons import OPTIMAL_CYCLE
from .shared.needs import Request, needs_from
from .shared.settings import DTYPE, HORIZON, IMAGES, RADIUS, REPRESENTATION, P
from .shared.task import exact_request, fitting_cost

NAME = "all-initial-states"
PAPER = "Figure 8"
TITLE = "Expected total cost from every start with a suboptimal greedy policy"
COLUMNS = ["radius", *STATE_COLUMNS, "optimal", "greedy", "fitted"]
SCHEMA = {
    "horizon": HORIZON.at(200),
    "p": P.at(0.4),
    **FIT_SCHEMA,
    "exact_radius": Setting(
        RADIUS.kind, "radius of a sweep by dynamic programming alone (skipped when it equals radius)"
    ).at(42),
    "radius": RADIUS.at(10, 42),
    "representation": REPRESENTATION.at("sparse-x4", "sparse-x64"),
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
    "dtype": DTYPE.at("float64", "float32"),
}


def units(settings: dict) -> list[dict]:
    fitted = [{"radius": settings["radius"], "fitted": True}]
    return fitted + (
        [{"radius": settings["exact_radius"], "fitted": False}]
        if settings["exact_radius"] != settings["radius"]
        else []
    )


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: fitted value iteration on the task of its radius, or the exact solvers alone,
    with a row per state.
    """
    if not unit["fitted"]:
        return [exact_request(unit["radius"], settings["horizon"], per_state_rows=True)]
    n = n_states_for_radius(unit["radius"])
    return [fit_request(settings, settings["images"], settings["representation"], n, sources)]


def validate(settings: dict) -> None:
    """The fitted unit's settings and every unit's steps (``check_radius_units``)."""
    check_radius_units(settings, [settings["images"]], requests, units(settings))


def run_unit(settings: dict, radius: int, fitted: bool) -> list[dict]:
    task = TrackingTask(radius, settings["p"], settings["boundary"])
    if fitted:
        optimal, greedy, fit, _ = costs(settings, task, settings["representation"])
    else:
        optimal = dynamic_programming(task, settings["horizon"]).values[0]
        greedy = evaluate_policy(task, greedy_controls(task), settings["horizon"])[0]
        fit = [math.nan] * task.n_states
    return state_rows(task, radius=[radius] * task.n_states, optimal=optimal, greedy=greedy, fitted=fit)


def radii(settings: dict) -> list[int]:
    return list(dict.fromkeys([settings["radius"], settings["exact_radius"]]))


BOUND_COLUMNS = ["radius", "p", "horizon", "state", "optimal", "periods_to_cycle"]


def bound_table(settings: dict) -> list[dict]:
    """The paper's reasoning on Figure 8 at p = 0, by dynamic programming at ``exact_radius`` (a
    fraction of a second at R = 42): from its lowest-cost start ((0,0),(1,1)) and its highest-cost
    start ((R,-R),(1,1)), the optimal cost over the horizon and the periods the optimal policy takes
    to reach the stationary cycle of Table 2 (None if it does not within the horizon).
    """
    radius, horizon = settings["exact_radius"], settings["horizon"]
    task = TrackingTask(radius, 0.0, settings["boundary"])
    solution = dynamic_programming(task, horizon)
    cycle = {task.index(*state) for state in OPTIMAL_CYCLE}
    table = []
    for start in (((0, 0), (1, 1)), ((radius, -radius), (1, 1))):
        i = first = task.index(*start)
        periods = None
        for k in range(horizon):  # p = 0: each state has one next move
            if i in cycle:
                periods = k
                break
            i = task.successors[i, solution.controls[k][i], int(task.probabilities[i].argmax())]
        table.append(
            {
                "radius": radius,
                "p": 0.0,
                "horizon": horizon,
                "state": state_label(start),
                "optimal": float(solution.values[0][first]),
                "periods_to_cycle": periods,
            }
        )
    return table


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """Counts of starts (greedy and fitted against optimal) and the extreme starts, per radius, and
    the p = 0 bound of the lowest-cost start.
    """
    counts = count_table(rows, {f"R={r}": (lambda row, r=r: row["radius"] == r) for r in radii(settings)})
    extremes = [e for r in radii(settings) for e in extreme_table([x for x in rows if x["radius"] == r], f"R={r}")]
    return {
        f"{NAME}-counts": (counts, COUNT_COLUMNS),
        f"{NAME}-extremes": (extremes, EXTREME_COLUMNS),
        f"{NAME}-bound": (bound_table(settings), BOUND_COLUMNS),
    }


COUNTS, EXTREMES, BOUND = f"{NAME}-counts", f"{NAME}-extremes", f"{NAME}-bound"
LOW_SUB, HIGH_SUB = "lowest optimal cost, greedy suboptimal", "highest optimal cost, greedy suboptimal"
LOW_OPT, HIGH_OPT = "lowest optimal cost, greedy optimal", "highest optimal cost, greedy optimal"


def _greedy_optimal_all(tables) -> int | None:
    """The paper's count: every start that is not greedy-suboptimal, infeasible ones included."""
    row = next((r for r in tables.get(COUNTS, []) if r["group"] == "R=42"), None)
    return None if row is None else row["starts"] - row["greedy_suboptimal"]


def _predicted_greedy(tables) -> float | None:
    """The paper's prediction of the greedy cost from the lowest-cost greedy-suboptimal start:
    Appendix A3's ratio 1 + 1/(1 - p) at p = 0.4 times that start's optimal cost.
    """
    optimal = value_at("optimal", EXTREMES, group="R=42", extreme=LOW_SUB)(tables)
    return None if optimal is None else (1 + 1 / (1 - 0.4)) * optimal


def _lowest_over_greedy(tables) -> float | None:
    """The lowest cost where greedy is optimal, from ((0,0),(0,0)), over the greedy cost from the
    lowest-cost greedy-suboptimal start, ((0,0),(1,1)).
    """
    low = value_at("optimal", EXTREMES, group="R=42", extreme=LOW_OPT)(tables)
    greedy = value_at("greedy", EXTREMES, group="R=42", extreme=LOW_SUB)(tables)
    return None if low is None or greedy is None else low / greedy


def _suboptimal_where(member):
    """Reader: (greedy-suboptimal starts, starts) among the R = 42 starts whose c - t = (ax, ay)
    satisfies ``member``, as 'K of M' (None without the R = 42 sweep).
    """

    def read(tables):
        mine = [r for r in tables["rows"] if r["radius"] == 42 and member(r["ax"], r["ay"])]
        return f"{sum(map(is_greedy_suboptimal, mine))} of {len(mine)}" if mine else None

    return read


_R42 = "(R=42, N=200, p=0.4)"
CLAIMS = [
    Claim(
        f"greedy is suboptimal from 10880 of 21675 starts {_R42}",
        10880,
        value_at("greedy_suboptimal", COUNTS, group="R=42"),
    ),
    Claim(
        f"greedy is optimal from the remaining 10795 starts {_R42}",
        10795,
        _greedy_optimal_all,
        kind="derived",
        note="the starts less the greedy-suboptimal ones",
    ),
    Claim(
        f"greedy is optimal from 10794 feasible starts; one start is infeasible (optimal value >= 1e6) {_R42}",
        10794,
        value_at("greedy_optimal", COUNTS, group="R=42"),
        ours=True,
        note="the paper's 10795 is 21675 - 10880 and counts the infeasible start",
    ),
    Claim(
        f"the lowest optimal cost among greedy-suboptimal starts is at ((0,0),(1,1)) {_R42}",
        "((0,0),(1,1))",
        value_at("state", EXTREMES, group="R=42", extreme=LOW_SUB),
    ),
    Claim(
        "the optimal cost from ((0,0),(1,1)) is 54",
        54,
        value_at("optimal", EXTREMES, group="R=42", extreme=LOW_SUB),
        tolerance=0.5,
        why="the paper gives a whole number: rounding to the nearest one",
    ),
    Claim(
        "the greedy cost from ((0,0),(1,1)) is 144",
        144,
        value_at("greedy", EXTREMES, group="R=42", extreme=LOW_SUB),
        tolerance=0.5,
        why="the paper gives a whole number: rounding to the nearest one",
    ),
    Claim(
        f"from starts with both coordinates of c - t negative greedy is optimal: suboptimal from 0 of 5292 {_R42}",
        "0 of 5292",
        _suboptimal_where(lambda ax, ay: ax < 0 and ay < 0),
        note="Figure 6's discussion: the tracker starts behind and to the left of the target and never catches up",
    ),
    Claim(
        "from starts with one coordinate of c - t positive and the other non-negative greedy is suboptimal: "
        f"from 5544 of 5544 {_R42}",
        "5544 of 5544",
        _suboptimal_where(lambda ax, ay: min(ax, ay) >= 0 and max(ax, ay) > 0),
        note="Figure 6's discussion: these starts reach the stationary policies, where greedy is not optimal",
    ),
    Claim(
        "for p = 0 the cost from ((0,0),(1,1)) over 200 periods is (200 - 2)/3 = 66 (R=42)",
        66,
        value_at("optimal", BOUND, state="((0,0),(1,1))"),
        requires={"horizon": 200, "exact_radius": 42},
    ),
    Claim(
        "for p = 0 the optimal policy from ((42,-42),(1,1)) reaches the target within 42 x 3 = 126 periods "
        "(periods to the stationary cycle of Table 2, R=42)",
        126,
        value_at("periods_to_cycle", BOUND, state="((42,-42),(1,1))"),
        requires={"horizon": 200, "exact_radius": 42},
        note="moving up three times in three periods gains one on the target in each coordinate",
    ),
    Claim(
        "the optimal cost 54 from ((0,0),(1,1)) at p = 0.4 is below that bound, 66 (R=42, N=200)",
        66,
        value_at("optimal", EXTREMES, group="R=42", extreme=LOW_SUB),
        compare="<",
        requires={"horizon": 200, "p": 0.4},
        note="the bound is the p = 0 claim's value, checked here rather than assumed: the horizon experiment "
        "finds the optimal cost outside the band of its p = 0 and p = 1 curves at some horizons",
    ),
    Claim(
        "(1 + 1/(1-p)) x 54 = 144 predicts the greedy cost from ((0,0),(1,1)) (R=42, N=200, p=0.4)",
        144,
        _predicted_greedy,
        tolerance=0.5,
        why="the paper gives a whole number: rounding to the nearest one",
        kind="derived",
        note="Appendix A3's infinite-horizon ratio times the optimal cost; the greedy cost itself is claimed above",
    ),
    Claim(
        f"the highest optimal cost among greedy-suboptimal starts is at ((42,-42),(1,1)) {_R42}",
        "((42,-42),(1,1))",
        value_at("state", EXTREMES, group="R=42", extreme=HIGH_SUB),
    ),
    Claim(
        "the optimal cost from ((42,-42),(1,1)) is 185870 (rounded)",
        185870,
        value_at("optimal", EXTREMES, group="R=42", extreme=HIGH_SUB),
        tolerance=5,
        why="the paper rounds to the nearest ten",
    ),
    Claim(
        "the greedy cost from ((42,-42),(1,1)) is 185890 (rounded)",
        185890,
        value_at("greedy", EXTREMES, group="R=42", extreme=HIGH_SUB),
        tolerance=5,
        why="the paper rounds to the nearest ten",
    ),
    Claim(
        f"where greedy is optimal, the lowest cost is at ((0,0),(0,0)) {_R42}",
        "((0,0),(0,0))",
        value_at("state", EXTREMES, group="R=42", extreme=LOW_OPT),
    ),
    Claim(
        "the optimal and greedy cost from ((0,0),(0,0)) is 145",
        145,
        value_at("optimal", EXTREMES, group="R=42", extreme=LOW_OPT),
        tolerance=0.5,
        why="the paper gives a whole number: rounding to the nearest one",
    ),
    Claim(
        "145, the lowest cost where greedy is optimal, is close to the greedy cost from ((0,0),(1,1)) (their ratio)",
        1,
        _lowest_over_greedy,
        tolerance=0.01,
        relative=True,
        kind="derived",
        why="'close' read as within 1%, among costs that run from 54 to 701100 over the starts",
    ),
    Claim(
        f"where greedy is optimal, the highest cost is at ((-42,-42),(1,1)) {_R42}",
        "((-42,-42),(1,1))",
        value_at("state", EXTREMES, group="R=42", extreme=HIGH_OPT),
    ),
    Claim(
        "the optimal and greedy cost from ((-42,-42),(1,1)) is 701100 (rounded)",
        701100,
        value_at("optimal", EXTREMES, group="R=42", extreme=HIGH_OPT),
        tolerance=50,
        why="the paper rounds to the nearest hundred",
    ),
    Claim(
        f"fitted VI (sparse-x64) is optimal from every feasible start {_R42}",
        21674,
        value_at("fitted_optimal", COUNTS, group="R=42"),
        requires={"radius": 42, "representation": "sparse-x64"},
        fitted=True,
        kind="by-rank",
        note=f"21674 feasible starts; {INTERPOLATES}",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    counts = next(r for r in tables[COUNTS] if r["group"] == f"R={settings['radius']}")
    return (
        f"Expected total cost over N = {settings['horizon']} periods (p = {settings['p']:g}) of the optimal, "
        f"greedy and fitted-VI ({settings['representation']}, R = {settings['radius']}) policies, each from the "
        f"same start, for the {counts['greedy_suboptimal']} starts where greedy is suboptimal (state order); the "
        f"close-up shows fitted VI on the optimum. Fitted VI is optimal from {counts['fitted_optimal']} of "
        f"{counts['starts'] - counts['infeasible']} feasible starts. The R = {settings['exact_radius']} counts and "
        "extremes of the paper come from dynamic programming alone (tables below)."
    )


def plot(rows: list[dict], settings: dict):
    title = (
        f"{TITLE}\n{settings['representation']}, R = {settings['radius']}, "
        f"N = {settings['horizon']}, p = {settings['p']:g}"
    )
    return plot_starts([r for r in rows if r["radius"] == settings["radius"]], title, (4000, 4050))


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
    tables=tables,
    validate=validate,
)
