"""The ``natural-control`` command line."""

from __future__ import annotations

import argparse
import faulthandler
import os
import re
import signal
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np

from .. import __version__
from ..infra.errors import ECHO_LIMIT, InputError, echo
from ..infra.files import writable_path
from ..infra.limits import cpu_budget, limit_blas_threads
from ..infra.resources import CSV_ROW_BYTES, ROW_BYTES, Needs, forced, value_tables
from ..model.solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ..model.task import BOUNDARIES, TrackingTask, radius_for_states
from ..reporting.claims import kind_counts
from ..reporting.results import state_columns, write_columns, write_manifest
from .benchmark import BENCHMARK_HELP, add_benchmark_arguments
from .images import IMAGES_HELP, REPRESENT_HELP, add_force_argument, add_images_arguments, add_represent_arguments


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2, and which takes
    no abbreviation of an option (``--rad`` is not ``--radius``: a later option could make it mean another)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})

    def error(self, message: str) -> None:  # type: ignore[override]
        message = re.sub(
            rf"'([^']{{{ECHO_LIMIT - 1},}})'", lambda m: echo(m.group(1)), message
        )  # argparse echoes values whole
        raise InputError(f"{message} (see '{self.prog} --help').")


def add_values_arguments(parser: Parser) -> None:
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
    radius = args.radius if args.radius is not None else radius_for_states(args.states)
    task = TrackingTask(radius, args.p, args.boundary)
    validate_horizon(args.horizon)
    out = writable_path(args.out)
    manifest = writable_path(out.with_suffix(".json"))
    n = task.n_states
    with forced(args.force):
        Needs(value_tables(n, args.horizon, 2) + n * ROW_BYTES, {out.parent: n * CSV_ROW_BYTES}).check(
            f"values on {echo(n)} states over {args.horizon} periods"
        )
    with forced():  # checked above, as a whole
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


def add_cluster_options(parser: Parser) -> None:
    """``--processes``, ``--workers``, ``--scheduler`` and ``--threads-per-worker`` on a sub-command."""
    from ..engine.executors.cluster import INSTALL_HINT
    from ..engine.executors.pool import POOL_MIN_SECONDS

    group = parser.add_argument_group(
        "parallel",
        "where the units run; default: as many at once on local worker processes as the CPUs this process may use "
        f"(affinity, cgroup quota: {cpu_budget().amount} here) and its memory allow, or in this process for a run "
        f"expected to take under {POOL_MIN_SECONDS:.0f} s",
    )
    where = group.add_mutually_exclusive_group()
    where.add_argument(
        "--processes",
        type=int,
        metavar="N",
        help="at most N units at once on local worker processes; 1: one after another in this process",
    )
    where.add_argument(
        "--workers",
        type=int,
        nargs="?",
        const=cpu_budget().amount,
        metavar="N",
        help=f"start a local Dask cluster ({INSTALL_HINT}) of N worker processes, each with 1/N of the memory this "
        "process may use; --workers alone: one per CPU this process may run on (%(const)s here)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"use the running Dask cluster ({INSTALL_HINT}) whose scheduler is at ADDRESS (e.g. tcp://host:8786)",
    )
    group.add_argument(
        "--threads-per-worker",
        type=int,
        metavar="T",
        help="BLAS threads per worker (default: the CPUs shared among local workers, 1 with --workers; "
        "the worker's own with --scheduler)",
    )


def executor_from_args(args: argparse.Namespace):
    """The executor the parallel options ask for."""
    from ..engine.executors import make_executor

    return make_executor(
        getattr(args, "workers", None),
        getattr(args, "scheduler", None),
        getattr(args, "threads_per_worker", None),
        force=getattr(args, "force", False),
        processes=getattr(args, "processes", None),
    )


def add_run_arguments(parser: Parser, name: str | None = None) -> None:
    """The ``run`` arguments; for a known experiment ``name`` its settings, each with its help and
    its quick and paper values from the experiment's schema (only that experiment is imported)."""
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
    from ..engine.registry import get_experiment
    from ..engine.runner import run_experiment

    experiment = get_experiment(args.name)
    overrides = {k[4:]: v for k, v in vars(args).items() if k.startswith("set_") and v is not None}
    with forced(args.force), executor_from_args(args) as executor:
        manifest = run_experiment(
            experiment, args.out, args.scale, overrides, progress=not args.no_progress, executor=executor
        )
    report(manifest, args.out)
    return 0


def report(manifest: dict, out: str) -> None:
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


def add_reproduce_arguments(parser: Parser) -> None:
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

    with forced(args.force):
        done = reproduce(
            args.out, args.scale, args.images, lambda: executor_from_args(args), not args.no_progress, told
        )
    print(f"claims: {kind_counts(done.claims)} in {done.index.parent / 'claims.csv'}")
    print(f"index: {done.index}")
    if done.failed:
        print(f"natural-control: {len(done.failed)} experiment(s) failed: {', '.join(done.failed)}", file=sys.stderr)
    return 1 if done.failed else 0


def add_experiments_arguments(parser: Parser) -> None:
    parser.description = (
        "One row per experiment: its paper figure, what it measures, and its time, peak memory and disk "
        "at quick scale (measured by benchmarks/bench_experiments.py) and at paper scale (~ estimates); "
        "then what quick scale leaves out."
    )
    parser.add_argument("--markdown", action="store_true", help="print Markdown (the README's table)")
    parser.set_defaults(func=experiments_command)


def experiments_command(args: argparse.Namespace) -> int:
    from ..engine.catalog import format_table, leaves_out, load_measured, machine_line, rows
    from ..engine.registry import EXPERIMENTS

    measured = load_measured()
    print(f"{machine_line(measured)}\n")
    print(format_table(rows(measured), markdown=args.markdown))
    print("\nWhat quick leaves out:\n")
    for name, experiment in EXPERIMENTS.items():
        print(f"- {name}: {leaves_out(experiment) or 'nothing (quick is paper scale)'}")
    return 0


def add_info_arguments(parser: Parser) -> None:
    parser.description = (
        "What a bug report needs: versions of the package, its dependencies and extras, the BLAS library "
        "and its threads, the CPUs and memory this process may use and what limits them, free disk, the cache."
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--out", default=".", help="the output folder whose free disk to show (default: here)")
    parser.set_defaults(func=info_command)


def info_command(args: argparse.Namespace) -> int:
    import json

    from ..infra.info import collect, format_text

    facts = collect(args.out)
    print(json.dumps(facts, indent=2) if args.json else format_text(facts))
    return 0


REPRESENTATIONS_HELP = "list every representation it can use: built-in, installed plug-ins and your own"


def add_representations_arguments(parser: Parser) -> None:
    from ..representations import GROUP

    parser.description = (
        "One row per representation it can use: its name, where it comes from (built-in, an installed "
        f"distribution's entry point in the group {GROUP}, or an import path), its scale, whether it is linear, "
        "the extractions with a structured operator, and its parameters (get_params()). An installed "
        "plug-in that cannot be used is listed after the table, with the reason."
    )
    parser.add_argument(
        "names", nargs="*", metavar="MODULE:ATTRIBUTE", help="codes of your own to describe too (probed first)"
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=representations_command)


def representations_command(args: argparse.Namespace) -> int:
    import json
    from dataclasses import asdict

    from ..representations import describe_representations

    rows = describe_representations(args.names)
    if args.json:
        print(
            json.dumps(
                [{**row, "origin": asdict(row["origin"]), "from": row["origin"].describe()} for row in rows],
                indent=2,
                default=str,
            )
        )
        return 0
    header = ["name", "from", "scale", "linear", "structured", "parameters"]
    table = [
        [
            row["name"],
            row["origin"].describe(),
            str(row["scale"]),
            "yes" if row["linear"] else "no",
            ", ".join(row["structured"]) or "no",
            "no get_params (not cached)"
            if row["params"] is None
            else ", ".join(f"{k}={v!r}" for k, v in row["params"].items()) or "none",
        ]
        for row in rows
        if row["error"] is None
    ]
    widths = [max(len(line[k]) for line in [header, *table]) for k in range(len(header) - 1)]
    for line in [header, *table]:
        print("  ".join([*(cell.ljust(width) for cell, width in zip(line, widths)), line[-1]]))
    broken = [row for row in rows if row["error"] is not None]
    if broken:
        print("\nInstalled but not usable:")
        for row in broken:
            print(f"  {row['name']}: {row['error']}")
    return 0


COMMANDS: dict[str, tuple[str, Callable[[Parser], None]]] = {
    "values": ("exact optimal and greedy values of every state (CSV)", add_values_arguments),
    "run": ("run one experiment of the paper (CSV, PNG, JSON)", add_run_arguments),
    "reproduce": ("run every experiment and write an index page", add_reproduce_arguments),
    "represent": (REPRESENT_HELP, add_represent_arguments),
    "images": (IMAGES_HELP, add_images_arguments),
    "representations": (REPRESENTATIONS_HELP, add_representations_arguments),
    "benchmark": (BENCHMARK_HELP, add_benchmark_arguments),
    "experiments": ("list the experiments: paper figure, time, memory and disk per scale", add_experiments_arguments),
    "info": ("versions, BLAS, usable CPUs and memory, disk and cache, for bug reports", add_info_arguments),
}
"""Sub-command -> (one-line help, function adding its arguments)."""


def build_parser(argv: Sequence[str] | None = None) -> Parser:
    """The command line. Given ``argv``, only the sub-command it names gets its arguments (so
    that a command imports only what it uses) and ``run NAME`` only NAME's settings; without
    ``argv``, every sub-command gets all of its arguments."""
    parser = Parser(prog="natural-control", description=__doc__)
    parser.add_argument("--version", action="version", version=f"natural-control {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    chosen = argv[0] if argv else None
    for command, (summary, add_arguments) in COMMANDS.items():
        if command == "run" and chosen == "run" and len(argv) > 1:
            add_arguments = partial(add_run_arguments, name=argv[1])
        sub = subparsers.add_parser(command, help=summary)
        if argv is None or command == chosen:
            add_arguments(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that it cleans up as after Ctrl-C."""


def terminate(signum: int, frame) -> None:
    raise Terminated


def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, without the source line Python prints under it."""
    print(f"natural-control: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run a sub-command; bad input gives one line on stderr and exit status 2, a
    warning one line; Ctrl-C or SIGTERM clean up, say so and exit 130 or 143."""
    faulthandler.enable(sys.__stderr__)  # a native crash (BLAS, LAPACK) prints the Python stack on fd 2
    previous = signal.signal(signal.SIGTERM, terminate)
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        # an image over Pillow's limit gets check_pixels' one line (what it is, how to read it), not Pillow's warning too
        warnings.filterwarnings(
            "ignore", message=r"Image size \(\d+ pixels\) exceeds limit"
        )  # Pillow's, not imported here
        try:
            return dispatch(argv)
        finally:
            signal.signal(signal.SIGTERM, previous)


def unrecognised(parser: Parser, args: argparse.Namespace, extra: list[str]) -> str:
    """The message for arguments no option takes: for ``run NAME`` and ``benchmark``, the setting they lack."""
    from ..engine.registry import EXPERIMENTS

    option = next((word for word in extra if word.startswith("--")), None)
    if getattr(args, "command", None) == "run" and args.name in EXPERIMENTS and option is not None:
        from ..engine.runner import no_setting

        return no_setting(EXPERIMENTS[args.name], option[2:].split("=")[0])
    if getattr(args, "command", None) == "benchmark" and option is not None:
        from ..experiments.scorecard import no_setting as no_scorecard_setting

        return no_scorecard_setting(option[2:].split("=")[0])
    return f"unrecognized arguments: {' '.join(echo(word) for word in extra)} (see '{parser.prog} --help')."


def dispatch(argv: Sequence[str] | None) -> int:
    """Parse ``argv`` and run its sub-command, turning bad input and interruptions into exit statuses."""
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv)
        args, extra = parser.parse_known_args(argv)
        if extra:
            raise InputError(unrecognised(parser, args, extra))
        with limit_blas_threads():  # the CPUs this process may use (affinity, cgroup quota), unless the user chose
            return args.func(args)
    except InputError as error:
        print(f"natural-control: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        print(
            "natural-control: error: ran out of memory; ask for less (the estimate before the work refuses "
            "such requests unless --force is given).",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:  # the reader went away (natural-control experiments | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's recipe: no error at exit
        return 128 + signal.SIGPIPE
    except KeyboardInterrupt as interrupt:
        terminated = isinstance(interrupt, Terminated)
        print(
            f"natural-control: interrupted{' (SIGTERM)' if terminated else ''}; rerun the same command to continue.",
            file=sys.stderr,
        )
        return 128 + (signal.SIGTERM if terminated else signal.SIGINT)
