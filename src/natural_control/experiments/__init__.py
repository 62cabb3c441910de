"""The paper's experiments, one module each; ``EXPERIMENTS`` maps CLI names to modules.

A module is imported when its experiment is first asked for, so naming the experiments (the
command line's help, ``run NAME``) imports none but the one named.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from types import ModuleType

from ..infra.errors import InputError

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


class Experiments(Mapping[str, ModuleType]):
    """CLI name -> experiment module, each imported on first access."""

    def __getitem__(self, name: str) -> ModuleType:
        return import_module(f"{__name__}.{MODULES[name]}")

    def __contains__(self, name: object) -> bool:  # without importing
        return name in MODULES

    def __iter__(self) -> Iterator[str]:
        return iter(MODULES)

    def __len__(self) -> int:
        return len(MODULES)


EXPERIMENTS = Experiments()


def get_experiment(name: str) -> ModuleType:
    """The experiment module called ``name``; InputError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}.")
    return EXPERIMENTS[name]
