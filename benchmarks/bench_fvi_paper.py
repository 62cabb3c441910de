"""Paper-scale fitted value iteration: `all-initial-states --scale paper` on a synthetic image.

21675 states, N = 200, sparse-x64 (23104 features), direct solver, float32 design matrix.
Targets: under 10 minutes on the 2-core machine, under 16 GB peak memory. The published
MATLAB code takes about 33 GPU-hours for this run. The command runs in a child process so
that its wall time and peak resident memory are measured alone; the representation cache
is a fresh temporary folder unless NATURAL_CONTROL_CACHE is set (then a warm cache is used).

It also prints how many feasible starts the fitted policy serves optimally (relative 1e-6).

Run: python benchmarks/bench_fvi_paper.py [--images dead-leaves:2844] [--radius 42] [--out DIR]
"""

import argparse
import csv
import os
import resource
import sys
import tempfile
import time

from child import run_child

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--images", default="dead-leaves:2844")
parser.add_argument("--radius", default="42")
parser.add_argument("--out", help="keep the experiment's files here (default: a temporary folder)")
args = parser.parse_args()

with tempfile.TemporaryDirectory() as scratch:
    out = args.out or os.path.join(scratch, "out")
    for suffix in (".json", ".csv", ".png"):  # a finished run with the same settings would be skipped
        if os.path.exists(os.path.join(out, "all-initial-states" + suffix)):
            os.remove(os.path.join(out, "all-initial-states" + suffix))
    env = {**os.environ}
    env.setdefault("NATURAL_CONTROL_CACHE", os.path.join(scratch, "cache"))
    command = [
        sys.executable,
        "-m",
        "natural_control.cli",
        "run",
        "all-initial-states",
        "--scale",
        "paper",
        "--images",
        args.images,
        "--radius",
        args.radius,
        "--out",
        out,
    ]
    started = time.perf_counter()
    run_child(command, env=env)
    seconds = time.perf_counter() - started
    peak_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20  # kB -> GB
    print(f"all-initial-states --scale paper --images {args.images} --radius {args.radius}")
    print(
        f"wall time {seconds:.1f} s ({seconds / 600:.2f} of the 10-minute target); "
        f"peak memory {peak_gb:.2f} GB ({peak_gb / 16:.2f} of the 16 GB target)"
    )
    print(f"speed-up over the published 33 GPU-hours: {33 * 3600 / seconds:.0f}x")
    with open(os.path.join(out, "all-initial-states.csv")) as file:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(file)]
    feasible = [r for r in rows if r["optimal"] < 1e6]
    optimal = sum(abs(r["fitted"] - r["optimal"]) <= 1e-6 * r["optimal"] for r in feasible)
    suboptimal_greedy = sum(abs(r["greedy"] - r["optimal"]) > 1e-9 * r["optimal"] for r in feasible)
    print(
        f"fitted policy optimal from {optimal} of {len(feasible)} feasible starts; "
        f"greedy suboptimal from {suboptimal_greedy}"
    )
