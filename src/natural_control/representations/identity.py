"""Where a representation comes from, for the keys of its results: its class's import path, and
the installed distribution (and version) that provides its package.

The disk cache keys a plug-in's representation images by these and its ``get_params()``
(``cache_identity``), and a run's checkpoint and manifest carry the same; a code of the
package's is keyed by the distributions and versions of the libraries it computes with
(``distribution_of``).
"""

from __future__ import annotations

import hashlib
import sys
from typing import Any


def import_path(rep: Any) -> str:
    """``module:qualname`` of a representation's class.

    Parameters
    ----------
    rep : Representation
        Any object.

    Returns
    -------
    str
        Where its class is defined, as an import path.
    """
    cls = type(rep)
    return f"{cls.__module__}:{cls.__qualname__}"


def is_own(rep: Any) -> bool:
    """Whether a representation's class is one of the package's (not a code of one's own).

    Parameters
    ----------
    rep : Representation
        Any object.

    Returns
    -------
    bool
        True for a class defined in ``natural_control``.
    """
    return type(rep).__module__.split(".")[0] == __name__.split(".")[0]


def cache_identity(rep: Any) -> dict[str, Any]:
    """What keys a representation of your own in the disk cache, beside its ``get_params()``.

    Its class's import path, and the name and version of the installed distribution its
    top-level package belongs to; a module that belongs to none (a file on ``PYTHONPATH``) is
    keyed by the SHA-256 of its source file instead, so that editing it computes afresh.

    Parameters
    ----------
    rep : Representation
        A representation whose class is not one of the package's.

    Returns
    -------
    dict of str to Any
        ``{"representation": "module:Class", "package": "dist version"}``, or with ``"source"``
        (the file's digest, None without a file) in place of ``"package"``.
    """
    module = type(rep).__module__
    dist = distribution_of(module.split(".")[0])
    if dist is not None:
        return {"representation": import_path(rep), "package": f"{dist[0]} {dist[1]}"}
    file = getattr(sys.modules.get(module), "__file__", None)
    try:
        with open(file, "rb") as handle:  # type: ignore[arg-type]
            digest: str | None = hashlib.sha256(handle.read()).hexdigest()[:32]
    except (OSError, TypeError):
        digest = None
    return {"representation": import_path(rep), "source": digest}


def distribution_of(top: str) -> tuple[str, str] | None:
    """The installed distribution that provides a top-level package.

    Parameters
    ----------
    top : str
        A top-level package name, such as ``"spams"``.

    Returns
    -------
    tuple of (str, str) or None
        Its distribution's name and version, None if no installed distribution provides it.
    """
    from importlib import metadata

    try:  # most distributions are named as their package; checking that is fast
        dist = metadata.distribution(top)
        if top in _top_levels(dist):
            return dist.name, dist.version
    except metadata.PackageNotFoundError:
        pass
    key = tuple(sys.path)
    if _PACKAGES.get("path") != key:
        _PACKAGES.clear()
        _PACKAGES.update(path=key, found=metadata.packages_distributions())
    names = _PACKAGES["found"].get(top)
    if not names:
        return None
    dist = metadata.distribution(names[0])
    return dist.name, dist.version


_PACKAGES: dict[str, Any] = {}


def _top_levels(dist: Any) -> set[str]:
    """The top-level packages a distribution installs (its top_level.txt, else its files)."""
    text = dist.read_text("top_level.txt")
    if text:
        return set(text.split())
    return {str(file).split("/")[0].removesuffix(".py") for file in dist.files or ()}
