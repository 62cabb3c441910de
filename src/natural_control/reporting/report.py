"""The reproduction report, ``index.html``: what this reproduction found (the *Ours* claims of the
experiments beyond the paper), what was run, which claims hold, and one section per experiment in
the paper's order (figure, caption, settings, tables).
"""

from __future__ import annotations

import csv
import datetime
import html
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

from .. import __version__
from .claims import COLUMNS as CLAIM_COLUMNS
from .claims import KINDS, OURS, SettingText, format_setting, kind_counts, plain_text, setting_changes
from .page import cell, csv_value, write_page
from .unchecked import COLUMNS as UNCHECKED_COLUMNS
from .unchecked import rows as unchecked_rows

MAX_ROWS = 25
"""Rows of a long table shown on the page; the CSV beside it holds them all."""
PAPER = (
    "P. N. Loxley, <i>Optimal Control with Natural Images: Efficient Reinforcement Learning using "
    "Overcomplete Sparse Codes</i>"
)
BEYOND = 200
"""``paper_order``'s rank of an experiment that is none of the paper's figures, tables or appendix."""


TABLE_FIGURES = {1: 4, 2: 5, 3: 5}
"""The figure each of the paper's tables sits beside: Table 1 sums up Figure 4, Tables 2 and 3 hold
Figure 5's policies."""


def paper_order(manifest: dict) -> tuple[int, int, str]:
    """Figures by number, an experiment of a table alone after its figure's, then the appendix, then
    anything not in the paper.
    """
    text = manifest.get("paper", "")
    figure, table = re.match(r"Figure (\d+)", text), re.match(r"Table (\d+)", text)
    if figure:
        return int(figure.group(1)), 0, manifest["experiment"]
    if table:
        return TABLE_FIGURES[int(table.group(1))], 1, manifest["experiment"]
    return 100 if text.startswith("Appendix") else BEYOND, 0, manifest["experiment"]


def table_html(path: Path, max_rows: int = MAX_ROWS) -> str:
    """A CSV file as an HTML table of its first ``max_rows`` rows, with a link to the whole file."""
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    header, body = rows[0], rows[1:]
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    lines = "".join("<tr>" + "".join(cell(csv_value(c)) for c in row) + "</tr>" for row in body[:max_rows])
    more = f"first {max_rows} of {len(body)} rows; " if len(body) > max_rows else ""
    return (
        f"<table><thead><tr>{head}</tr></thead><tbody>{lines}</tbody></table>"
        f"<p class=note>{more}all rows in <a href='{path.name}'>{path.name}</a></p>"
    )


def kinds_html() -> str:
    """What each kind of claim means, one line."""
    return "; ".join(f"<b>{html.escape(k)}</b>: {html.escape(v)}" for k, v in KINDS.items())


def styled_table_html(columns: list[str], rows: list[dict], verdicts: bool = False) -> str:
    """``rows`` as a table of the claims' style, every row whole; with ``verdicts``, each row and
    its verdict cell classed by the row's verdict (the colours).
    """
    head = "".join(f"<th>{c}</th>" for c in columns)
    body = "".join(
        (f"<tr class='{r['verdict']}'>" if verdicts else "<tr>")
        + "".join(
            f"<td class=v>{html.escape(r[k])}</td>"
            if verdicts and k == "verdict"
            else f"<td>{html.escape(str(r[k]))}</td>"
            for k in columns
        )
        + "</tr>"
        for r in rows
    )
    return f"<table class=claims><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def claims_html(claims: list[dict]) -> str:
    """The rows of ``claims.csv`` as a table, each coloured by its verdict."""
    return styled_table_html(CLAIM_COLUMNS, claims, verdicts=True)


def unchecked_html() -> str:
    """The paper's statements no claim checks, with the reason, as a table."""
    return styled_table_html(UNCHECKED_COLUMNS, unchecked_rows())


def beyond_the_paper(manifest: dict) -> bool:
    """Whether an experiment is none of the paper's figures, tables or appendix (``paper_order`` puts it last)."""
    return paper_order(manifest)[0] == BEYOND


def claimed(row: dict) -> str:
    """What a claim row states: ``'below 0.5'``, ``'1 (exact)'``, ``'10 (±1)'``."""
    bound = row["tolerance"].startswith(("above ", "below "))
    return row["tolerance"] if bound else f"{row['paper']} ({row['tolerance']})"


def findings_html(manifests: list[dict]) -> str:
    """The section "What this reproduction found": each *Ours* claim of the experiments beyond the
    paper, with its verdict, what it measured against what it states, and its note (which sentence
    of the paper it bears on); empty if no such experiment has one.
    """
    findings = [
        (m["experiment"], c)
        for m in manifests
        if beyond_the_paper(m)
        for c in m.get("claims", [])
        if c["claim"].startswith(OURS)
    ]
    if not findings:
        return ""
    items = "".join(
        f"<li class='{c['verdict']}'><span class=v>{html.escape(c['verdict'])}</span> "
        f"{html.escape(c['claim'].removeprefix(OURS))} "
        f"<small>(<a href='#{name}'>{html.escape(name)}</a>; {html.escape(c['kind'])}; this run "
        f"{html.escape(c['measured'] or '-')}, claimed {html.escape(claimed(c))})</small>"
        f"<br><span class=note>{html.escape(c['note'])}</span></li>"
        for name, c in findings
    )
    return (
        "<section id='findings'><h2>What this reproduction found</h2><p>Our findings beyond the paper, each "
        "a claim checked against this run's rows like the paper's own (verdict first); the claims table below "
        f"holds them all.</p><ul class=findings>{items}</ul></section>"
    )


def settings_html(settings: dict, text: SettingText = plain_text) -> str:
    """A run's settings as a table of name and value, each value as ``text`` writes it."""
    items = "".join(
        f"<tr><th>{html.escape(k.replace('_', '-'))}</th><td>{html.escape(text(k, v))}</td></tr>"
        for k, v in settings.items()
    )
    return f"<table class=settings>{items}</table>"


def reductions(
    manifests: list[dict], paper_settings: dict[str, dict], texts: Mapping[str, SettingText] | None = None
) -> list[str]:
    """Per experiment, the settings that differ from its ``--scale paper`` ones, as sentences."""
    lines = []
    for m in manifests:
        text = (texts or {}).get(m["experiment"], plain_text)
        diff = setting_changes(m["settings"], paper_settings.get(m["experiment"], {}), "paper scale:", text)
        if diff:
            lines.append(f"<b>{html.escape(m['experiment'])}</b>: {html.escape(diff)}")
    return lines


def machine(out_dir: Path) -> str:
    """The machine line: the facts of ``natural-control info``."""
    from ..infra.info import collect, machine_line

    return machine_line(collect(out_dir))


def section(out_dir: Path, manifest: dict, text: SettingText = plain_text) -> str:
    """An experiment's section of the report: heading, caption, figure, claims, settings and tables; for a failed
    run, why it failed instead of the figure and tables.
    """
    name = manifest["experiment"]
    heading = (
        f"<section id='{name}'><h2>{html.escape(manifest.get('paper', ''))}: {html.escape(manifest['title'])} "
        f"<small>({name})</small></h2>"
    )
    claims = manifest.get("claims", [])
    claims_part = f"<h3>Claims</h3>{claims_html(claims)}" if claims else ""
    settings = f"<h3>Settings</h3>{settings_html(manifest['settings'], text)}"
    if "failed" in manifest:
        return (
            f"{heading}<p class=failed><b>This experiment failed</b>: {html.escape(manifest['failed'])}. "
            f"It wrote no figure or table; its claims read <i>failed</i>.</p>{claims_part}{settings}</section>"
        )
    tables = "".join(
        f"<h4>{html.escape(f)}</h4>{table_html(out_dir / f)}" for f in manifest["files"] if f.endswith(".csv")
    )
    return (
        f"{heading}<p class=caption>{html.escape(manifest.get('caption', ''))}</p>"
        f"<img src='{name}.png' alt='{html.escape(manifest.get('paper', name))}'>"
        + claims_part
        + f"{settings}<p class=note>{manifest['seconds']:.1f} s; "
        f"<a href='{name}.json'>manifest</a></p><h3>Data</h3>{tables}</section>"
    )


def write_index(
    out_dir: str | os.PathLike,
    manifests: list[dict],
    scale: str = "quick",
    paper_settings: dict[str, dict] | None = None,
    seconds: float = math.nan,
    texts: Mapping[str, SettingText] | None = None,
) -> Path:
    """Write ``out_dir/index.html`` for the given experiment manifests (a failed or skipped
    experiment's from ``natural_control.engine.runner.failed_manifest``: a skipped one has no
    section, its claims are listed); ``paper_settings`` (per experiment)
    show what a reduced run leaves out; ``texts`` (per experiment) write its settings as its schema
    does. Returns the page's path.
    """
    out_dir = Path(out_dir)
    findings = findings_html(manifests)  # in the order the experiments ran
    manifests = sorted(manifests, key=paper_order)
    claims = [c for m in manifests for c in m.get("claims", [])]
    skipped = {m["experiment"]: m["skipped"] for m in manifests if "skipped" in m}
    manifests = [m for m in manifests if "skipped" not in m]
    counts = kind_counts(claims)
    images = sorted({format_setting(m["settings"]["images"]) for m in manifests if "images" in m["settings"]})
    reduced = reductions(manifests, paper_settings or {}, texts)
    scale_text = (
        (
            f"<b>{scale}</b>: a reduced run; it differs from <code>--scale paper</code> in<ul>"
            + "".join(f"<li>{line}</li>" for line in reduced)
            + "</ul>"
        )
        if reduced
        else f"<b>{scale}</b>"
    )
    skipped_html = "".join(
        f"<li><b>{html.escape(k)}</b>: skipped, {html.escape(v)}</li>" for k, v in skipped.items()
    ) + "".join(
        f"<li><b><a href='#{m['experiment']}'>{html.escape(m['experiment'])}</a></b>: failed, "
        f"{html.escape(m['failed'])}</li>"
        for m in manifests
        if "failed" in m
    )
    links = " · ".join(
        f"<a href='#{m['experiment']}'>{html.escape(m.get('paper', m['experiment']))}</a>" for m in manifests
    )
    own = sum(m.get("seconds", 0.0) for m in manifests)
    body = f"""<h1>Reproduction report: {PAPER}</h1>
{findings}
<table class=meta>
<tr><th>package</th><td>natural-control {html.escape(__version__)}</td></tr>
<tr><th>scale</th><td>{scale_text}</td></tr>
<tr><th>images</th><td>{html.escape("; ".join(images))} (the paper used the 48 Geisler-Perry images of Set 5)</td></tr>
<tr><th>date</th><td>{datetime.datetime.now().astimezone().isoformat(timespec="minutes")}</td></tr>
<tr><th>time</th><td>{seconds:.0f} s for this call; the experiments' own runs took {own:.0f} s</td></tr>
<tr><th>machine</th><td>{html.escape(machine(out_dir))}</td></tr>
</table>
<h2>Claims</h2><p>The paper's statements checked against this run, counted by kind of evidence
({html.escape(counts)}); <i>Ours</i> marks our own findings. All in <a href='claims.csv'>claims.csv</a>.</p>
<p class=note>{kinds_html()}</p>{claims_html(claims)}
<h2>Statements not checked</h2><p>The paper's other checkable statements, each with the reason no claim
checks it: with the claims they account for every number the paper states. Also in
<a href='unchecked.csv'>unchecked.csv</a>.</p>{unchecked_html()}
{f"<h2>Skipped or failed</h2><ul>{skipped_html}</ul>" if skipped_html else ""}
<p>{links}</p>{"".join(section(out_dir, m, (texts or {}).get(m["experiment"], plain_text)) for m in manifests)}"""
    path = out_dir / "index.html"
    write_page(path, "natural-control reproduction report", body)
    return path
