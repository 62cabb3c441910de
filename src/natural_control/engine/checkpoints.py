"""What a run leaves behind to be continued or reused: the checkpoint of its finished units
(``.NAME.checkpoint.jsonl``: a first line that identifies the run, ``stamp``, then one record as
each unit starts and finishes, read back by ``read_checkpoint``) and the manifest of a finished
run, which a run with the same settings and version returns instead of running again
(``finished``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__
from ..reporting.claims import COLUMNS as CLAIM_COLUMNS
from .schema import representation_identities

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from .contract import Experiment


def stamp(settings: dict, codes: dict | None = None) -> dict:
    """What identifies a run's results: its settings (as JSON reads them back), the package
    version, and the identity of every code of one's own the settings name.

    Parameters
    ----------
    settings : dict
        The run's resolved settings.
    codes : dict, optional
        ``representation_identities`` of those settings; a run of the package's codes only has none.

    Returns
    -------
    dict
        ``{"settings": ..., "version": ...}`` (and ``"codes"``): the checkpoint's first line, and
        what the manifest of an earlier run must match for that run to count as finished.
    """
    identity = {"settings": json.loads(json.dumps(settings, default=str)), "version": __version__}
    return {**identity, "codes": json.loads(json.dumps(codes, default=str))} if codes else identity


def read_checkpoint(
    path: Path,
    settings: dict,
    started: set[str] | None = None,
    codes: dict | None = None,
    seconds: dict[str, float] | None = None,
    interrupted: set[str] | None = None,
    read: set[str] | None = None,
) -> dict[str, list[dict]]:
    """Rows of finished units from an earlier run with the same settings and version (else nothing).

    A last line cut short by an interruption is cut off the file, so that the records
    appended next start on a line of their own.

    Parameters
    ----------
    path : Path
        The checkpoint file, ``.NAME.checkpoint.jsonl``.
    settings : dict
        This run's settings, which the checkpoint's first line must match (see ``stamp``).
    started : set of str, optional
        When given, the keys of the units the earlier run started are added to it.
    codes : dict, optional
        ``representation_identities`` of this run's settings, which the checkpoint must match too.
    seconds : dict of str to float, optional
        When given, each finished unit's wall seconds, by key, are added to it.
    interrupted : set of str, optional
        When given, the keys of the units in flight when the earlier run was interrupted (its
        ``{"interrupted": true}`` record: Ctrl-C, SIGTERM) are added to it.
    read : set of str, optional
        When given, the keys of the units whose rows were read from the result cache
        (``engine.reuse``), not run, are added to it.

    Returns
    -------
    dict of str to list of dict
        Unit key (see ``unit_key``) to that unit's rows; empty when there is no checkpoint, or it
        is of other settings or another version.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}
    lines = data.split(b"\n")[:-1]  # what follows the last newline is a torn line, or nothing
    try:
        if not lines or json.loads(lines[0]) != stamp(settings, codes):
            return {}
    except json.JSONDecodeError:
        return {}
    done, end = {}, len(lines[0]) + 1
    for line in lines[1:]:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by an interruption: redo that unit
            break
        if "started" in record:
            if started is not None:
                started.add(record["started"])
        elif "interrupted" in record:
            if started is not None and interrupted is not None:
                interrupted.update(started - set(done))
        else:
            done[record["unit"]] = record["rows"]
            if seconds is not None and "seconds" in record:
                seconds[record["unit"]] = record["seconds"]
            if read is not None and record.get("read"):
                read.add(record["unit"])
        end += len(line) + 1
    if end < len(data):
        os.truncate(path, end)
    return done


def _header(path: Path) -> str | None:
    """The first line of a CSV file (None if it cannot be read)."""
    try:
        with open(path, newline="") as file:
            return file.readline().rstrip("\r\n")
    except (OSError, UnicodeDecodeError):
        return None


def finished(experiment: Experiment, out_dir: Path, settings: dict) -> dict | None:
    """The manifest of a finished earlier run with the same settings and package version.

    Only a run all of whose files exist counts as finished.

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    out_dir : Path
        The output folder.
    settings : dict
        The settings of the run asked for.

    Returns
    -------
    dict or None
        The manifest read from NAME.json; None if it is missing or unreadable, of other settings or
        another version, of claims or rows in another form than this version writes, or a file it lists is
        missing.
    """
    path = out_dir / f"{experiment.name}.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    expected = stamp(settings, representation_identities(experiment.schema, settings))
    same = {key: manifest.get(key) for key in ("settings", "version", "codes") if key in manifest or key in expected}
    same = same == expected
    current = all(list(claim) == CLAIM_COLUMNS for claim in manifest.get("claims", [])) and _header(
        out_dir / f"{experiment.name}.csv"
    ) == ",".join(experiment.columns)  # claims and rows of today's form
    if same and current and all((out_dir / name).exists() for name in manifest.get("files", [])):
        return manifest
    return None
