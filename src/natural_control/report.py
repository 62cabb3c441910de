"""The index page of a reproduction: every figure with its table."""

from __future__ import annotations

import csv
import html
import os
from pathlib import Path

from . import __version__
from .files import atomic_write

MAX_ROWS = 40
"""Rows of a table shown on the page; the CSV beside it holds them all."""


def table_html(path: Path) -> str:
    with open(path, newline="") as file:
        rows = list(csv.reader(file))
    header, body = rows[0], rows[1:]
    shown = body[:MAX_ROWS]
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    lines = ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in shown]
    note = f"<p class=note>first {MAX_ROWS} of {len(body)} rows; all in <a href='{path.name}'>{path.name}</a></p>" \
        if len(body) > MAX_ROWS else ""
    return f"<table><thead><tr>{cells}</tr></thead><tbody>{''.join(lines)}</tbody></table>{note}"


def write_index(out_dir: str | os.PathLike, manifests: list[dict]) -> Path:
    """Write ``out_dir/index.html`` for the given experiment manifests; returns its path."""
    out_dir = Path(out_dir)
    sections = []
    for manifest in manifests:
        name = manifest["experiment"]
        tables = "".join(f"<h3>{html.escape(f)}</h3>{table_html(out_dir / f)}"
                         for f in manifest["files"] if f.endswith(".csv"))
        settings = html.escape(", ".join(f"{k}={v}" for k, v in manifest["settings"].items()))
        sections.append(
            f"<section id='{name}'><h2>{html.escape(manifest['title'])} <small>({name})</small></h2>"
            f"<img src='{name}.png' alt='{name} figure'><p class=note>{settings}; {manifest['seconds']:.1f} s; "
            f"<a href='{name}.json'>manifest</a></p>{tables}</section>"
        )
    links = " · ".join(f"<a href='#{m['experiment']}'>{m['experiment']}</a>" for m in manifests)
    page = f"""<!doctype html><html><head><meta charset=utf-8><title>natural-control results</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}}img{{max-width:100%}}
table{{border-collapse:collapse;font-size:12px}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}
.note{{color:#555;font-size:12px}}</style></head><body>
<h1>natural-control {__version__}: reproduction of Loxley, Optimal Control with Natural Images</h1>
<p>{links}</p>{''.join(sections)}</body></html>"""
    path = out_dir / "index.html"
    atomic_write(path, lambda file: file.write(page))
    return path
