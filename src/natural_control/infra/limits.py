"""What this process may really use: memory and CPUs under cgroups (Slurm, Docker, Kubernetes),
resource limits (``ulimit``) and CPU affinity (``taskset``, Slurm's ``--cpus-per-task``), not
only what the host has.

Every reader takes ``root`` (default ``/``), the folder that holds ``proc`` and ``sys``, so that
tests can give it a fake tree; limits it cannot read count as absent.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:  # POSIX only: where it is absent (Windows) no ulimit applies
    import resource
except ImportError:
    resource = None  # type: ignore[assignment]

LIBRARY_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
"""The variables with which a user sets one BLAS library's thread count."""
BLAS_VARIABLES = ("OMP_NUM_THREADS", *LIBRARY_VARIABLES)
"""The usual variables that set BLAS and OpenMP thread counts."""
UNLIMITED = 1 << 62
"""Stands for "no limit" (cgroup v1 writes a page-rounded 2^63 - 1 for none)."""


@dataclass(frozen=True)
class Limit:
    """A resource limit: what is left of it and the words that name it.

    Attributes
    ----------
    amount : int
        What is left: bytes of memory, or a number of CPUs.
    name : str
        The words that name the limit in a message ("this job's memory limit (cgroup)").
    total : int or None, default None
        The limit that ``amount`` is left of; None where the limit is the host's own.
    """

    amount: int
    name: str
    total: int | None = None


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError):
        return None


def _number(text: str | None) -> int | None:
    """An integer file's value; None for none, unreadable or ``max``."""
    try:
        value = int(text.split()[0]) if text else None
    except ValueError:
        return None
    return None if value is None or value >= UNLIMITED else value


def _stat(text: str | None, key: str) -> int:
    """``key``'s value in a ``memory.stat`` file (0 if absent)."""
    for line in (text or "").splitlines():
        name, _, value = line.partition(" ")
        if name == key and value.strip().isdigit():
            return int(value)
    return 0


def _groups(root: Path) -> dict[str, str]:
    """The cgroup path of this process per controller, from ``/proc/self/cgroup`` (``""`` for v2)."""
    groups = {}
    for line in (_read(root / "proc/self/cgroup") or "").splitlines():
        parts = line.split(":", 2)
        if len(parts) == 3:
            for controller in parts[1].split(",") if parts[1] else [""]:
                groups[controller] = parts[2].strip() or "/"
    return groups


def _up(base: Path, group: str) -> list[Path]:
    """The folders of ``group`` under the hierarchy mounted at ``base`` and of each of its parents."""
    parts = [p for p in group.split("/") if p]
    return [base.joinpath(*parts[:k]) for k in range(len(parts), -1, -1)]


def cgroup_memory(root: Path = Path("/")) -> Limit | None:
    """Memory this process's cgroup (or a parent's) may still take, under cgroup v2 or v1.

    A group's room is its limit minus what it uses, not counting inactive file cache (the kernel
    reclaims it first); the least room over the group and its parents is the one given.

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc`` and ``sys``.

    Returns
    -------
    Limit or None
        Bytes left and the cgroup's limit in ``total``; None without a readable limit.
    """
    groups, best = _groups(root), None
    candidates = []
    if "" in groups:  # cgroup v2, mounted at /sys/fs/cgroup (or /sys/fs/cgroup/unified beside v1)
        for base in (root / "sys/fs/cgroup", root / "sys/fs/cgroup/unified"):
            candidates += [(d, "memory.max", "memory.current", "inactive_file") for d in _up(base, groups[""])]
    if "memory" in groups:  # cgroup v1
        base = root / "sys/fs/cgroup/memory"
        candidates += [
            (d, "memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file")
            for d in _up(base, groups["memory"])
        ]
    for folder, limit_file, usage_file, inactive in candidates:
        limit = _number(_read(folder / limit_file))
        if limit is None:
            continue
        used = _number(_read(folder / usage_file)) or 0
        used -= min(used, _stat(_read(folder / "memory.stat"), inactive))
        left = max(limit - used, 0)
        if best is None or left < best.amount:
            best = Limit(left, "this job's memory limit (cgroup)", limit)
    return best


def rlimit_memory(root: Path = Path("/")) -> Limit | None:
    """Memory the address-space and data limits (``ulimit -v``, ``ulimit -d``) still allow.

    Each limit's room is its soft limit minus the process's mapped size (``VmSize``) or data
    size (``VmData``) from ``proc/self/status``.

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc``.

    Returns
    -------
    Limit or None
        The tighter of the two, bytes left and the soft limit in ``total``; None if neither is set
        (or the platform has none, as Windows).
    """
    if resource is None:
        return None
    status = _read(root / "proc/self/status") or ""
    mapped = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in status.splitlines() if line.endswith(" kB")}
    best = None
    for kind, field, words in (
        (resource.RLIMIT_AS, "VmSize", "this process's address-space limit (ulimit -v)"),
        (resource.RLIMIT_DATA, "VmData", "this process's data limit (ulimit -d)"),
    ):
        soft, _ = resource.getrlimit(kind)
        if soft == resource.RLIM_INFINITY or soft >= UNLIMITED:
            continue
        left = max(soft - mapped.get(field, 0), 0)
        if best is None or left < best.amount:
            best = Limit(left, words, soft)
    return best


def host_memory(root: Path = Path("/")) -> Limit | None:
    """The host's available memory (``MemAvailable``; without ``/proc``, the free pages).

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc``.

    Returns
    -------
    Limit or None
        Bytes available, ``total`` None; None if neither source can be read.
    """
    for line in (_read(root / "proc/meminfo") or "").splitlines():
        if line.startswith("MemAvailable:"):
            return Limit(int(line.split()[1]) * 1024, "this machine's free memory")
    try:
        return Limit(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "this machine's free memory")
    except (ValueError, OSError, AttributeError):
        return None


def memory_budget(root: Path = Path("/")) -> Limit:
    """The least of the host's free memory, the cgroup's and the resource limits' room.

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc`` and ``sys``.

    Returns
    -------
    Limit
        The tightest limit found, or ``UNLIMITED`` bytes when none can be read.
    """
    found = [limit for limit in (host_memory(root), cgroup_memory(root), rlimit_memory(root)) if limit is not None]
    return min(found, key=lambda limit: limit.amount, default=Limit(UNLIMITED, "no readable memory limit"))


def cpu_quota(root: Path = Path("/")) -> Limit | None:
    """CPUs a cgroup CPU quota allows, rounded up, the least over the process's group and its parents.

    The quota is ``cpu.max`` in cgroup v2, ``cpu.cfs_quota_us / cpu.cfs_period_us`` in v1.

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc`` and ``sys``.

    Returns
    -------
    Limit or None
        The number of CPUs (at least 1), also in ``total``; None without a quota.
    """
    groups, best = _groups(root), None
    candidates = []
    if "" in groups:
        for base in (root / "sys/fs/cgroup", root / "sys/fs/cgroup/unified"):
            for folder in _up(base, groups[""]):
                text = (_read(folder / "cpu.max") or "").split()
                if len(text) == 2:
                    candidates.append((_number(text[0]), _number(text[1])))
    if "cpu" in groups:  # cgroup v1: the cpu controller, mounted alone or with cpuacct
        for mount in ("cpu", "cpu,cpuacct", "cpuacct,cpu"):
            for folder in _up(root / "sys/fs/cgroup" / mount, groups["cpu"]):
                candidates.append(
                    (_number(_read(folder / "cpu.cfs_quota_us")), _number(_read(folder / "cpu.cfs_period_us")))
                )
    for quota, period in candidates:
        if not quota or not period or quota < 0 or period < 0:  # none, unreadable, max or v1's -1
            continue
        cpus = max(1, math.ceil(quota / period))
        if best is None or cpus < best.amount:
            best = Limit(cpus, "the cgroup CPU quota", cpus)
    return best


def cpu_budget(root: Path = Path("/")) -> Limit:
    """CPUs this process may run on: its affinity mask, or a smaller cgroup CPU quota.

    Where the affinity mask cannot be read, the host's CPU count stands for it.

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc`` and ``sys``.

    Returns
    -------
    Limit
        The number of CPUs and the words naming what sets it.
    """
    try:
        affinity = Limit(len(os.sched_getaffinity(0)), "the CPU affinity of this process")
    except (AttributeError, OSError):
        affinity = Limit(os.cpu_count() or 1, "the CPUs of this machine")
    quota = cpu_quota(root)
    return quota if quota is not None and quota.amount < affinity.amount else affinity


def _variable(name: str) -> int | None:
    """A positive integer environment variable's value (None if unset or not one)."""
    value = os.environ.get(name, "").strip()
    return int(value) if value.isdigit() and int(value) > 0 else None


def blas_threads(root: Path = Path("/"), current: dict[str, int] | None = None) -> dict[str, int]:
    """Threads per threadpoolctl API (``blas``, ``openmp``) for the CPUs this process may use.

    Each API gets the CPUs of ``cpu_budget``, or the ``current`` count where that is fewer
    (a limit the caller set already stays), unless the user set a BLAS library's variable or
    ``OMP_NUM_THREADS``, which win (OpenBLAS alone would cap them at the CPUs of the affinity mask).

    Parameters
    ----------
    root : Path, default Path("/")
        The folder that holds ``proc`` and ``sys``.
    current : dict of str to int, optional
        Threads each API uses now, by API name.

    Returns
    -------
    dict of str to int
        ``{"blas": threads, "openmp": threads}``.
    """
    cpus, omp = cpu_budget(root).amount, _variable("OMP_NUM_THREADS")
    own = next(filter(None, map(_variable, LIBRARY_VARIABLES)), None)
    fewer = {api: min(cpus, (current or {}).get(api, cpus)) for api in ("blas", "openmp")}
    return {"blas": own or omp or fewer["blas"], "openmp": omp or fewer["openmp"]}


def limit_blas_threads() -> Any:
    """A threadpoolctl context with ``blas_threads`` for NumPy's and SciPy's libraries.

    The threads each API uses now (``current_threads``) are passed as ``current``.

    Returns
    -------
    threadpoolctl.threadpool_limits
        The limits, already in force; use it in a ``with`` block to restore the previous counts after.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=blas_threads(current=current_threads()))


@functools.cache
def _controller():
    """The threadpoolctl controller of the libraries NumPy and SciPy load, loaded first: it sees
    only the libraries already loaded when it is made.
    """
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def current_threads() -> dict[str, int]:
    """Threads per threadpoolctl API (``blas``, ``openmp``) now: the fewest of its libraries'.

    Returns
    -------
    dict of str to int
        API name to threads, for the APIs of the libraries loaded.
    """
    current: dict[str, int] = {}
    for lib in _controller().lib_controllers:
        current[lib.user_api] = min(current.get(lib.user_api, lib.num_threads), lib.num_threads)
    return current


def blas_threads_now() -> int:
    """The BLAS threads this process has now (at least 1): its share of the CPUs, as
    ``threadpoolctl`` limits and a Dask worker's settings leave it.

    Returns
    -------
    int
        ``current_threads()["blas"]``, 1 where no BLAS is loaded.
    """
    return max(1, current_threads().get("blas", 1))


def blas_held_to_one():
    """A context in which every BLAS library runs one thread (cheap: the libraries are found once).

    Returns
    -------
    contextlib.AbstractContextManager
        ``threadpoolctl``'s limit, restored on leaving.
    """
    return _controller().limit(limits=1, user_api="blas")
