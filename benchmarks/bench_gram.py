"""The direct solver's Gram product and Cholesky factorisation at the paper's order, 21675.

Compares the package's tiled versions (threaded gemm; every symmetric level-3 call of order
at most 2048) with the whole-matrix ``dsyrk`` and ``dpotrf`` restricted to one BLAS thread,
the only safe way to call those two at this order (threaded OpenBLAS 0.3.30/0.3.31 segfaults
there), in the same run.  Needs about 9 GB.

Run: python benchmarks/bench_gram.py [--order 21675] [--columns 2048]
"""

import argparse
import time

import numpy as np
import scipy.linalg
from scipy.linalg.blas import dsyrk
from threadpoolctl import threadpool_info, threadpool_limits

from natural_control.learning import tiled

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--order", type=int, default=21675)
parser.add_argument("--columns", type=int, default=2048)
args = parser.parse_args()

n, q = args.order, args.columns
A = np.random.default_rng(0).standard_normal((n, q), dtype=np.float32)
threads = max(info["num_threads"] for info in threadpool_info())
print(f"A: {n} x {q} float32; BLAS threads {threads}")


def timed(function):
    started = time.perf_counter()
    value = function()
    return value, time.perf_counter() - started


def one_thread_syrk():
    with threadpool_limits(1):
        return dsyrk(1.0, np.asfortranarray(A, dtype=np.float64))


G, tiled_gram = timed(lambda: tiled.gram(A))
reference, serial_gram = timed(one_thread_syrk)
assert np.allclose(np.triu(G[:500, :500]), np.triu(reference[:500, :500]))
del reference
G[np.diag_indices(n)] += q
(U, info), tiled_cholesky = timed(lambda: tiled.cholesky(G))
assert info == 0
del U


def one_thread_potrf():
    with threadpool_limits(1):
        return scipy.linalg.lapack.dpotrf(G, lower=False, clean=False, overwrite_a=True)


(_, info), serial_cholesky = timed(one_thread_potrf)
assert info == 0
print(
    f"Gram     tiled {tiled_gram:7.1f} s   one-thread dsyrk  {serial_gram:7.1f} s   ratio {serial_gram / tiled_gram:.2f}x"
)
print(
    f"Cholesky tiled {tiled_cholesky:7.1f} s   one-thread dpotrf {serial_cholesky:7.1f} s   "
    f"ratio {serial_cholesky / tiled_cholesky:.2f}x"
)
