"""Planning a scorecard run: every part's settings for every code, checked with the outputs before
the first part runs (``prepare``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .. import __version__
from ..engine.checkpoints import finished
from ..engine.runner import check_outputs, resolve_and_estimate
from ..experiments import capacity
from ..images import ImageSource, load_source
from ..infra.cache import Cache
from ..infra.errors import InputError, one_line
from ..infra.files import check_replaceable, writable_path
from ..model.task import n_states_for_radius
from ..reporting.results import read_csv
from ..representations import (
    LearnedCode,
    PluginError,
    feature_count,
    get_representation,
    representation_image,
    representation_origin,
)
from ..representations.base import Representation
from ..representations.image_cache import cache_parts, coded_squares, is_cached
from .columns import TEXT_COLUMNS, capacity_columns
from .parts import PARTS, OwnTransform, Part, Plan, slug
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
        features = feature_count(name, patch)
        stored = max((n for n in counts if n <= features), default=counts[0])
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
    representation: str | Sequence[str],
    out_dir: str | Path,
    scale: str = "quick",
    overrides: dict | None = None,
    announce: Callable[[str], None] | None = None,
) -> Plan:
    """Check everything a scorecard run needs, before any part runs.

    The settings and codes (``resolve``), every part's settings as its experiment checks them
    (states, memory and disk of every unit; tracking cost at the counts it may need), every
    output file and folder, and the card already in the folder (``earlier_card``): its codes
    under test that this run does not score keep their rows.

    Parameters
    ----------
    representation : str or sequence of str
        The code under test, or several.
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
    representations = list(dict.fromkeys([representation] if isinstance(representation, str) else representation))
    if not representations:
        raise InputError("give at least one code to score (--representation NAME).")
    settings, notes = resolve(representations, scale, overrides)
    codes = list(dict.fromkeys([*representations, *settings["references"]]))
    card = earlier_card(Path(out_dir).expanduser(), scale, settings)
    if announce is not None:
        announce(f"scorecard: checking the settings of {len(codes) * len(PARTS)} parts ({len(codes)} codes) first.")
    plan = Plan(representations, scale, settings, notes, codes, Path(out_dir).expanduser())
    plan.scored = list(dict.fromkeys([*card["scored"], *representations]))
    plan.kept = {code: kept for code, kept in card["kept"].items() if code not in codes}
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


def earlier_card(out: Path, scale: str, settings: dict) -> dict:
    """The card already in ``out``, checked to be made as this run's will be.

    A folder holds one card, a leaderboard: each run into it adds its codes' rows, so the card
    there must have been made by this version of the package at the same scale and settings.

    Parameters
    ----------
    out : Path
        The output folder (it may not exist yet).
    scale : str
        This run's scale.
    settings : dict
        This run's resolved settings.

    Returns
    -------
    dict
        ``scored`` (the card's codes under test, in its order; empty without a card) and ``kept``
        (each of them to its ``row``, manifest ``record`` and ``parts``).

    Raises
    ------
    InputError
        Where the card's manifest or rows cannot be read, or were made otherwise, naming each
        difference.
    """
    manifest_path, rows_path = out / "scorecard.json", out / "scorecard.csv"
    if not manifest_path.is_file():
        return {"scored": [], "kept": {}}
    try:
        manifest = json.loads(manifest_path.read_text())
        rows = read_csv(rows_path, text=("representation", "origin")) if rows_path.is_file() else []
        made = {"version": manifest["version"], "scale": manifest["scale"], **manifest["settings"]}
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputError(
            f"{manifest_path} is not a scorecard's manifest ({one_line(error)}); move it away or score into another folder."
        ) from error
    written = json.loads(json.dumps(settings, default=str))  # the settings as the manifest writes them
    here = {"version": __version__, "scale": scale, **written}
    differ = [key for key in dict.fromkeys([*here, *made]) if made.get(key) != here.get(key)]
    if differ:
        raise InputError(
            f"the card in {out} was made with other settings ("
            + "; ".join(f"{key} {made.get(key)!r} there, {here.get(key)!r} here" for key in differ)
            + "): a folder holds one card, of codes scored alike; score into another folder or with its settings."
        )
    scored = [row["representation"] for row in rows if row["under_test"]]
    kept = {
        row["representation"]: {
            "row": row,
            "record": manifest.get("codes", {}).get(row["representation"]),
            "parts": manifest.get("parts", {}).get(row["representation"], {}),
        }
        for row in rows
        if row["under_test"]
    }
    return {"scored": scored, "kept": kept}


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


def own_transforms(plan: Plan) -> dict[str, OwnTransform]:
    """Time each code whose transform the measured times leave out on a real image, and what its
    transforms will cost the run: a code of one's own, or a built-in one that learns from the
    images (``LearnedCode``), under test or a reference.

    The measured times of ``Plan.estimate`` are those of the paper's codes; another code may take
    far longer (a learned dictionary: 91 s of an estimated 14 s on ``builtin:camera``).
    Its first representation image the pending parts need and the cache lacks (``pending_squares``)
    is made here, timed, and kept in the cache, so the run reads it back (where none is needed, the
    source's first image is timed and not kept); the others are counted at the same seconds per
    pixel, and the code-cost part's two transforms of the source's first image besides. A code
    whose representation images are not cached (no ``get_params``) computes them again in every
    unit: its one transform is timed, and the estimate says it is not counted. Not timed: a code
    that fails on the image (its first part says so in its one line).

    Parameters
    ----------
    plan : Plan
        What ``prepare`` checked.

    Returns
    -------
    dict of str to OwnTransform
        Each such code with pending parts that was timed.
    """
    source, cache, timed = load_source(plan.settings["images"]), Cache(), {}
    for code in plan.codes:
        parts = [part for part in plan.pending() if part.code == code]
        if not parts:
            continue
        rep = get_representation(code, random_state=plan.settings["seed"])
        if representation_origin(code).kind == "built-in" and not isinstance(rep, LearnedCode):
            continue
        cached = is_cached(rep, cache)
        squares = pending_squares(parts, rep, source, cache) if cached else []
        coding = 2 * source.images[0].usable_side ** 2 * sum(part.name == "code-cost" for part in parts)
        if cached and not squares and not coding:
            continue
        index, square, dtype = (squares or [(0, source.images[0].usable_side, np.float64)])[0]
        image = source.images[index]
        started = time.perf_counter()
        try:
            representation_image(image, rep, dtype=dtype, cache=cache if squares else None, square=square)
        except PluginError:
            continue
        took = time.perf_counter() - started
        pixels = sum(side**2 for _, side, _ in squares[1:]) + coding
        timed[code] = OwnTransform(took * pixels / square**2 if cached else took, image.name, cached)
    return timed


def pending_squares(
    parts: list[Part], rep: Representation, source: ImageSource, cache: Cache
) -> list[tuple[int, int, type]]:
    """The representation images of ``rep`` the parts' units build that the cache does not hold yet.

    Each part's ``needs`` names the cache files its units build (``design_needs``), a drawn image's
    by its recipe; a drawn image whose pixels are not at hand yet is counted as not cached.

    Parameters
    ----------
    parts : list of Part
        Pending parts of the code.
    rep : Representation
        The code, with ``get_params``.
    source : ImageSource
        The scorecard's images.
    cache : Cache
        The cache the parts build in.

    Returns
    -------
    list of tuple
        ``(image index, square, dtype)``, image by image, the largest square first.
    """
    wanted = {path for part in parts for path in part.needs.disk}
    found = []
    for index, image in enumerate(source.images):
        for square in reversed(coded_squares(image, rep)):
            shape = (rep.scale * square,) * 2
            for dtype in (np.float64, np.float32):
                if cache.array_path(cache_parts(image, rep, estimate=True), shape, dtype) not in wanted:
                    continue
                if image.drawing_bytes == 0 and cache.array_path(cache_parts(image, rep), shape, dtype).exists():
                    continue
                found.append((index, square, dtype))
    return found
