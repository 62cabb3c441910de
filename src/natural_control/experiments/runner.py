"""Run an experiment: resolve its settings, do its units with progress, write its files.

An experiment module declares ``NAME``, ``TITLE``, ``COLUMNS``, ``SETTINGS`` (one plain
dict per scale), ``units(settings)`` (the sweep, a list of keyword dicts),
``run_unit(settings, **unit)`` (rows for one unit) and ``plot(rows, settings)``. Finished
units are appended to a checkpoint file, so an interrupted run continues where it stopped.
"""

from __future__ import annotations

import json
import os
import time
from importlib.util import find_spec
from pathlib import Path
from types import ModuleType
from typing import Any


from .. import __version__
from ..errors import InputError
from ..progress import bar, shown
from ..results import save_figure, write_csv, write_manifest, writable_path

SCALES = ("quick", "paper")


def resolve_settings(module: ModuleType, scale: str, overrides: dict[str, Any] | None = None) -> dict:
    """The experiment's settings at ``scale`` with ``overrides`` applied (same names everywhere)."""
    if scale not in SCALES:
        raise InputError(f"unknown scale {scale!r}; choose one of {', '.join(SCALES)}.")
    settings = dict(module.SETTINGS[scale])
    for key, value in (overrides or {}).items():
        if key not in settings:
            raise InputError(
                f"experiment {module.NAME!r} has no setting {key.replace('_', '-')!r}; "
                f"its settings are {', '.join(k.replace('_', '-') for k in settings)}."
            )
        settings[key] = coerce(key, value, settings[key])
    if hasattr(module, "validate"):
        module.validate(settings)
    return settings


def missing_requirements(module: ModuleType) -> list[str]:
    """Optional modules an experiment needs (its ``REQUIRES``) that are not installed."""
    return [name for name in getattr(module, "REQUIRES", ()) if find_spec(name) is None]


def coerce(key: str, value: Any, default: Any) -> Any:
    """Convert a command-line string to the type of the setting's default (lists: comma-separated)."""
    if not isinstance(value, str):
        return value
    try:
        if is_state(key):
            return parse_state(value)
        if key == "starts":
            return [parse_state(part) for part in value.split(";") if part.strip()]
        if isinstance(default, list) and default and isinstance(default[0], list):  # groups separated by ';'
            return [coerce(key, part, default[0]) for part in value.split(";") if part.strip()]
        if isinstance(default, list):
            item = default[0] if default else ""
            return [coerce(key, part.strip(), item) for part in value.split(",") if part.strip()]
        if isinstance(default, bool):
            if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return value.lower() in ("true", "1", "yes")
        if isinstance(default, int):
            return int(value)
        if isinstance(default, float):
            return float(value)
    except ValueError:
        kind = "a comma-separated list" if isinstance(default, list) else type(default).__name__
        if is_state(key):
            kind = "a state 'ax,ay,bx,by'"
        elif key == "starts":
            kind = "states 'ax,ay,bx,by' separated by ';'"
        elif isinstance(default, list) and default and isinstance(default[0], list):
            kind = "comma-separated lists separated by ';'"
        raise InputError(f"--{key.replace('_', '-')} must be {kind}, got {value!r}.") from None
    return value


def is_state(key: str) -> bool:
    """Settings named ``*_start`` hold one state ``[[ax, ay], [bx, by]]``."""
    return key.endswith("_start")


def parse_state(text: str) -> list[list[int]]:
    """``'ax,ay,bx,by'`` (brackets allowed) as ``[[ax, ay], [bx, by]]``."""
    numbers = [int(part) for part in text.replace("(", " ").replace(")", " ").replace(",", " ").split()]
    if len(numbers) != 4:
        raise ValueError(text)
    return [numbers[:2], numbers[2:]]


def unit_key(unit: dict) -> str:
    return json.dumps(unit, sort_keys=True, default=str)


def stamp(settings: dict) -> dict:
    """What identifies a run's results: its settings (as JSON reads them back) and the package version."""
    return {"settings": json.loads(json.dumps(settings, default=str)), "version": __version__}


def read_checkpoint(path: Path, settings: dict) -> dict[str, list[dict]]:
    """Rows of finished units from an earlier run with the same settings and version (else nothing)."""
    if not path.exists():
        return {}
    lines = path.read_text().splitlines()
    try:
        if not lines or json.loads(lines[0]) != stamp(settings):
            return {}
    except json.JSONDecodeError:
        return {}
    done = {}
    for line in lines[1:]:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by an interruption: redo that unit
            break
        done[record["unit"]] = record["rows"]
    return done


def run_experiment(
    module: ModuleType,
    out_dir: str | os.PathLike,
    scale: str = "quick",
    overrides: dict[str, Any] | None = None,
    progress: bool = True,
) -> dict:
    """Run ``module`` into ``out_dir``: NAME.csv, NAME.png, NAME.json. Returns the manifest.

    A finished run with the same settings is not repeated; an interrupted one continues
    from its checkpoint."""
    missing = missing_requirements(module)
    if missing:
        raise InputError(f"experiment {module.NAME!r} needs {', '.join(missing)}: install natural-control[deep].")
    settings = resolve_settings(module, scale, overrides)
    out_dir = writable_path(out_dir, directory=True)
    earlier = finished(module, out_dir, settings)
    if earlier is not None:
        return {**earlier, "up_to_date": True}
    checkpoint = out_dir / f".{module.NAME}.checkpoint.jsonl"
    done = read_checkpoint(checkpoint, settings)
    if not done:
        checkpoint.write_text(json.dumps(stamp(settings)) + "\n")
    started = time.perf_counter()
    units = module.units(settings)
    rows: list[dict] = []
    with shown(progress), open(checkpoint, "a") as log, bar(units, desc=module.NAME, unit="unit") as units_bar:
        for unit in units_bar:
            key = unit_key(unit)
            units_bar.set_postfix_str(", ".join(f"{k}={v}" for k, v in unit.items()), refresh=False)
            if key not in done:
                done[key] = [plain(row) for row in module.run_unit(settings, **unit)]
                log.write(json.dumps({"unit": key, "rows": done[key]}) + "\n")
                log.flush()
                os.fsync(log.fileno())
            rows.extend(done[key])
    seconds = time.perf_counter() - started
    manifest = {
        "experiment": module.NAME,
        "title": module.TITLE,
        "scale": scale,
        "settings": settings,
        "seconds": round(seconds, 3),
        "files": [f"{module.NAME}.csv", f"{module.NAME}.png"],
    }
    if hasattr(module, "summary"):  # claims and notes computed from the rows
        manifest["summary"] = module.summary(rows, settings)
    extra = module.tables(rows, settings) if hasattr(module, "tables") else {}
    for name, (table, columns) in extra.items():
        write_csv(out_dir / f"{name}.csv", table, columns)
        write_manifest(out_dir / f"{name}.json", **{**manifest, "files": [f"{name}.csv"], "derived_from": module.NAME})
        manifest["files"].append(f"{name}.csv")
    stem = out_dir / module.NAME
    write_csv(stem.with_suffix(".csv"), rows, module.COLUMNS)
    save_figure(module.plot(rows, settings), stem.with_suffix(".png"))
    write_manifest(stem.with_suffix(".json"), **manifest)
    checkpoint.unlink()
    return manifest


def finished(module: ModuleType, out_dir: Path, settings: dict) -> dict | None:
    """The manifest of a finished earlier run with the same settings and package version, if
    all its files exist."""
    path = out_dir / f"{module.NAME}.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if {key: manifest.get(key) for key in ("settings", "version")} == stamp(settings) and all((out_dir / name).exists() for name in manifest.get("files", [])):
        return manifest
    return None


def plain(row: dict) -> dict:
    """A row with NumPy scalars turned into Python ones, so it survives JSON unchanged."""
    return {key: value.item() if hasattr(value, "item") else value for key, value in row.items()}
