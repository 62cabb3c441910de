"""Time LSQR iterations against the bare products they need, and the direct solver.

One LSQR iteration should cost at most 1.15 x (one ``A @ x`` + one ``A.T @ y``) on the same
matrix.  Run: ``PYTHONPATH=src python benchmarks/bench_lsqr.py [--iterations K]``; on a
shared machine ``OPENBLAS_NUM_THREADS=1`` gives steadier figures.  K LSQR iterations make
K + 1 products with ``A.T`` (the first builds ``v_1``), which the ratio includes.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from natural_control.learning.least_squares import DirectSolver
from natural_control.learning.lsqr import LsqrFlag, lsqr

TARGET_RATIO = 1.15


def random_matrix(rng: np.random.Generator, shape: tuple[int, int], dtype: type) -> np.ndarray:
    """Positive, correlated columns (like image features) plus noise, so LSQR converges
    slowly and runs the full K iterations at tol = 0."""
    n, m = shape
    A = np.abs(rng.standard_normal((n, 32)) @ rng.standard_normal((32, m))) + rng.random((n, m))
    return A.astype(dtype)


def best_of(repeats: int, *fns: Callable[[], object]) -> list[float]:
    """Smallest wall time of each function over ``repeats`` rounds; the functions take turns
    within a round so that load from other processes hits them alike."""
    best = [float("inf")] * len(fns)
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - start)
    return best


def bench_lsqr(A: np.ndarray, b: np.ndarray, iterations: int, repeats: int) -> None:
    x = np.ones(A.shape[1], dtype=A.dtype)
    y = np.ones(A.shape[0], dtype=A.dtype)

    def products() -> None:
        for _ in range(iterations):
            A @ x
            A.T @ y

    result = lsqr(A, b, tol=0, maxit=iterations)
    assert result.flag == LsqrFlag.MAXIT and result.iterations == iterations, result
    run, bare = best_of(repeats, lambda: lsqr(A, b, tol=0, maxit=iterations), products)
    per_iteration, baseline = run / iterations, bare / iterations
    ratio = per_iteration / baseline
    verdict = "ok" if ratio <= TARGET_RATIO else "OVER TARGET"
    print(
        f"  LSQR {per_iteration * 1e3:8.3f} ms/iteration   A@x + A.T@y {baseline * 1e3:8.3f} ms"
        f"   ratio {ratio:5.3f} (target <= {TARGET_RATIO}: {verdict})"
    )


def bench_direct(A: np.ndarray, b: np.ndarray, repeats: int) -> None:
    start = time.perf_counter()
    solver = DirectSolver(A)
    factorise = time.perf_counter() - start
    solve, predict = best_of(repeats, lambda: solver.solve(b), lambda: solver.train_predictions(b))
    print(
        f"  direct: factorise {factorise:7.3f} s (rank {solver.rank})   solve {solve * 1e3:8.3f} ms"
        f"   training predictions {predict * 1e3:8.3f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=50, help="LSQR iterations K timed")
    parser.add_argument("--repeats", type=int, default=5, help="timings kept: the best of these")
    parser.add_argument("--shapes", default="6000x1444,1444x6000", help="comma-separated NxM")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    for spec in args.shapes.split(","):
        shape = tuple(int(s) for s in spec.split("x"))
        for dtype in (np.float64, np.float32):
            A = random_matrix(rng, shape, dtype)
            b = rng.standard_normal(shape[0])
            print(f"{shape[0]} x {shape[1]} {np.dtype(dtype).name}, K = {args.iterations}:")
            bench_lsqr(A, b, args.iterations, args.repeats)
            bench_direct(A, b, args.repeats)


if __name__ == "__main__":
    main()
