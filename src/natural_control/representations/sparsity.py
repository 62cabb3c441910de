"""How sparse a code is: the fraction of exact zeros, of near zeros, Hoyer's measure and kurtosis.

Hoyer's measure of a vector ``x`` of ``n`` entries (P. O. Hoyer, JMLR 5, 2004) is
``(sqrt(n) - |x|_1 / |x|_2) / (sqrt(n) - 1)``: 1 for a vector with one nonzero, 0 for one
whose entries all have the same magnitude. Reported for the rows of a design matrix (one state's
features each) as their mean; a zero row (no state has one: Proposition 1) is left out.

A near zero is a coefficient below ``SMALL`` times the largest magnitude of its row: a code that
puts its weight on few features has most of its coefficients there, exact zeros or not. The
kurtosis is the excess kurtosis of all the coefficients together (0 for a Gaussian, larger for
heavier tails: a sparse code's few large coefficients over many small ones).
"""

from __future__ import annotations

import numpy as np

_BAND_BYTES = 1 << 26
SMALL = 0.01
"""Near zero: below this fraction of the row's largest magnitude."""
MEASURES = ("zero_fraction", "small_fraction", "hoyer", "kurtosis")


def sparsity(matrix: np.ndarray) -> dict[str, float]:
    """``MEASURES`` of the rows of ``matrix``, a band of rows at a time (so a memory-mapped design
    matrix is not read into memory whole).
    """
    n, m = matrix.shape
    if n == 0 or m == 0:
        return dict.fromkeys(MEASURES, float("nan"))
    band = max(1, _BAND_BYTES // (8 * m))
    zeros, small, hoyer, counted = 0, 0, 0.0, 0
    sums = np.zeros(5)  # sums of x^0 .. x^4 over every coefficient
    root = np.sqrt(m)
    for i in range(0, n, band):
        rows = np.asarray(matrix[i : i + band], dtype=np.float64)
        magnitudes = np.abs(rows)
        zeros += int(np.count_nonzero(rows == 0))
        small += int(np.count_nonzero(magnitudes < SMALL * magnitudes.max(axis=1, keepdims=True)))
        l1, l2 = magnitudes.sum(axis=1), np.sqrt(np.einsum("ij,ij->i", rows, rows))
        keep = l2 > 0
        hoyer += float(((root - l1[keep] / l2[keep]) / (root - 1)).sum()) if m > 1 else 0.0
        counted += int(keep.sum())
        power = np.ones_like(rows)
        for k in range(5):
            sums[k] += power.sum()
            power *= rows
    return {
        "zero_fraction": zeros / (n * m),
        "small_fraction": small / (n * m),
        "hoyer": hoyer / counted if counted else float("nan"),
        "kurtosis": _excess_kurtosis(sums),
    }


def _excess_kurtosis(sums: np.ndarray) -> float:
    """Excess kurtosis from the sums of x^0 .. x^4 (nan for constant coefficients)."""
    _, m1, m2, m3, m4 = sums / sums[0]
    variance = m2 - m1**2
    fourth = m4 - 4 * m1 * m3 + 6 * m1**2 * m2 - 3 * m1**4
    return float(fourth / variance**2 - 3) if variance > 0 else float("nan")
