"""The ``natural-control`` command line."""

from __future__ import annotations

import argparse
import faulthandler
import sys
import time
from collections.abc import Sequence

import numpy as np

from . import __version__
from .cli_images import add_images_parser, add_represent_parser
from .errors import InputError
from .results import STATE_COLUMNS, state_rows, write_csv, write_manifest, writable_path
from .solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from .task import BOUNDARIES, TrackingTask, radius_for_states




class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{message} (see '{self.prog} --help').")


def add_values_parser(subparsers) -> None:
    parser = subparsers.add_parser("values", help="exact optimal and greedy values of every state (CSV)")
    size = parser.add_mutually_exclusive_group(required=True)
    size.add_argument("--radius", type=int, help="R: positions are {-R..R}^2")
    size.add_argument("--states", type=int, help="number of states n = 3(2R+1)^2, instead of --radius")
    parser.add_argument("--horizon", type=int, required=True, help="number of periods N")
    parser.add_argument("--p", type=float, required=True, help="target chain parameter in [0, 1]")
    parser.add_argument("--boundary", default="reference", help=f"leaving-D rules: {' or '.join(BOUNDARIES)}")
    parser.add_argument("--out", required=True, help="output CSV file (a JSON manifest is written beside it)")
    parser.set_defaults(func=values_command)


def values_command(args: argparse.Namespace) -> int:
    radius = args.radius if args.radius is not None else radius_for_states(args.states)
    task = TrackingTask(radius, args.p, args.boundary)
    validate_horizon(args.horizon)
    out = writable_path(args.out)
    started = time.perf_counter()
    optimal = dynamic_programming(task, args.horizon).values[0]
    greedy = evaluate_policy(task, greedy_controls(task), args.horizon)[0]
    seconds = time.perf_counter() - started
    write_csv(out, state_rows(task, optimal=optimal, greedy=greedy), [*STATE_COLUMNS, "optimal", "greedy"])
    write_manifest(
        out.with_suffix(".json"),
        command="values",
        settings={"radius": radius, "states": task.n_states, "horizon": args.horizon, "p": args.p,
                  "boundary": args.boundary},
        solver_seconds=round(seconds, 4),
        dead_states=int(np.isinf(optimal).sum()),
        files=[out.name],
    )
    print(f"wrote {task.n_states} states to {out} ({seconds:.3f} s solver time)")
    return 0


def add_run_parser(subparsers) -> None:
    from .experiments import EXPERIMENTS
    from .experiments.runner import SCALES

    parser = subparsers.add_parser("run", help="run one experiment of the paper (CSV, PNG, JSON)")
    parser.add_argument("name", help=f"experiment: {', '.join(EXPERIMENTS)}")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scale", default="quick", help=f"settings: {' or '.join(SCALES)} (default quick)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    settings = sorted({key for module in EXPERIMENTS.values() for scale in SCALES for key in module.SETTINGS[scale]})
    overrides = parser.add_argument_group("settings", "override any setting of the experiment, same name everywhere "
                                          "(lists comma-separated; states 'ax,ay,bx,by' separated by ';')")
    for name in settings:
        overrides.add_argument(f"--{name.replace('_', '-')}", dest=f"set_{name}", metavar="VALUE")
    parser.set_defaults(func=run_command)


def run_command(args: argparse.Namespace) -> int:
    from .experiments import get_experiment
    from .experiments.runner import run_experiment

    module = get_experiment(args.name)
    overrides = {k[4:]: v for k, v in vars(args).items() if k.startswith("set_") and v is not None}
    report(run_experiment(module, args.out, args.scale, overrides, progress=not args.no_progress), args.out)
    return 0


def report(manifest: dict, out: str) -> None:
    name = manifest["experiment"]
    if manifest.get("up_to_date"):
        print(f"{name}: up to date in {out} (same settings; delete {name}.json to recompute)")
    else:
        print(f"{name}: wrote {', '.join(manifest['files'])} and {name}.json to {out} ({manifest['seconds']:.1f} s)")


def add_reproduce_parser(subparsers) -> None:
    from .experiments.runner import SCALES

    parser = subparsers.add_parser("reproduce", help="run every experiment and write an index page")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--scale", default="quick", help=f"settings: {' or '.join(SCALES)} (default quick)")
    parser.add_argument("--images", help="image source for every experiment (default: each experiment's own)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    parser.set_defaults(func=reproduce_command)


def reproduce_command(args: argparse.Namespace) -> int:
    from .experiments import EXPERIMENTS
    from .experiments.runner import missing_requirements, resolve_settings, run_experiment
    from .report import write_index

    experiments = {}
    for name, module in EXPERIMENTS.items():
        missing = missing_requirements(module)
        if missing:
            print(f"{name}: skipped, it needs {', '.join(missing)} (pip install 'natural-control[deep]')")
        else:
            experiments[name] = module
    overrides = {name: ({"images": args.images} if args.images and "images" in module.SETTINGS[args.scale] else {})
                 for name, module in experiments.items()}
    for name, module in experiments.items():  # check every setting before the first long run
        resolve_settings(module, args.scale, overrides[name])
    manifests = []
    for name, module in experiments.items():
        manifests.append(run_experiment(module, args.out, args.scale, overrides[name], progress=not args.no_progress))
        report(manifests[-1], args.out)
    index = write_index(args.out, manifests)
    print(f"index: {index}")
    return 0


def build_parser() -> Parser:
    parser = Parser(prog="natural-control", description=__doc__)
    parser.add_argument("--version", action="version", version=f"natural-control {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_values_parser(subparsers)
    add_run_parser(subparsers)
    add_reproduce_parser(subparsers)
    add_represent_parser(subparsers)
    add_images_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run a sub-command; bad input gives one line on stderr and exit status 2."""
    try:
        faulthandler.enable()  # a crash in native code (BLAS, LAPACK) prints the Python stack
    except (AttributeError, OSError, ValueError):  # stderr without a file descriptor (captured by a caller)
        pass
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except InputError as error:
        print(f"natural-control: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("natural-control: interrupted; rerun the same command to continue.", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
