"""MkDocs hook: pages whose tables come from the package and from a run's files, never typed.

A page marks a place with ``<!-- generated: NAME -->``; NAME is one of ``MAKERS``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def _table(header: list[str], rows: list[list[str]]) -> str:
    cell = lambda text: str(text).replace("|", "\\|").replace("\n", " ")  # noqa: E731
    lines = ["| " + " | ".join(map(cell, header)) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(map(cell, row)) + " |" for row in rows])


def schema_rows(schema: dict) -> list[list[str]]:
    """One table row per declared setting: option, what it takes, help, quick and paper values."""
    return [
        [
            f"`--{key.replace('_', '-')}`",
            setting.kind.words,
            setting.help,
            f"`{setting.kind.text(setting.quick)}`",
            f"`{setting.kind.text(setting.paper)}`",
        ]
        for key, setting in schema.items()
    ]


def settings() -> str:
    """Every experiment's settings from its schema: option, what it takes, help, quick and paper values."""
    from natural_control.engine.registry import EXPERIMENTS

    parts = []
    for name in EXPERIMENTS:
        experiment = EXPERIMENTS[name]
        rows = schema_rows(experiment.schema)
        parts.append(
            f"## {name}\n\n{experiment.paper}: {experiment.title}. `natural-control run {name} --out DIR [--scale quick|paper]`\n\n"
            + _table(["option", "takes", "what", "quick", "paper"], rows)
        )
    return "\n\n".join(parts)


def commands() -> str:
    """Each sub-command with its one-line help and its usage line, from the parser itself."""
    from natural_control.cli import COMMANDS, build_parser

    parts = []
    for name, (text, _) in COMMANDS.items():
        parser = build_parser([name])
        sub = next(action for action in parser._actions if action.dest == "command").choices[name]
        usage = " ".join(sub.format_usage().split()).removeprefix("usage: ")
        parts.append(f"## {name}\n\n{text}.\n\n```text\n{usage}\n```")
    return "\n\n".join(parts)


def catalog() -> str:
    """``natural-control experiments --markdown``: measured times and peaks per experiment, and the
    scorecards measured at paper scale."""
    from natural_control.engine.catalog import summary

    return summary(markdown=True)


def _csv(name: str, folder: str = "") -> tuple[list[str], list[list[str]]]:
    with open(RESULTS / folder / name, newline="") as file:
        rows = list(csv.reader(file))
    return rows[0], rows[1:]


def run_note(folder: str = "") -> str:
    """Where the files of a results page come from (their manifest)."""
    manifest = json.loads((RESULTS / folder / "claims.json").read_text())
    where = "/".join(part for part in ("docs/results", folder) if part)
    return f"`natural-control reproduce --scale {manifest.get('scale', '?')}`, files in `{where}/`."


def table1(folder: str = "") -> str:
    header, rows = _csv("table1.csv", folder)
    return _table(header, rows)


def table1_images(folder: str = "") -> str:
    header, rows = _csv("table1-images-summary.csv", folder)
    return _table(header, [[_number(cell) for cell in row] for row in rows])


def claims(folder: str = "") -> str:
    header, rows = _csv("claims.csv", folder)
    return _table(header, rows)


def unchecked(folder: str = "") -> str:
    header, rows = _csv("unchecked.csv", folder)
    return _table(header, rows)


def scorecard_settings() -> str:
    """The scorecard's settings from its schema: option, what it takes, help, quick and paper values."""
    from natural_control.scorecard.settings import SCHEMA

    rows = schema_rows(SCHEMA)
    return _table(["option", "takes", "what", "quick", "paper"], rows)


def card(folder: str) -> str:
    """A card in ``docs/results/FOLDER``: one line per column of ``scorecard.csv``, one column per
    code, with the column's words from ``scorecard.json``, and the command that made it."""
    header, rows = _csv(f"{folder}/scorecard.csv")
    manifest = json.loads((RESULTS / folder / "scorecard.json").read_text())
    names = [f"**{row[0]}** (under test)" if row[1] == "True" else row[0] for row in rows]
    scored = "".join(f" --representation {row[0]}" for row in rows if row[1] == "True")
    references = ",".join(manifest["settings"]["references"])
    lines = [
        [f"`{column}`", manifest["columns"][column], *(_number(row[k]) for row in rows)]
        for k, column in enumerate(header)
        if column not in ("representation", "under_test")
    ]
    parts = [part for code in manifest["parts"].values() for part in code.values() if "seconds" in part]
    versions = ", ".join(f"{name} {version}" for name, version in manifest["versions"].items() if name != "platform")
    plugin = any(code["origin"].startswith("entry point") for code in manifest["codes"].values())
    note = (
        f"`natural-control scorecard{scored} --references {references} --scale {manifest['scale']}`"
        f"{' with the example plug-in installed' if plugin else ''}, on `{manifest['settings']['images']}`; its "
        f"{len(parts)} parts computed in {sum(part['seconds'] for part in parts):.0f} s; {versions}. "
        f"Files in `docs/results/{folder}/`."
    )
    return f"{note}\n\n{_table(['column', 'what', *names], lines)}"


def _number(text: str) -> str:
    """A CSV cell as the card shows it (``reporting.page``)."""
    from natural_control.reporting.page import csv_value, number

    value = csv_value(text)
    return number(value) if isinstance(value, float) else value


def rooms() -> str:
    """The rooms of the package, top to bottom, as the import-linter layers in ``pyproject.toml``
    order them, each with the first paragraph of its own docstring."""
    import importlib
    import tomllib

    project = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    (layers,) = [c["layers"] for c in project["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    rows = []
    for name in layers:
        doc = (importlib.import_module(name).__doc__ or "").strip().split("\n\n")[0]
        rows.append([f"`{name.removeprefix('natural_control.')}`", " ".join(doc.split())])
    return _table(["room", "its job"], rows)


def readme() -> str:
    """The README, the site's home page, its links into ``docs/`` made relative to the site."""
    return (Path(__file__).parent.parent / "README.md").read_text().replace("](docs/", "](")


MAKERS = {
    "readme": readme,
    "rooms": rooms,
    "scorecard-settings": scorecard_settings,
    "scorecard": lambda: card("scorecard"),
    "leaderboard": lambda: card("leaderboard"),
    "settings": settings,
    "commands": commands,
    "catalog": catalog,
    "run-note": run_note,
    "table1": table1,
    "table1-images": table1_images,
    "claims": claims,
    "unchecked": unchecked,
    "paper-run-note": lambda: run_note("paper"),
    "paper-table1": lambda: table1("paper"),
    "paper-table1-images": lambda: table1_images("paper"),
    "paper-claims": lambda: claims("paper"),
}


def on_page_markdown(markdown: str, **_: object) -> str:
    for name, make in MAKERS.items():
        marker = f"<!-- generated: {name} -->"
        if marker in markdown:
            markdown = markdown.replace(marker, make())
    return markdown
