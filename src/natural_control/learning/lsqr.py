"""LSQR (Paige & Saunders 1982) with MATLAB's stopping rules, from ``x0 = 0``.

One algorithm, kept whole: ``lsqr`` and ``lsqr_many`` run the one generator of steps
(``lsqr_steps``), whose rules are below.

SciPy's ``scipy.sparse.linalg.lsqr`` cannot reproduce MATLAB's iteration counts: its
residual test adds ``atol |A| |x|`` and its normal-equations test uses a smaller running
``|A|`` estimate.  This module transcribes the loop of MATLAB's ``lsqr.m`` (no
preconditioner) so that iteration counts and relative residuals match the published ones:

* Before the loop, ``beta_1 u_1 = b`` and ``alpha_1 v_1 = A^T u_1``.  ``b = 0`` returns
  ``x = 0`` after 0 iterations (relres 0, the 0/0 convention MATLAB uses); ``A^T b = 0``
  returns ``x = 0``, already the least-squares solution, after 0 iterations with flag
  ``NORMAL_EQUATIONS`` and the true relres 1 (the MATLAB source reports relres 0 here).
* Iteration ``i`` (one Golub-Kahan step) first forms ``beta_{i+1} u_{i+1} = A v_i -
  alpha_i u_i`` and updates ``normA = sqrt(sum_{j<=i} alpha_j^2 + beta_{j+1}^2)``; only then
  is the *previous* iterate ``x_{i-1}`` tested, with the residual norm ``normr`` and
  ``normar = |A^T r|`` carried by the recurrences (``normr = prod |s_j| |b|``,
  ``normar = alpha_i |s_{i-1} phi_{i-1}|``):

  - ``normr <= tol |b|``                      -> flag ``RESIDUAL``
  - ``normar <= tol * normA * normr``         -> flag ``NORMAL_EQUATIONS``

  If either holds, LSQR returns ``x_{i-1}`` and reports ``i - 1`` iterations, so the first
  test (at ``i = 1``) can succeed at iteration 0 with ``x = 0``.  MATLAB reports flag 0 for
  both rules; when both hold we report ``RESIDUAL``.
* Stagnation as MATLAB: when the step ``|phi_i d_i|`` is below ``eps |x_{i-1}|`` for three
  consecutive iterations, ``x_{i-1}`` is returned with flag ``STAGNATION`` (``eps`` of the
  working precision, so float32 input stagnates at float32 resolution).
* After ``maxit`` iterations the final iterate is tested once more with the same two rules
  (``normA`` then lacks the step ``maxit + 1`` terms, as in MATLAB); if neither holds the
  flag is ``MAXIT`` (MATLAB's flag 1).

``relres = normr / |b|`` is the recurrence estimate, as MATLAB returns; it agrees with the
true residual of ``x`` to rounding in double precision. ``acond`` is the running estimate of
the condition number of ``A`` that SciPy's ``lsqr`` returns, ``normA * sqrt(sum_j |d_j|^2)``
over the steps taken (``d_j`` the search directions): it grows towards the Frobenius-norm
condition number ``|A|_F |A^+|_F`` from below and costs nothing beyond the step norms the
stagnation rule already forms.

A second residual rule on a subset of the rows (``rows``) can run in the same pass: the
iterate is tested with ``|b_rows - A_rows x| <= tol |b_rows|`` in place of the residual rule
(the normal-equations and stagnation rules stay), and LSQR goes on until both rules have
stopped, so the MATLAB result is exactly the one without ``rows``. The recurrences carry no
residual vector, so the restricted residual is updated alongside ``x``: with ``w = A d``
(``A v`` is the product each step already forms, ``A v_i = beta_{i+1} u_{i+1} + alpha_i
u_i``) the update ``x += phi d`` gives ``r_rows -= phi w_rows``, O(rows) work per
iteration and no extra product with ``A``.

Each iteration costs one ``A @ v``, one ``A.T @ u`` and O(m + n) vector work; there is no
reorthogonalisation. An operator with a ``workers`` attribute runs its products on threads of
its own (``StructuredDesign``): while LSQR iterates on it, BLAS is held to one thread, so that
BLAS's threads, which wait spinning after each vector operation, do not take the cores from
the operator's. ``A`` may also be a linear operator (``shape``, ``dtype``, ``matvec``
and ``rmatvec``, e.g. a ``scipy.sparse.linalg.LinearOperator``), whose two products are used.  ``u`` and ``v`` stay in ``A``'s dtype (so float32 matrices are never
converted); ``x`` and the search direction are accumulated in float64.
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from ..infra.errors import InputError
from ..infra.limits import blas_held_to_one

STAGNATION_STEPS = 3
"""Consecutive negligible steps after which LSQR stops (MATLAB's ``maxstagsteps``)."""


class LsqrFlag(IntEnum):
    """Why LSQR stopped."""

    RESIDUAL = 0
    """``|b - Ax| <= tol |b|``."""
    NORMAL_EQUATIONS = 1
    """``|A^T (b - Ax)| <= tol normA |b - Ax|``."""
    MAXIT = 2
    """``maxit`` iterations without meeting either rule."""
    STAGNATION = 3
    """Three consecutive steps below machine precision relative to ``|x|``."""


@dataclass(frozen=True)
class LsqrResult:
    """What LSQR returned.

    Attributes
    ----------
    x : ndarray of shape (n,)
        The iterate returned, float64.
    iterations : int
        Its iteration count, as MATLAB counts (see the module docstring).
    relres : float
        ``|b - Ax| / |b|``, from the recurrences.
    flag : LsqrFlag
        Why it stopped.
    normar : float
        ``|A^T (b - Ax)|``, from the recurrences.
    acond : float
        The running estimate of ``|A|_F |A^+|_F`` at the iterate returned (0 before any step).
    restricted : LsqrResult or None
        With ``rows``: the iterate where the residual rule on those rows (or the normal-equations,
        stagnation or ``maxit`` rule) stopped, from the same pass; its ``relres`` is
        ``|b_rows - A_rows x| / |b_rows|`` (0 when ``b_rows = 0``). None without ``rows``.
    """

    x: np.ndarray
    iterations: int
    relres: float
    flag: LsqrFlag
    normar: float
    acond: float = 0.0
    restricted: LsqrResult | None = None


def _norm(w: np.ndarray) -> float:
    return float(np.linalg.norm(w))


def _is_operator(A: Any) -> bool:
    return callable(getattr(A, "matvec", None)) and callable(getattr(A, "rmatvec", None))


def _operator(A: Any) -> tuple[Any, np.dtype, tuple[int, int]]:
    """``A`` as LSQR multiplies it (a linear operator, or a float32 or float64 array), its working
    dtype and its shape.
    """
    if _is_operator(A):
        dtype = np.dtype(A.dtype)
        if dtype not in (np.float32, np.float64) or len(A.shape) != 2:
            raise InputError(f"LSQR needs a 2-D float32 or float64 operator, got {dtype} of shape {A.shape}.")
        return A, dtype, tuple(A.shape)
    A = np.asarray(A)
    if A.ndim != 2:
        raise InputError(f"LSQR needs a 2-D matrix, got an array of shape {A.shape}.")
    if A.dtype not in (np.float32, np.float64):
        A = A.astype(np.float64)
    return A, A.dtype, A.shape


def _times(A: Any, x: np.ndarray, transposed: bool) -> np.ndarray:
    """``A x`` or ``A^T x`` for an ``A`` of ``_operator``, ``x`` one vector or a block of columns (an
    operator without ``matmat`` takes a block column by column).
    """
    if not _is_operator(A):
        M = A.T if transposed else A
        return M.dot(x) if x.ndim == 1 else M @ x
    if x.ndim == 1:
        return A.rmatvec(x) if transposed else A.matvec(x)
    if hasattr(A, "matmat"):
        return A.rmatmat(x) if transposed else A.matmat(x)
    one = A.rmatvec if transposed else A.matvec
    return np.column_stack([one(column) for column in x.T])


def _row_indices(rows: Any, m: int) -> np.ndarray:
    """``rows`` (a boolean mask of shape (m,) or indices into m rows) as sorted unique indices."""
    rows = np.asarray(rows)
    if rows.dtype == bool:
        if rows.shape != (m,):
            raise InputError(f"a mask of rows must have shape ({m},) to match A, got {rows.shape}.")
        return np.flatnonzero(rows)
    if rows.ndim != 1 or (
        rows.size and (not np.issubdtype(rows.dtype, np.integer) or rows.min() < 0 or rows.max() >= m)
    ):
        raise InputError(f"rows must be a boolean mask or indices in [0, {m}).")
    return np.unique(rows)


def lsqr(A: Any, b: np.ndarray, *, tol: float = 1e-6, maxit: int = 50000, rows: np.ndarray | None = None) -> LsqrResult:
    """Least-squares solution of ``A x ~ b`` by LSQR from ``x = 0``, stopping as MATLAB's ``lsqr`` does.

    See the module docstring for the exact rules and iteration count, and for ``rows``.

    Parameters
    ----------
    A : ndarray of shape (m, n), or linear operator
        A float32 or float64 array (used without copying; another type is converted to float64), or a
        float32 or float64 linear operator with ``shape``, ``dtype``, ``matvec`` and ``rmatvec``.
    b : ndarray of shape (m,)
        The right-hand side.
    tol : float, default 1e-6
        Tolerance of both stopping rules, >= 0.
    maxit : int, default 50000
        Most iterations, a whole number >= 0 (of the one pass, for both rules).
    rows : ndarray of bool, shape (m,), or ndarray of int, optional
        Rows whose residual gives a second residual rule, ``|b_rows - A_rows x| <= tol |b_rows|``,
        tested in the same pass (its result is ``restricted``).

    Returns
    -------
    LsqrResult
        The iterate, its iteration count, ``relres``, ``normar`` and why LSQR stopped, and with ``rows``
        the ``restricted`` result.

    Raises
    ------
    InputError
        If ``A`` is not 2-D (or an operator is not float32 or float64), ``b`` does not have shape (m,)
        or is not finite, ``tol`` is not a number >= 0, ``maxit`` is not a whole number >= 0, or
        ``rows`` is neither a mask of shape (m,) nor indices in [0, m).
    """
    A, dtype, shape = _operator(A)
    steps = lsqr_steps(shape, dtype, b, tol=tol, maxit=maxit, rows=rows)
    with blas_held_to_one() if hasattr(A, "workers") else nullcontext():
        return drive([steps], lambda kind, running, vectors: [_times(A, vectors[0], kind == TRANSPOSED)])[0]


PRODUCT, TRANSPOSED = "product", "transposed"
"""What a step of ``lsqr_steps`` asks for: ``A v`` or ``A^T u``."""


def drive(steps: list, products) -> list[LsqrResult]:
    """Run several ``lsqr_steps`` in lockstep to their ends: their requests are answered together.

    Every LSQR asks for ``A^T u`` first and then ``A v`` and ``A^T u`` in turn, so those still running
    always ask for the same kind; one that stops leaves the others.

    Parameters
    ----------
    steps : list of generator
        ``lsqr_steps`` generators, not started.
    products : callable
        ``products(kind, running, vectors)``: the products ``kind`` (``PRODUCT`` or ``TRANSPOSED``)
        of the operators of the LSQRs ``running`` (their indices into ``steps``) with their
        ``vectors``, in that order.

    Returns
    -------
    list of LsqrResult
        Each LSQR's result, in the order of ``steps``.
    """
    results: list[LsqrResult | None] = [None] * len(steps)
    asked = {}
    for j, gen in enumerate(steps):
        try:
            asked[j] = next(gen)
        except StopIteration as stop:
            results[j] = stop.value
    while asked:
        (kind,) = {kind for kind, _ in asked.values()}
        running = list(asked)
        answers = products(kind, running, [asked[j][1] for j in running])
        for j, answer in zip(running, answers):
            try:
                asked[j] = steps[j].send(answer)
            except StopIteration as stop:
                results[j] = stop.value
                del asked[j]
    return results


def lsqr_many(
    problems: list[tuple[Any, np.ndarray | None, np.ndarray, np.ndarray | None]],
    *,
    tol: float = 1e-6,
    maxit: int = 50000,
) -> list[LsqrResult]:
    """``lsqr`` of several problems in lockstep, each step's products of all of them at once.

    A problem ``(A, index, b, rows)`` is ``lsqr(A[index], b, rows=rows)`` (``index``: the rows of
    ``A`` it takes, None for all), so problems on row subsets of one operator share it. Per
    operator, its problems' vectors are one block of columns: an array or linear operator
    multiplies it whole (``matmat``), and operators of a type with ``together`` (as
    ``StructuredDesign``) multiply all their blocks in one call. A block's products agree with
    the single ones to rounding, so iteration counts may differ from ``lsqr``'s by a few in ten
    thousand; a block of one column is the single product (arrays and ``StructuredDesign``), so
    one problem alone gives ``lsqr``'s result.

    Parameters
    ----------
    problems : list of tuple
        ``(A, index, b, rows)`` per problem: an operator as ``lsqr`` takes, row indices into it or
        None, the right-hand side and ``lsqr``'s ``rows`` (of the problem's own rows).
    tol, maxit
        As ``lsqr``, for every problem.

    Returns
    -------
    list of LsqrResult
        In the order of ``problems``.

    Raises
    ------
    InputError
        As ``lsqr``, for any problem, before any product.
    """
    steps, parts = [], []
    for A, index, b, rows in problems:
        A, dtype, (m, n) = _operator(A)
        steps.append(lsqr_steps((m if index is None else len(index), n), dtype, b, tol=tol, maxit=maxit, rows=rows))
        parts.append((A, index, dtype))
    bases = list({id(A): A for A, *_ in parts}.values())

    def products(kind: str, running: list[int], vectors: list[np.ndarray]) -> list[np.ndarray]:
        transposed = kind == TRANSPOSED
        blocks, where = [], {}  # per base, its block; per running problem, (base, column)
        for base in bases:
            mine = [(j, v) for j, v in zip(running, vectors) if parts[j][0] is base]
            if not mine:
                continue
            if transposed:
                block = np.zeros((base.shape[0], len(mine)), dtype=parts[mine[0][0]][2])
                for col, (j, v) in enumerate(mine):
                    block[slice(None) if parts[j][1] is None else parts[j][1], col] = v
            else:
                block = np.column_stack([v for _, v in mine])
            where.update({j: (len(blocks), col) for col, (j, _) in enumerate(mine)})
            blocks.append((base, block))
        together = getattr(type(blocks[0][0]), "together", None)
        if together is not None and all(type(base) is type(blocks[0][0]) for base, _ in blocks):
            outs = together([base for base, _ in blocks], [block for _, block in blocks], transposed)
        else:
            outs = [_times(base, block, transposed) for base, block in blocks]
        answers = []
        for j in running:
            out = outs[where[j][0]][:, where[j][1]]
            index = None if transposed else parts[j][1]
            answers.append(np.ascontiguousarray(out if index is None else out[index]))
        return answers

    with blas_held_to_one() if any(hasattr(A, "workers") for A in bases) else nullcontext():
        return drive(steps, products)


def lsqr_steps(
    shape: tuple[int, int],
    dtype: np.dtype,
    b: np.ndarray,
    *,
    tol: float = 1e-6,
    maxit: int = 50000,
    rows: np.ndarray | None = None,
):
    """LSQR of ``lsqr`` for an ``A`` it does not hold: the products come from outside.

    Parameters
    ----------
    shape : tuple of int
        ``(m, n)``, the shape of ``A``.
    dtype : numpy.dtype
        ``A``'s dtype, float32 or float64 (the working precision of ``u`` and ``v``).
    b : ndarray of shape (m,)
        The right-hand side.
    tol, maxit, rows
        As ``lsqr``.

    Returns
    -------
    generator
        Yields ``(kind, vector)`` for each product it needs (``PRODUCT``: ``A v``;
        ``TRANSPOSED``: ``A^T u``), is sent the product, and returns the ``LsqrResult`` (the
        value of its ``StopIteration``); ``drive`` runs it.

    Raises
    ------
    InputError
        As ``lsqr``, when called, before the first request.
    """
    m, n = shape
    b = np.asarray(b, dtype=np.float64)
    if b.shape != (m,):
        raise InputError(f"the right-hand side must have shape ({m},) to match A, got {b.shape}.")
    if not np.isfinite(b).all():
        raise InputError("the right-hand side must be finite.")
    if not (tol >= 0):
        raise InputError(f"tol must be a number >= 0, got {tol}.")
    if int(maxit) != maxit or maxit < 0:
        raise InputError(f"maxit must be a whole number >= 0, got {maxit}.")
    index = None if rows is None else _row_indices(rows, m)
    return _lsqr(dtype, n, b, tol, maxit, index)


def _lsqr(dtype: np.dtype, n: int, b: np.ndarray, tol: float, maxit: int, index: np.ndarray | None):
    eps = float(np.finfo(dtype).eps)
    x = np.zeros(n)
    n2b = _norm(b)
    if n2b == 0:
        return _before_iterating(LsqrResult(x, 0, 0.0, LsqrFlag.RESIDUAL, 0.0), b, index)
    beta = n2b
    u = (b / beta).astype(dtype)
    v = yield TRANSPOSED, u
    alpha = _norm(v)
    if alpha == 0:
        return _before_iterating(LsqrResult(x, 0, 1.0, LsqrFlag.NORMAL_EQUATIONS, 0.0), b, index)
    v /= alpha

    tolb = tol * n2b
    normr = beta
    normar = alpha * beta
    norma = 0.0
    c, s, phibar = 1.0, 0.0, beta
    d = np.zeros(n)
    ddnorm = 0.0  # sum of |d_j|^2 over the steps taken, for acond
    stag = 0
    full: LsqrResult | None = None  # MATLAB's result, once its rules have stopped
    restricted: LsqrResult | None = None
    if index is not None:
        r_rows = b[index].copy()  # b_rows - A_rows x, updated with x
        w_rows = np.zeros(index.size)  # (A d)_rows
        n2b_rows = _norm(r_rows)

    def acond() -> float:
        return norma * math.sqrt(ddnorm)

    def converged(residual_met: bool) -> LsqrFlag | None:
        if residual_met:
            return LsqrFlag.RESIDUAL
        if normar <= tol * norma * normr:
            return LsqrFlag.NORMAL_EQUATIONS
        return None

    def stop(flag: LsqrFlag | None, iterations: int, *, final: bool = False) -> LsqrResult | None:
        """The result once both rules have stopped (None while one goes on); a ``flag`` given stops
        every rule still going (stagnation), ``final`` marks the test after ``maxit``.
        """
        nonlocal full, restricted
        if full is None:
            reason = converged(normr <= tolb) if flag is None else flag
            if reason is None and final:
                reason = LsqrFlag.MAXIT
            if reason is not None:
                full = LsqrResult(x if index is None else x.copy(), iterations, normr / n2b, reason, normar, acond())
        if index is None:
            return full
        if restricted is None:
            normr_rows = _norm(r_rows)
            reason = converged(normr_rows <= tol * n2b_rows) if flag is None else flag
            if reason is None and final:
                reason = LsqrFlag.MAXIT
            if reason is not None:
                relres_rows = normr_rows / n2b_rows if n2b_rows else 0.0
                restricted = LsqrResult(x.copy(), iterations, relres_rows, reason, normar, acond())
        if full is None or restricted is None:
            return None
        return LsqrResult(full.x, full.iterations, full.relres, full.flag, full.normar, full.acond, restricted)

    for i in range(1, int(maxit) + 1):
        product_v = yield PRODUCT, v
        u = product_v - alpha * u
        beta = _norm(u)
        if beta != 0:
            u /= beta
        norma = math.hypot(norma, alpha, beta)
        result = stop(None, i - 1)
        if result is not None:
            return result

        thet = -s * alpha
        rhot = c * alpha
        rho = math.hypot(rhot, beta)
        c = rhot / rho
        s = -beta / rho
        phi = c * phibar
        phibar = s * phibar
        d = (v - thet * d) / rho
        norm_d = _norm(d)
        stag = stag + 1 if abs(phi) * norm_d < eps * _norm(x) else 0
        if stag >= STAGNATION_STEPS:
            return stop(LsqrFlag.STAGNATION, i - 1)

        x += phi * d
        ddnorm += norm_d**2
        if index is not None:
            w_rows = (product_v[index] - thet * w_rows) / rho
            r_rows -= phi * w_rows
        normr *= abs(s)
        v = (yield TRANSPOSED, u) - beta * v
        alpha = _norm(v)
        if alpha != 0:
            v /= alpha
        normar = alpha * abs(s * phi)

    return stop(None, int(maxit), final=True)


def _before_iterating(result: LsqrResult, b: np.ndarray, index: np.ndarray | None) -> LsqrResult:
    """``result`` (``x = 0``, stopped before any iteration), with ``x = 0`` as its restricted result too
    when rows are given: relres 1 on the rows, or 0 where ``b_rows = 0``.
    """
    if index is None:
        return result
    restricted = LsqrResult(result.x.copy(), 0, float(b[index].any()), result.flag, result.normar)
    return LsqrResult(result.x, 0, result.relres, result.flag, result.normar, restricted=restricted)
