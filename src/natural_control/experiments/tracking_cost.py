"""Figure 'result3': cost of fitted value iteration at the largest count each code stores and
the next one, beside the exact optimal and greedy costs."""

from __future__ import annotations

import numpy as np

from ..task import GREEDY_START, OPTIMAL_START, TrackingTask, radius_for_states
from ..errors import InputError
from . import fitted
from .fitted import costs

NAME = "tracking-cost"
TITLE = "Expected total cost of tracking versus number of states"
COLUMNS = ["representation", "states", "fitted", "optimal", "greedy"]
_COMMON = {"horizon": 30, "p": 0.75, "boundary": "reference", "patch": 19, "extraction": "mosaic",
           "solver": "direct", "tol": 1e-6, "maxit": 50000, "seed": 0, "dtype": "float64",
           "optimal_start": [list(OPTIMAL_START[0]), list(OPTIMAL_START[1])], "greedy_start": [list(GREEDY_START[0]), list(GREEDY_START[1])]}
SETTINGS = {
    "quick": {**_COMMON, "images": "builtin", "representations": ["whitened", "sparse-x4"],
              "states": [[243, 363], [1323, 1587]]},
    "paper": {**_COMMON, "images": "dead-leaves:2844", "dtype": "float32",
              "representations": ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"],
              "states": [[243, 363], [1323, 1587], [5547, 6075], [21675]]},
}


def validate(settings: dict) -> None:
    if len(settings["states"]) != len(settings["representations"]):
        raise InputError(f"give one group of state counts per representation ({len(settings['representations'])} "
                         f"groups separated by ';'), got {len(settings['states'])}.")
    for n in {n for counts in settings["states"] for n in counts}:
        task = TrackingTask(radius_for_states(n), settings["p"], settings["boundary"])
        task.index(*settings["optimal_start"])
        task.index(*settings["greedy_start"])
    fitted.check_units(settings, [(settings["images"], unit["representation"], unit["states"]) for unit in units(settings)])


def units(settings: dict) -> list[dict]:
    return [{"representation": name, "states": n}
            for name, counts in zip(settings["representations"], settings["states"]) for n in counts]


def run_unit(settings: dict, representation: str, states: int) -> list[dict]:
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    optimal, greedy, fitted, _ = costs(settings, task, representation)
    i_opt, i_greedy = task.index(*settings["optimal_start"]), task.index(*settings["greedy_start"])
    return [{"representation": representation, "states": states, "fitted": float(fitted[i_opt]),
             "optimal": float(optimal[i_opt]), "greedy": float(greedy[i_greedy])}]


def plot(rows: list[dict], settings: dict):
    from ..plotting import figure

    fig, (ax,) = figure(width=7.0, height=4.5)
    names = list(dict.fromkeys(r["representation"] for r in rows))
    labels = [f"{r['representation']}\n{r['states']}" for r in rows]
    x = np.arange(len(rows))
    colours = dict(zip(names, ["tab:blue", "tab:orange", "tab:green", "tab:red"] * 3))
    ax.bar(x, [r["fitted"] for r in rows], color=[colours[r["representation"]] for r in rows],
           label="fitted VI")
    ax.plot(x, [r["optimal"] for r in rows], "o", color="black", mfc="none", label="exact optimal")
    ax.plot(x, [r["greedy"] for r in rows], "_", color="tab:red", ms=18, mew=2, label="exact greedy")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set(xlabel="representation and number of states", ylabel="expected total cost",
           title=f"{TITLE}\nN = {settings['horizon']}, p = {settings['p']:g}")
    ax.legend(loc="upper left")
    return fig
