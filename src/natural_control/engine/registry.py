"""The experiments by command-line name: the package's own (``natural_control.experiments.MODULES``)
and, after them, those an installed distribution registers in the entry-point group ``GROUP``
(``my-experiment = "mypackage.module:EXPERIMENT"``), as ``docs/guide/adding-an-experiment.md`` shows.

A module is imported when its experiment is first asked for, so naming the experiments (the
command line's help, ``run NAME``) imports none but the one named. The engine finds the package's
own experiments by name, as it finds anyone's: it imports no experiment module itself.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from importlib import import_module
from typing import TYPE_CHECKING

from ..infra.entry_points import EXPERIMENTS_GROUP, entry_points
from ..infra.errors import InputError, unknown

if TYPE_CHECKING:
    from .contract import Experiment

SCALES = ("quick", "paper")
GROUP = EXPERIMENTS_GROUP
"""The entry-point group in which an installed distribution registers its experiments."""
PACKAGE = "natural_control.experiments"
"""The package whose ``MODULES`` lists the package's own experiments, in the order of the paper."""


def builtin() -> dict[str, str]:
    """CLI name -> module of the package's own experiments, in the order of the paper."""
    return import_module(PACKAGE).MODULES


class Experiments(Mapping[str, "Experiment"]):
    """CLI name -> experiment, its module imported on first access: the package's, then the installed ones."""

    def __getitem__(self, name: str) -> Experiment:
        modules = builtin()
        if name in modules:
            return import_module(f"{PACKAGE}.{modules[name]}").EXPERIMENT
        point = installed()[name]  # KeyError for a name nothing registers
        from .contract import Experiment

        experiment = point.load()
        if not isinstance(experiment, Experiment) or experiment.name != name:
            raise InputError(
                f"the entry point {name!r} of {GROUP} ({point.value}) is not an Experiment named {name!r}; "
                "it must name a module's EXPERIMENT (natural_control.engine.contract.Experiment)."
            )
        return experiment

    def __contains__(self, name: object) -> bool:  # without importing
        return name in builtin() or name in installed()

    def __iter__(self) -> Iterator[str]:
        return iter([*builtin(), *installed()])

    def __len__(self) -> int:
        return len(builtin()) + len(installed())


def installed() -> dict:
    """The experiments installed distributions register, by name (a built-in name wins, with a warning)."""
    return entry_points(builtin(), GROUP, "experiment")


EXPERIMENTS = Experiments()


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; InputError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise unknown("experiment", name, EXPERIMENTS)
    return EXPERIMENTS[name]
