"""Units that another run has done: a unit whose recipe (``Experiment.recipe``) has rows in the
result cache is read, not run, whichever experiment or output folder ran it first.

A recipe says everything a unit's rows depend on, so equal recipes have equal rows: the cache
holds them under the recipe, the identities of the codes of one's own the settings name
(``schema.representation_identities``) and the package version, as the image cache holds a
representation image (``infra.cache``: checksummed, written whole or not at all). A run's
manifest lists the units it read (``units_read``). ``NATURAL_CONTROL_REUSE=0`` runs every unit
(a benchmark's timings, a test of where units run).
"""

from __future__ import annotations

import os
import warnings
from typing import TYPE_CHECKING

from ..infra.cache import Cache
from ..infra.errors import InputError
from .units import describe, unit_key

if TYPE_CHECKING:
    from .contract import Experiment


def result_cache() -> Cache | None:
    """The result cache: the disk cache's folder (``infra.cache``).

    Returns
    -------
    Cache or None
        The cache; None where ``NATURAL_CONTROL_REUSE=0``.
    """
    return None if os.environ.get("NATURAL_CONTROL_REUSE", "1") == "0" else Cache()


class Reuse:
    """The result cache as one run of one experiment reads and fills it.

    Parameters
    ----------
    experiment : Experiment
        The experiment; without a recipe nothing is read or kept.
    settings : dict
        Its resolved settings.
    codes : dict
        ``representation_identities`` of the settings, part of every key.
    cache : Cache or None
        The result cache (``result_cache``); None: nothing is read or kept.
    """

    def __init__(self, experiment: Experiment, settings: dict, codes: dict, cache: Cache | None) -> None:
        self.experiment, self.settings, self.codes = experiment, settings, codes
        self.cache = cache if experiment.recipe is not None else None
        self._keys: dict[str, dict] = {}  # each unit's parts, found once: a recipe may read its images' pixels

    def _parts(self, unit: dict) -> dict:
        key = unit_key(unit)
        if key not in self._keys:
            self._keys[key] = {"rows-of": self.experiment.recipe(self.settings, unit), "codes": self.codes}
        return self._keys[key]

    def read(self, units: list[dict]) -> dict[str, list[dict]]:
        """The rows the cache holds for ``units``.

        Parameters
        ----------
        units : list of dict
            The units to look for.

        Returns
        -------
        dict of str to list of dict
            Unit key (``unit_key``) to rows, for the units found.
        """
        if self.cache is None:
            return {}
        found = {unit_key(unit): self.cache.load_record(self._parts(unit)) for unit in units}
        return {key: rows for key, rows in found.items() if rows is not None}

    def keep(self, unit: dict, rows: list[dict]) -> None:
        """Keep a finished unit's rows under its recipe, for the next run that asks for it.

        Parameters
        ----------
        unit : dict
            The unit.
        rows : list of dict
            Its rows, as the checkpoint holds them.

        Warns
        -----
        UserWarning
            Where the cache cannot take them (no space, rows strict JSON cannot hold): they are in
            the run's own checkpoint and files all the same.
        """
        if self.cache is None:
            return
        try:
            self.cache.store_record(self._parts(unit), rows)
        except (OSError, InputError, ValueError) as error:
            warnings.warn(
                f"the rows of unit {describe(unit)} of {self.experiment.name} were not kept in the result cache "
                f"({error}); a later run will compute them again.",
                stacklevel=2,
            )
