"""Units of work: plain keyword dicts (names and numbers, so that they travel to any worker),
their key in a run's checkpoint and their words on a progress line.
"""

from __future__ import annotations

import json


def unit_key(unit: dict) -> str:
    """The key of a unit in the checkpoint: its keyword arguments as JSON with sorted keys.

    Parameters
    ----------
    unit : dict
        One unit of the sweep, as the experiment's ``units(settings)`` gives it.

    Returns
    -------
    str
        The JSON text; values JSON cannot hold are written as their ``str``.
    """
    return json.dumps(unit, sort_keys=True, default=str)


def describe(unit: dict) -> str:
    """A unit as a progress line or a message names it: ``key=value, ...`` in its own order.

    Parameters
    ----------
    unit : dict
        One unit of the sweep.

    Returns
    -------
    str
        Its keywords and values.
    """
    return ", ".join(f"{key}={value}" for key, value in unit.items())
