"""Paper-scale fitted value iteration: `all-initial-states --scale paper` on a synthetic image.

21675 states, N = 200, sparse-x64 (23104 features), direct solver, float32 design matrix.
Targets: under 10 minutes on the 2-core machine, under 16 GB peak memory. The published
MATLAB code takes about 33 GPU-hours for this run. The command runs in a child process so
that its wall time and peak resident memory are measured alone; the representation cache
is a fresh temporary folder unless NATURAL_CONTROL_CACHE is set (then a warm cache is used).

Run: python benchmarks/bench_fvi_paper.py [--images dead-leaves:2844] [--radius 42]
"""

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--images", default="dead-leaves:2844")
parser.add_argument("--radius", default="42")
args = parser.parse_args()

with tempfile.TemporaryDirectory() as scratch:
    env = {**os.environ}
    env.setdefault("NATURAL_CONTROL_CACHE", os.path.join(scratch, "cache"))
    command = [sys.executable, "-m", "natural_control.cli", "run", "all-initial-states", "--scale", "paper",
               "--images", args.images, "--radius", args.radius, "--out", os.path.join(scratch, "out")]
    started = time.perf_counter()
    result = subprocess.run(command, env=env)
    seconds = time.perf_counter() - started
    peak_gb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20  # kB -> GB
    if result.returncode:
        sys.exit(result.returncode)
    print(f"all-initial-states --scale paper --images {args.images} --radius {args.radius}")
    print(f"wall time {seconds:.1f} s ({seconds / 600:.2f} of the 10-minute target); "
          f"peak memory {peak_gb:.2f} GB ({peak_gb / 16:.2f} of the 16 GB target)")
    print(f"speed-up over the published 33 GPU-hours: {33 * 3600 / seconds:.0f}x")
