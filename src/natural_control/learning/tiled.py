"""Level-3 BLAS kernels tiled so that no symmetric call is large: the Gram product ``A A^T`` and
a blocked Cholesky factorisation, and products with float32 matrices accumulated in float64.

We own the tiling rather than calling ``dsyrk``/``dpotrf`` on the whole matrix: OpenBLAS's
threaded ``syrk`` (which its ``potrf`` calls) segfaults at orders above about 20000 (0.3.30 and
0.3.31, the wheels numpy 2.4 and scipy 1.17 ship), and the paper's run has order 21675. Here
every symmetric level-3 call has order at most ``TILE``; the bulk of the work is ``gemm``,
threaded and safe.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import scipy.linalg

BLOCK_BYTES = 1 << 26
"""Size of the float64 band of rows converted at a time in a product with a float32 matrix."""

GRAM_BLOCK_BYTES = 1 << 29
"""Size of the float64 column block converted at a time while forming a Gram matrix: each
block costs one pass over the Gram matrix, so blocks are large."""

TILE = 2048
"""Order of the diagonal tiles of the Gram product and of the blocked Cholesky
factorisation, well below the orders where threaded OpenBLAS ``syrk`` crashes."""

PAGE_BYTES = 4096
"""A memory page: the unit in which the untouched part of a fresh array stays unresident."""


def matvec(M: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``M @ w`` in float64 for a float32 or float64 matrix (a transposed view too), a band of
    rows converted at a time: float32 accumulation would lose the accuracy the fit needs.
    """
    w = np.asarray(w, dtype=np.float64)
    if M.dtype == np.float64:
        return M @ w
    out = np.empty(M.shape[0])
    band = max(1, BLOCK_BYTES // (8 * M.shape[1]))
    for i in range(0, M.shape[0], band):
        out[i : i + band] = M[i : i + band].astype(np.float64) @ w
    return out


def transposed_matvec(M, w: np.ndarray) -> np.ndarray:
    """``M^T @ w`` in float64 for an array (``matvec`` of its transpose) or a matrix read by row bands
    (``fit.SlicedMatrix``), a band at a time.
    """
    if isinstance(M, np.ndarray):
        return matvec(M.T, w)
    w = np.asarray(w, dtype=np.float64)
    out = np.zeros(M.shape[1])
    band = max(1, BLOCK_BYTES // (8 * M.shape[1]))
    for i in range(0, M.shape[0], band):
        out += np.asarray(M[i : i + band], dtype=np.float64).T @ w[i : i + band]
    return out


def all_finite(M: np.ndarray) -> bool:
    """Whether every entry of ``M`` is finite, a band of rows at a time (no matrix-sized temporary)."""
    band = max(1, BLOCK_BYTES // max(1, M.itemsize * M.shape[1]))
    return all(np.isfinite(M[i : i + band]).all() for i in range(0, M.shape[0], band))


def gram(A: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Upper triangle of ``A A^T`` in float64 (Fortran order), by column panels of at most
    ``TILE`` columns (a ``gemm`` each), accumulated over column blocks of ``A`` so a
    float32 ``A`` is never converted whole.  The lower triangle outside the diagonal tiles
    stays zero (or, in ``out``, as it was); ``out``: a Fortran-order float64 array to fill.
    """
    p, q = A.shape
    G = np.zeros((p, p), order="F") if out is None else out
    cols = max(1, GRAM_BLOCK_BYTES // (8 * p))
    for j in range(0, q, cols):
        block = np.asarray(A[:, j : j + cols], dtype=np.float64)
        for i in range(0, p, TILE):
            panel = G[: i + TILE, i : i + TILE]
            product = block[: i + TILE] @ block[i : i + TILE].T
            if j:
                panel += product
            else:
                panel[...] = product
        del block  # before the next block is read: one block held at a time
    return G


def touched_rows(p: int) -> np.ndarray:
    """Per column of a ``p x p`` Fortran-order array that ``gram`` or ``cholesky`` fills, how many
    of its first entries they touch: down to the end of its diagonal tile (the upper triangle
    and the diagonal tiles).
    """
    return np.minimum(p, (np.arange(p) // TILE + 1) * TILE)


def untouched_ranges(p: int) -> Iterator[tuple[int, int]]:
    """The byte ranges of a ``p x p`` Fortran-order float64 array that ``gram`` and ``cholesky``
    never touch, the rest of each column below ``touched_rows``.
    """
    for j, rows in enumerate(touched_rows(p).tolist()):
        if rows < p:
            yield 8 * (p * j + rows), 8 * p * (j + 1)


def triangle_bytes(p: int) -> int:
    """Resident bytes of a fresh ``p x p`` float64 array that ``gram`` or ``cholesky`` fills: the
    entries of ``touched_rows``, and the pages those parts begin and end in, whole.
    """
    return min(8 * p * p, 8 * int(touched_rows(p).sum()) + 2 * PAGE_BYTES * p)


def gram_and_cholesky_bytes(p: int, q: int, copied: int) -> int:
    """Peak bytes of ``gram`` of a ``p x q`` matrix into a fresh array and then ``cholesky`` of it
    into another (as ``least_squares.gram_and_factor`` does).

    The Gram phase holds the Gram matrix's touched pages (``triangle_bytes``), one column block of
    ``copied`` bytes per entry (the reads and the float64 conversion of a block that is not a view,
    which exist together while the block is converted) and a panel product, with the next one made
    before the last is released; the factor phase both matrices' touched pages, two row panels (the
    last one and the next, or one and a trailing product) and three diagonal tiles (the last one,
    LAPACK's copy and its result).

    Parameters
    ----------
    p, q : int
        The matrix's rows (the Gram matrix's order) and columns.
    copied : int
        Bytes per entry of the column block that are copies: 0 for a float64 array read in place,
        8 for a float32 one, plus the entry size of a matrix read into new arrays.

    Returns
    -------
    int
        Bytes at the larger of the two phases' peaks.
    """
    cols, tile, triangle = min(q, max(1, GRAM_BLOCK_BYTES // (8 * p))), min(p, TILE), triangle_bytes(p)
    gram_phase = triangle + copied * p * cols + 16 * p * tile
    factor_phase = 2 * triangle + 16 * p * tile + 24 * tile * tile
    return max(gram_phase, factor_phase)


def symmetric_norm1(S: np.ndarray) -> float:
    """1-norm of the symmetric matrix whose upper triangle is the Fortran-order ``S``, read by bands
    of columns inside a diagonal tile's: only the pages ``gram`` writes are read (a band of rows
    read the whole lower triangle too, 1.9 GB of a cached Gram matrix's file at paper scale).
    """
    n = S.shape[0]
    columns, rows = np.zeros(n), np.zeros(n)
    band = min(
        TILE, 1 << max(0, (BLOCK_BYTES // (8 * n)).bit_length() - 1)
    )  # a power of two: none crosses a tile of 2048
    for j in range(0, n, band):
        e = min(j + band, n)
        block = np.abs(np.triu(S[:e, j:e], k=-j))
        columns[j:e] = block.sum(axis=0)  # each column's entries on and above the diagonal
        rows[:e] += block.sum(axis=1)  # the same entries, as the lower part of the column of their row
    return float((columns + rows - np.abs(np.diag(S))).max())


def cholesky(S: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Upper Cholesky factor of the symmetric matrix whose upper triangle is ``S`` (left
    intact), blocked right-looking: ``dpotrf`` on diagonal tiles of order ``TILE``,
    ``dtrsm`` for the row panel, ``gemm`` for the trailing update.  Returns ``(U, info)``
    with LAPACK's ``info`` (> 0: the leading minor of that order is not positive definite).
    Below the diagonal tiles ``U`` keeps what ``S`` had there (given ``out``: what ``out`` had, zeros for
    a new one, so that the pages of the lower triangle, half the matrix, are never touched); only the
    upper triangle is read. ``out``: a Fortran-order float64 array that becomes ``U``.
    """
    n = S.shape[0]
    if out is None:
        U = np.array(S, order="F")
    else:  # the upper triangle and the diagonal tiles, all ``gram`` writes: below them ``out`` keeps its own
        U = out
        for k in range(0, n, TILE):
            U[: k + TILE, k : k + TILE] = S[: k + TILE, k : k + TILE]
    for k in range(0, n, TILE):
        e = min(k + TILE, n)
        tile, info = scipy.linalg.lapack.dpotrf(U[k:e, k:e], lower=False, clean=True)
        if info:
            return U, k + info if info > 0 else info
        U[k:e, k:e] = tile
        if e == n:
            break
        panel = scipy.linalg.blas.dtrsm(1.0, tile, U[k:e, e:], side=0, lower=0, trans_a=1)
        U[k:e, e:] = panel
        for j in range(e, n, TILE):
            f = min(j + TILE, n)
            U[e:f, j:f] -= panel[:, : f - e].T @ panel[:, j - e : f - e]
    return U, 0
