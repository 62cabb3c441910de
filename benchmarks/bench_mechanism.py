"""Speed of the mechanism experiment's codes, each against a baseline measured in the same run.

    PYTHONPATH=src python benchmarks/bench_mechanism.py                  # all
    PYTHONPATH=src python benchmarks/bench_mechanism.py --only omp --side 1200

``omp``: the omp-x4 code of a side x side dead-leaves image (2844: 56169 code patches) against
the minimum-norm sparse-x4 code of the same image; the target: within 3x, or the floor explained.
The floor, in flops per 12 x 12 code patch (p = 144 pixels, K = 576 atoms, k = 36):
the minimum-norm code is one GEMM row, ``2 p K`` = 0.17 Mflop. OMP with the Gram matrix
precomputed needs the same correlations ``D x`` (``2 p K``), then per step j = 1..k an argmax
over K, a correlation update ``G[:, S] gamma`` (``2 K j``) and Cholesky and triangular solves
(about ``3 j^2``): 1.0 Mflop in all, 6x the minimum-norm code before any overhead, and in
level-2 products (matrix-vector, memory-bound) rather than one level-3 GEMM. So 3x is out of
reach for any OMP. scikit-learn's ``orthogonal_mp_gram`` adds a per-patch Python loop: per patch
a copy of the 576 x 576 Gram matrix (2.7 MB) and per step about six BLAS/LAPACK calls from
Python; the output prints the measured ms per patch beside the flop floor, so the share of the
time that is scikit-learn's per-patch loop rather than arithmetic can be read off each run.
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

import numpy as np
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
    k, atoms, pixels = OMPCode(4).nonzeros, 576, 144
    floor = omp_flops(k, atoms, pixels) / (2 * pixels * atoms)
    print(
        f"omp / min-norm: {omp / base:.1f}x wall, {omp_cpu / base_cpu:.1f}x CPU (target 3x); flop floor "
        f"{omp_flops(k, atoms, pixels) / 1e6:.2f} Mflop per patch against {2 * pixels * atoms / 1e6:.2f} "
        f"({floor:.1f}x); scikit-learn's per-patch OMP: {1e3 * omp_cpu / patches:.2f} ms CPU per patch",
        flush=True,
    )


def omp_flops(k: int, atoms: int, pixels: int) -> int:
    """Flops of Gram-precomputed OMP for one patch: correlations, then per step an argmax, the
    correlation update and the Cholesky and triangular solves."""
    j = np.arange(1, k + 1)
    return int(2 * pixels * atoms + (atoms + 2 * atoms * j + 3 * j**2).sum())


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
