"""Writing results: atomic CSV, PNG and JSON manifest files.

Every file is written by ``natural_control.infra.files.atomic_write`` to a temporary name in
its own folder and moved into place, so an interrupted run never leaves a half-written file
under the final name.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .. import __version__
from ..infra.files import atomic_write


def format_value(value: Any) -> Any:
    """Integral floats as integers (``10``, not ``10.0``); other values as Python writes them."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer() and abs(value) < 1e16:
        return str(int(value))
    return value


STATE_COLUMNS = ["ax", "ay", "bx", "by"]


def state_columns(task, **columns: Any) -> dict[str, list]:
    """Columns ``ax,ay,bx,by`` then ``columns`` (one value per state each, in state order), as
    lists of plain Python numbers.
    """
    values = {"ax": task.a[:, 0], "ay": task.a[:, 1], "bx": task.b[:, 0], "by": task.b[:, 1], **columns}
    return {key: np.asarray(value).tolist() for key, value in values.items()}


def state_rows(task, **columns: Any) -> list[dict]:
    """One row per state of ``task`` in state order: ``ax,ay,bx,by`` then ``columns`` (one
    value per state each), as plain Python numbers.
    """
    values = state_columns(task, **columns)
    return [dict(zip(values, row)) for row in zip(*values.values())]


def write_csv(path: str | os.PathLike, rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> None:
    """Write ``rows`` (dicts) with ``columns`` in that order."""

    def write(file: io.StringIO) -> None:
        writer = csv.DictWriter(file, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({key: format_value(row[key]) for key in columns})

    atomic_write(path, write)


def read_csv(path: str | os.PathLike, text: Sequence[str] = ()) -> list[dict]:
    """The rows ``write_csv`` wrote, each value read back as the type it was written from.

    An empty cell is None, ``True``/``False`` a bool, a number an int or a float (``nan`` and
    ``inf`` included); anything else, and every value of the ``text`` columns, stays a string.

    Parameters
    ----------
    path : str or PathLike
        A CSV file with a header line.
    text : sequence of str, optional
        Columns whose values are always strings (names, which could read as numbers).

    Returns
    -------
    list of dict
        One dict per row, keyed by the header's column names.
    """

    def value(cell: str) -> Any:
        if cell == "":
            return None
        if cell in ("True", "False"):
            return cell == "True"
        for kind in (int, float):
            try:
                return kind(cell)
            except ValueError:
                pass
        return cell

    with open(path, newline="") as file:
        return [
            {key: cell if key in text else value(cell) for key, cell in row.items()} for row in csv.DictReader(file)
        ]


def write_columns(path: str | os.PathLike, columns: Mapping[str, Sequence[Any]]) -> None:
    """Write equal-length ``columns`` (name -> values): the bytes ``write_csv`` writes for
    the same rows, without a dict per row.
    """
    cells = [map(format_value, values) for values in columns.values()]

    def write(file: io.StringIO) -> None:
        writer = csv.writer(file)
        writer.writerow(columns)
        writer.writerows(zip(*cells))

    atomic_write(path, write)


def write_manifest(path: str | os.PathLike, **payload: Any) -> None:
    """JSON manifest: the given payload plus the package version and platform, as strict JSON
    (a NaN or infinite number is written ``null``, which every JSON parser reads).
    """
    manifest = {"package": "natural-control", "version": __version__, "python": platform.python_version(), **payload}
    text = json.dumps(strict(manifest), indent=2, sort_keys=False, default=str, allow_nan=False)
    atomic_write(path, lambda file: file.write(text))


def strict(value: Any) -> Any:
    """``value`` with every NaN or infinite float, at any depth of dicts and lists, made None.

    Parameters
    ----------
    value : Any
        What is about to be written as JSON.

    Returns
    -------
    Any
        The same structure, with no number that strict JSON (RFC 8259) cannot hold.
    """
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: strict(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(item) for item in value]
    return value


def save_figure(figure, path: str | os.PathLike) -> None:
    """Save a Matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    atomic_write(path, lambda file: figure.savefig(file, format="png", dpi=150, bbox_inches="tight"), binary=True)
    plt.close(figure)


def plain(row: dict) -> dict:
    """A row with NumPy scalars turned into Python ones, so it survives JSON unchanged."""
    return {key: value.item() if hasattr(value, "item") else value for key, value in row.items()}
