"""The direct solver's Gram product at the paper's order, 21675, with threaded BLAS.

OpenBLAS's threaded ``dsyrk`` (and ``dpotrf``, which calls it) segfaults at orders above about
20000, so this runs in a child process: a crash fails the test with the signal's name instead
of killing the test session.  About 4 GB of memory. The blocked Cholesky factor keeps every
``dpotrf`` within a tile (``test_lsqr``, with tiny tiles); at the paper's order, n^3/3 flops,
it runs in ``benchmarks/bench_gram.py``.
"""

import signal
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent(
    """
    import faulthandler
    import numpy as np
    from natural_control.learning import tiled

    faulthandler.enable()
    n, m = 21675, 193  # whole-matrix threaded dsyrk survives 64 columns here but not 193
    A = np.random.default_rng(0).standard_normal((n, m), dtype=np.float32)
    S = tiled.gram(A)
    rows = [0, 1, 9999, 20000, n - 1]
    A64 = A.astype(np.float64)
    for i in rows:
        for j in rows:
            if i <= j:
                assert abs(S[i, j] - A64[i] @ A64[j]) <= 1e-12 * m, (i, j)
    print("ok")
    """
)


@pytest.mark.long
def test_gram_at_order_21675_float32():
    result = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=900)
    if result.returncode < 0:
        raise AssertionError(
            f"the child was killed by {signal.Signals(-result.returncode).name}:\n{result.stderr[-3000:]}"
        )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.startswith("ok")
