"""The sub-commands that compute and write files: ``values``, ``run`` and ``reproduce``."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..infra.errors import echo
from ..infra.files import writable_path
from ..infra.resources import CSV_ROW_BYTES, ROW_BYTES, Needs, value_tables, without_refusals
from ..model.solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ..model.task import BOUNDARIES, TrackingTask, radius_for_states
from ..reporting.claims import kind_counts
from ..reporting.results import state_columns, write_columns, write_manifest
from .options import add_cluster_options, add_force_argument, executor_from_args


def add_values_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``values`` arguments: the task's size (``--radius`` or ``--states``), horizon, ``p``, boundary and output."""
    size = parser.add_mutually_exclusive_group(required=True)
    size.add_argument("--radius", type=int, help="R: positions are {-R..R}^2")
    size.add_argument("--states", type=int, help="number of states n = 3(2R+1)^2, instead of --radius")
    parser.add_argument("--horizon", type=int, required=True, help="number of periods N")
    parser.add_argument("--p", type=float, required=True, help="target chain parameter in [0, 1]")
    parser.add_argument("--boundary", default="reference", help=f"leaving-D rules: {' or '.join(BOUNDARIES)}")
    parser.add_argument("--out", required=True, help="output CSV file (a JSON manifest is written beside it)")
    add_force_argument(parser)
    parser.set_defaults(func=values_command)


def values_command(args: argparse.Namespace) -> int:
    """Write every state's exact optimal and greedy values (CSV) and a JSON manifest beside them, memory and
    disk checked first.
    """
    radius = args.radius if args.radius is not None else radius_for_states(args.states)
    task = TrackingTask(radius, args.p, args.boundary)
    validate_horizon(args.horizon)
    out = writable_path(args.out)
    manifest = writable_path(out.with_suffix(".json"))
    n = task.n_states
    with without_refusals(args.force):
        Needs(value_tables(n, args.horizon, 2) + n * ROW_BYTES, {out.parent: n * CSV_ROW_BYTES}).check(
            f"values on {echo(n)} states over {args.horizon} periods"
        )
    with without_refusals():  # checked above, as a whole
        started = time.perf_counter()
        optimal = dynamic_programming(task, args.horizon).values[0]
        greedy = evaluate_policy(task, greedy_controls(task), args.horizon)[0]
        seconds = time.perf_counter() - started
    write_columns(out, state_columns(task, optimal=optimal, greedy=greedy))
    write_manifest(
        manifest,
        command="values",
        settings={
            "radius": radius,
            "states": task.n_states,
            "horizon": args.horizon,
            "p": args.p,
            "boundary": args.boundary,
        },
        solver_seconds=round(seconds, 4),
        dead_states=int(np.isinf(optimal).sum()),
        files=[out.name],
    )
    print(f"wrote {task.n_states} states to {out} ({seconds:.3f} s solver time)")
    return 0


def add_run_arguments(parser: argparse.ArgumentParser, name: str | None = None) -> None:
    """The ``run`` arguments; for a known experiment ``name`` its settings, each with its help and
    its quick and paper values from the experiment's schema (only that experiment is imported).
    """
    from ..engine.registry import EXPERIMENTS, SCALES

    experiment = EXPERIMENTS.get(name)
    parser.description = (
        f"{experiment.paper}: {experiment.title}"
        if experiment
        else "Run one experiment; 'run NAME --help' lists its settings."
    )
    parser.add_argument("name", help=f"experiment: {', '.join(EXPERIMENTS)}")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scale", default="quick", help=f"settings: {' or '.join(SCALES)} (default quick)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_cluster_options(parser)
    add_force_argument(parser)
    parser.set_defaults(func=run_command)
    if experiment is None:
        return
    overrides = parser.add_argument_group(
        "settings", "override a setting (lists comma-separated; states 'ax,ay,bx,by' separated by ';')"
    )
    for key, setting in experiment.schema.items():
        overrides.add_argument(
            f"--{key.replace('_', '-')}",
            dest=f"set_{key}",
            metavar="VALUE",
            help=setting.describe().replace("%", "%%"),
        )


def run_command(args: argparse.Namespace) -> int:
    """Run one experiment at its scale with the settings given, on the executor the options choose, and report it."""
    from ..engine.registry import get_experiment
    from ..engine.runner import run_experiment

    experiment = get_experiment(args.name)
    overrides = {k[4:]: v for k, v in vars(args).items() if k.startswith("set_") and v is not None}
    with without_refusals(args.force), executor_from_args(args) as executor:
        manifest = run_experiment(
            experiment, args.out, args.scale, overrides, progress=not args.no_progress, executor=executor
        )
    report(manifest, args.out)
    return 0


def report(manifest: dict, out: str) -> None:
    """Print what a run wrote (or that it was up to date), the claims that did not match, and the verdicts per kind."""
    name = manifest["experiment"]
    if manifest.get("up_to_date"):
        print(f"{name}: up to date in {out} (same settings; delete {name}.json to recompute)")
    else:
        print(f"{name}: wrote {', '.join(manifest['files'])} and {name}.json to {out} ({manifest['seconds']:.1f} s)")
    for claim in manifest.get("claims", []):
        if claim["verdict"] != "match":
            measured = claim["measured"] or "-"
            print(f"  {claim['verdict']}: {claim['claim']} (paper {claim['paper']}, measured {measured})")
    if manifest.get("claims"):
        print(f"  claims: {kind_counts(manifest['claims'])}")


def add_reproduce_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``reproduce`` arguments: output folder, scale, one image source for all, progress, executor, ``--force``."""
    from ..engine.registry import SCALES

    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scale", default="quick", help=f"settings: {' or '.join(SCALES)} (default quick)")
    parser.add_argument("--images", help="image source for every experiment (default: each experiment's own)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    add_cluster_options(parser)
    add_force_argument(parser)
    parser.set_defaults(func=reproduce_command)


def reproduce_command(args: argparse.Namespace) -> int:
    """Every experiment (``engine.reproduce``); exit status 1 if any failed midway."""
    from ..engine.reproduce import reproduce

    def told(manifest: dict) -> None:
        if "skipped" in manifest:
            print(f"{manifest['experiment']}: skipped, {manifest['skipped']}")
        elif "failed" in manifest:
            print(f"natural-control: {manifest['experiment']} failed: {manifest['failed']}", file=sys.stderr)
        else:
            report(manifest, args.out)

    with without_refusals(args.force):
        done = reproduce(
            args.out, args.scale, args.images, lambda: executor_from_args(args), not args.no_progress, told
        )
    print(f"claims: {kind_counts(done.claims)} in {done.index.parent / 'claims.csv'}")
    print(f"index: {done.index}")
    if done.failed:
        print(f"natural-control: {len(done.failed)} experiment(s) failed: {', '.join(done.failed)}", file=sys.stderr)
    return 1 if done.failed else 0
