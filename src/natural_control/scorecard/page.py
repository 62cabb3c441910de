"""The scorecard's page, ``scorecard.html``: the card."""

from __future__ import annotations

import html
from pathlib import Path

from .. import __version__
from ..reporting.page import cell, write_page
from .parts import Plan, slug


def write_card(path: Path, plan: Plan, rows: list[dict], columns: dict[str, str], manifest: dict) -> None:
    """``scorecard.html``: the figure, then one line per measure with a column per code.

    The columns of the codes under test are highlighted (class ``under-test``).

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
    lines = []
    for key, words in columns.items():
        if key in ("representation", "under_test"):
            continue
        cells = "".join(cell(r.get(key), ["under-test"] if r["under_test"] else []) for r in rows)
        lines.append(f"<tr><td>{html.escape(key)}</td><td class='what'>{html.escape(words)}</td>{cells}</tr>")
    notes = "".join(f"<p class=note>{html.escape(note)}</p>" for note in plan.notes)
    failed = "".join(f"<p class=note>failed: {html.escape(item)}</p>" for item in manifest["failed"])
    links = ", ".join(
        f"<a href='{html.escape(part.name)}/{html.escape(slug(code))}/{html.escape(part.experiment.name)}.png'>"
        f"{html.escape(part.name)}</a>"
        for code in plan.codes[:1]
        for part in plan.parts[code]
    )
    title = f"Scorecard: {', '.join(plan.scored)}"
    body = f"""<h1>{html.escape(title)}</h1>
<p>natural-control {html.escape(__version__)}, {html.escape(plan.scale)} scale, images {html.escape(plan.settings["images"])};
the codes under test are highlighted; every code of the card ran at the same settings on the same images.</p>
{notes}{failed}
<img src="scorecard.png" class=card alt="capacity of each code">
<p class=caption>{html.escape(manifest["caption"])}</p>
<table><thead><tr>{head}</tr></thead><tbody>{"".join(lines)}</tbody></table>
<p class=note>All values in <a href="scorecard.csv">scorecard.csv</a>, settings, versions and images in
<a href="scorecard.json">scorecard.json</a>; each part's own figure, data and claims, for {html.escape(plan.codes[0])}: {links}
(the other codes' in the folders beside them).</p>"""
    write_page(path, title, body)
