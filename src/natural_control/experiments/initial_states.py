"""Figure 'result6' (Figure 6): optimal and greedy cost versus horizon from several initial states."""

from __future__ import annotations

from ..engine.compound import ListOf, State
from ..engine.contract import Experiment
from ..engine.schema import Setting
from ..model.task import TrackingTask
from ..reporting.claims import Claim, state_label
from ..reporting.plotting import FITTED, figure, legend_outside
from .shared.horizons import FITTED_SCHEMA, check_fitted, curve_requests, fitted_claim, fitted_curves, horizon_curves
from .shared.needs import needs_from
from .shared.settings import HORIZON, RADIUS, P
from .shared.task import check_task, fitting_cost

NAME = "initial-states"
PAPER = "Figure 6"
TITLE = "Expected total cost versus horizon from different initial states"
COLUMNS = ["start", "ax", "ay", "bx", "by", "horizon", "optimal", "greedy", "fitted"]
SCHEMA = {
    "radius": RADIUS.at(4),
    "p": P.at(0.0),
    "horizon": HORIZON.at(30),
    "starts": Setting(ListOf(State(), sep=";"), "start states 'ax,ay,bx,by' separated by ';'").at(
        [[[0, 1], [0, 0]], [[3, 0], [0, 0]], [[4, 0], [0, 0]]]
    ),
    **FITTED_SCHEMA,
}


def validate(settings: dict) -> None:
    check_task(settings, [settings["p"]], settings["horizon"], settings["starts"])
    check_fitted(settings, settings["p"], units(settings))


def units(settings: dict) -> list[dict]:
    return [{"start": state_label(start)} for start in settings["starts"]]


def run_unit(settings: dict, start: str) -> list[dict]:
    task = TrackingTask(settings["radius"], settings["p"], settings["boundary"])
    (ax, ay), (bx, by) = state = next(s for s in settings["starts"] if state_label(s) == start)
    curves = horizon_curves(task, settings["horizon"], state, state)
    fits = fitted_curves(settings, task, state)
    return [
        {"start": start, "ax": ax, "ay": ay, "bx": bx, "by": by, "horizon": h, "optimal": o, "greedy": g, "fitted": f}
        for h, ((o, g), (f,)) in enumerate(zip(curves, fits), start=1)
    ]


def plot(rows: list[dict], settings: dict):
    fig, (ax,) = figure(width=6.0, height=4.5)
    colours = ["tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for colour, start in zip(colours * 10, dict.fromkeys(r["start"] for r in rows)):
        mine = [r for r in rows if r["start"] == start]
        h = [r["horizon"] for r in mine]
        ax.plot(h, [r["optimal"] for r in mine], "o-", color=colour, mfc="none", ms=4, label=f"optimal {start}")
        ax.plot(h, [r["greedy"] for r in mine], "+--", color=colour, ms=6, label=f"greedy {start}")
        ax.plot(h, [r["fitted"] for r in mine], **{**FITTED, "color": colour, "label": f"fitted VI {start}"})
    ax.set(
        title=f"{TITLE}\n(p = {settings['p']:g}, R = {settings['radius']})",
        xlabel="horizon N (time periods)",
        ylabel="expected total cost",
    )
    legend_outside(fig, ax)
    return fig


def greedy_optimal_until(start: str):
    """Reader: the longest horizon up to which greedy costs the optimal amount from ``start``."""

    def read(tables) -> int | None:
        mine = sorted((r["horizon"], r["greedy"] - r["optimal"]) for r in tables["rows"] if r["start"] == start)
        gaps = [gap > 1e-9 for _, gap in mine]
        return None if not mine else (mine[gaps.index(True) - 1][0] if True in gaps else mine[-1][0])

    return read


def _pairs_in_order(tables) -> bool | None:
    """Reader: whether the horizon up to which greedy is optimal rises from the bottom pair
    ((0,1),(0,0)) to the middle ((3,0),(0,0)) to the top ((4,0),(0,0)).
    """
    horizons = [greedy_optimal_until(start)(tables) for start in ("((0,1),(0,0))", "((3,0),(0,0))", "((4,0),(0,0))")]
    return None if None in horizons else horizons[0] < horizons[1] < horizons[2]


CLAIMS = [
    fitted_claim("Figure 6", "from every start"),
    Claim(
        "from ((4,0),(0,0)) (top pair, p=0) the policies reach the stationary cycle around N=14: greedy is "
        "optimal up to that horizon",
        14,
        greedy_optimal_until("((4,0),(0,0))"),
        tolerance=1,
        why="the paper says 'around 14': one period either side",
    ),
    Claim(
        "the bottom pair reaches the stationary policies at very short horizons, the middle and top pairs later "
        "(p=0): the horizons up to which greedy is optimal rise from the bottom to the middle to the top pair",
        True,
        _pairs_in_order,
        requires={"p": 0.0},
        note="'reaching the stationary policies' read, as for the top pair, as the horizon up to which greedy is "
        "optimal; each pair's horizon is in initial-states.csv",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    starts = ", ".join(state_label(s) for s in settings["starts"])
    return (
        f"Expected total cost of the optimal (circles, solid), greedy (pluses, dashed) and fitted-VI "
        f"({settings['representation']} on {settings['images']}; crosses) policies over "
        f"N = 1..{settings['horizon']} at p = {settings['p']:g}, all from the same start, one colour per start: "
        f"{starts}. Far from the target greedy is optimal; the curves part once the tracker reaches "
        "the stationary cycle of Tables 2 and 3, later for starts further away."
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
    needs=needs_from(curve_requests),
    claims=CLAIMS,
    validate=validate,
)
