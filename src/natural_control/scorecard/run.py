"""Running a scorecard: every part of a checked plan, then the scorecard's files (its CSV, figure,
manifest and card).
"""

from __future__ import annotations

import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..engine.executors import Executor, SerialExecutor
from ..engine.runner import resolve_and_estimate, run_resolved
from ..experiments import capacity
from ..images import load_source
from ..infra.errors import one_line
from ..infra.info import versions
from ..infra.progress import bar, progress_shown
from ..reporting.results import read_csv, save_figure, write_csv, write_manifest
from ..representations import PluginError, representation_identity, representation_origin, representation_with
from .columns import TEXT_COLUMNS, capacity_columns, score_row, scorecard_columns
from .figure import caption, plot
from .page import write_card
from .parts import PARTS, Plan
from .plan import overrides_for, prepare, tracking_states

TITLE = "Scorecard of a code"
LIBRARIES = ("numpy", "scipy", "scikit-learn", "scikit-image", "matplotlib")
"""The libraries the numbers depend on, whose versions the manifest records."""


def representation_record(code: str, under_test: bool, seed: int = 0) -> dict[str, Any]:
    """What the manifest says of a code: origin, parameters and, for a plug-in, its identity.

    Parameters
    ----------
    code : str
        The code.
    under_test : bool
        Whether it is the code under test.
    seed : int, default 0
        The seed it is made with.

    Returns
    -------
    dict
        ``under_test``, ``origin`` in words, ``params`` (``get_params()``, None without) and
        ``identity`` (``representation_identity``: import path, distribution version or source digest;
        None for the package's codes).
    """
    rep = representation_with(code, seed)
    get_params = getattr(rep, "get_params", None)
    return {
        "under_test": under_test,
        "origin": representation_origin(code).describe(),
        "params": get_params() if callable(get_params) else None,
        "identity": representation_identity(rep),
    }


def image_record(spec: str) -> dict[str, Any]:
    """The images of the source: name, size, usable side and the digest of the pixels.

    Parameters
    ----------
    spec : str
        The image source.

    Returns
    -------
    dict
        ``source`` and ``images``, one entry per image.
    """
    source = load_source(spec)
    return {
        "source": spec,
        "images": [
            {
                "name": image.name,
                "size": list(image.original_size),
                "usable_side": image.usable_side,
                "recipe": image.recipe,
                "sha256": image.digest(),
            }
            for image in source.images
        ],
    }


def run_plan(plan: Plan, progress: bool = True, executor: Executor | None = None) -> dict:
    """Run every part of a checked plan and write the scorecard's files.

    A part that fails is reported on stderr in one line, its cells left empty, and the others
    still run (tracking cost waits for its code's capacity). Each part's own files stay in its
    folder.

    Parameters
    ----------
    plan : Plan
        What ``prepare`` checked.
    progress : bool, default True
        Whether to show progress: which code and which part, and the part's own units.
    executor : SerialExecutor, PoolExecutor or DaskExecutor, optional
        Runs the units of every part (default: serially in this process).

    Returns
    -------
    dict
        The manifest written to ``scorecard.json``; its ``failed`` lists the parts that failed.
    """
    started = time.perf_counter()
    executor = executor or SerialExecutor()
    settings, scale = plan.settings, plan.scale
    patch = capacity.EXPERIMENT.settings[scale]["patch"]
    results: dict[str, dict[str, list[dict]]] = {code: {} for code in plan.codes}
    record: dict[str, dict[str, Any]] = {code: {} for code in plan.codes}
    failures: list[str] = []
    broken: dict[str, str] = {}  # code -> the part in which it failed on a real image: its other parts would too
    total = sum(len(parts) for parts in plan.parts.values())
    with progress_shown(progress), bar(total=total, desc="scorecard", unit="part") as parts_bar:
        for code in plan.codes:
            for part in plan.parts[code]:
                experiment, words = PARTS[part.name]
                parts_bar.set_description(f"scorecard: {code}, {words}")
                if code in broken:
                    record[code][part.name] = {"skipped": f"the code failed on a real image in {broken[code]}"}
                    parts_bar.update()
                    continue
                if part.name == "tracking-cost":
                    if "capacity" not in results[code]:
                        record[code][part.name] = {"skipped": "capacity did not run"}
                        parts_bar.update()
                        continue
                    stored = capacity_columns(results[code]["capacity"])["stored_states"]
                    counts = tracking_states(settings, stored, patch, code)
                    if not counts:
                        record[code][part.name] = {"skipped": "the code stores no count of the sweep"}
                        parts_bar.update()
                        continue
                    part.overrides = overrides_for(part.name, code, settings, counts)
                try:
                    if part.name == "tracking-cost":  # at the counts capacity found, checked here
                        part.settings, part.needs = resolve_and_estimate(experiment, scale, part.overrides)
                        executor.check(experiment, part.settings, part.needs.memory)
                    manifest = run_resolved(experiment, part.folder, scale, part.settings, progress, executor)
                    results[code][part.name] = read_csv(part.folder / f"{experiment.name}.csv", text=TEXT_COLUMNS)
                except Exception as error:  # one part's failure must not cost the rest of the card
                    reason = one_line(error)
                    failures.append(f"{code} {part.name}")
                    record[code][part.name] = {"failed": reason}
                    if isinstance(error, PluginError):
                        broken[code] = part.name
                    print(f"natural-control: scorecard: {part.name} of {code} failed: {reason}", file=sys.stderr)
                else:
                    record[code][part.name] = {
                        "folder": str(part.folder.relative_to(plan.out)),
                        "up_to_date": bool(manifest.get("up_to_date")),
                        "seconds": manifest.get("seconds"),
                        "settings": manifest.get("settings"),
                    }
                parts_bar.update()
    card = plan.card_codes()
    rows = [
        plan.kept[code]["row"] if code in plan.kept else score_row(code, code in plan.scored, results[code], plan)
        for code in card
    ]
    columns = scorecard_columns(plan, rows)
    rows = [{key: row.get(key) for key in columns} for row in rows]  # a failed part's row lacks the per-count cells
    write_csv(plan.out / "scorecard.csv", rows, list(columns))
    curves = {
        code: kept_capacity(plan, code) if code in plan.kept else results[code].get("capacity", []) for code in card
    }
    save_figure(plot(curves, plan), plan.out / "scorecard.png")
    manifest = {
        "command": "scorecard",
        "title": TITLE,
        "representations": plan.scored,
        "scale": scale,
        "settings": settings,
        "notes": plan.notes,
        "codes": {
            code: plan.kept[code]["record"]
            if code in plan.kept
            else representation_record(code, code in plan.scored, settings["seed"])
            for code in card
        },
        "images": image_record(settings["images"]),
        "versions": {
            "natural-control": __version__,
            "python": platform.python_version(),
            **versions(LIBRARIES),
            "platform": platform.platform(),
        },
        "columns": columns,
        "parts": {code: plan.kept[code]["parts"] if code in plan.kept else record[code] for code in card},
        "failed": failures,
        "broken": broken,
        "caption": caption(plan),
        "files": ["scorecard.csv", "scorecard.png", "scorecard.html"],
        "seconds": round(time.perf_counter() - started, 3),
    }
    write_manifest(plan.out / "scorecard.json", **manifest)
    write_card(plan.out / "scorecard.html", plan, rows, columns, manifest)
    return manifest


def kept_capacity(plan: Plan, code: str) -> list[dict]:
    """The capacity rows of a code the folder's card keeps, from the folder its manifest names.

    Parameters
    ----------
    plan : Plan
        The run.
    code : str
        A key of ``plan.kept``.

    Returns
    -------
    list of dict
        Its capacity rows; empty where its capacity part did not run or its file is gone.
    """
    folder = plan.kept[code]["parts"].get("capacity", {}).get("folder")
    path = plan.out / folder / f"{capacity.EXPERIMENT.name}.csv" if folder else None
    return read_csv(path, text=TEXT_COLUMNS) if path is not None and path.is_file() else []


def run_scorecard(
    representation: str | Sequence[str],
    out_dir: str | Path,
    scale: str = "quick",
    overrides: dict | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> dict:
    """The scorecard of ``representation``, one code or several: ``prepare`` then ``run_plan``.

    Parameters
    ----------
    representation : str or sequence of str
        The code under test, or several.
    out_dir : str or Path
        The output folder.
    scale : {"quick", "paper"}, default "quick"
        The scale of every part.
    overrides : dict, optional
        Scorecard settings to replace the scale's.
    progress : bool, default True
        Whether to show progress.
    executor : SerialExecutor, PoolExecutor or DaskExecutor, optional
        Runs the units of every part.

    Returns
    -------
    dict
        The manifest written to ``scorecard.json``.

    Raises
    ------
    InputError
        For any bad input, before any part runs.
    """
    return run_plan(prepare(representation, out_dir, scale, overrides), progress, executor)
