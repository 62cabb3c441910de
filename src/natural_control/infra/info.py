"""What a bug report needs to know about this installation and this process's machine, for
``natural-control info``, the report's machine line and the scorecard's versions (as
``sklearn.show_versions`` and Dask's ``get_versions`` do).
"""

from __future__ import annotations

import os
import platform
import re
import shutil
from collections.abc import Iterable
from importlib.metadata import PackageNotFoundError, entry_points, requires, version
from pathlib import Path
from typing import Any

from .. import __version__
from .entry_points import EXPERIMENTS_GROUP, REPRESENTATIONS_GROUP
from .limits import cpu_budget, memory_budget

PLUGIN_GROUPS = (REPRESENTATIONS_GROUP, EXPERIMENTS_GROUP)
"""The entry-point groups in which installed distributions register codes and experiments."""
DEVELOPMENT_EXTRAS = ("test", "docs")
"""Extras for working on the package, not features of it: ``info`` leaves them out."""


def requirements() -> tuple[list[str], dict[str, list[str]]]:
    """The distributions natural-control requires and, by extra, those each optional feature adds,
    read from its installed metadata (``pyproject.toml``'s lists, so they cannot drift).

    Returns
    -------
    tuple of (list of str, dict of str to list of str)
        The required distributions; each extra (but ``DEVELOPMENT_EXTRAS``) to its distributions.
    """
    try:
        lines = requires("natural-control") or []
    except PackageNotFoundError:  # run from a source tree that was never installed
        return [], {}
    required: list[str] = []
    extras: dict[str, list[str]] = {}
    for line in lines:
        name = re.match(r"[A-Za-z0-9._-]+", line)[0]
        extra = re.search(r"""extra\s*==\s*['"]([^'"]+)['"]""", line)
        if extra is None:
            required.append(name)
        elif extra[1] not in DEVELOPMENT_EXTRAS:
            extras.setdefault(extra[1], []).append(name)
    return required, extras


def _extra(names: list[str]) -> dict[str, Any]:
    """An extra's distributions with their versions, and whether all are installed."""
    found = versions(names)
    return {**found, "installed": all(found.values())}


def plugins() -> list[dict[str, str | None]]:
    """Every entry point installed distributions register in ``PLUGIN_GROUPS``.

    Returns
    -------
    list of dict
        ``group``, ``name``, ``value`` (``module:attribute``) and the ``distribution`` with its ``version``.
    """
    return [
        {
            "group": group,
            "name": point.name,
            "value": point.value,
            "distribution": point.dist.name if point.dist else None,
            "version": point.dist.version if point.dist else None,
        }
        for group in PLUGIN_GROUPS
        for point in entry_points(group=group)
    ]


def versions(names: Iterable[str]) -> dict[str, str | None]:
    """The installed version of each distribution named.

    Parameters
    ----------
    names : iterable of str
        Distribution names.

    Returns
    -------
    dict of str to str or None
        Name to version, None where it is not installed.
    """
    found: dict[str, str | None] = {}
    for name in names:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = None
    return found


def _free(folder: Path) -> int | None:
    """Free bytes on the disk that holds ``folder`` (or its nearest existing parent)."""
    folder = folder.expanduser().absolute()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return shutil.disk_usage(folder).free
    except OSError:
        return None


def _size(folder: Path) -> int:
    try:
        return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file())
    except OSError:
        return 0


def blas() -> list[dict[str, Any]]:
    """The BLAS and OpenMP libraries NumPy and SciPy loaded, with their thread counts (threadpoolctl)."""
    import numpy  # noqa: F401 (threadpoolctl sees only the libraries already loaded)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    keys = ("internal_api", "version", "num_threads", "threading_layer", "filepath")
    return [{k: lib.get(k) for k in keys} for lib in threadpool_info()]


def collect(out_dir: str | os.PathLike = ".") -> dict[str, Any]:
    """Every fact ``natural-control info`` prints, as plain data."""
    from .cache import default_cache_dir

    cpus, memory = cpu_budget(), memory_budget()
    cache = default_cache_dir()
    required, extras = requirements()
    return {
        "natural-control": __version__,
        "python": platform.python_version(),
        "platform": f"{platform.system()} {platform.release()} {platform.machine()}",
        "location": str(Path(__file__).resolve().parents[1]),
        "dependencies": versions(required),
        "extras": {extra: _extra(names) for extra, names in extras.items()},
        "plugins": plugins(),
        "blas": blas(),
        "cpus": {"usable": cpus.amount, "set_by": cpus.name, "machine": os.cpu_count()},
        "memory": {"budget_bytes": memory.amount, "set_by": memory.name, "limit_bytes": memory.total},
        "disk": {"output_folder": str(Path(out_dir).absolute()), "output_free_bytes": _free(Path(out_dir))},
        "cache": {"folder": str(cache), "bytes": _size(cache), "free_bytes": _free(cache)},
    }


def machine_line(facts: dict[str, Any]) -> str:
    """One line for the report: system, usable CPUs and memory budget, BLAS, Python."""
    from .resources import human

    libs = ", ".join(f"{b['internal_api']} {b['version']} ({b['num_threads']} threads)" for b in facts["blas"])
    return (
        f"{facts['platform']}; {facts['cpus']['usable']} usable CPUs ({facts['cpus']['set_by']}; "
        f"{facts['cpus']['machine']} on the machine); memory budget {human(facts['memory']['budget_bytes'])} "
        f"({facts['memory']['set_by']}); {libs or 'no BLAS found'}; Python {facts['python']}"
    )


def format_text(facts: dict[str, Any]) -> str:
    """The facts as the plain text ``natural-control info`` prints."""
    from .resources import human

    def size(value: int | None) -> str:
        return "unknown" if value is None else human(value)

    lines = [
        f"natural-control {facts['natural-control']} ({facts['location']})",
        f"python {facts['python']} on {facts['platform']}",
        "",
    ]
    lines += ["dependencies:", *(f"  {k}: {v or 'not installed'}" for k, v in facts["dependencies"].items())]
    lines += ["extras:"]
    for extra, found in facts["extras"].items():
        versions = ", ".join(f"{k} {v or '-'}" for k, v in found.items() if k != "installed")
        lines.append(f"  {extra}: {'installed' if found['installed'] else 'not installed'} ({versions})")
    found = [
        f"  {p['name']} ({p['group'].rsplit('.', 1)[1]}): {p['value']}, from {p['distribution']} {p['version']}"
        for p in facts["plugins"]
    ]
    lines += ["plug-ins:", *(found or ["  none installed"])]
    lines += ["blas:"]
    lines += [
        f"  {b['internal_api']} {b['version']}: {b['num_threads']} thread{'s' * (b['num_threads'] != 1)} ({b['filepath']})"
        for b in facts["blas"]
    ]
    memory = facts["memory"]
    limit = f", limit {human(memory['limit_bytes'])}" if memory["limit_bytes"] is not None else ""
    lines += [
        f"cpus: {facts['cpus']['usable']} usable, set by {facts['cpus']['set_by']} ({facts['cpus']['machine']} on the machine)",
        f"memory: {human(memory['budget_bytes'])} usable, set by {memory['set_by']}{limit}",
        f"output folder: {facts['disk']['output_folder']} ({size(facts['disk']['output_free_bytes'])} free)",
        f"cache: {facts['cache']['folder']} ({size(facts['cache']['bytes'])} used, {size(facts['cache']['free_bytes'])} free)",
    ]
    return "\n".join(lines)
