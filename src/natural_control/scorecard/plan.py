"""Planning a scorecard run: every part's settings for every code, checked with the outputs before
the first part runs (``prepare``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..engine.checkpoints import finished
from ..engine.runner import check_outputs, resolve_and_estimate
from ..experiments import capacity
from ..infra.files import check_replaceable, writable_path
from ..model.task import n_states_for_radius
from ..reporting.results import read_csv
from ..representations import get_representation
from .columns import TEXT_COLUMNS, capacity_columns, features
from .parts import PARTS, Part, Plan, slug
from .settings import resolve

FILES = ("scorecard.csv", "scorecard.png", "scorecard.json", "scorecard.html")
"""What a scorecard run writes into its folder, beside its parts' folders."""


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
        announce(f"scorecard: checking the settings of {len(codes) * len(PARTS)} parts ({len(codes)} codes) first.")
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
