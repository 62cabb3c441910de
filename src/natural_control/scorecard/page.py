"""The scorecard's page, ``scorecard.html``: the card."""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from .. import __version__
from ..infra.files import atomic_write
from .parts import Plan, slug

STYLE = """body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}
img{max-width:100%;width:640px}table{border-collapse:collapse;font-size:12px;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px}td.n{text-align:right}td.what{color:#555;max-width:420px}
.under-test{background:#fff1a8;font-weight:bold}.note{color:#555;font-size:12px}p.caption{max-width:900px}"""


def _cell(value: Any, under_test: bool) -> str:
    """A cell of the card: empty for None, yes/no for a bool, integers whole, other numbers to
    four significant digits (in powers of ten from a million), text escaped; the code under
    test's cells have the class ``under-test``."""
    classes, text = ["under-test"] if under_test else [], ""
    if isinstance(value, bool):
        text = "yes" if value else "no"
    elif isinstance(value, (int, float)):
        classes.append("n")
        text = str(value) if isinstance(value, int) else f"{value:.3g}" if abs(value) >= 1e6 else f"{value:.4g}"
    elif value is not None:
        text = html.escape(str(value))
    return f"<td class='{' '.join(classes)}'>{text}</td>" if classes else f"<td>{text}</td>"


def write_card(path: Path, plan: Plan, rows: list[dict], columns: dict[str, str], manifest: dict) -> None:
    """``scorecard.html``: the figure, then one line per measure with a column per code.

    The code under test's column is highlighted (class ``under-test``).

    Parameters
    ----------
    path : Path
        Where to write the page.
    plan : Plan
        The run.
    rows : list of dict
        The scorecard's rows.
    columns : dict of str to str
        Column name to description.
    manifest : dict
        The scorecard's manifest (its caption, notes and failures).
    """

    head = "<th>measure</th><th>what</th>" + "".join(
        f"<th class='under-test'>{html.escape(r['representation'])} (under test)</th>"
        if r["under_test"]
        else f"<th>{html.escape(r['representation'])}</th>"
        for r in rows
    )
    body = []
    for key, words in columns.items():
        if key in ("representation", "under_test"):
            continue
        cells = "".join(_cell(r.get(key), r["under_test"]) for r in rows)
        body.append(f"<tr><td>{html.escape(key)}</td><td class='what'>{html.escape(words)}</td>{cells}</tr>")
    notes = "".join(f"<p class=note>{html.escape(note)}</p>" for note in plan.notes)
    failed = "".join(f"<p class=note>failed: {html.escape(item)}</p>" for item in manifest["failed"])
    links = ", ".join(
        f"<a href='{html.escape(part.name)}/{html.escape(slug(code))}/{html.escape(part.experiment.name)}.png'>"
        f"{html.escape(part.name)}</a>"
        for code in plan.codes[:1]
        for part in plan.parts[code]
    )
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>Scorecard: {html.escape(plan.representation)}</title>
<style>{STYLE}</style></head><body>
<h1>Scorecard: {html.escape(plan.representation)}</h1>
<p>natural-control {html.escape(__version__)}, {html.escape(plan.scale)} scale, images {html.escape(plan.settings["images"])};
the code under test is highlighted; the reference codes ran in the same run on the same images.</p>
{notes}{failed}
<img src="scorecard.png" alt="capacity of each code">
<p class=caption>{html.escape(manifest["caption"])}</p>
<table><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>
<p class=note>All values in <a href="scorecard.csv">scorecard.csv</a>, settings, versions and images in
<a href="scorecard.json">scorecard.json</a>; each part's own figure, data and claims, for the code under test: {links}
(the other codes' in the folders beside them).</p>
</body></html>
"""
    atomic_write(path, lambda file: file.write(page))
