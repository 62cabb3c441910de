"""Figure 'result9': fitted value iteration trained on 78% of the states."""

from __future__ import annotations

import numpy as np

from ..fvi import partial_training_set
from ..task import TrackingTask
from ..results import STATE_COLUMNS, state_rows
from .fitted import costs, plot_starts, validate  # noqa: F401

NAME = "partial-training"
TITLE = "Fitted value iteration trained on the partial training set"
COLUMNS = [*STATE_COLUMNS, "optimal", "greedy", "fitted", "trained"]
_PAPER = {"radius": 10, "horizon": 400, "p": 0.4, "boundary": "reference", "representation": "sparse-x4",
          "images": "builtin", "patch": 19, "extraction": "mosaic", "solver": "direct", "tol": 1e-6,
          "maxit": 50000, "seed": 0, "dtype": "float64", "fraction": 0.78}
SETTINGS = {"quick": _PAPER, "paper": {**_PAPER, "images": "dead-leaves:2844"}}


def units(settings: dict) -> list[dict]:
    return [{"radius": settings["radius"]}]


def run_unit(settings: dict, radius: int) -> list[dict]:
    task = TrackingTask(radius, settings["p"], settings["boundary"])
    training = partial_training_set(task, settings["fraction"])
    optimal, greedy, fitted, _ = costs(settings, task, settings["representation"], training)
    trained = np.zeros(task.n_states, dtype=bool)
    trained[training] = True
    return state_rows(task, optimal=optimal, greedy=greedy, fitted=fitted, trained=trained)


def plot(rows: list[dict], settings: dict):
    trained = sum(r["trained"] for r in rows)
    title = (f"{TITLE} ({trained} of {len(rows)} states)\n{settings['representation']}, "
             f"R = {settings['radius']}, N = {settings['horizon']}, p = {settings['p']:g}")
    return plot_starts(rows, title, (300, 350))
