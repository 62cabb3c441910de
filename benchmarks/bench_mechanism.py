"""Issue 9's speed targets, each with its baseline measured in the same run.

    PYTHONPATH=src python benchmarks/bench_mechanism.py                  # all
    PYTHONPATH=src python benchmarks/bench_mechanism.py --only omp --side 1200

``omp``: the omp-x4 code of a side x side dead-leaves image (2844: 56169 code patches) against
the minimum-norm sparse-x4 code of the same image; target within 3x. scikit-learn's OMP
(``sparse_encode(algorithm="omp")`` with the Gram matrix precomputed) still solves one patch at a
time inside ``orthogonal_mp_gram`` (a Python loop over patches, k Cholesky updates each), while
the minimum-norm code is one matrix product, so the floor is ``patches x per-patch OMP time``;
the line printed gives both, per patch, and the CPU time beside the wall time (a loaded
machine inflates the wall time).
``experiments``: ``mechanism`` and ``generalisation`` at quick scale from a cold cache (target:
under 5 minutes each), with ``partial-training`` at quick scale as the baseline, each in a child
process. ``mechanism`` computes one SVD per design matrix (one per unit).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

from child import run_child


def bench_omp(side: int) -> None:
    from natural_control.images import dead_leaves
    from natural_control.representations import OMPCode, SparseCode

    gray = dead_leaves(side, 0)
    patches = (side // 12) ** 2
    results = {}
    for name, rep in (("sparse-x4 (min-norm)", SparseCode(4)), ("omp-x4 (k=36)", OMPCode(4))):
        getattr(rep, "_solver", rep.dictionary)(12)  # dictionary set-up is not timed
        wall, cpu = time.perf_counter(), time.process_time()
        rep.transform_image(gray)
        results[name] = (time.perf_counter() - wall, time.process_time() - cpu)
        print(
            f"{name}: {results[name][0]:.2f} s wall, {results[name][1]:.2f} s CPU, "
            f"{1e6 * results[name][0] / patches:.1f} us per code patch ({patches} patches, side {side})",
            flush=True,
        )
    (base, base_cpu), (omp, omp_cpu) = results.values()
    print(
        f"omp / min-norm: {omp / base:.1f}x wall, {omp_cpu / base_cpu:.1f}x CPU (target 3x; floor: "
        f"{1e3 * omp_cpu / patches:.2f} ms CPU per patch in scikit-learn's per-patch OMP)",
        flush=True,
    )


def bench_experiments() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        env = {**os.environ, "NATURAL_CONTROL_CACHE": os.path.join(scratch, "cache")}
        for name in ("partial-training", "mechanism", "generalisation"):
            command = [
                sys.executable,
                "-m",
                "natural_control.cli",
                "run",
                name,
                "--scale",
                "quick",
                "--no-progress",
                "--out",
                os.path.join(scratch, "out"),
            ]
            wall, cpu = time.perf_counter(), os.times()
            run_child(command, env=env, capture_output=True, text=True)
            after = os.times()
            seconds = time.perf_counter() - wall
            child_cpu = after.children_user + after.children_system - cpu.children_user - cpu.children_system
            target = "baseline" if name == "partial-training" else f"{seconds / 300:.2f} of the 5-minute target"
            print(
                f"{name} --scale quick (cold cache): {seconds:.1f} s wall, {child_cpu:.1f} s CPU ({target}); "
                f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", type=int, default=2844)
    parser.add_argument("--only", choices=("omp", "experiments"))
    a = parser.parse_args()
    if a.only in (None, "omp"):
        bench_omp(a.side)
    if a.only in (None, "experiments"):
        bench_experiments()


if __name__ == "__main__":
    main()
