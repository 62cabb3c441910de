"""Memory and disk a request needs, estimated from its sizes before any work, against what this
process may use (``natural_control.infra.limits.memory_budget``: the host's free memory, a
cgroup's limit, ``ulimit``). The estimates aim at the measured peaks (within a few tens of
percent), so that a request that fits runs and one that cannot is refused in one line instead
of failing midway.

A refusal is an InputError; inside ``with without_refusals():`` (the CLI's ``--force``) nothing is refused.
"""

from __future__ import annotations

import contextvars
import shutil
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError
from .limits import Limit, memory_budget

STATE_BYTES = 640
"""Peak bytes per state of the task's arrays and operators while the exact solvers run."""
ROW_BYTES = 250
"""Bytes per state of a per-state result row held as Python objects."""
CSV_ROW_BYTES = 32
"""Disk bytes of one per-state CSV row."""
DEAD_LEAVES_PIXEL_BYTES = 40
"""Peak bytes per pixel while a dead-leaves image is drawn."""
WORK_BYTES = 1 << 27
"""Working buffers of fixed size (converted blocks, chunks of codes)."""

_FORCED = contextvars.ContextVar("natural_control_forced", default=False)


@contextmanager
def without_refusals(flag: bool = True) -> Iterator[None]:
    """Inside this block requests are not refused for lack of memory or disk (``--force``).

    Parameters
    ----------
    flag : bool, default True
        Whether to stop refusing; ``False`` restores the checks inside an enclosing ``without_refusals()``.

    Yields
    ------
    None
    """
    token = _FORCED.set(flag)
    try:
        yield
    finally:
        _FORCED.reset(token)


def value_tables(n_states: int, horizon: int, tables: int = 1) -> int:
    """Bytes of ``tables`` float64 value tables of ``horizon + 1`` periods, plus the task itself.

    Parameters
    ----------
    n_states : int
        Number of states of the task.
    horizon : int
        Number of periods ``N``.
    tables : int, default 1
        Number of value tables of shape (N + 1, n) held at once.

    Returns
    -------
    int
        Estimated peak bytes.
    """
    return n_states * (STATE_BYTES + 8 * (horizon + 1) * tables)


@dataclass
class Needs:
    """Bytes of memory, and of disk per folder or per file to be written, that a request needs.

    Two requests add with ``+`` (memory summed, disk summed per path).

    Attributes
    ----------
    memory : int, default 0
        Bytes of memory.
    disk : dict of Path to int
        Bytes of disk per folder, or per file to be written; empty by default.
    """

    memory: int = 0
    disk: dict[Path, int] = field(default_factory=dict)

    def __add__(self, other: Needs) -> Needs:
        disk = dict(self.disk)
        for folder, size in other.disk.items():
            disk[folder] = disk.get(folder, 0) + size
        return Needs(self.memory + other.memory, disk)

    def check(self, what: str) -> None:
        """Refuse the request if memory or a disk falls short.

        Inside ``without_refusals`` nothing is checked. Disk needs are summed per file system (the nearest
        existing folder's device) before they are compared with its free space.

        Parameters
        ----------
        what : str
            The request in words, the start of the refusal's message ("dynamic programming on 75 states").

        Raises
        ------
        InputError
            Naming the estimate and what is free, if memory or a disk falls short.
        """
        if _FORCED.get():
            return
        budget = memory_budget()
        if self.memory > budget.amount:
            raise InputError(
                f"{what} needs about {human(self.memory)} of memory; {describe(budget)} "
                "(ask for less, or use --force to try anyway)."
            )
        per_disk: dict[int, tuple[Path, int]] = {}
        for folder, size in self.disk.items():
            existing = _existing(folder)
            device = existing.stat().st_dev
            per_disk[device] = (existing, per_disk.get(device, (existing, 0))[1] + size)
        for folder, size in per_disk.values():
            room = shutil.disk_usage(folder).free
            if size > room:
                raise InputError(
                    f"{what} needs about {human(size)} of disk under {folder}; it has {human(room)} "
                    "free (ask for less, free some space, or use --force to try anyway)."
                )


def combined(requests: Iterable[Needs]) -> Needs:
    """What requests made one after another need: the largest memory of any, and the disk of all
    of them, each file (or folder) once, at its largest.

    A unit's steps run one after another, and so, for a pool's sizing and the catalog, do a run's
    units: the units of one image and code share its cached representation image.

    Parameters
    ----------
    requests : iterable of Needs
        The requests.

    Returns
    -------
    Needs
        Their combined needs; ``Needs()`` for none.
    """
    memory, files = 0, {}
    for needs in requests:
        memory = max(memory, needs.memory)
        for path, size in needs.disk.items():
            files[path] = max(files.get(path, 0), size)
    return Needs(memory, files)


def describe(limit: Limit) -> str:
    """A memory budget in words: the host's free memory, or a limit and what is left of it.

    Parameters
    ----------
    limit : Limit
        The budget, as ``natural_control.infra.limits.memory_budget`` gives it.

    Returns
    -------
    str
        "<name> is 8 GB, with 2 GB left" for a limit with a ``total``; for the host's own, how much
        it has free ("... has 2 GB free").
    """
    if limit.total is None:
        return f"this machine has {human(limit.amount)} free"
    return f"{limit.name} is {human(limit.total)}, with {human(limit.amount)} left"


def _existing(folder: Path) -> Path:
    """``folder`` (or the file to be written there) or its nearest existing parent folder (where the files will land)."""
    folder = Path(folder).expanduser().absolute()
    while not folder.is_dir():
        folder = folder.parent
    return folder


def human(size: int) -> str:
    """Bytes in the largest unit that keeps the number >= 1: '41 GB', '2.5 MB'.

    Parameters
    ----------
    size : int
        A number of bytes.

    Returns
    -------
    str
        At most two significant digits below 10 units, a whole number from 10; units are powers of
        1000 (KB, MB, GB, TB, PB).
    """
    value = float(size)
    for unit in ("bytes", "KB", "MB", "GB", "TB"):  # noqa: B007 (the unit the loop stops at is the answer)
        if value < 1000:
            break
        value /= 1000
    else:
        unit = "PB"
        if value >= 1000:
            return f"{value:.1e} PB"
    return f"{value:.2g} {unit}" if value < 10 else f"{value:.0f} {unit}"
