"""Least-squares solvers for fitted value iteration: LSQR or a factorise-once direct solver.

FVI solves ``r_k = argmin_r |Phi r - beta_k|`` for every period with the same training
design matrix ``Phi`` (n states x m features).  ``make_solver`` gives either solver behind
one ``.solve(beta)`` call, so FVI can use the paper's LSQR or the direct solver alike.
``.solve(beta, rows)`` also reports the fit of a second residual rule, on the rows given: the
direct solver's one fit measured there, or LSQR run on in the same pass until the residual of
those rows is within its tolerance.

The direct solver factorises the smaller Gram matrix once: ``G = Phi Phi^T`` (n x n) when
``n <= m``, else ``H = Phi^T Phi`` (m x m), computed in float64 even for float32 ``Phi``:
by Cholesky when it is well conditioned (the fast path at paper scale), else by a
symmetric eigendecomposition with a rank cutoff.  Each solve is then O(n m) at most.

The Gram product and the Cholesky factorisation are tiled (``natural_control.learning.tiled``).
A large Gram matrix and its factor are kept in a disk cache when the solver is given one, under
the SHA-256 of the design matrix's bytes: paper-scale tracking-cost and all-initial-states fit
the same 2 GB x64 design matrix, whose Gram product and factorisation took 270 s of each.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable

import numpy as np
import scipy.linalg
from scipy.sparse.linalg import LinearOperator

from ..infra.cache import Cache
from ..infra.errors import InputError
from ..infra.files import pages_where_touched
from ..infra.resources import WORK_BYTES
from .fit import Fit, LeastSquaresSolver, check_rows, float_matrix, relres, rows_relres
from .lsqr import lsqr
from .tiled import (
    BLOCK_BYTES,
    cholesky,
    gram,
    gram_and_cholesky_bytes,
    matvec,
    symmetric_norm1,
    transposed_matvec,
    untouched_ranges,
)

CACHED_GRAM_MACS = 1e12
"""A Gram product of at least this many multiply-adds (half a minute or more on two cores) is
kept in the cache a ``DirectSolver`` is given; smaller ones are cheaper to redo than to store."""


class DirectSolver:
    """Minimum-norm least squares ``x = Phi^+ beta`` for many ``beta``, one factorisation.

    The Gram matrix of the smaller side, ``S = Q diag(lam) Q^T``, keeps the singular values
    ``sqrt(lam) > rtol * max(sqrt(lam))`` of ``Phi`` (``rtol`` as in ``numpy.linalg.pinv``).
    Forming ``S`` squares the singular values, and float64 rounding in ``S`` is about
    ``max(n, m) * eps * max(lam)`` (``numpy.linalg.matrix_rank``'s tolerance for ``S``; a few
    ``eps`` at least for tiny matrices), so the default ``rtol = sqrt(max(n, m, 32) * eps)``
    (float64 eps; ~2e-6 at paper scale) is the finest cutoff ``S`` resolves: a
    pseudo-inverse at that resolution, which is what lets one Gram product stand in for an
    SVD or a QR of a copy of ``Phi``.  For float32 ``Phi`` it is also above the rounding
    level of the data (~``eps32 * max sigma``) once ``max(n, m) >= 64``.

    A well-conditioned ``S`` (LAPACK's reciprocal condition estimate above ``rtol^2``) is
    factorised by Cholesky, n^3/3 flops, instead of the eigendecomposition's ~9 n^3.

    ``Phi`` is kept by reference, not copied; products with it are accumulated in float64
    (a band of rows at a time), since float32 accumulation loses the accuracy the fit needs.
    Memory beyond ``Phi`` is two float64 matrices of the smaller side's size: ``S`` and its
    Cholesky factor, of which the pages of about half each are ever touched (``solver_bytes``), or
    ``S`` and its eigenvectors during factorisation and then the ``rank`` kept eigenvectors.

    Parameters
    ----------
    Phi : ndarray or SlicedMatrix of shape (n, m)
        The design matrix: n training states by m features, float32 or float64 (other types are
        converted to float64). A ``SlicedMatrix`` with ``n <= m`` is never held whole: the Gram
        product reads it a block of columns at a time, and the predictions need only the Gram matrix.
    rtol : float, optional
        Relative cutoff of the singular values kept; default ``sqrt(max(n, m, 32) * eps)``.
    cache : Cache, optional
        Where a Gram matrix of at least ``CACHED_GRAM_MACS`` multiply-adds and its factor are
        read from, or written to once made (``gram_and_factor``); None: always computed, never stored.

    Attributes
    ----------
    rank : int
        The numerical rank kept: ``min(n, m)`` when the Cholesky path is taken.

    Raises
    ------
    InputError
        If ``Phi`` is not 2-D and non-empty, or has entries that are not finite.
    """

    def __init__(self, Phi: np.ndarray, *, rtol: float | None = None, cache: Cache | None = None) -> None:
        self.Phi = float_matrix(Phi)
        n, m = self.Phi.shape
        self._rows_side = n <= m
        if not self._rows_side and not isinstance(self.Phi, np.ndarray):
            self.Phi = self.Phi[:, :]  # the columns' Gram product reads the transpose, so it is held whole
        if rtol is None:
            rtol = float(np.sqrt(max(n, m, 32) * np.finfo(np.float64).eps))
        S, self._cholesky = gram_and_factor(self.Phi if self._rows_side else self.Phi.T, rtol**2, cache)
        if self._cholesky is not None:
            self.rank = S.shape[0]
            if self._rows_side:  # kept for accurate predictions G c (Phi x = beta in exact arithmetic)
                self._gram_matrix = S
            return
        lam, Q = scipy.linalg.eigh(S, lower=False, overwrite_a=S.flags.writeable, check_finite=False)
        del S
        first = int(np.searchsorted(lam, rtol**2 * max(lam[-1], 0.0), side="right"))
        self.rank = lam.size - first
        self._lam = lam[first:]
        self._Q = np.ascontiguousarray(Q[:, first:]) if first else Q

    def _check(self, beta: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        beta = np.asarray(beta, dtype=np.float64)
        n = self.Phi.shape[0]
        if beta.shape != (n,):
            raise InputError(f"beta must have shape ({n},) to match the design matrix, got {beta.shape}.")
        check_rows(rows, n)
        return beta

    def train_predictions(self, beta: np.ndarray) -> np.ndarray:
        """``Phi @ x`` for the minimum-norm solution ``x``: the projection of ``beta`` on the range of ``Phi``.

        No pass over ``Phi`` is made when ``n <= m``.

        Parameters
        ----------
        beta : ndarray of shape (n,)
            Targets, one per row of ``Phi``.

        Returns
        -------
        ndarray of shape (n,)
            The fitted values, float64.

        Raises
        ------
        InputError
            If ``beta`` does not have shape (n,).
        """
        return self.solve(beta).predictions

    def solve(self, beta: np.ndarray, rows: np.ndarray | None = None) -> Fit:
        """Minimum-norm least-squares solution of ``Phi x ~ beta``, all in float64.

        With ``n <= m`` the predictions come from the Gram matrix alone and ``x = Phi^T c``
        is formed only when asked for; with ``n > m``, ``x = H^+ Phi^T beta``.

        Parameters
        ----------
        beta : ndarray of shape (n,)
            Targets, one per row of ``Phi``.
        rows : ndarray of bool, shape (n,), optional
            Rows whose relative residual the fit also reports (``rows_relres``; the solution is the same).

        Returns
        -------
        Fit
            ``x``, ``relres``, the predictions ``Phi x`` and the rank used; ``iterations`` and
            ``rows_iterations`` are None.

        Raises
        ------
        InputError
            If ``beta`` does not have shape (n,), or ``rows`` not (n,).
        """
        beta = self._check(beta, rows)
        if self._rows_side:
            if self._cholesky is not None:
                c = _cholesky_solve(self._cholesky, beta)
                p = scipy.linalg.blas.dsymv(1.0, self._gram_matrix, c, lower=0)
            else:  # c = Q lam^-1 Q^T beta, Phi x = Q Q^T beta
                w = self._Q.T @ beta
                c, p = self._Q @ (w / self._lam), self._Q @ w
            return Fit(
                lambda: transposed_matvec(self.Phi, c), relres(beta, p), None, p, self.rank, rows_relres(beta, p, rows)
            )
        rhs = matvec(self.Phi.T, beta)
        if self._cholesky is not None:
            x = _cholesky_solve(self._cholesky, rhs)
        else:
            x = self._Q @ ((self._Q.T @ rhs) / self._lam)
        p = matvec(self.Phi, x)
        return Fit(x, relres(beta, p), None, p, self.rank, rows_relres(beta, p, rows))


def gram_and_factor(
    A: np.ndarray, min_rcond: float, cache: Cache | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """``S = gram(A)`` and its upper Cholesky factor when ``S`` is well conditioned, both kept in
    ``cache`` when the Gram product takes at least ``CACHED_GRAM_MACS`` multiply-adds.

    The entries' key is the SHA-256 of ``A``'s bytes (in row order, with its shape and dtype), so
    they are found again for the same matrix however it was made, and never for another. A
    factor refused for its condition is not stored (the eigendecomposition that follows costs
    far more than factorising again).

    Parameters
    ----------
    A : ndarray of shape (p, q)
        float32 or float64.
    min_rcond : float
        The least reciprocal condition number (LAPACK's estimate) the factor is kept at.
    cache : Cache, optional
        None: computed, not stored.

    Returns
    -------
    S : ndarray of shape (p, p)
        The upper triangle of ``A A^T`` in float64, Fortran order; read-only when cached.
    U : ndarray of shape (p, p) or None
        Its upper Cholesky factor, Fortran order; None if ``S`` is not positive definite with
        reciprocal condition number above ``min_rcond``.

    Raises
    ------
    InputError
        If ``A`` has entries that are not finite.
    """
    p, q = A.shape
    parts = None
    if cache is not None and cached_gram_bytes(p, q):
        digest = hashlib.sha256()
        band = max(1, BLOCK_BYTES // (A.itemsize * q))
        for i in range(0, p, band):
            digest.update(np.ascontiguousarray(A[i : i + band]).data)
        parts = {"gram-of": digest.hexdigest(), "rows": p, "columns": q, "of-dtype": A.dtype.str}

    def kept(key: dict, build: Callable[[np.ndarray], None]) -> np.ndarray:
        """A (p, p) Fortran-order array that ``build`` fills: in memory, or the cache's entry."""
        if parts is None:
            out = np.zeros((p, p), order="F")
            build(out)
            return out
        # stored in C order: the transpose of a Fortran-order upper triangle is that array's lower one
        entry = cache.get_or_build({**parts, **key}, (p, p), np.float64, lambda out: build(pages_where_touched(out).T))
        return pages_where_touched(entry, untouched_ranges(p)).T

    S = kept({}, lambda out: gram(A, out=out))
    if not np.isfinite(np.diag(S)).all():
        raise InputError("the design matrix must be finite.")

    def factorise(out: np.ndarray) -> None:
        if _well_conditioned_cholesky(S, min_rcond, out) is None:
            raise _NotKept

    try:
        return S, kept({"cholesky-min-rcond": min_rcond}, factorise)
    except _NotKept:
        return S, None


class _NotKept(Exception):
    """A Cholesky factor refused for its condition: its cache entry is not written."""


def solver_bytes(rows: int, features: int, solver: str, itemsize: int = 8, read: bool = False) -> int:
    """Peak bytes of a least-squares solver beyond its ``rows x features`` design matrix.

    The direct solver forms the float64 Gram matrix of the smaller side and its Cholesky factor
    (``tiled.gram_and_cholesky_bytes``: the pages they touch, half of each, and their working
    arrays; the eigendecomposition taken instead for an ill-conditioned Gram matrix is not
    counted); LSQR holds a few vectors. Both add fixed working buffers.

    Parameters
    ----------
    rows : int
        Rows of the design matrix (training states).
    features : int
        Columns of the design matrix.
    solver : str
        ``"direct"``; any other name is costed as LSQR.
    itemsize : int, default 8
        Bytes of an entry of the design matrix (4 for float32, whose blocks are converted).
    read : bool, default False
        Whether the design matrix is read into new arrays a block at a time
        (``representations.DesignRows``) rather than held.

    Returns
    -------
    int
        Estimated bytes beyond the design matrix.
    """
    if solver != "direct":
        return 8 * 4 * (rows + features) + WORK_BYTES
    copied = (itemsize if read else 0) + (8 if itemsize != 8 else 0)
    return gram_and_cholesky_bytes(min(rows, features), max(rows, features), copied) + WORK_BYTES


def cached_gram_bytes(rows: int, features: int) -> int:
    """Disk the direct solver's cache entries for a design matrix take (``gram_and_factor``).

    Parameters
    ----------
    rows, features : int
        The design matrix's shape.

    Returns
    -------
    int
        The float64 Gram matrix of the smaller side and its Cholesky factor, with their files'
        headers and trailers, or 0 if the Gram product is below ``CACHED_GRAM_MACS`` and not kept.
    """
    p, q = sorted((rows, features))
    return 2 * (8 * p * p + 4096) if float(p) * p * q >= CACHED_GRAM_MACS else 0


def _cholesky_solve(U: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(U^T U)^-1 b`` for the upper factor ``U``: two triangular solves (``dtrsv``), 2.5x faster
    than ``dpotrs`` with one right-hand side at order 21675 (0.28 s against 0.69 s).
    """
    w = scipy.linalg.blas.dtrsv(U, b, lower=0, trans=1)
    return scipy.linalg.blas.dtrsv(U, w, lower=0, trans=0)


def _well_conditioned_cholesky(S: np.ndarray, min_rcond: float, out: np.ndarray) -> np.ndarray | None:
    """Upper Cholesky factor of the Gram matrix ``S`` (upper triangle given) if ``S`` is positive
    definite with reciprocal condition number (LAPACK's estimate) above ``min_rcond``; else
    None, and the caller falls back to the eigendecomposition. This is the fast path (n^3/3
    flops instead of about 9 n^3) for the full-rank design matrices FVI meets at scale;
    ``S`` is left intact for the fallback; ``out``: the Fortran-order array the factor is written to.
    """
    factor, info = cholesky(S, out=out)
    if info != 0:
        return None
    rcond, info = scipy.linalg.lapack.dpocon(factor, symmetric_norm1(S), uplo="U")
    return factor if info == 0 and rcond > min_rcond else None


class LsqrSolver:
    """``lsqr`` bound to one design matrix (or float64 linear operator) and its tolerance and iteration limit.

    Parameters
    ----------
    Phi : ndarray of shape (n, m), or LinearOperator
        The design matrix, float32 or float64 (other types are converted to float64), or a float64
        linear operator.
    tol : float, default 1e-6
        Tolerance of LSQR's stopping rules.
    maxit : int, default 50000
        Most iterations per solve.

    Raises
    ------
    InputError
        If ``Phi`` is an array that is not 2-D and non-empty.
    """

    def __init__(self, Phi: np.ndarray | LinearOperator, *, tol: float = 1e-6, maxit: int = 50000) -> None:
        self.Phi = Phi if isinstance(Phi, LinearOperator) else float_matrix(Phi)
        self.tol = tol
        self.maxit = maxit

    def solve(self, beta: np.ndarray, rows: np.ndarray | None = None) -> Fit:
        """LSQR from zero with MATLAB's stopping rules.

        Parameters
        ----------
        beta : ndarray of shape (n,)
            Targets, one per row of ``Phi``.
        rows : ndarray of bool, shape (n,), optional
            Rows whose residual gives LSQR a second residual rule in the same pass (``lsqr``'s ``rows``):
            the fit's ``rows_relres`` and ``rows_iterations`` are those of the iterate it stops.

        Returns
        -------
        Fit
            The iterate, its relres (from the recurrences), the iterations taken and ``Phi x``; ``rank`` is None.

        Raises
        ------
        InputError
            If ``beta`` does not have shape (n,) or is not finite, ``rows`` is not a mask of shape (n,), or
            ``tol`` or ``maxit`` is invalid.
        """
        check_rows(rows, self.Phi.shape[0])
        result = lsqr(self.Phi, beta, tol=self.tol, maxit=self.maxit, rows=rows)
        restricted = result.restricted
        return Fit(
            result.x,
            result.relres,
            result.iterations,
            matvec(self.Phi, result.x),
            rows_relres=None if restricted is None else restricted.relres,
            rows_iterations=None if restricted is None else restricted.iterations,
            acond=result.acond,
        )


SOLVER_KINDS = ("lsqr", "direct")


def check_solver(kind: str) -> None:
    """Check the name of a least-squares solver.

    Parameters
    ----------
    kind : str
        The name.

    Raises
    ------
    InputError
        Unless ``kind`` is one of ``SOLVER_KINDS``.
    """
    if kind not in SOLVER_KINDS:
        raise InputError(f"unknown least-squares solver {kind!r}; choose one of {', '.join(SOLVER_KINDS)}.")


def make_solver(
    kind: str, Phi: np.ndarray, *, tol: float = 1e-6, maxit: int = 50000, cache: Cache | None = None
) -> LeastSquaresSolver:
    """The solver FVI asks for, bound to one design matrix (the direct solver factorises it here, once).

    Parameters
    ----------
    kind : {"lsqr", "direct"}
        ``"lsqr"`` (tol and maxit apply) or ``"direct"`` (exact minimum-norm solution; tol and maxit
        do not apply).
    Phi : ndarray of shape (n, m)
        The design matrix of the training states (for ``"lsqr"``, a float64 linear operator too).
    tol : float, default 1e-6
        LSQR tolerance.
    maxit : int, default 50000
        Most LSQR iterations per solve.
    cache : Cache, optional
        Where the direct solver keeps a large Gram matrix and its factor (``gram_and_factor``).

    Returns
    -------
    LeastSquaresSolver
        A ``LsqrSolver`` or a ``DirectSolver``.

    Raises
    ------
    InputError
        For an unknown ``kind``, or a design matrix the solver cannot take.
    """
    check_solver(kind)
    return LsqrSolver(Phi, tol=tol, maxit=maxit) if kind == "lsqr" else DirectSolver(Phi, cache=cache)
