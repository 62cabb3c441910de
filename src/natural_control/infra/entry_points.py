"""Plug-ins that installed distributions register through ``importlib.metadata`` entry points
(as pytest, Dask and Gymnasium find theirs): the representations' group and the experiments'.

A built-in name always wins over an entry point, the first distribution found wins over a later
one, and each clash is reported once per process as a ``PluginWarning``.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Collection
from typing import Any

REPRESENTATIONS_GROUP = "natural_control.representations"
"""The entry-point group in which an installed distribution registers its codes."""
EXPERIMENTS_GROUP = "natural_control.experiments"
"""The entry-point group in which an installed distribution registers its experiments."""
_REPORTED: set[tuple[str, ...]] = set()  # clashes already warned about in this process
_FOUND: dict[tuple, dict[str, Any]] = {}


class PluginWarning(UserWarning):
    """A plug-in's entry point is shadowed by another name, or its images cannot be cached."""


def entry_points(builtin: Collection[str], group: str, what: str) -> dict[str, Any]:
    """The installed entry points of ``group`` by name, without those a built-in name shadows.

    Parameters
    ----------
    builtin : collection of str
        The built-in names.
    group : str
        The entry-point group.
    what : str
        What an entry point of the group names ("representation", "experiment"), for the warnings.

    Returns
    -------
    dict of str to importlib.metadata.EntryPoint
        Entry-point name to entry point, in the order ``importlib.metadata`` finds them.
    """
    from importlib.metadata import entry_points as installed

    key = (group, tuple(sys.path), tuple(builtin))
    if key in _FOUND:  # entry points change with the folders on sys.path
        return _FOUND[key]
    found: dict[str, Any] = {}
    for point in installed(group=group):
        where = _distribution_words(point)
        if point.name in builtin:
            warn_once(
                ("built-in", point.name, where),
                f"{where} registers the {what} {point.name!r} ({point.value}), a built-in name; "
                f"the built-in is used (the distribution should rename its entry point, or use {point.value}).",
            )
        elif point.name in found:
            first = _distribution_words(found[point.name])
            warn_once(
                ("twice", point.name, where, first),
                f"{where} and {first} both register the {what} {point.name!r}; {first}'s is used "
                f"(name the other by its import path, {point.value}).",
            )
        else:
            found[point.name] = point
    _FOUND[key] = found
    return found


def _distribution_words(point: Any) -> str:
    dist = getattr(point, "dist", None)
    return f"distribution {dist.name} {dist.version}" if dist is not None else "a distribution"


def warn_once(key: tuple[str, ...], message: str) -> None:
    """Warn ``message`` as a ``PluginWarning`` the first time ``key`` is seen in this process."""
    if key not in _REPORTED:
        _REPORTED.add(key)
        warnings.warn(message, PluginWarning, stacklevel=4)
