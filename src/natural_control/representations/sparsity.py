"""How sparse a code is: the fraction of exact zeros and Hoyer's measure.

Hoyer's measure of a vector ``x`` of ``n`` entries (P. O. Hoyer, JMLR 5, 2004) is
``(sqrt(n) - |x|_1 / |x|_2) / (sqrt(n) - 1)``: 1 for a vector with one nonzero, 0 for one
whose entries all have the same magnitude. Reported for the rows of a design matrix (one state's
features each) as their mean; a zero row (no state has one: Proposition 1) is left out.
"""

from __future__ import annotations

import numpy as np

_BAND_BYTES = 1 << 26


def sparsity(matrix: np.ndarray) -> dict[str, float]:
    """``{"zero_fraction", "hoyer"}`` of the rows of ``matrix``, a band of rows at a time
    (so a memory-mapped design matrix is not read into memory whole).
    """
    n, m = matrix.shape
    if n == 0 or m == 0:
        return {"zero_fraction": float("nan"), "hoyer": float("nan")}
    band = max(1, _BAND_BYTES // (8 * m))
    zeros, hoyer, counted = 0, 0.0, 0
    root = np.sqrt(m)
    for i in range(0, n, band):
        rows = np.asarray(matrix[i : i + band], dtype=np.float64)
        zeros += int(np.count_nonzero(rows == 0))
        l1, l2 = np.abs(rows).sum(axis=1), np.sqrt(np.einsum("ij,ij->i", rows, rows))
        keep = l2 > 0
        hoyer += float(((root - l1[keep] / l2[keep]) / (root - 1)).sum()) if m > 1 else 0.0
        counted += int(keep.sum())
    return {"zero_fraction": zeros / (n * m), "hoyer": hoyer / counted if counted else float("nan")}
