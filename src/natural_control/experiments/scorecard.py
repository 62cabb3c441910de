"""The scorecard of one code: the paper's protocol for it, beside reference codes measured in the same run.

For the code under test and each reference code (by default the paper's codes at the scale), on
one image source, the scorecard runs these parts, each an experiment run by the runner into
``DIR/<experiment>/<code>/`` (so that a rerun, or a scorecard of another code into the same
folder, finds the parts with the same settings up to date and reuses them, the reference codes'
among them, and an interrupted part resumes from its checkpoint):

- ``capacity``: the largest state count the code stores (LSQR's relative residual <= 1e-6,
  N = 1, p = 0) and the mean iterations there (Table 1's semantics), and the iterations at
  each of Table 1's counts in the sweep; where the capacity experiment judges stored by more
  than the paper's criterion, each criterion gets its columns;
- ``tracking-cost``: fitted value iteration at Figure 7's settings at the largest count stored
  (whether its policy is optimal) and at the next count of the sweep (its cost, and that cost
  over the greedy policy's);
- ``mechanism``: numerical rank and condition number of the design matrix at two counts, for
  mosaic and (where the code has ``transform_patches``) aligned extraction;
- ``partial-training``: Figure 9's 78% training set: the share of the greedy-suboptimal starts,
  and of all feasible starts, from which the fitted policy is optimal;
- ``generalisation``: the share of untrained feasible starts from which it is optimal;
- ``code-cost``: the time and traced peak memory of one ``transform_image``.

It writes ``scorecard.csv`` (one row per code, the code under test first), ``scorecard.png``
(iterations against states per code: the capacity curves), ``scorecard.json`` (the manifest:
settings, versions, images, each part's folder and settings, what each column means) and
``scorecard.html``, the one-page card. Every setting, code and output is checked before the
first part runs (``prepare``); ``run_plan`` runs them.
"""

from __future__ import annotations

import hashlib
import html
import math
import platform
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..engine.catalog import duration, expected_seconds, load_measured
from ..engine.checkpoints import finished
from ..engine.contract import Experiment
from ..engine.executors import Executor, SerialExecutor
from ..engine.kinds import Choice
from ..engine.registry import SCALES
from ..engine.runner import check_outputs, resolve_and_estimate, run_resolved
from ..engine.schema import Setting, scales
from ..images import check_source, load_source
from ..infra.errors import InputError, echo, one_line
from ..infra.files import atomic_write, check_replaceable, writable_path
from ..infra.progress import bar, shown
from ..infra.resources import Needs, combined, human
from ..model.task import n_states_for_radius
from ..reporting.plotting import figure, legend_outside
from ..reporting.results import read_csv, save_figure, write_csv, write_manifest
from ..representations import (
    check_representation,
    code_identity,
    code_with,
    get_representation,
    is_linear,
    representation_origin,
)
from . import capacity, code_cost, generalisation, mechanism, partial_training, tracking_cost
from .generalisation import TRAINING_SETS
from .shared import storage
from .shared.fitted import FITTED_RTOL
from .shared.settings import CODES, FRACTION, HORIZON, IMAGES, RADIUS, SEED

NAME = "scorecard"
TITLE = "Scorecard of a code"
SCHEMA = {
    "references": Setting(CODES.kind, "reference codes, measured beside the code under test on the same images").at(
        tracking_cost.EXPERIMENT.settings["quick"]["representations"],
        capacity.EXPERIMENT.settings["paper"]["representations"],
    ),
    "images": IMAGES.at(
        tracking_cost.EXPERIMENT.settings["quick"]["images"], tracking_cost.EXPERIMENT.settings["paper"]["images"]
    ),
    "capacity_radius": RADIUS.many(
        "R of the capacity sweep (the counts stored and their iterations; tracking cost at the largest stored and the next)"
    ).at(capacity.EXPERIMENT.settings["quick"]["radius"], capacity.EXPERIMENT.settings["paper"]["radius"]),
    "mechanism_radius": RADIUS.many("R of the mechanism row: rank and condition at these counts").at([5, 7], [10, 20]),
    "partial_radius": RADIUS.at(
        partial_training.EXPERIMENT.settings["quick"]["radius"], partial_training.EXPERIMENT.settings["paper"]["radius"]
    ),
    "partial_horizon": HORIZON.at(
        partial_training.EXPERIMENT.settings["quick"]["horizon"],
        partial_training.EXPERIMENT.settings["paper"]["horizon"],
    ),
    "generalisation_radius": RADIUS.at(
        generalisation.EXPERIMENT.settings["quick"]["radius"], generalisation.EXPERIMENT.settings["paper"]["radius"]
    ),
    "generalisation_horizon": HORIZON.at(
        generalisation.EXPERIMENT.settings["quick"]["horizon"], generalisation.EXPERIMENT.settings["paper"]["horizon"]
    ),
    "generalisation_training_set": Setting(
        Choice(TRAINING_SETS), "training set of the generalisation part: ordered (SPEC's) or random (seeded)"
    ).at("random"),
    "generalisation_fraction": FRACTION.at(partial_training.EXPERIMENT.settings["quick"]["fraction"]),
    "seed": SEED.at(0),
}
SETTINGS = scales(SCHEMA)
PARTS = {  # part -> (experiment, words for the progress bar), in the order they run for each code
    "capacity": (capacity.EXPERIMENT, "capacity"),
    "tracking-cost": (tracking_cost.EXPERIMENT, "tracking cost"),
    "mechanism": (mechanism.EXPERIMENT, "mechanism"),
    "partial-training": (partial_training.EXPERIMENT, "partial training"),
    "generalisation": (generalisation.EXPERIMENT, "generalisation"),
    "code-cost": (code_cost.EXPERIMENT, "time and memory of the code"),
}
TABLE1_STATES = (243, 1323, 5043, 19683, 21675)
"""The state counts of the paper's Table 1 (the capacity claims check the same counts)."""
FILES = ("scorecard.csv", "scorecard.png", "scorecard.json", "scorecard.html")
TEXT_COLUMNS = ("representation", "image", "extraction", "training_set", "subset", "group")
"""Columns of the experiments' CSV files read back as strings (names)."""
STYLE = """body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}
img{max-width:100%;width:640px}table{border-collapse:collapse;font-size:12px;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px}td.n{text-align:right}td.what{color:#555;max-width:420px}
.under-test{background:#fff1a8;font-weight:bold}.note{color:#555;font-size:12px}p.caption{max-width:900px}"""


def criteria() -> dict[str, tuple[str, str]]:
    """The stored criteria the capacity rows carry: name to (iterations column, stored column).

    Returns
    -------
    dict of str to tuple of str
        ``storage.CRITERIA``: the paper's criterion and the uniform one over the feasible targets.
    """
    return dict(storage.CRITERIA)


def slug(name: str) -> str:
    """A folder name for a code: its name where that is safe, else a safe form and a digest.

    Parameters
    ----------
    name : str
        A representation name (``module:attribute`` included).

    Returns
    -------
    str
        Letters, digits, ``.``, ``_`` and ``-`` only; two names never share one.
    """
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "code"
    return safe if safe == name else f"{safe}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


@dataclass
class Part:
    """One experiment run of the scorecard: a part of one code's row.

    Attributes
    ----------
    code : str
        The code the run measures.
    name : str
        The part, a key of ``PARTS``.
    experiment : Experiment
        The experiment.
    folder : Path
        Where its files go, ``DIR/<experiment>/<code>``.
    overrides : dict
        The settings it overrides at the scale.
    settings : dict
        Its resolved settings (tracking cost's are resolved again once capacity has run).
    needs : Needs
        The memory and disk its units need (see ``catalog.estimate``).
    """

    code: str
    name: str
    experiment: Experiment
    folder: Path
    overrides: dict
    settings: dict
    needs: Needs = field(default_factory=Needs)


@dataclass
class Plan:
    """A checked scorecard run: its settings, codes, parts and output folder.

    Attributes
    ----------
    representation : str
        The code under test.
    scale : str
        The scale the settings come from.
    settings : dict
        The scorecard's resolved settings, after trimming to the source.
    notes : list of str
        What was trimmed to fit the image source, one sentence each.
    codes : list of str
        The code under test, then the references (without a repeat of it).
    out : Path
        The output folder.
    parts : dict
        Code to its parts, in running order.
    """

    representation: str
    scale: str
    settings: dict
    notes: list[str]
    codes: list[str]
    out: Path
    parts: dict[str, list[Part]] = field(default_factory=dict)

    def pending(self) -> list[Part]:
        """The parts whose earlier run (same settings, same version) is not in their folder.

        Returns
        -------
        list of Part
            In running order.
        """
        return [
            part
            for parts in self.parts.values()
            for part in parts
            if finished(part.experiment, part.folder, part.settings) is None
        ]

    def estimate(self) -> str:
        """What the run will cost, in one line, before it starts.

        Time: each pending part's experiment's quick-scale time measured by
        ``benchmarks/bench_experiments.py`` (``natural-control experiments``), scaled by the
        ratio of its work to the quick run's (``catalog.expected_seconds``); memory and disk: the package's
        own estimates (``catalog.estimate``). Tracking cost is counted as if each code stored as
        many values as the sweep holds up to its number of features; the time of one
        ``transform_image`` per code is not counted.

        Returns
        -------
        str
            One sentence.
        """
        pending = self.pending()
        if not pending:
            return f"benchmark: every part is up to date in {self.out}."
        measured = load_measured().get("experiments", {})
        seconds, unmeasured = 0.0, set()
        for part in pending:
            expected = expected_seconds(part.experiment, part.settings)
            if math.isfinite(expected):
                seconds += expected
            else:
                unmeasured.add(part.experiment.name)
        needs = combined(part.needs for part in pending)
        names = {part.experiment.name for part in pending}
        cores = sorted({measured[name]["machine"]["cores"] for name in names if "machine" in measured.get(name, {})})
        where = f" on a machine like the one measured ({' or '.join(map(str, cores))} cores)" if cores else ""
        left = f"; the {', '.join(sorted(unmeasured))} part is not counted" if unmeasured else ""
        done = sum(len(parts) for parts in self.parts.values()) - len(pending)
        return (
            f"benchmark at {self.scale} scale: {len(pending)} parts to run ({done} up to date), about "
            f"{duration(seconds)}{where}, at most {human(needs.memory)} of memory and {human(sum(needs.disk.values()))} "
            f"of cache disk (estimates; tracking cost as if each code stored up to its number of features{left})."
        )


def _trimmed(settings: dict, overrides: dict, key: str, holds: int, notes: list[str], what: str) -> list[int] | int:
    """``settings[key]`` (a radius or a list of them) cut to the counts the source holds, with a note.

    A scale's value is cut; a value the user gave is left for the experiment to refuse."""
    value = settings[key]
    radii = value if isinstance(value, list) else [value]
    kept = [r for r in radii if n_states_for_radius(r) <= holds]
    if key in overrides or kept == radii:
        return value
    if isinstance(value, list):
        if not kept:
            raise InputError(
                f"the image source holds at most {holds} states, fewer than the {n_states_for_radius(min(radii))} "
                f"of the smallest {what} count; use a larger image or more images."
            )
        notes.append(
            f"the image source holds at most {holds} states, so the {what} runs at R = "
            f"{', '.join(map(str, kept))} only (the scale asks for R = {', '.join(map(str, radii))})."
        )
        return kept
    largest = max((r for r in range(1, value) if n_states_for_radius(r) <= holds), default=None)
    if largest is None:
        raise InputError(f"the image source holds at most {holds} states, too few for any {what}; use a larger image.")
    notes.append(
        f"the image source holds at most {holds} states, so {what} runs at R = {largest} "
        f"({n_states_for_radius(largest)} states) instead of R = {value}."
    )
    return largest


def no_setting(key: str) -> str:
    """The message for a setting the scorecard does not have, naming those it has.

    Parameters
    ----------
    key : str
        The setting asked for (underscores or hyphens).

    Returns
    -------
    str
        One sentence, settings written as their options are.
    """
    return (
        f"benchmark has no setting {echo('--' + str(key).replace('_', '-'))}; its settings are "
        f"{', '.join('--' + k.replace('_', '-') for k in SCHEMA)}."
    )


def resolve(representation: str, scale: str = "quick", overrides: dict | None = None) -> tuple[dict, list[str]]:
    """The scorecard's settings at ``scale`` with ``overrides``, its codes checked, cut to the source.

    Parameters
    ----------
    representation : str
        The code under test: a built-in name, an installed plug-in's or ``module:attribute``.
    scale : {"quick", "paper"}, default "quick"
        The scale of every part's settings.
    overrides : dict, optional
        Scorecard settings (``SCHEMA``) to replace the scale's, as strings or Python values.

    Returns
    -------
    settings : dict
        Every scorecard setting's value.
    notes : list of str
        What was cut to the counts the source holds (the scale's sweeps only).

    Raises
    ------
    InputError
        For an unknown scale or setting, a value its declaration refuses, a code that cannot be
        used (a plug-in that breaks the protocol, probed), or an image source that cannot be read
        or holds too few states.
    """
    if scale not in SCALES:
        raise InputError(f"unknown scale {echo(scale)}; choose one of {', '.join(SCALES)}.")
    overrides = dict(overrides or {})
    settings = dict(SETTINGS[scale])
    for key, value in overrides.items():
        if key not in SCHEMA:
            raise InputError(no_setting(key))
        settings[key] = SCHEMA[key].read(key, value)
    check_representation(representation)
    for name in settings["references"]:
        check_representation(name)
    check_source(settings["images"])
    holds = load_source(settings["images"]).capacity(capacity.EXPERIMENT.settings[scale]["patch"])
    notes: list[str] = []
    for key, what in (
        ("capacity_radius", "capacity sweep"),
        ("mechanism_radius", "mechanism row"),
        ("partial_radius", "partial training"),
        ("generalisation_radius", "generalisation"),
    ):
        settings[key] = _trimmed(settings, overrides, key, holds, notes, what)
    return settings, notes


def features(name: str, patch: int) -> int:
    """Number of features of a code's design matrix: ``(scale x patch)^2``.

    Parameters
    ----------
    name : str
        A representation name.
    patch : int
        Side of a state patch in pixels.

    Returns
    -------
    int
        The features per state.
    """
    return (int(get_representation(name).scale) * patch) ** 2


def tracking_states(settings: dict, stored: int | None, patch: int, name: str) -> list[int]:
    """Figure 7's counts for a code: the largest it stores and the next count of the sweep.

    Parameters
    ----------
    settings : dict
        The scorecard's resolved settings.
    stored : int or None
        The largest count stored; None before capacity has run (then the largest count of the
        sweep up to the code's number of features stands in, for the checks and the estimate).
    patch : int
        Side of a state patch in pixels.
    name : str
        The code.

    Returns
    -------
    list of int
        ``[stored, next]``, ``[stored]`` when no count of the sweep is larger, ``[]`` when it
        stores none.
    """
    counts = sorted(n_states_for_radius(r) for r in settings["capacity_radius"])
    if stored is None:
        stored = max((n for n in counts if n <= features(name, patch)), default=counts[0])
    if not stored:
        return []
    return [stored, *[n for n in counts if n > stored][:1]]


def overrides_for(part: str, code: str, settings: dict, tracking: list[int] | None = None) -> dict:
    """The settings of one part's experiment run for one code.

    Parameters
    ----------
    part : str
        A key of ``PARTS``.
    code : str
        The code.
    settings : dict
        The scorecard's resolved settings.
    tracking : list of int, optional
        Tracking cost's counts (see ``tracking_states``).

    Returns
    -------
    dict
        Setting name to value, the overrides of the experiment's run (as ``run_experiment`` takes them).
    """
    images, seed = settings["images"], settings["seed"]
    if part == "capacity":
        return {"representations": [code], "images": [images], "radius": settings["capacity_radius"], "seed": seed}
    if part == "tracking-cost":
        return {"representations": [code], "images": images, "states": [tracking], "seed": seed}
    if part == "mechanism":
        aligned = callable(getattr(get_representation(code), "transform_patches", None))
        return {
            "representations": [code],
            "images": [images],
            "radius": settings["mechanism_radius"],
            "extractions": ["mosaic", "aligned"] if aligned else ["mosaic"],
            "seed": seed,
        }
    if part == "partial-training":
        return {
            "representation": code,
            "images": [images],
            "radius": settings["partial_radius"],
            "horizon": settings["partial_horizon"],
            "seed": seed,
        }
    if part == "generalisation":
        return {
            "representations": [code],
            "images": images,
            "radius": settings["generalisation_radius"],
            "horizon": settings["generalisation_horizon"],
            "training_sets": [settings["generalisation_training_set"]],
            "fractions": [settings["generalisation_fraction"]],
            "seed": seed,
        }
    return {"representations": [code], "images": images, "seed": seed}


def prepare(
    representation: str,
    out_dir: str | Path,
    scale: str = "quick",
    overrides: dict | None = None,
    announce: Callable[[str], None] | None = None,
) -> Plan:
    """Check everything a scorecard run needs, before any part runs.

    The settings and codes (``resolve``), every part's settings as its experiment checks them
    (states, memory and disk of every unit; tracking cost at the counts it may need), and every
    output file and folder.

    Parameters
    ----------
    representation : str
        The code under test.
    out_dir : str or Path
        The output folder, made if missing.
    scale : {"quick", "paper"}, default "quick"
        The scale of every part.
    overrides : dict, optional
        Scorecard settings to replace the scale's.
    announce : callable, optional
        Given one sentence when the settings and codes have passed and the parts' checks begin
        (at paper scale they draw the images and fit the codes that take image statistics).

    Returns
    -------
    Plan
        The checked run.

    Raises
    ------
    InputError
        For any bad input, in one sentence.
    """
    settings, notes = resolve(representation, scale, overrides)
    codes = list(dict.fromkeys([representation, *settings["references"]]))
    if announce is not None:
        announce(f"benchmark: checking the settings of {len(codes) * len(PARTS)} parts ({len(codes)} codes) first.")
    plan = Plan(representation, scale, settings, notes, codes, Path(out_dir).expanduser())
    patch = capacity.EXPERIMENT.settings[scale]["patch"]
    for code in codes:
        plan.parts[code] = []
        for part, (experiment, _) in PARTS.items():
            folder = plan.out / part / slug(code)
            tracking = None
            if part == "tracking-cost":  # at the counts an up-to-date capacity run found, else at a stand-in
                capacity_part = plan.parts[code][0]  # capacity runs first
                tracking = tracking_states(settings, stored_earlier(capacity_part), patch, code)
                tracking = tracking or tracking_states(settings, None, patch, code)
            part_overrides = overrides_for(part, code, settings, tracking)
            resolved, needs = resolve_and_estimate(experiment, scale, part_overrides)
            plan.parts[code].append(Part(code, part, experiment, folder, part_overrides, resolved, needs))
    plan.out = writable_path(out_dir, directory=True)  # the outputs last: bad settings leave no folder behind
    for name in FILES:
        check_replaceable(plan.out / name)
    for parts in plan.parts.values():
        for part in parts:
            part.folder = check_outputs(part.experiment, plan.out / part.name / slug(part.code))
    return plan


def stored_earlier(part: Part) -> int | None:
    """The largest count a finished earlier capacity run in the part's folder stored.

    Parameters
    ----------
    part : Part
        A capacity part.

    Returns
    -------
    int or None
        ``stored_states`` of its rows; None when no run with its settings is finished there.
    """
    if finished(part.experiment, part.folder, part.settings) is None:
        return None
    return capacity_columns(read_csv(part.folder / f"{part.experiment.name}.csv", text=TEXT_COLUMNS))["stored_states"]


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
    total = sum(len(parts) for parts in plan.parts.values())
    with shown(progress), bar(total=total, desc="benchmark", unit="part") as parts_bar:
        for code in plan.codes:
            for part in plan.parts[code]:
                experiment, words = PARTS[part.name]
                parts_bar.set_description(f"benchmark: {code}, {words}")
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
                    print(f"natural-control: benchmark: {part.name} of {code} failed: {reason}", file=sys.stderr)
                else:
                    record[code][part.name] = {
                        "folder": str(part.folder.relative_to(plan.out)),
                        "up_to_date": bool(manifest.get("up_to_date")),
                        "seconds": manifest.get("seconds"),
                        "settings": manifest.get("settings"),
                    }
                parts_bar.update()
    rows = [score_row(code, code == plan.representation, results[code], plan) for code in plan.codes]
    columns = scorecard_columns(plan, rows)
    write_csv(plan.out / "scorecard.csv", rows, list(columns))
    curves = {code: results[code].get("capacity", []) for code in plan.codes}
    save_figure(plot(curves, plan), plan.out / "scorecard.png")
    manifest = {
        "command": "benchmark",
        "title": TITLE,
        "representation": plan.representation,
        "scale": scale,
        "settings": settings,
        "notes": plan.notes,
        "codes": {code: code_record(code, code == plan.representation, settings["seed"]) for code in plan.codes},
        "images": image_record(settings["images"]),
        "versions": versions(),
        "columns": columns,
        "parts": record,
        "failed": failures,
        "caption": caption(plan),
        "files": ["scorecard.csv", "scorecard.png", "scorecard.html"],
        "seconds": round(time.perf_counter() - started, 3),
    }
    write_manifest(plan.out / "scorecard.json", **manifest)
    write_card(plan.out / "scorecard.html", plan, rows, columns, manifest)
    return manifest


def run_scorecard(
    representation: str,
    out_dir: str | Path,
    scale: str = "quick",
    overrides: dict | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> dict:
    """The scorecard of ``representation``: ``prepare`` then ``run_plan``.

    Parameters
    ----------
    representation : str
        The code under test.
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


def curve(rows: list[dict], iterations: str, stored: str) -> list[tuple[int, float, bool]]:
    """A code's capacity curve: per count, iterations averaged over images and stored by all.

    Parameters
    ----------
    rows : list of dict
        The capacity rows of one code.
    iterations, stored : str
        The columns of a criterion (see ``criteria``).

    Returns
    -------
    list of (int, float, bool)
        ``(states, mean iterations, stored)`` in increasing states; iterations NaN where none
        were counted (the direct solver).
    """
    out = []
    for n in sorted({r["states"] for r in rows}):
        mine = [r for r in rows if r["states"] == n]
        counted = [r[iterations] for r in mine if r.get(iterations) is not None]
        out.append((n, float(np.mean(counted)) if counted else math.nan, all(r.get(stored) for r in mine)))
    return out


def capacity_columns(rows: list[dict]) -> dict[str, Any]:
    """Table 1's semantics from a code's capacity rows, for each criterion the rows carry.

    Parameters
    ----------
    rows : list of dict
        The capacity rows of one code.

    Returns
    -------
    dict
        ``stored_states`` (the largest count stored by every image, 0 if none),
        ``stored_iterations`` (the mean iterations there, None if none) and ``iterations_N``
        (at each of ``TABLE1_STATES`` in the sweep, None where not stored); for a criterion
        other than the paper's, the same names with ``_CRITERION`` after ``stored_states``,
        ``stored_iterations`` and ``iterations``.
    """
    out: dict[str, Any] = {}
    for criterion, (iterations, stored) in criteria().items():
        suffix = "" if criterion == "paper" else f"_{criterion}"
        points = curve(rows, iterations, stored)
        best = max((p for p in points if p[2]), key=lambda p: p[0], default=None)
        out[f"stored_states{suffix}"] = best[0] if best else 0
        out[f"stored_iterations{suffix}"] = best[1] if best and math.isfinite(best[1]) else None
        for n, mean, ok in points:
            if n in TABLE1_STATES:
                out[f"iterations{suffix}_{n}"] = mean if ok and math.isfinite(mean) else None
    return out


def tracking_columns(rows: list[dict]) -> dict[str, Any]:
    """Figure 7's verdicts from a code's tracking-cost rows (the largest stored count first).

    Parameters
    ----------
    rows : list of dict
        Tracking-cost rows, at most two: the largest count stored, then the next count.

    Returns
    -------
    dict
        ``tracking_states``, ``tracking_optimal`` (fitted cost within ``FITTED_RTOL`` of the
        optimal), ``tracking_next_states``, ``tracking_next_cost`` (fitted) and
        ``tracking_next_vs_greedy`` (fitted over greedy cost); None where not run.
    """
    out = dict.fromkeys(
        ("tracking_states", "tracking_optimal", "tracking_next_states", "tracking_next_cost", "tracking_next_vs_greedy")
    )
    rows = sorted(rows, key=lambda r: r["states"])
    if rows:
        first = rows[0]
        out["tracking_states"] = first["states"]
        out["tracking_optimal"] = bool(np.isclose(first["fitted"], first["optimal"], rtol=FITTED_RTOL, atol=0))
    if len(rows) > 1:
        last = rows[1]
        out["tracking_next_states"] = last["states"]
        out["tracking_next_cost"] = last["fitted"]
        out["tracking_next_vs_greedy"] = last["fitted"] / last["greedy"] if last["greedy"] else None
    return out


def mechanism_columns(rows: list[dict], plan: Plan) -> dict[str, Any]:
    """Rank and condition number per extraction and count (None where not run).

    Parameters
    ----------
    rows : list of dict
        Mechanism rows of one code.
    plan : Plan
        The run (its mechanism counts).

    Returns
    -------
    dict
        ``rank_EXTRACTION_N`` and ``condition_EXTRACTION_N``.
    """
    out: dict[str, Any] = {}
    for extraction in ("mosaic", "aligned"):
        for n in mechanism_counts(plan):
            row = next((r for r in rows if r["extraction"] == extraction and r["states"] == n), None)
            out[f"rank_{extraction}_{n}"] = None if row is None else row["rank"]
            out[f"condition_{extraction}_{n}"] = None if row is None else row["condition"]
    return out


def partial_columns(rows: list[dict], settings: dict) -> dict[str, Any]:
    """Figure 9's shares: where the fitted policy with 78% training is optimal.

    Parameters
    ----------
    rows : list of dict
        Partial-training rows (one per state).
    settings : dict
        The partial-training run's settings.

    Returns
    -------
    dict
        ``partial_optimal_greedy_suboptimal`` (share of the greedy-suboptimal starts) and
        ``partial_optimal_all`` (share of the feasible starts); None where not run.
    """
    if not rows:
        return {"partial_optimal_greedy_suboptimal": None, "partial_optimal_all": None}
    table = partial_training.tables(rows, settings)[partial_training.COUNTS][0]
    by = {r["group"]: r for r in table}

    def share(group: str) -> float | None:
        feasible = by[group]["starts"] - by[group]["infeasible"]
        return by[group]["fitted_optimal"] / feasible if feasible else None

    return {
        "partial_optimal_greedy_suboptimal": share("greedy suboptimal"),
        "partial_optimal_all": share("every start"),
    }


def score_row(code: str, under_test: bool, results: dict[str, list[dict]], plan: Plan) -> dict[str, Any]:
    """A code's row of the scorecard, from the rows of its parts.

    Parameters
    ----------
    code : str
        The code.
    under_test : bool
        Whether it is the code under test.
    results : dict of str to list of dict
        Part name to the rows its run wrote (parts that failed are missing).
    plan : Plan
        The run.

    Returns
    -------
    dict
        Column name to value (None for a cell of a part that did not run).
    """
    patch = capacity.EXPERIMENT.settings[plan.scale]["patch"]
    rep = get_representation(code)
    row: dict[str, Any] = {
        "representation": code,
        "under_test": under_test,
        "origin": representation_origin(code).describe(),
        "linear": is_linear(rep),
        "features": features(code, patch),
    }
    stored = capacity_columns(results.get("capacity", []))
    row.update(stored if "capacity" in results else dict.fromkeys(stored))  # not run: empty, not "stores none"
    row.update(tracking_columns(results.get("tracking-cost", [])))
    row.update(mechanism_columns(results.get("mechanism", []), plan))
    partial = next(p for p in plan.parts[code] if p.name == "partial-training")
    row.update(partial_columns(results.get("partial-training", []), partial.settings))
    untrained = [r for r in results.get("generalisation", []) if r["subset"] == "untrained"]
    share = untrained[0]["fitted_optimal_share"] if untrained else None
    row["untrained_optimal_share"] = share if share is not None and math.isfinite(share) else None
    cost = results.get("code-cost", [])
    row["transform_seconds"] = cost[0]["seconds"] if cost else None
    row["transform_peak_mib"] = cost[0]["peak_bytes"] / 2**20 if cost else None
    return row


def mechanism_counts(plan: Plan) -> list[int]:
    """The state counts of the mechanism row, in increasing order.

    Parameters
    ----------
    plan : Plan
        The run.

    Returns
    -------
    list of int
        ``n_states_for_radius`` of each mechanism radius.
    """
    return sorted(n_states_for_radius(r) for r in plan.settings["mechanism_radius"])


def scorecard_columns(plan: Plan, rows: list[dict]) -> dict[str, str]:
    """The scorecard's columns, in order, each with what it holds in words.

    Parameters
    ----------
    plan : Plan
        The run (its settings name the counts in the words).
    rows : list of dict
        The rows; the capacity columns are those the rows have.

    Returns
    -------
    dict of str to str
        Column name to its description.
    """
    s = plan.settings
    scale = plan.scale
    track = tracking_cost.EXPERIMENT.settings[scale]
    part = partial_training.EXPERIMENT.settings[scale]
    crit = {
        "": "relres <= 1e-6 over all targets, the paper's criterion",
        **{f"_{c}": f"the capacity experiment's criterion {c!r}" for c in criteria() if c != "paper"},
    }
    words: dict[str, str] = {
        "representation": "the code",
        "under_test": "the code under test (True) or a reference",
        "origin": "where the code comes from",
        "linear": "whether the code declares itself linear in the patch",
        "features": "features per state, (scale x patch side)^2",
    }
    for suffix, rule in crit.items():
        words[f"stored_states{suffix}"] = f"largest count of the capacity sweep stored ({rule}; N = 1, p = 0; 0: none)"
        words[f"stored_iterations{suffix}"] = "mean LSQR iterations to store that count (Table 1)"
        for n in TABLE1_STATES:
            key = f"iterations{suffix}_{n}"
            if any(key in row for row in rows):
                words[key] = f"LSQR iterations to store {n} values, a count of Table 1 (empty: not stored)"
    words.update(
        {
            "tracking_states": "largest count stored, where fitted value iteration is run "
            f"(N = {track['horizon']}, p = {track['p']:g}, Figure 7)",
            "tracking_optimal": "whether the fitted policy's cost there equals the optimal one "
            f"(relative {FITTED_RTOL:g})",
            "tracking_next_states": "the next count of the capacity sweep",
            "tracking_next_cost": "expected total cost of the fitted policy at the next count",
            "tracking_next_vs_greedy": "that cost over the greedy policy's (above 1: worse than greedy)",
        }
    )
    for extraction in ("mosaic", "aligned"):
        for n in mechanism_counts(plan):
            bound = f"pixel bound d = {capacity.EXPERIMENT.settings[scale]['patch'] ** 2}"
            words[f"rank_{extraction}_{n}"] = (
                f"numerical rank of the {n}-state design matrix, {extraction} extraction"
                + (f" ({bound}; empty: the code has no transform_patches)" if extraction == "aligned" else "")
            )
            words[f"condition_{extraction}_{n}"] = f"its condition number ({extraction} extraction)"
    words.update(
        {
            "partial_optimal_greedy_suboptimal": "share of the greedy-suboptimal starts where fitted VI is optimal, "
            f"trained on {part['fraction']:g} of the states (R = {s['partial_radius']}, "
            f"N = {s['partial_horizon']}, p = {part['p']:g}, Figure 9)",
            "partial_optimal_all": "the same share over every feasible start",
            "untrained_optimal_share": "share of the untrained feasible starts where fitted VI is optimal "
            f"({s['generalisation_training_set']} training set of {s['generalisation_fraction']:g}, "
            f"R = {s['generalisation_radius']}, N = {s['generalisation_horizon']})",
            "transform_seconds": "seconds of one transform_image of the source's first image",
            "transform_peak_mib": "peak memory of that call traced by tracemalloc (MiB)",
        }
    )
    return words


def code_record(code: str, under_test: bool, seed: int = 0) -> dict[str, Any]:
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
        ``identity`` (``code_identity``: import path, distribution version or source digest;
        None for the package's codes).
    """
    rep = code_with(code, seed)
    get_params = getattr(rep, "get_params", None)
    return {
        "under_test": under_test,
        "origin": representation_origin(code).describe(),
        "params": get_params() if callable(get_params) else None,
        "identity": code_identity(rep),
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


def versions() -> dict[str, str | None]:
    """Versions of the libraries the numbers depend on, and the platform.

    Returns
    -------
    dict of str to str or None
        Distribution name to version (None where not installed), and ``platform``.
    """
    from importlib import metadata

    found: dict[str, str | None] = {"natural-control": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "scikit-learn", "scikit-image", "matplotlib"):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    found["platform"] = platform.platform()
    return found


def caption(plan: Plan) -> str:
    """What the card's figure and table compare.

    Parameters
    ----------
    plan : Plan
        The run.

    Returns
    -------
    str
        One paragraph.
    """
    others = [c for c in plan.codes if c != plan.representation]
    s = plan.settings
    return (
        f"LSQR iterations for a linear network to store n cost-to-go values (N = 1, p = 0) against n, for the code "
        f"under test, {plan.representation} (thick line), and the reference codes {', '.join(others) or 'none'}, "
        f"all on {s['images']} at R = {', '.join(map(str, s['capacity_radius']))} ({plan.scale} scale). Filled "
        f"circles on each code's line: stored (relres <= {storage.STORED_RELRES:g}); crosses: not stored, at the "
        "iterations where LSQR stopped; dashed lines: each code's number of features (grey where codes share it). "
        "The table compares the same codes on every part of the paper's protocol."
    )


def plot(curves: dict[str, list[dict]], plan: Plan):
    """The card's capacity figure: iterations against states, one curve per code.

    Parameters
    ----------
    curves : dict of str to list of dict
        Code to its capacity rows (empty where capacity failed).
    plan : Plan
        The run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, its legend below the axes.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, (ax,) = figure(width=6.4, height=4.2)
    iterations, stored = criteria()["paper"]
    patch = capacity.EXPERIMENT.settings[plan.scale]["patch"]
    drawn, sharing = False, {}
    for k, code in enumerate(plan.codes):
        colour = f"C{k}"
        mine = plan.representation == code
        points = curve(curves.get(code, []), iterations, stored)
        label = f"{code}{' (under test)' if mine else ''}, {features(code, patch)} features"
        states = np.array([p[0] for p in points], dtype=float)
        iters = np.array([p[1] for p in points], dtype=float)
        ok = np.array([p[2] for p in points], dtype=bool)
        width, order = (2.8, 3) if mine else (1.2, 2)
        ax.plot(states[ok], iters[ok], "o-", color=colour, lw=width, ms=5, label=label, zorder=order)
        ax.plot(states[~ok], iters[~ok], "x", color=colour, ms=8, mew=2, zorder=order)
        sharing.setdefault(features(code, patch), []).append(colour)
        drawn = drawn or bool(np.isfinite(iters).any())
    for count, colours in sharing.items():  # one line per feature count, grey where codes share it
        ax.axvline(count, color=colours[0] if len(colours) == 1 else "0.4", ls="--", lw=0.9)
    ax.plot([], [], "o", color="0.3", label="stored")
    ax.plot([], [], "x", color="0.3", mew=2, label="not stored")
    ax.set(
        xscale="log",
        yscale="log" if drawn else "linear",
        xlabel="number of stored cost-to-go values (states n)",
        ylabel="least-squares iterations",
        title=f"Capacity on {plan.settings['images']}, {plan.scale} scale",
    )
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in (ax.xaxis, ax.yaxis):
        if drawn or axis is ax.xaxis:
            axis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(NullFormatter())
    legend_outside(fig, ax, fontsize=8)
    return fig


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
