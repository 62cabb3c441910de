"""The structured design operator's products split over threads against one thread, in the same
run: LSQR time per iteration (figures are ratios one thread / all threads) and whether the
iterates are the same bytes.

The operator is built once, with the BLAS threads this process has (every CPU it may use);
``workers`` is then set to 1 for the baseline (LSQR holds BLAS to one thread in both). Target:
at least 1.3 x faster on two cores (the parts stream the spectra and the tiles' inputs from
memory, so two cores do not double the speed). Run:
``python benchmarks/bench_structured_threads.py [--source dead-leaves:2844] [--cases sparse-x64:42,sparse-x16:20] [--iterations K]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from natural_control.infra.limits import blas_threads_now
from natural_control.learning.lsqr import lsqr
from natural_control.model.task import n_states_for_radius
from natural_control.representations import design_operator

TARGET = 1.3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", default="dead-leaves:2844")
    parser.add_argument("--cases", default="sparse-x64:42,sparse-x16:20")
    parser.add_argument("--iterations", type=int, default=60)
    args = parser.parse_args()
    print(f"source {args.source}; BLAS threads {blas_threads_now()}; {args.iterations} LSQR iterations a timing")
    failed = False
    for case in args.cases.split(","):
        name, radius = case.split(":")
        n = n_states_for_radius(int(radius))
        operator = design_operator(args.source, name, n, patch=19, operator="structured")
        b = np.random.default_rng(0).standard_normal(n)
        seconds, iterates = {}, {}
        for workers in (1, operator.workers, 1, operator.workers):  # alternated: drift hits both
            operator.workers = workers
            started = time.perf_counter()
            result = lsqr(operator, b, tol=0, maxit=args.iterations)
            elapsed = (time.perf_counter() - started) / args.iterations
            seconds[workers] = min(seconds.get(workers, np.inf), elapsed)
            iterates[workers] = result.x.tobytes()
        threads = max(seconds)
        ratio = seconds[1] / seconds[threads]
        same = iterates[1] == iterates[threads]
        ok = same and (threads == 1 or ratio >= TARGET)
        failed |= not ok
        print(
            f"{name} R={radius} ({n} states): one thread {1e3 * seconds[1]:.1f} ms/iteration, {threads} threads "
            f"{1e3 * seconds[threads]:.1f} ms/iteration; ratio {ratio:.2f} (target >= {TARGET}); same bytes: {same}"
            f"{'' if ok else '  FAILED'}"
        )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
