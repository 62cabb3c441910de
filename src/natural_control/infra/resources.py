"""Memory and disk a request needs, estimated from its sizes before any work, against what this
process may use (:func:`~natural_control.infra.limits.memory_budget`: the host's free memory, a
cgroup's limit, ``ulimit``). The estimates aim at the measured peaks (within a few tens of
percent), so that a request that fits runs and one that cannot is refused in one line instead
of failing midway.

A refusal is an InputError; inside ``with forced():`` (the CLI's ``--force``) nothing is refused.
"""

from __future__ import annotations

import contextvars
import shutil
from collections.abc import Iterator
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
_ESTIMATES: contextvars.ContextVar[list | None] = contextvars.ContextVar("natural_control_estimates", default=None)


@contextmanager
def forced(flag: bool = True) -> Iterator[None]:
    """Inside this block requests are not refused for lack of memory or disk (``--force``)."""
    token = _FORCED.set(flag)
    try:
        yield
    finally:
        _FORCED.reset(token)


@contextmanager
def estimating() -> Iterator[list[Needs]]:
    """Inside this block nothing is refused: every request checked is appended to the list
    yielded, so that validating a run's settings gives its estimates without running it."""
    seen: list[Needs] = []
    token = _ESTIMATES.set(seen)
    try:
        yield seen
    finally:
        _ESTIMATES.reset(token)


def value_tables(n_states: int, horizon: int, tables: int = 1) -> int:
    """Bytes of ``tables`` float64 value tables of ``horizon + 1`` periods, plus the task itself."""
    return n_states * (STATE_BYTES + 8 * (horizon + 1) * tables)


def gram_bytes(rows: int, features: int, solver: str) -> int:
    """Extra bytes of a least-squares solver on a ``rows x features`` design matrix: the direct
    solver's float64 Gram matrix of the smaller side and its factor, LSQR's vectors."""
    if solver == "direct":
        return 16 * min(rows, features) ** 2 + WORK_BYTES
    return 8 * 4 * (rows + features) + WORK_BYTES


@dataclass
class Needs:
    """Bytes of memory, and of disk per folder or per file to be written, that a request needs."""

    memory: int = 0
    disk: dict[Path, int] = field(default_factory=dict)

    def __add__(self, other: Needs) -> Needs:
        disk = dict(self.disk)
        for folder, size in other.disk.items():
            disk[folder] = disk.get(folder, 0) + size
        return Needs(self.memory + other.memory, disk)

    def check(self, what: str) -> None:
        """InputError naming the estimate and what is free, if memory or a disk falls short."""
        seen = _ESTIMATES.get()
        if seen is not None:
            seen.append(self)
            return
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


def describe(limit: Limit) -> str:
    """A memory budget in words: 'this machine has 2 GB free', or a limit and what is left of it."""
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
    """Bytes in the largest unit that keeps the number >= 1: '41 GB', '2.5 MB'."""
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
