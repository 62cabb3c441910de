"""The ``scorecard`` sub-command: the scorecard of codes beside the reference codes, one card per folder."""

from __future__ import annotations

import argparse
import sys

from ..infra.resources import without_refusals
from .options import add_cluster_options, add_force_argument, executor_from_args

SCORECARD_HELP = "score codes beside the reference codes: capacity, mechanism, control, cost (CSV, JSON, HTML card)"


def add_scorecard_arguments(parser: argparse.ArgumentParser) -> None:
    """``scorecard``: its options, and one per scorecard setting with its quick and paper values."""
    from ..engine.registry import SCALES
    from ..scorecard.settings import SCHEMA

    parser.description = (
        "The paper's protocol for each code given, with reference codes measured in the same run on the same "
        "images: capacity (largest count stored, Table 1's iterations), the mechanism row (rank and condition), "
        "control (fitted value iteration at Figure 7's settings, partial training, untrained starts) and the "
        "time and peak memory of one transform. Writes scorecard.csv, scorecard.png, scorecard.json and "
        "scorecard.html to --out; each part's own files go to --out/EXPERIMENT/REPRESENTATION/, where a rerun finds "
        "them up to date. A folder holds one card: each code scored into it keeps its row, the references' once."
    )
    parser.add_argument(
        "--representation",
        required=True,
        action="append",
        metavar="NAME",
        help="the code under test: a built-in name, an installed plug-in's name, or module:attribute "
        "('natural-control representations' lists them); give it again to score several; each code scored "
        "into --out keeps its row on the folder's card",
    )
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scale", default="quick", help=f"settings: {' or '.join(SCALES)} (default quick)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    add_cluster_options(parser)
    add_force_argument(parser)
    group = parser.add_argument_group("settings", "override a setting (lists comma-separated)")
    for key, setting in SCHEMA.items():
        group.add_argument(
            f"--{key.replace('_', '-')}", dest=f"set_{key}", metavar="VALUE", help=setting.describe().replace("%", "%%")
        )
    parser.set_defaults(func=scorecard_command)


def scorecard_command(args: argparse.Namespace) -> int:
    """Check everything, say what the run will cost, run it and say where the card is.

    Exit status 0; 2 when a code under test failed on a real image (its one line said so; its other
    parts are skipped, the other codes' cells filled); else 1 when a part failed midway (its cells
    are empty, the others filled).
    """
    from ..scorecard.plan import own_transforms, prepare
    from ..scorecard.run import run_plan

    overrides = {key[4:]: value for key, value in vars(args).items() if key.startswith("set_") and value is not None}
    with without_refusals(args.force), executor_from_args(args) as executor:
        announce = (lambda text: print(text, flush=True)) if args.scale == "paper" else None  # minutes of checks
        plan = prepare(args.representation, args.out, args.scale, overrides, announce)
        for part in (part for parts in plan.parts.values() for part in parts):
            executor.check(part.experiment, part.settings, part.needs.memory)
        plan.transforms = own_transforms(plan)  # after the checks: it codes a real image
        for note in plan.notes:
            print(f"note: {note}")
        print(plan.estimate(), flush=True)
        manifest = run_plan(plan, progress=not args.no_progress, executor=executor)
    print(
        f"scorecard: wrote {', '.join(manifest['files'])} and scorecard.json to {plan.out} "
        f"({manifest['seconds']:.1f} s); the card is {plan.out / 'scorecard.html'}"
    )
    broken = manifest["broken"]  # a code that failed on a real image: bad input, said in its one line
    said = {f"{code} {name}" for code, name in broken.items()}
    others = [part for part in manifest["failed"] if part not in said]
    if others:
        print(
            f"natural-control: scorecard: {len(others)} part(s) failed, their cells left empty: {', '.join(others)}",
            file=sys.stderr,
        )
    return 2 if broken else 1 if others else 0
