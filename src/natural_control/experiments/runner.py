"""Run an experiment: resolve its settings, do its units with progress, write its files.

An experiment module declares ``NAME``, ``TITLE``, ``COLUMNS``, ``SETTINGS`` (one plain
dict per scale), ``units(settings)`` (the sweep, a list of keyword dicts),
``run_unit(settings, **unit)`` (rows for one unit) and ``plot(rows, settings)``; optionally
``tables(rows, settings)`` (derived tables) and ``CLAIMS`` (see ``claims``). Finished
units are appended to a checkpoint file, so an interrupted run continues where it stopped;
a lock on ``.NAME.lock`` keeps a second run of the same experiment into the same folder
waiting until the first is done.
"""

from __future__ import annotations

import json
import os
import time
from importlib.util import find_spec
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from .. import __version__
from ..cache import Cache
from ..claims import check, failed
from ..errors import InputError, echo
from ..files import atomic_write, check_replaceable, exclusive_lock, space_for, writable_path
from ..progress import shown
from ..resources import forced
from ..results import save_figure, write_csv, write_manifest
from . import SCALES
from .executors import DaskExecutor, SerialExecutor


def resolve_settings(module: ModuleType, scale: str, overrides: dict[str, Any] | None = None) -> dict:
    """The experiment's settings at ``scale`` with ``overrides`` applied (same names everywhere)."""
    if scale not in SCALES:
        raise InputError(f"unknown scale {echo(scale)}; choose one of {', '.join(SCALES)}.")
    settings = dict(module.SETTINGS[scale])
    for key, value in (overrides or {}).items():
        if key not in settings:
            raise InputError(
                f"experiment {module.NAME!r} has no setting {echo(str(key).replace('_', '-'))}; "
                f"its settings are {', '.join(k.replace('_', '-') for k in settings)}."
            )
        settings[key] = coerce(key, value, settings[key])
        if not fits(key, settings[key], module.SETTINGS[scale][key]):
            raise InputError(
                f"--{key.replace('_', '-')} must be {kind(key, module.SETTINGS[scale][key])}, got {echo(value)}."
            )
        twice = repeated(settings[key])
        if twice is not None:
            raise InputError(
                f"--{key.replace('_', '-')} lists {echo(twice)} more than once; give each value once "
                "(a sweep runs each unit once)."
            )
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
        raise InputError(f"--{key.replace('_', '-')} must be {kind(key, default)}, got {echo(value)}.") from None
    return value


def kind(key: str, default: Any) -> str:
    """What a setting holds, in the words of its error messages."""
    if is_state(key):
        return "a state 'ax,ay,bx,by'"
    if key == "starts":
        return "one or more states 'ax,ay,bx,by' separated by ';'"
    if isinstance(default, list) and default and isinstance(default[0], list):
        return "one or more comma-separated lists separated by ';'"
    if isinstance(default, list):
        return f"a comma-separated list of one or more {type(default[0]).__name__ if default else 'value'}s"
    return {"int": "an integer", "float": "a number", "str": "a string", "bool": "true or false"}.get(
        type(default).__name__, type(default).__name__
    )


def fits(key: str, value: Any, default: Any) -> bool:
    """Whether ``value`` has the type and nesting of the setting's default (lists not empty)."""
    if is_state(key):
        return is_state_value(value)
    if key == "starts":
        return isinstance(value, list) and len(value) > 0 and all(is_state_value(v) for v in value)
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, (int, float)):
        number = (int, np.integer) if isinstance(default, int) else (int, float, np.integer, np.floating)
        return isinstance(value, number) and not isinstance(value, (bool, np.bool_))
    if isinstance(default, list):
        return (
            isinstance(value, list) and len(value) > 0 and (not default or all(fits(key, v, default[0]) for v in value))
        )
    return isinstance(value, type(default))


def repeated(value: Any) -> Any | None:
    """The first item a list setting repeats (within each ';' group of a list of groups), else None."""
    if not isinstance(value, list) or is_state_value(value):
        return None
    if value and isinstance(value[0], list) and not is_state_value(value[0]):  # groups separated by ';'
        return next((item for item in map(repeated, value) if item is not None), None)
    return next((item for i, item in enumerate(value) if item in value[:i]), None)


def is_state_value(value: Any) -> bool:
    """Whether ``value`` is a state ``[[ax, ay], [bx, by]]`` of integers."""
    pairs = value if isinstance(value, (list, tuple)) and len(value) == 2 else [None]
    return all(
        isinstance(pair, (list, tuple))
        and len(pair) == 2
        and all(isinstance(c, (int, np.integer)) and not isinstance(c, (bool, np.bool_)) for c in pair)
        for pair in pairs
    )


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
    """Rows of finished units from an earlier run with the same settings and version (else nothing).

    A last line cut short by an interruption is cut off the file, so that the records
    appended next start on a line of their own."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}
    lines = data.split(b"\n")[:-1]  # what follows the last newline is a torn line, or nothing
    try:
        if not lines or json.loads(lines[0]) != stamp(settings):
            return {}
    except json.JSONDecodeError:
        return {}
    done, end = {}, len(lines[0]) + 1
    for line in lines[1:]:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by an interruption: redo that unit
            break
        done[record["unit"]] = record["rows"]
        end += len(line) + 1
    if end < len(data):
        os.truncate(path, end)
    return done


def run_experiment(
    module: ModuleType,
    out_dir: str | os.PathLike,
    scale: str = "quick",
    overrides: dict[str, Any] | None = None,
    progress: bool = True,
    executor: SerialExecutor | DaskExecutor | None = None,
) -> dict:
    """Run ``module`` into ``out_dir``: NAME.csv, NAME.png, NAME.json. Returns the manifest.

    A finished run with the same settings is not repeated; an interrupted one continues
    from its checkpoint; a run of the same experiment into the same folder is waited for.
    ``executor`` runs the units (default: serially in this process)."""
    missing = missing_requirements(module)
    if missing:
        raise InputError(f"experiment {module.NAME!r} needs {', '.join(missing)}: install natural-control[deep].")
    settings = resolve_settings(module, scale, overrides)
    out_dir = check_outputs(module, out_dir)
    if "images" in settings:
        Cache().prepare()
    with exclusive_lock(out_dir / f".{module.NAME}.lock"):
        earlier = finished(module, out_dir, settings)
        if earlier is not None:
            return {**earlier, "up_to_date": True}
        return run_units(module, out_dir, scale, settings, progress, executor)


def check_outputs(module: ModuleType, out_dir: str | os.PathLike) -> Path:
    """``out_dir`` as a writable folder in which ``module``'s checkpoint and files may be (re)placed."""
    out_dir = writable_path(out_dir, directory=True)
    for name in (
        f".{module.NAME}.checkpoint.jsonl",
        *(f"{module.NAME}{suffix}" for suffix in (".csv", ".png", ".json")),
    ):
        check_replaceable(out_dir / name)
    return out_dir


def run_units(
    module: ModuleType,
    out_dir: Path,
    scale: str,
    settings: dict,
    progress: bool,
    executor: SerialExecutor | DaskExecutor | None = None,
) -> dict:
    """Do the units not in the checkpoint, then write the files; returns the manifest."""
    checkpoint = out_dir / f".{module.NAME}.checkpoint.jsonl"
    done = read_checkpoint(checkpoint, settings)
    if not done:
        atomic_write(checkpoint, lambda file: file.write(json.dumps(stamp(settings)) + "\n"))
    started = time.perf_counter()
    units = module.units(settings)
    pending = [unit for unit in units if unit_key(unit) not in done]
    # validate() checked the memory and disk of every unit, so the units are not refused midway
    with forced(), shown(progress), open(checkpoint, "a") as log:
        for unit, unit_rows in (executor or SerialExecutor()).run(module, settings, pending, len(units)):
            key = unit_key(unit)  # units arrive as they finish; only this process writes
            done[key] = [plain(row) for row in unit_rows]
            record = json.dumps({"unit": key, "rows": done[key]}) + "\n"
            with space_for(checkpoint, len(record)):
                log.write(record)
                log.flush()
                os.fsync(log.fileno())
    rows: list[dict] = [row for unit in units for row in done[unit_key(unit)]]  # in unit order, however run
    seconds = time.perf_counter() - started
    manifest = {
        "experiment": module.NAME,
        "paper": module.PAPER,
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
    tables = {"rows": rows, **{name: table for name, (table, _) in extra.items()}}
    manifest["caption"] = module.caption(tables, settings)
    manifest["claims"] = check(getattr(module, "CLAIMS", []), module.NAME, tables, settings, module.SETTINGS["paper"])
    stem = out_dir / module.NAME
    write_csv(stem.with_suffix(".csv"), rows, module.COLUMNS)
    save_figure(module.plot(rows, settings), stem.with_suffix(".png"))
    write_manifest(stem.with_suffix(".json"), **manifest)
    checkpoint.unlink()
    return manifest


def failed_manifest(module: ModuleType, scale: str, settings: dict, reason: str) -> dict:
    """What the report and ``claims.csv`` show of an experiment whose run failed: its settings,
    the one-line ``reason``, and each of its claims with verdict ``failed``."""
    return {
        "experiment": module.NAME,
        "paper": module.PAPER,
        "title": module.TITLE,
        "scale": scale,
        "settings": settings,
        "failed": reason,
        "files": [],
        "claims": failed(getattr(module, "CLAIMS", []), module.NAME, reason),
    }


def finished(module: ModuleType, out_dir: Path, settings: dict) -> dict | None:
    """The manifest of a finished earlier run with the same settings and package version, if
    all its files exist."""
    path = out_dir / f"{module.NAME}.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    same = {key: manifest.get(key) for key in ("settings", "version")} == stamp(settings)
    if same and all((out_dir / name).exists() for name in manifest.get("files", [])):
        return manifest
    return None


def plain(row: dict) -> dict:
    """A row with NumPy scalars turned into Python ones, so it survives JSON unchanged."""
    return {key: value.item() if hasattr(value, "item") else value for key, value in row.items()}
