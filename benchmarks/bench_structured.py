"""Structured design operator against the dense design matrix: LSQR time per iteration,
peak memory and build time, measured in the same run (figures are ratios dense / structured).

Targets at x64, R = 42: at least 2.5 x faster per iteration and at most 1/8 of the memory.
``auto`` must pick the faster of the two. Run:
``PYTHONPATH=src python benchmarks/bench_structured.py [--source dead-leaves:2844]
[--cases sparse-x64:20,sparse-x64:42] [--iterations K]``. The dense build writes the
representation image to a temporary cache (removed afterwards); the structured one builds none.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

from natural_control.infra.cache import Cache
from natural_control.learning.lsqr import LsqrFlag, lsqr
from natural_control.model.task import n_states_for_radius
from natural_control.representations import design_operator

TARGET_SPEED = 2.5
TARGET_MEMORY = 1 / 8


def traced(fn: Callable[[], object]) -> tuple[object, float, int]:
    """``fn()``, its wall time and the peak bytes NumPy and Python allocated meanwhile."""
    tracemalloc.start()
    start = time.perf_counter()
    result = fn()
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return result, seconds, peak


def best_per_iteration(operators: list, b: np.ndarray, iterations: int, repeats: int) -> list[float]:
    """Best LSQR seconds per iteration of each operator (tol 0: exactly ``iterations``); the
    operators take turns within a round, so load from other processes hits them alike."""
    best = [float("inf")] * len(operators)
    for _ in range(repeats):
        for i, A in enumerate(operators):
            start = time.perf_counter()
            result = lsqr(A, b, tol=0, maxit=iterations)
            best[i] = min(best[i], (time.perf_counter() - start) / iterations)
            assert result.flag == LsqrFlag.MAXIT, result
    return best


def bench(source: str, representation: str, radius: int, iterations: int, repeats: int, cache: Cache) -> None:
    n = n_states_for_radius(radius)
    b = np.random.default_rng(0).standard_normal(n)

    def built(kind: str) -> tuple[object, float]:
        """The operator, its build time; then two LSQR iterations, so the peak includes a run."""
        start = time.perf_counter()
        A = design_operator(source, representation, n, operator=kind, cache=cache)
        seconds = time.perf_counter() - start
        lsqr(A, b, tol=0, maxit=2)
        return A, seconds

    (structured, s_build), _, s_mem = traced(lambda: built("structured"))
    (dense, d_build), _, d_mem = traced(lambda: built("dense"))
    auto = "dense" if isinstance(design_operator(source, representation, n, cache=cache), np.ndarray) else "structured"
    d_time, s_time = best_per_iteration([dense, structured], b, iterations, repeats)
    faster = "structured" if s_time < d_time else "dense"
    print(f"{representation} R={radius} ({n} x {dense.shape[1]}), K = {iterations}:")
    print(
        f"  per iteration: dense {d_time * 1e3:8.1f} ms  structured {s_time * 1e3:8.1f} ms"
        f"  speed-up {d_time / s_time:5.2f} x (target >= {TARGET_SPEED})"
    )
    print(
        f"  peak memory:   dense {d_mem / 2**20:8.0f} MiB structured {s_mem / 2**20:8.0f} MiB"
        f"  ratio {s_mem / d_mem:5.3f} (target <= {TARGET_MEMORY:.3f})"
    )
    print(
        f"  build:         dense {d_build:8.1f} s   structured {s_build:8.1f} s"
        f"  (model cost ratio structured/dense {structured.cost() / structured.dense_cost():.3f})"
    )
    print(f"  auto picks {auto}; measured faster: {faster} ({'ok' if auto == faster else 'WRONG'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default="dead-leaves:2844")
    parser.add_argument("--cases", default="sparse-x64:20,sparse-x64:42", help="comma-separated REPRESENTATION:RADIUS")
    parser.add_argument("--iterations", type=int, default=10, help="LSQR iterations timed per run")
    parser.add_argument("--repeats", type=int, default=3, help="timings kept: the best of these")
    args = parser.parse_args()
    root = tempfile.mkdtemp(prefix="bench-structured-cache-")
    try:
        for case in args.cases.split(","):
            name, radius = case.split(":")
            bench(args.source, name, int(radius), args.iterations, args.repeats, Cache(root))
    finally:
        shutil.rmtree(root)


if __name__ == "__main__":
    main()
