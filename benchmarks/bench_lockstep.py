"""Lockstep LSQR against the same problems one after another, in the same run: time per LSQR
iteration of each problem (figures are ratios lockstep / one after another) and how far the
iterates drift apart (the products' sums are in another order).

The problems are ``table1-images``' x64 trials: the paper's count 19683 and the next, 21675, on
each of ``--images`` dead-leaves sources; in lockstep the two counts of a source share the
operator of 21675 states and every operator shares the code's spectrum. Each problem runs a fixed
number of iterations (``tol = 0``), so that both sides do the same steps. Target: lockstep at most
0.6 of the time one after another (the 60-minute target of ``table1-images`` needs about that).
Run: ``python benchmarks/bench_lockstep.py [--name sparse-x64] [--counts 19683,21675] [--images 2] [--iterations K]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from natural_control.experiments.shared.storage import rows_among
from natural_control.infra.limits import blas_threads_now
from natural_control.learning.lsqr import lsqr, lsqr_many
from natural_control.representations import design_operator

TARGET = 0.6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", default="sparse-x64")
    parser.add_argument("--counts", default="19683,21675")
    parser.add_argument("--images", type=int, default=2, help="dead-leaves:2844:SEED sources, seeds 0, 1, ...")
    parser.add_argument("--iterations", type=int, default=40)
    args = parser.parse_args()
    counts = sorted(int(n) for n in args.counts.split(","))
    sources = [f"dead-leaves:2844:{seed}" for seed in range(args.images)]
    print(f"{args.name} at {counts} on {', '.join(sources)}; BLAS threads {blas_threads_now()}; "
          f"{args.iterations} LSQR iterations per problem")  # fmt: skip
    rng = np.random.default_rng(0)
    problems, alone = [], []
    for source in sources:
        base = design_operator(source, args.name, counts[-1], patch=19, operator="structured")
        for n in counts:
            index = None if n == counts[-1] else rows_among(source, n, counts[-1], 19)
            b = rng.standard_normal(n)
            problems.append((base, index, b, None))
            alone.append((design_operator(source, args.name, n, patch=19, operator="structured"), b))
    seconds = {"alone": np.inf, "lockstep": np.inf}
    for _ in range(2):  # alternated: drift hits both
        started = time.perf_counter()
        singles = [lsqr(A, b, tol=0, maxit=args.iterations) for A, b in alone]
        seconds["alone"] = min(seconds["alone"], time.perf_counter() - started)
        started = time.perf_counter()
        together = lsqr_many(problems, tol=0, maxit=args.iterations)
        seconds["lockstep"] = min(seconds["lockstep"], time.perf_counter() - started)
    drift = max(np.linalg.norm(a.x - b.x) / np.linalg.norm(b.x) for a, b in zip(together, singles))
    per = {key: 1e3 * value / (len(problems) * args.iterations) for key, value in seconds.items()}
    ratio = seconds["lockstep"] / seconds["alone"]
    ok = ratio <= TARGET
    print(
        f"{len(problems)} problems: one after another {per['alone']:.1f} ms per problem-iteration, in lockstep "
        f"{per['lockstep']:.1f}; ratio {ratio:.2f} (target <= {TARGET}); iterates apart by {drift:.1e} relative"
        f"{'' if ok else '  FAILED'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
