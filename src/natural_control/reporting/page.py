"""The package's HTML pages, the reproduction report (``index.html``) and the scorecard's card
(``scorecard.html``): the document around a page's body, its one stylesheet, and the table cell
both show values in.
"""

from __future__ import annotations

import html
import os
from collections.abc import Sequence
from typing import Any

from ..infra.files import atomic_write

STYLE = """body{font-family:sans-serif;max-width:1150px;margin:auto;padding:1em;line-height:1.4}
img{max-width:100%}img.card{width:640px}table{border-collapse:collapse;font-size:12px;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px}td.n{text-align:right}td.what{color:#555;max-width:420px}
.note{color:#555;font-size:12px}p.caption{max-width:900px}.under-test{background:#fff1a8;font-weight:bold}
tr.match td.v{background:#c8efc8}tr.differs td.v{background:#f6c6c6}tr.not-run td.v{background:#e4e4e4}
tr.failed td.v{background:#f0b070}
ul.findings li{margin:.3em 0}span.v{padding:0 4px}li.match span.v{background:#c8efc8}
li.differs span.v{background:#f6c6c6}li.not-run span.v{background:#e4e4e4}li.failed span.v{background:#f0b070}"""
"""The stylesheet of every page: the card's highlighted code (``under-test``), the claims' verdict colours."""


def number(value: float) -> str:
    """A number as the pages show it.

    Parameters
    ----------
    value : float
        The number (an int too).

    Returns
    -------
    str
        Whole where it is an integer below 10^15; else in powers of ten to three significant
        digits from a million, to the unit from ten thousand, and to four significant digits below.
    """
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    if abs(value) >= 1e6:
        return f"{value:.3g}"
    return f"{value:.0f}" if abs(value) >= 1e4 else f"{value:.4g}"


def csv_value(text: str) -> float | str:
    """A CSV file's value as a page shows it.

    Parameters
    ----------
    text : str
        The value as the file writes it.

    Returns
    -------
    float or str
        Its number where it writes one, else the text.
    """
    try:
        return float(text)
    except ValueError:
        return text


def cell(value: Any, classes: Sequence[str] = ()) -> str:
    """A table cell of a page.

    Parameters
    ----------
    value : object
        What it shows: empty for None, yes or no for a bool, a number as ``number`` writes it
        (right-aligned, class ``n``), anything else as escaped text.
    classes : sequence of str, default ()
        Its classes (before ``n``).

    Returns
    -------
    str
        The ``<td>`` element.
    """
    classes, text = list(classes), ""
    if isinstance(value, bool):
        text = "yes" if value else "no"
    elif isinstance(value, (int, float)):
        classes.append("n")
        text = number(value)
    elif value is not None:
        text = html.escape(str(value))
    return f"<td class='{' '.join(classes)}'>{text}</td>" if classes else f"<td>{text}</td>"


def write_page(path: str | os.PathLike, title: str, body: str) -> None:
    """Write a page: ``body`` in the HTML document with ``title`` and the stylesheet, atomically.

    Parameters
    ----------
    path : str or path-like
        Where to write it.
    title : str
        The document's title, as text.
    body : str
        The HTML of its body.
    """
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>{STYLE}</style></head><body>
{body}
</body></html>
"""
    atomic_write(path, lambda file: file.write(page))
