"""Progress bars that a caller can switch off for everything it runs (``--no-progress``)."""

from __future__ import annotations

import contextvars
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tqdm import tqdm

_SHOWN = contextvars.ContextVar("natural_control_progress", default=True)


@contextmanager
def progress_shown(flag: bool) -> Iterator[None]:
    """Show (or hide) every progress bar opened inside this block."""
    token = _SHOWN.set(flag)
    try:
        yield
    finally:
        _SHOWN.reset(token)


def bar(
    iterable=None, *, total: int | None = None, desc: str = "", unit: str = "it", leave: bool = True, initial: int = 0
) -> tqdm:
    """A tqdm bar saying what it is doing (``initial`` of ``total`` done before), hidden when
    progress is switched off.
    """
    from tqdm.auto import tqdm  # imported when a bar opens: tqdm.auto takes longer to import than NumPy

    return tqdm(
        iterable,
        total=total,
        desc=desc,
        unit=unit,
        leave=leave,
        initial=initial,
        disable=not _SHOWN.get(),
        dynamic_ncols=True,
    )
