"""One paper-scale scorecard to the end, on a fresh venv with a cold cache: its wall and CPU time
and peak memory, each as a ratio to the estimate the scorecard printed before it ran.

    python benchmarks/bench_scorecard_paper.py [--python PY] [--representation NAME] [--references A,B] [--write-measured]

A fresh venv is made in a temporary folder and the checkout installed into it with pip (unless
``--python`` names an interpreter that has natural-control installed). The card runs as
``natural-control scorecard --scale paper`` in a child process under GNU time, into a fresh
output folder and cache (``NATURAL_CONTROL_CACHE``). The default card scores the learned PCA
basis ``pca-complete`` beside ``whitened`` (the paper's complete code): a card a user may run in
minutes; the paper's own four references (up to ``sparse-x64``) are estimated at hours.
``--write-measured`` stores the figures, with the machine and the estimate, under ``scorecards``
in ``measured.json``, which ``natural-control experiments`` shows below its table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
from pathlib import Path

from bench_experiments import machine, write_json
from bench_reproduce_paper import fresh_python, timed
from child import Terminated, stop_on_sigterm

from natural_control.engine.catalog import MEASURED, duration
from natural_control.infra.resources import human

UNITS = {"s": 1, "min": 60, "h": 3600, "bytes": 1, "KB": 1e3, "MB": 1e6, "GB": 1e9, "TB": 1e12}
"""The units of ``catalog.duration`` and ``resources.human``, which write the estimate."""


def estimated(printed: str) -> tuple[float, float]:
    """The seconds and memory bytes of the estimate line ``scorecard`` printed."""
    seconds = re.search(r"parts to run \(\d+ up to date\), about ([\d.]+) (s|min|h)\b", printed)
    memory = re.search(r"at most ([\d.]+) (bytes|KB|MB|GB|TB) of memory", printed)
    if not (seconds and memory):
        sys.exit(f"no estimate line in the scorecard's output:\n{printed[-2000:]}")
    return float(seconds[1]) * UNITS[seconds[2]], float(memory[1]) * UNITS[memory[2]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", help="an interpreter with natural-control installed (default: a fresh venv)")
    parser.add_argument("--representation", default="pca-complete", help="the code under test (default pca-complete)")
    parser.add_argument(
        "--references", default="whitened", help="the reference codes, comma-separated (default whitened)"
    )
    parser.add_argument("--write-measured", action="store_true", help=f"store the figures in {MEASURED}")
    args = parser.parse_args()
    stop_on_sigterm()
    try:
        bench(args)
    except Terminated:
        sys.exit("stopped by SIGTERM; the scorecard was stopped too")


def bench(args: argparse.Namespace) -> None:
    """Everything ``main`` does after reading its arguments."""
    with tempfile.TemporaryDirectory(prefix="bench-scorecard-paper-") as scratch:
        scratch = Path(scratch)
        python = args.python or fresh_python(scratch)
        env = {**os.environ, "NATURAL_CONTROL_CACHE": str(scratch / "cache")}
        command = ["scorecard", "--representation", args.representation, "--references", args.references]
        command += ["--scale", "paper", "--no-progress"]
        where = machine()  # before the run: the load it started on
        log = scratch / "scorecard.log"
        figures = timed([python, "-m", "natural_control.cli", *command, "--out", str(scratch / "card")], env, log)
        printed = log.read_text()
        print(printed.strip(), flush=True)
        if figures["status"]:
            sys.exit(figures["status"])
        seconds, memory = estimated(printed)
        print(
            f"\nnatural-control {' '.join(command)}: wall {duration(figures['seconds'])} "
            f"({figures['seconds'] / seconds:.2f} of the estimated {duration(seconds)}), "
            f"{figures['cpu_seconds'] / figures['seconds']:.2f} cores busy, peak {human(figures['peak_rss_bytes'])} "
            f"({figures['peak_rss_bytes'] / memory:.2f} of the estimated {human(memory)})"
        )
        if args.write_measured:
            measured = json.loads(MEASURED.read_text())
            card = {"command": f"natural-control {' '.join(command)}", **figures, "machine": where}
            card |= {"estimated_seconds": seconds, "estimated_memory_bytes": memory}
            del card["status"]
            cards = [c for c in measured.get("scorecards", []) if c["command"] != card["command"]]
            measured["scorecards"] = [*cards, card]
            write_json(MEASURED, measured)
            print(f"wrote the card's figures to {MEASURED}")


if __name__ == "__main__":
    main()
