"""Run an experiment: resolve its settings, do its units with progress, write its files.

What an experiment declares is its ``EXPERIMENT`` (``contract.Experiment``). Finished units
are appended to a checkpoint file (``checkpoints``), so an interrupted run continues where it
stopped and a finished one is not repeated; a lock on ``.NAME.lock`` keeps a second run of the
same experiment into the same folder waiting until the first is done.
"""

from __future__ import annotations

import json
import os
import time
import warnings
from importlib.util import find_spec
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..infra.cache import Cache
from ..infra.errors import InputError, echo, unknown
from ..infra.files import atomic_write, check_replaceable, exclusive_lock, space_for, writable_path
from ..infra.progress import progress_shown
from ..infra.resources import Needs, without_refusals
from ..reporting.claims import check, unrun
from ..reporting.results import plain, save_figure, write_csv, write_manifest
from . import reuse
from .checkpoints import finished, read_checkpoint, stamp
from .executors import Executor, SerialExecutor
from .registry import SCALES
from .schema import representation_identities, setting_text
from .units import describe, unit_key

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from .contract import Experiment


def resolve_settings(experiment: Experiment, scale: str, overrides: dict[str, Any] | None = None) -> dict:
    """The experiment's settings at ``scale`` with ``overrides`` applied (same names everywhere).

    Each override is read and checked by its declaration in the experiment's ``SCHEMA``, then the
    experiment's own ``validate`` runs (checks that join settings, and every unit's needs).

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    scale : {"quick", "paper"}
        The scale whose ``SETTINGS`` the overrides start from.
    overrides : dict of str to Any, optional
        Setting name (with underscores) to value: a command-line string or a Python value.

    Returns
    -------
    dict
        Every setting's name to its value.

    Raises
    ------
    InputError
        For an unknown scale or setting, a value its declaration does not accept, or settings the
        experiment's ``validate`` refuses.
    """
    if scale not in SCALES:
        raise unknown("scale", scale, SCALES)
    settings = dict(experiment.settings[scale])
    for key, value in (overrides or {}).items():
        if key not in experiment.schema:
            raise InputError(no_setting(experiment, key))
        settings[key] = experiment.schema[key].read(key, value)
    if experiment.validate is not None:
        experiment.validate(settings)
    return settings


def resolve_and_estimate(
    experiment: Experiment, scale: str, overrides: dict[str, Any] | None = None
) -> tuple[dict, Needs]:
    """``resolve_settings``, and what the run needs by its units' ``needs`` (``catalog.estimate``).

    Parameters
    ----------
    experiment, scale, overrides
        As for ``resolve_settings``.

    Returns
    -------
    tuple of (dict, Needs)
        The settings, and the largest memory of any unit and the disk of all of them.
    """
    from .catalog import estimate  # the catalog's imports are not for --help

    settings = resolve_settings(experiment, scale, overrides)
    return settings, estimate(experiment, settings)


def no_setting(experiment: Experiment, key: str) -> str:
    """The message for a setting ``key`` the experiment does not have, naming those it has.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    key : str
        The setting asked for.

    Returns
    -------
    str
        One sentence, with settings written as their command-line options are (hyphens for underscores).
    """
    return (
        f"experiment {experiment.name!r} has no setting {echo(str(key).replace('_', '-'))}; "
        f"its settings are {', '.join(k.replace('_', '-') for k in experiment.schema)}."
    )


def missing_requirements(experiment: Experiment) -> list[str]:
    """Optional modules an experiment needs (its ``REQUIRES``) that are not installed.

    Parameters
    ----------
    experiment : Experiment
        The experiment.

    Returns
    -------
    list of str
        The names in ``REQUIRES`` that cannot be found, in order; empty when all are installed.
    """
    return [name for name in experiment.requires if find_spec(name) is None]


def run_experiment(
    experiment: Experiment,
    out_dir: str | os.PathLike,
    scale: str = "quick",
    overrides: dict[str, Any] | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> dict:
    """Run ``experiment`` into ``out_dir``, writing NAME.csv, NAME.png and NAME.json.

    A finished run with the same settings is not repeated; an interrupted one continues
    from its checkpoint; a run of the same experiment into the same folder is waited for.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    out_dir : str or PathLike
        The output folder, made if missing.
    scale : {"quick", "paper"}, default "quick"
        The scale of the settings.
    overrides : dict of str to Any, optional
        Settings that replace the scale's (see ``resolve_settings``).
    progress : bool, default True
        Whether to show progress.
    executor : SerialExecutor, PoolExecutor or DaskExecutor, optional
        Runs the units (default: serially in this process).

    Returns
    -------
    dict
        The run's manifest; for a finished earlier run, that run's manifest with ``"up_to_date": True``.

    Raises
    ------
    InputError
        If the experiment needs optional modules that are not installed, a setting is invalid, or
        ``out_dir`` or one of the files cannot be written.
    """
    missing = missing_requirements(experiment)
    if missing:
        raise InputError(f"experiment {experiment.name!r} needs {', '.join(missing)}: install natural-control[deep].")
    settings, needs = resolve_and_estimate(experiment, scale, overrides)
    (executor or SerialExecutor()).check(experiment, settings, needs.memory)
    return run_resolved(experiment, check_outputs(experiment, out_dir), scale, settings, progress, executor)


def run_resolved(
    experiment: Experiment,
    out_dir: Path,
    scale: str,
    settings: dict,
    progress: bool = True,
    executor: Executor | None = None,
) -> dict:
    """``run_experiment`` for settings already resolved and checked, into a folder already checked.

    A caller that checks several runs before the first starts (the scorecard) runs each with it,
    so that their settings are not checked twice.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    out_dir : Path
        The output folder, checked by ``check_outputs``.
    scale : str
        The scale the settings come from, recorded in the manifest.
    settings : dict
        The settings, as ``resolve_settings`` gave them.
    progress : bool, default True
        Whether to show progress.
    executor : SerialExecutor, PoolExecutor or DaskExecutor, optional
        Runs the units (default: serially in this process).

    Returns
    -------
    dict
        As ``run_experiment``.
    """
    if "images" in settings:
        Cache().prepare()
    with exclusive_lock(out_dir / f".{experiment.name}.lock"):
        earlier = finished(experiment, out_dir, settings)
        if earlier is not None:
            return {**earlier, "up_to_date": True}
        return run_units(experiment, out_dir, scale, settings, progress, executor)


def check_outputs(experiment: Experiment, out_dir: str | os.PathLike) -> Path:
    """``out_dir`` as a writable folder in which ``experiment``'s checkpoint and files may be (re)placed.

    Parameters
    ----------
    experiment : Experiment
        The experiment, whose ``NAME`` names the files.
    out_dir : str or PathLike
        The output folder, made with its parents if missing.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    InputError
        If the folder cannot be written, or a path of the checkpoint or a file is not a regular file.
    """
    out_dir = writable_path(out_dir, directory=True)
    for name in (
        f".{experiment.name}.checkpoint.jsonl",
        *(f"{experiment.name}{suffix}" for suffix in (".csv", ".png", ".json")),
    ):
        check_replaceable(out_dir / name)
    return out_dir


def run_units(
    experiment: Experiment,
    out_dir: Path,
    scale: str,
    settings: dict,
    progress: bool,
    executor: Executor | None = None,
) -> dict:
    """Do the units not in the checkpoint, then write the files; returns the manifest.

    Every unit is recorded in the checkpoint when it starts and, with its rows, when it finishes;
    one whose recipe's rows the result cache holds (``reuse``) is read, not run.
    Derived tables are written beside NAME.csv, NAME.png and NAME.json, and the checkpoint is
    removed at the end.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    out_dir : Path
        The output folder, already checked (see ``check_outputs``).
    scale : str
        The scale the settings come from, recorded in the manifest.
    settings : dict
        The resolved settings (see ``resolve_settings``).
    progress : bool
        Whether to show progress.
    executor : SerialExecutor, PoolExecutor or DaskExecutor, optional
        Runs the pending units (default: serially in this process).

    Returns
    -------
    dict
        The manifest: experiment, scale, settings, seconds, files, each unit's wall seconds
        (``unit_seconds``), the units read from the result cache (``units_read``, for an
        experiment with a recipe), caption, claims and any summary.

    Warns
    -----
    UserWarning
        For each unit the previous run started but did not finish: interrupted (Ctrl-C, SIGTERM),
        or stopped with no record of why (a run killed for memory leaves no other message).
    """
    checkpoint = out_dir / f".{experiment.name}.checkpoint.jsonl"
    begun: set[str] = set()
    interrupted: set[str] = set()
    codes = representation_identities(experiment.schema, settings)
    took: dict[str, float] = {}  # each finished unit's wall seconds, this run's and the checkpoint's
    read: set[str] = set()  # the units whose rows the result cache held (``reuse``)
    done = read_checkpoint(checkpoint, settings, begun, codes, took, interrupted, read)
    for key in sorted(begun - set(done)):
        if key in interrupted:
            warnings.warn(
                f"the previous run of {experiment.name} was interrupted during unit {describe(json.loads(key))}; "
                "resuming.",
                stacklevel=2,
            )
            continue
        warnings.warn(  # a kill (the OOM killer's SIGKILL) leaves no message but this
            f"the previous run of {experiment.name} stopped during unit {describe(json.loads(key))}; if it was killed "
            "for memory (exit status 137, no message), ask for less or run where more memory is free. Resuming.",
            stacklevel=2,
        )
    if not done:
        atomic_write(checkpoint, lambda file: file.write(json.dumps(stamp(settings, codes)) + "\n"))
    started = time.perf_counter()
    units = experiment.units(settings)
    results = reuse.Reuse(experiment, settings, codes, reuse.result_cache())
    # validate() checked the memory and disk of every unit, so the units are not refused midway
    with without_refusals(), progress_shown(progress), open(checkpoint, "a") as log:

        def write(record: dict) -> None:
            line = json.dumps(record) + "\n"
            with space_for(checkpoint, len(line)):
                log.write(line)
                log.flush()
                os.fsync(log.fileno())

        def begin(unit: dict) -> None:
            write({"started": unit_key(unit)})

        pending = [unit for unit in units if unit_key(unit) not in done]
        for key, unit_rows in results.read(pending).items():
            done[key] = unit_rows
            read.add(key)
            write({"unit": key, "rows": unit_rows, "read": True})
        pending = [unit for unit in pending if unit_key(unit) not in done]
        try:
            for unit, unit_rows, unit_seconds in (executor or SerialExecutor()).run(
                experiment, settings, pending, len(units), begin
            ):
                key = unit_key(unit)  # units arrive as they finish; only this process writes
                done[key], took[key] = [plain(row) for row in unit_rows], round(unit_seconds, 3)
                write({"unit": key, "rows": done[key], "seconds": took[key]})
                results.keep(unit, done[key])
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the rerun says so, not "killed for memory"
            write({"interrupted": True})
            raise
    rows: list[dict] = [row for unit in units for row in done[unit_key(unit)]]  # in unit order, however run
    seconds = time.perf_counter() - started
    manifest = {
        "experiment": experiment.name,
        "paper": experiment.paper,
        "title": experiment.title,
        "scale": scale,
        "settings": settings,
        "seconds": round(seconds, 3),
        "files": [f"{experiment.name}.csv", f"{experiment.name}.png"],
        **({"codes": codes} if codes else {}),
    }
    if experiment.summary is not None:  # claims and notes computed from the rows
        manifest["summary"] = experiment.summary(rows, settings)
    extra = experiment.tables(rows, settings) if experiment.tables is not None else {}
    for name, (table, columns) in extra.items():
        write_csv(out_dir / f"{name}.csv", table, columns)
        write_manifest(
            out_dir / f"{name}.json", **{**manifest, "files": [f"{name}.csv"], "derived_from": experiment.name}
        )
        manifest["files"].append(f"{name}.csv")
    manifest["unit_seconds"] = [
        {**unit, "seconds": took[unit_key(unit)]} for unit in units if unit_key(unit) in took
    ]  # where the time went: each unit's wall time where it ran
    if experiment.recipe is not None:  # the rows another run computed
        manifest["units_read"] = [unit for unit in units if unit_key(unit) in read]
    tables = {"rows": rows, **{name: table for name, (table, _) in extra.items()}}
    manifest["caption"] = experiment.caption(tables, settings)
    manifest["claims"] = check(
        experiment.claims,
        experiment.name,
        tables,
        settings,
        experiment.settings["paper"],
        setting_text(experiment.schema),
    )
    stem = out_dir / experiment.name
    write_csv(stem.with_suffix(".csv"), rows, experiment.columns)
    save_figure(experiment.plot(rows, settings), stem.with_suffix(".png"))
    write_manifest(stem.with_suffix(".json"), **manifest)
    checkpoint.unlink()
    return manifest


def failed_manifest(experiment: Experiment, scale: str, settings: dict, reason: str, skipped: bool = False) -> dict:
    """What the report and ``claims.csv`` show of an experiment whose run failed, or that was skipped.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    scale : str
        The scale of the run.
    settings : dict
        The run's settings.
    reason : str
        One line saying why the run failed or was skipped.
    skipped : bool, default False
        The experiment was not started (its optional modules are missing), rather than failed.

    Returns
    -------
    dict
        A manifest with the settings, ``"failed": reason`` (or ``"skipped": reason``), no files, and
        each of the experiment's claims with verdict ``failed`` (or ``not-run``).
    """
    key, verdict = ("skipped", "not-run") if skipped else ("failed", "failed")
    return {
        "experiment": experiment.name,
        "paper": experiment.paper,
        "title": experiment.title,
        "scale": scale,
        "settings": settings,
        key: reason,
        "files": [],
        "claims": unrun(experiment.claims, experiment.name, verdict, f"{key}: {reason}" if skipped else reason),
    }
