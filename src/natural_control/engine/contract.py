"""The experiment contract: what an experiment declares, once, as one typed object.

Each experiment module ends with ``EXPERIMENT = Experiment(...)``; the runner, the executors,
the catalog, ``reproduce`` and the report read nothing else of it. A piece missing or of the
wrong type is a ``TypeError`` when the module is imported, not a failure midway through a run;
``tests/test_contract.py`` checks every registered experiment against the rest of the contract
(settings round-trip, units cover the work, ``needs`` bounds what a run uses, claims name real
settings, the catalog has its row).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..infra.resources import Needs
from ..reporting.claims import Claim
from .schema import Schema, Setting, scales

Rows = list[dict]
Tables = Mapping[str, Rows]


@dataclass(frozen=True)
class Experiment:
    """One experiment: its plain-data settings apart from the code that runs and analyses it.

    Attributes
    ----------
    name : str
        The command-line name (``run NAME``) and the stem of its files.
    module : str
        The import name of the module whose ``EXPERIMENT`` it is (``__name__`` there), by which a
        worker process finds it: only names and numbers travel to a worker.
    paper : str
        Where it stands in the paper ("Figure 4", "not in the paper (...)").
    title : str
        What it measures, in a few words.
    columns : sequence of str
        The columns of ``NAME.csv``, in order.
    schema : Schema
        Every setting, declared once (``schema.Setting``); ``settings`` derives each scale's values.
    units : callable
        ``units(settings) -> list[dict]``: the sweep, one keyword dict per unit of work.
    run_unit : callable
        ``run_unit(settings, **unit) -> list[dict]``: one unit's rows.
    plot : callable
        ``plot(rows, settings) -> Figure``.
    caption : callable
        ``caption(tables, settings) -> str``: what the figure compares and from which start.
    cost : callable
        ``cost(settings, unit) -> float``: a unit's work relative to the experiment's other units,
        by which a pool sizes and orders them and the catalog scales measured times.
    needs : callable
        ``needs(settings, unit) -> Needs``: a unit's memory and disk by the experiment's own
        estimate, by which a worker refuses a unit it cannot hold, a pool sizes itself and the
        catalog lists a run's memory (the largest unit's) and disk (every file once); ``validate``
        refuses, before any work, a unit that does not fit by the same estimate.
    claims : sequence of Claim, default ()
        The statements its rows check.
    tables : callable, optional
        ``tables(rows, settings) -> {name: (rows, columns)}``: derived tables, each written as a CSV.
    validate : callable, optional
        ``validate(settings)``: every check that joins settings, and each unit's ``needs``, before any work.
    summary : callable, optional
        ``summary(rows, settings) -> dict``: figures computed from the rows, kept in the manifest.
    requires : tuple of str, default ()
        Optional modules it needs (an extra); ``reproduce`` skips it without them.
    recipe : callable, optional
        ``recipe(settings, unit) -> dict``: what determines the unit's rows, as plain data (every
        setting they depend on, the images and the code, and which rows they are). Units of any
        experiment or run with equal recipes have the same rows, so a unit whose recipe's rows
        are in the result cache is read, not run (``engine.reuse``). None: never read.
    """

    name: str
    module: str
    paper: str
    title: str
    columns: Sequence[str]
    schema: Schema
    units: Callable[[dict], list[dict]]
    run_unit: Callable[..., Rows]
    plot: Callable[[Rows, dict], Any]
    caption: Callable[[Tables, dict], str]
    cost: Callable[[dict, dict], float]
    needs: Callable[[dict, dict], Needs]
    claims: Sequence[Claim] = ()
    tables: Callable[[Rows, dict], dict[str, tuple[Rows, list[str]]]] | None = None
    validate: Callable[[dict], None] | None = None
    summary: Callable[[Rows, dict], dict] | None = None
    requires: tuple[str, ...] = ()
    recipe: Callable[[dict, dict], dict] | None = None
    settings: dict[str, dict[str, Any]] = field(init=False, repr=False, compare=False)
    """Each scale's values, ``{"quick": {...}, "paper": {...}}``, derived from ``schema``."""

    def __post_init__(self) -> None:
        for key in ("name", "module", "paper", "title"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key):
                raise TypeError(f"experiment {self.name!r}: {key} must be a non-empty str")
        if isinstance(self.columns, str) or not all(isinstance(c, str) for c in self.columns):
            raise TypeError(f"experiment {self.name!r}: columns must be a sequence of str")
        if not isinstance(self.schema, dict) or not all(isinstance(s, Setting) for s in self.schema.values()):
            raise TypeError(f"experiment {self.name!r}: schema must map each setting's name to a Setting")
        for key in ("units", "run_unit", "plot", "caption", "cost", "needs"):
            if not callable(getattr(self, key)):
                raise TypeError(f"experiment {self.name!r}: {key} must be callable")
        for key in ("tables", "validate", "summary", "recipe"):
            if getattr(self, key) is not None and not callable(getattr(self, key)):
                raise TypeError(f"experiment {self.name!r}: {key} must be callable or None")
        if not all(isinstance(claim, Claim) for claim in self.claims):
            raise TypeError(f"experiment {self.name!r}: claims must be Claim objects")
        if isinstance(self.requires, str) or not all(isinstance(r, str) for r in self.requires):
            raise TypeError(f"experiment {self.name!r}: requires must be a tuple of module names")
        object.__setattr__(self, "settings", scales(self.schema))
