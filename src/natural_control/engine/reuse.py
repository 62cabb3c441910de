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


def _parts(experiment: Experiment, settings: dict, unit: dict, codes: dict) -> dict | None:
    return None if experiment.recipe is None else {"rows-of": experiment.recipe(settings, unit), "codes": codes}


def read_rows(
    experiment: Experiment, settings: dict, units: list[dict], codes: dict, cache: Cache | None
) -> dict[str, list[dict]]:
    """The rows the cache holds for ``units``, by unit key (``unit_key``); none without a recipe.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    settings : dict
        Its resolved settings.
    units : list of dict
        The units to look for.
    codes : dict
        ``representation_identities`` of the settings.
    cache : Cache or None
        The result cache (``result_cache``); None: nothing is read.

    Returns
    -------
    dict of str to list of dict
        The units found, with their rows.
    """
    found = {}
    for unit in units:
        parts = None if cache is None else _parts(experiment, settings, unit, codes)
        rows = None if parts is None else cache.load_record(parts)
        if rows is not None:
            found[unit_key(unit)] = rows
    return found


def keep_rows(
    experiment: Experiment, settings: dict, unit: dict, rows: list[dict], codes: dict, cache: Cache | None
) -> None:
    """Keep a finished unit's ``rows`` under its recipe, for the next run that asks for it.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    settings : dict
        Its resolved settings.
    unit : dict
        The unit.
    rows : list of dict
        Its rows, as the checkpoint holds them.
    codes : dict
        ``representation_identities`` of the settings.
    cache : Cache or None
        The result cache (``result_cache``); None: nothing is kept.

    Warns
    -----
    UserWarning
        Where the cache cannot take them (no space, rows strict JSON cannot hold): they are in the
        run's own checkpoint and files all the same.
    """
    parts = None if cache is None else _parts(experiment, settings, unit, codes)
    if parts is None:
        return
    try:
        cache.store_record(parts, rows)
    except (OSError, InputError, ValueError) as error:
        warnings.warn(
            f"the rows of unit {describe(unit)} of {experiment.name} were not kept in the result cache ({error}); "
            "a later run will compute them again.",
            stacklevel=2,
        )
