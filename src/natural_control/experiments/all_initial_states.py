"""Figure 'result7': optimal, greedy and fitted cost from every initial state."""

from __future__ import annotations

from ..task import TrackingTask
from ..results import STATE_COLUMNS, state_rows
from .fitted import costs, plot_starts, validate  # noqa: F401

NAME = "all-initial-states"
TITLE = "Expected total cost from every start with a suboptimal greedy policy"
COLUMNS = [*STATE_COLUMNS, "optimal", "greedy", "fitted"]
_COMMON = {"horizon": 200, "p": 0.4, "boundary": "reference", "patch": 19, "extraction": "mosaic",
           "solver": "direct", "tol": 1e-6, "maxit": 50000, "seed": 0}
SETTINGS = {
    "quick": {**_COMMON, "radius": 10, "representation": "sparse-x4", "images": "builtin", "dtype": "float64"},
    "paper": {**_COMMON, "radius": 42, "representation": "sparse-x64", "images": "dead-leaves:2844",
              "dtype": "float32"},
}


def units(settings: dict) -> list[dict]:
    return [{"radius": settings["radius"]}]


def run_unit(settings: dict, radius: int) -> list[dict]:
    task = TrackingTask(radius, settings["p"], settings["boundary"])
    optimal, greedy, fitted, _ = costs(settings, task, settings["representation"])
    return state_rows(task, optimal=optimal, greedy=greedy, fitted=fitted)


def plot(rows: list[dict], settings: dict):
    title = (f"{TITLE}\n{settings['representation']}, R = {settings['radius']}, "
             f"N = {settings['horizon']}, p = {settings['p']:g}")
    return plot_starts(rows, title, (4000, 4050))
