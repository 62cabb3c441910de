"""The paper's experiments and ours, one module each, ending with its ``EXPERIMENT`` (see
``contract``); ``EXPERIMENTS`` maps CLI names to them.

A module is imported when its experiment is first asked for, so naming the experiments (the
command line's help, ``run NAME``) imports none but the one named.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from typing import TYPE_CHECKING

from ..infra.errors import InputError

if TYPE_CHECKING:
    from .contract import Experiment

SCALES = ("quick", "paper")
MODULES = {  # CLI name -> module of this package, in the order of the paper
    "horizon": "horizon",
    "initial-states": "initial_states",
    "discounted": "discounted",
    "iterations": "iterations",
    "capacity": "capacity",
    "table1-images": "table1_images",
    "tracking-cost": "tracking_cost",
    "all-initial-states": "all_initial_states",
    "partial-training": "partial_training",
    "paper-solver": "paper_solver",
    "mechanism": "mechanism",
    "generalisation": "generalisation",
    "deep-baseline": "deep_baseline",
}


class Experiments(Mapping[str, "Experiment"]):
    """CLI name -> experiment, its module imported on first access."""

    def __getitem__(self, name: str) -> Experiment:
        return import_module(f"{__name__}.{MODULES[name]}").EXPERIMENT

    def __contains__(self, name: object) -> bool:  # without importing
        return name in MODULES

    def __iter__(self) -> Iterator[str]:
        return iter(MODULES)

    def __len__(self) -> int:
        return len(MODULES)


EXPERIMENTS = Experiments()


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; InputError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}.")
    return EXPERIMENTS[name]
