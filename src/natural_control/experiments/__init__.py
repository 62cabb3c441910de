"""The paper's experiments and ours, one module each, ending with its ``EXPERIMENT`` (see
``contract``); ``EXPERIMENTS`` maps CLI names to them, the package's own (``MODULES``) and, after
them, those an installed distribution registers in the entry-point group ``GROUP``
(``my-experiment = "mypackage.module:EXPERIMENT"``), as ``docs/guide/adding-an-experiment.md`` shows.

A module is imported when its experiment is first asked for, so naming the experiments (the
command line's help, ``run NAME``) imports none but the one named.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from typing import TYPE_CHECKING

from ..infra.entry_points import entry_points
from ..infra.errors import InputError

if TYPE_CHECKING:
    from .contract import Experiment

SCALES = ("quick", "paper")
GROUP = "natural_control.experiments"
"""The entry-point group in which an installed distribution registers its experiments."""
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
    """CLI name -> experiment, its module imported on first access: the package's, then the installed ones."""

    def __getitem__(self, name: str) -> Experiment:
        if name in MODULES:
            return import_module(f"{__name__}.{MODULES[name]}").EXPERIMENT
        point = installed()[name]  # KeyError for a name nothing registers
        from .contract import Experiment

        experiment = point.load()
        if not isinstance(experiment, Experiment) or experiment.name != name:
            raise InputError(
                f"the entry point {name!r} of {GROUP} ({point.value}) is not an Experiment named {name!r}; "
                "it must name a module's EXPERIMENT (natural_control.experiments.contract.Experiment)."
            )
        return experiment

    def __contains__(self, name: object) -> bool:  # without importing
        return name in MODULES or name in installed()

    def __iter__(self) -> Iterator[str]:
        return iter([*MODULES, *installed()])

    def __len__(self) -> int:
        return len(MODULES) + len(installed())


def installed() -> dict:
    """The experiments installed distributions register, by name (a built-in name wins, with a warning)."""
    return entry_points(MODULES, GROUP, "experiment")


EXPERIMENTS = Experiments()


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; InputError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}.")
    return EXPERIMENTS[name]
