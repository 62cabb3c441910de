"""Start-up of the command line, as whole processes, each against a baseline measured in the same run.

    python benchmarks/bench_startup.py [--repeats 9]

``help``: ``natural-control --help`` against ``python -c "import numpy, scipy.sparse"``;
target within 1.5x. ``values``: ``natural-control values --radius 42 --horizon 200 --p 0.4``
against ``benchmarks/values_numpy.py``, a plain NumPy script writing the same CSV (the bytes
are compared, so both do the same work); target 1.0x. Command and baseline alternate, so a
load that comes and goes hits both alike; each time printed is the median of the repeats.
"""

from __future__ import annotations

import argparse
import filecmp
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from child import run_child

HERE = Path(__file__).resolve().parent
VALUES = ("42", "200", "0.4")  # radius, horizon, p: the paper's R=42 sweep


def command_line() -> list[str]:
    """The installed console script beside this Python, else the module."""
    script = Path(sys.executable).with_name("natural-control")
    return [str(script)] if script.exists() else [sys.executable, "-m", "natural_control.cli"]


def seconds(command: list[str]) -> float:
    started = time.perf_counter()
    run_child(command, capture_output=True, text=True)
    return time.perf_counter() - started


def compare(name: str, command: list[str], baseline: list[str], target: float, repeats: int) -> None:
    """Alternate the two processes ``repeats`` times; print the medians, their ratio and the verdict."""
    times: dict[str, list[float]] = {"command": [], "baseline": []}
    for _ in range(repeats):
        times["command"].append(seconds(command))
        times["baseline"].append(seconds(baseline))
    command_s, baseline_s = (statistics.median(times[key]) for key in ("command", "baseline"))
    ratio = command_s / baseline_s
    verdict = "met" if ratio <= target else "NOT met"
    print(f"{name}: {command_s:.3f} s vs baseline {baseline_s:.3f} s: {ratio:.2f}x (target {target}x: {verdict})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="runs of each process (default 9)")
    args = parser.parse_args()
    cli = command_line()
    compare("help", [*cli, "--help"], [sys.executable, "-c", "import numpy, scipy.sparse"], 1.5, args.repeats)
    folder = Path(tempfile.mkdtemp(prefix="bench-startup-"))
    try:
        ours, theirs = folder / "cli.csv", folder / "numpy.csv"
        radius, horizon, p = VALUES
        command = [*cli, "values", "--radius", radius, "--horizon", horizon, "--p", p, "--out", str(ours)]
        baseline = [sys.executable, str(HERE / "values_numpy.py"), radius, horizon, p, str(theirs)]
        compare("values", command, baseline, 1.0, args.repeats)
        if not filecmp.cmp(ours, theirs, shallow=False):
            sys.exit(f"values: the CSV files differ ({ours}, {theirs}); the comparison is not fair.")
        print(f"values: the two CSV files are byte for byte the same ({ours.stat().st_size} bytes)")
    finally:
        shutil.rmtree(folder)


if __name__ == "__main__":
    main()
