"""`natural-control reproduce --scale quick` from a cold cache: target under 10 minutes.

Run: python benchmarks/bench_reproduce_quick.py
"""

import os
import sys
import tempfile
import time

from child import run_child

with tempfile.TemporaryDirectory() as scratch:
    env = {**os.environ, "NATURAL_CONTROL_CACHE": os.path.join(scratch, "cache")}
    command = [
        sys.executable,
        "-m",
        "natural_control.cli",
        "reproduce",
        "--scale",
        "quick",
        "--no-progress",
        "--out",
        os.path.join(scratch, "out"),
    ]
    started = time.perf_counter()
    run_child(command, env=env)
    seconds = time.perf_counter() - started
    print(f"reproduce --scale quick (cold cache): {seconds:.1f} s = {seconds / 600:.2f} of the 10-minute target")
