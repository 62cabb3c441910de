"""Figure 'result3' (Figure 7): cost of fitted value iteration at the largest count each code stores and
the next one, beside the exact optimal and greedy costs.
"""

from __future__ import annotations

import numpy as np

from ..engine.contract import Experiment
from ..model.task import OUTSIDE_PENALTY, TrackingTask, radius_for_states
from ..reporting.claims import Claim, state_label, value_at
from .shared import fitted
from .shared.fitted import FIGURE7, FIT_SCHEMA, INTERPOLATES, costs, subset_row
from .shared.needs import Request, needs_from
from .shared.settings import DTYPE, GREEDY_START, HORIZON, IMAGES, OPTIMAL_START, REPRESENTATION_LIST, STATE_GROUPS, P
from .shared.task import fitting_cost

NAME = "tracking-cost"
PAPER = "Figure 7"
TITLE = "Expected total cost of tracking versus number of states"
COLUMNS = [
    "representation",
    "states",
    "fitted",
    "optimal",
    "greedy",
    "greedy_same_start",
    "starts",
    "fitted_optimal_share",
    "median_ratio",
    "worst_ratio",
    "greedy_optimal_share",
]
"""A unit's costs from the paper's starts (``greedy_same_start``: the greedy policy's from the fitted
policy's start, to compare like with like), then, over every feasible start (``starts`` of them), the
share where the fitted (greedy) policy is optimal and the median and worst fitted/optimal ratio."""
SCHEMA = {
    "horizon": HORIZON.at(30),
    "p": P.at(0.75),
    **FIT_SCHEMA,
    "dtype": DTYPE.at("float64", "float32"),
    "optimal_start": OPTIMAL_START,
    "greedy_start": GREEDY_START,
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
    "representations": REPRESENTATION_LIST.at(
        ["whitened", "sparse-x4"], ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"]
    ),
    "states": STATE_GROUPS.at([[243, 363], [1323, 1587]], [[243, 363], [1323, 1587], [5547, 6075], [21675]]),
}


def validate(settings: dict) -> None:
    fitted.check_state_groups(settings)
    for n in {n for counts in settings["states"] for n in counts}:
        task = TrackingTask(radius_for_states(n), settings["p"], settings["boundary"])
        task.index(*settings["optimal_start"])
        task.index(*settings["greedy_start"])
    fitted.check_units(
        settings,
        [(settings["images"], unit["representation"], unit["states"]) for unit in units(settings)],
        requests,
        units(settings),
    )


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: fitted value iteration with its code on its states."""
    return [fitted.fit_request(settings, settings["images"], unit["representation"], unit["states"], sources)]


def units(settings: dict) -> list[dict]:
    return [
        {"representation": name, "states": n}
        for name, counts in zip(settings["representations"], settings["states"])
        for n in counts
    ]


def run_unit(settings: dict, representation: str, states: int) -> list[dict]:
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    optimal, greedy, fitted_cost, _ = costs(settings, task, representation)
    i_opt, i_greedy = task.index(*settings["optimal_start"]), task.index(*settings["greedy_start"])
    return [
        {
            "representation": representation,
            "states": states,
            "fitted": float(fitted_cost[i_opt]),
            "optimal": float(optimal[i_opt]),
            "greedy": float(greedy[i_greedy]),
            "greedy_same_start": float(greedy[i_opt]),
            **subset_row(optimal, greedy, fitted_cost, optimal < OUTSIDE_PENALTY),
        }
    ]


def percent(share: float) -> str:
    """A share as a percentage to two significant figures ('100%', '1.8%', '0.33%')."""
    return f"{float(f'{100 * share:.2g}'):g}%"


def plot(rows: list[dict], settings: dict):
    from ..reporting.plotting import figure

    fig, (ax,) = figure(width=7.0, height=4.5)
    names = list(dict.fromkeys(r["representation"] for r in rows))
    labels = [f"{r['representation']}\n{r['states']}\n{percent(r['fitted_optimal_share'])}" for r in rows]
    x = np.arange(len(rows))
    colours = dict(zip(names, ["tab:blue", "tab:orange", "tab:green", "tab:red"] * 3))
    ax.bar(x, [r["fitted"] for r in rows], color=[colours[r["representation"]] for r in rows], label="fitted VI")
    ax.plot(x, [r["optimal"] for r in rows], "o", color="black", mfc="none", label="exact optimal")
    ax.plot(x, [r["greedy"] for r in rows], "_", color="tab:red", ms=18, mew=2, label="exact greedy")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set(
        xlabel="representation, number of states, share of feasible starts where fitted VI is optimal",
        ylabel="expected total cost",
        title=f"{TITLE}\nN = {settings['horizon']}, p = {settings['p']:g}",
    )
    handles, names = ax.get_legend_handles_labels()
    starts = {"fitted VI": "optimal_start", "exact optimal": "optimal_start", "exact greedy": "greedy_start"}
    fig.legend(
        handles, [f"{n} from {state_label(settings[starts[n]])}" for n in names], loc="outside lower center", ncols=3
    )
    return fig


def ratio(column: str, representation: str, states: int):
    """Reader: fitted cost over ``column`` (``optimal`` or ``greedy_same_start``, both from the fitted
    policy's start) at one representation and state count.
    """

    def read(tables):
        row = next((r for r in tables["rows"] if (r["representation"], r["states"]) == (representation, states)), None)
        return None if row is None else row["fitted"] / row[column]

    return read


def share(representation: str, states: int):
    """Reader: the share of feasible starts where fitted VI is optimal, at one representation and count."""
    return value_at("fitted_optimal_share", representation=representation, states=states)


def _optimal_until(name: str, stored: int, beyond: int | None) -> list[Claim]:
    claims = [
        Claim(
            f"fitted VI with {name} is optimal at {stored} states (N=30, p=0.75)",
            1,
            ratio("optimal", name, stored),
            tolerance=1e-6,
            relative=True,
            why="the fit stores its targets to LSQR's relres 1e-6, so its cost is the optimal one to about that",
            requires=FIGURE7,
            fitted=True,
            kind="by-rank",
            note=INTERPOLATES,
        ),
        Claim(
            f"fitted VI with {name} is optimal from every feasible start at {stored} states (the share)",
            1,
            share(name, stored),
            requires=FIGURE7,
            fitted=True,
            kind="by-rank",
            note=INTERPOLATES,
        ),
    ]
    if beyond:
        claims += [
            Claim(
                f"fitted VI with {name} costs more than greedy from the same start at {beyond} states",
                1,
                ratio("greedy_same_start", name, beyond),
                compare=">",
                requires=FIGURE7,
                fitted=True,
                note="both from ((0,1),(0,0)); the paper's figure sets the fitted cost from there beside the greedy "
                "cost from ((0,0),(0,0)), a ratio of two starts",
            ),
            Claim(
                f"fitted VI with {name} is not optimal from every feasible start at {beyond} states (the share "
                "where it is)",
                1,
                share(name, beyond),
                compare="<",
                requires=FIGURE7,
                fitted=True,
                note="the paper's statement, that the code cannot solve the benchmark optimally at this count, "
                "read over every start instead of the one above (worst and median cost ratios in the CSV)",
            ),
        ]
    return claims


def _exact_ratio(tables) -> float | None:
    """Reader: the exact greedy over optimal cost of the run's largest count (the same at every count
    whose region holds both starts' 30 periods).
    """
    rows = tables["rows"]
    row = max(rows, key=lambda r: r["states"]) if rows else None
    return None if row is None else row["greedy"] / row["optimal"]


def _least_greedy_share(tables) -> float | None:
    """Reader: the least share of feasible starts where the greedy policy is optimal, over the run's counts."""
    found = [r["greedy_optimal_share"] for r in tables["rows"]]
    return min(found) if found else None


CLAIMS = [
    Claim(
        "at p = 0.75 the greedy policy is optimal from every feasible start (N = 30), so Figure 7's exact optimal "
        "and greedy columns differ by their starts, not by their policies (the least share over the counts run)",
        1,
        _least_greedy_share,
        requires=FIGURE7,
        ours=True,
        note="the paper compares the optimal policy from ((0,1),(0,0)) with the greedy policy from ((0,0),(0,0)), "
        "the first states of the cycles of Tables 2 and 3; at p = 0 and 1 the horizon experiment finds Figure 5's gap "
        "a difference of starts too: at p = 1 greedy is optimal from every feasible start, at p = 0 from about half",
    ),
    Claim(
        "Figure 7's exact columns show the greedy/optimal cost ratio 5 of p = 0.75 (N = 30)",
        5,
        _exact_ratio,
        tolerance=0.1,
        relative=True,
        why="a ratio 'seen' in a figure: 10%, about what a reader tells apart between two bars by eye",
        requires=FIGURE7,
        note="5 is the infinite-horizon ratio 1 + 1/(1 - p) of Appendix A3 (the discounted experiment checks it); "
        "over N = 30 periods the exact costs give a lower ratio",
    ),
    *_optimal_until("whitened", 243, 363),
    *_optimal_until("sparse-x4", 1323, 1587),
    *_optimal_until("sparse-x16", 5547, 6075),
    *_optimal_until("sparse-x64", 21675, None),
]


def caption(tables: dict, settings: dict) -> str:
    return (
        f"Expected total cost over N = {settings['horizon']} periods (p = {settings['p']:g}) of the fitted-VI "
        f"policy (bars) and the exact optimal policy (circles), both from {state_label(settings['optimal_start'])}"
        f", and of the exact greedy policy from {state_label(settings['greedy_start'])} (dashes), as in the paper. "
        "Each code is run at the largest state count it stores and the next one: a bar on the circle is optimal, "
        "a bar above the dash is worse than greedy. Under each bar: the share of all feasible starts from which "
        f"the fitted policy is optimal. Codes run: {', '.join(settings['representations'])}."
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
