"""The sub-commands that describe: ``experiments``, ``representations`` and ``info``."""

from __future__ import annotations

import argparse


def add_experiments_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``experiments`` arguments: ``--markdown`` for the README's table."""
    parser.description = (
        "One row per experiment: its paper figure, what it measures, and its time, peak memory and disk "
        "at quick scale (measured by benchmarks/bench_experiments.py) and at paper scale (~ estimates); "
        "then the scorecards measured at paper scale and what quick scale leaves out."
    )
    parser.add_argument("--markdown", action="store_true", help="print Markdown (the README's table)")
    parser.set_defaults(func=experiments_command)


def experiments_command(args: argparse.Namespace) -> int:
    """Print the machine that measured the experiments, their table, and what quick scale leaves out of each."""
    from ..engine.catalog import leaves_out, summary
    from ..engine.registry import EXPERIMENTS

    print(summary(markdown=args.markdown))
    print("\nWhat quick leaves out:\n")
    for name, experiment in EXPERIMENTS.items():
        print(f"- {name}: {leaves_out(experiment) or 'nothing (quick is paper scale)'}")
    return 0


def add_info_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``info`` arguments: ``--json``, and ``--out``, the folder whose free disk to show."""
    parser.description = (
        "What a bug report needs: versions of the package, its dependencies and extras, the BLAS library "
        "and its threads, the CPUs and memory this process may use and what limits them, free disk, the cache."
    )
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--out", default=".", help="the output folder whose free disk to show (default: here)")
    parser.set_defaults(func=info_command)


def info_command(args: argparse.Namespace) -> int:
    """Print what a bug report needs (``infra.info.collect``), as text or JSON."""
    import json

    from ..infra.info import collect, format_text

    facts = collect(args.out)
    print(json.dumps(facts, indent=2) if args.json else format_text(facts))
    return 0


REPRESENTATIONS_HELP = "list every representation it can use: built-in, installed plug-ins and your own"


def add_representations_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``representations`` arguments: codes of your own to describe too (``MODULE:ATTRIBUTE``) and ``--json``."""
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
    """Print one row per representation it can use, as a table or JSON, then the plug-ins it cannot use and why."""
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
