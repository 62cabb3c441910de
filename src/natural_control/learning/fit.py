"""What a least-squares solver of fitted value iteration is (``LeastSquaresSolver``) and gives
back (``Fit``), with the checks and residuals its two solvers share (``least_squares``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from ..infra.errors import InputError


class Fit:
    """A least-squares fit of ``Phi x ~ beta``.

    ``x`` may be given as a function that computes it on first use: fitted value iteration on all
    states needs only the predictions.

    Parameters
    ----------
    x : ndarray of shape (m,), or callable
        The solution, or a function of no arguments that returns it.
    relres : float
        ``|beta - Phi x| / |beta|`` (0 when ``beta = 0``).
    iterations : int or None
        The iterations LSQR took; None for the direct solver.
    predictions : ndarray of shape (n,)
        ``Phi x`` in float64.
    rank : int or None, default None
        The numerical rank of ``Phi`` the direct solver used; None for LSQR.
    rows_relres : float or None, default None
        With rows given to ``solve``: ``|beta_rows - (Phi x')_rows| / |beta_rows|`` (0 when
        ``beta_rows = 0``) of the fit ``x'`` made to the rows' residual rule (the direct solver's
        ``x'`` is ``x``); None without rows.
    rows_iterations : int or None, default None
        The LSQR iterations of ``x'``; None for the direct solver or without rows.
    acond : float or None, default None
        LSQR's running estimate of the condition number ``|Phi|_F |Phi^+|_F`` (from below); None
        for the direct solver.
    """

    def __init__(
        self,
        x: np.ndarray | Callable[[], np.ndarray],
        relres: float,
        iterations: int | None,
        predictions: np.ndarray,
        rank: int | None = None,
        rows_relres: float | None = None,
        rows_iterations: int | None = None,
        acond: float | None = None,
    ) -> None:
        self._x = x
        self.relres = relres
        self.iterations = iterations
        self.predictions = predictions
        self.rank = rank
        self.rows_relres = rows_relres
        self.rows_iterations = rows_iterations
        self.acond = acond

    @property
    def x(self) -> np.ndarray:
        """The solution, computed on first access when it was given as a function."""
        if callable(self._x):
            self._x = self._x()
        return self._x


class LeastSquaresSolver(Protocol):
    """A solver bound to one design matrix, solving ``min |Phi x - beta|`` per call."""

    def solve(self, beta: np.ndarray, rows: np.ndarray | None = None) -> Fit:
        """Least-squares fit of one right-hand side.

        Parameters
        ----------
        beta : ndarray of shape (n,)
            Targets, one per row of the design matrix.
        rows : ndarray of bool, shape (n,), optional
            Rows whose residual gives a second criterion (the fit's ``rows_relres``).

        Returns
        -------
        Fit
            The solution, its relative residual and the predictions ``Phi x``.
        """
        ...


@runtime_checkable
class SlicedMatrix(Protocol):
    """A float32 or float64 matrix read a block at a time, never held whole (``representations.DesignRows``):
    ``M[i:j]`` or ``M[indices]`` its rows, ``M[:, j:k]`` a block of columns, as float arrays.
    """

    shape: tuple[int, int]
    dtype: np.dtype
    ndim: int
    itemsize: int

    def __getitem__(self, key) -> np.ndarray: ...


def float_matrix(Phi: np.ndarray) -> np.ndarray:
    """``Phi`` as a 2-D float32/float64 array, without copying one that already is (a ``SlicedMatrix``
    is given back as it is).

    Parameters
    ----------
    Phi : array_like or SlicedMatrix of shape (n, m)
        The design matrix; a type other than float32 or float64 is converted to float64.

    Returns
    -------
    ndarray or SlicedMatrix of shape (n, m)
        float32 or float64.

    Raises
    ------
    InputError
        If ``Phi`` is not 2-D and non-empty.
    """
    if not isinstance(Phi, np.ndarray) and isinstance(Phi, SlicedMatrix) and Phi.dtype in (np.float32, np.float64):
        return Phi
    Phi = np.asarray(Phi)
    if Phi.ndim != 2 or Phi.size == 0:
        raise InputError(f"the design matrix must be 2-D and non-empty, got shape {Phi.shape}.")
    return Phi if Phi.dtype in (np.float32, np.float64) else Phi.astype(np.float64)


def relres(beta: np.ndarray, predictions: np.ndarray) -> float:
    """The relative residual of a fit.

    Parameters
    ----------
    beta : ndarray of shape (n,)
        The targets.
    predictions : ndarray of shape (n,)
        The fit's ``Phi x``.

    Returns
    -------
    float
        ``|beta - Phi x| / |beta|``, 0 when ``beta = 0``.
    """
    norm = float(np.linalg.norm(beta))
    return float(np.linalg.norm(beta - predictions)) / norm if norm else 0.0


def check_rows(rows: np.ndarray | None, n: int) -> None:
    """Check the rows of a second residual rule given to a solver's ``solve``.

    Parameters
    ----------
    rows : ndarray of bool or None
        The mask, or None for none.
    n : int
        The number of rows of the design matrix.

    Raises
    ------
    InputError
        Unless ``rows`` is None or a boolean mask of shape (n,).
    """
    if rows is not None and (np.shape(rows) != (n,) or np.asarray(rows).dtype != bool):
        raise InputError(f"rows must be a boolean mask of shape ({n},), one per row of the design matrix.")


def rows_relres(beta: np.ndarray, predictions: np.ndarray, rows: np.ndarray | None) -> float | None:
    """The relative residual of a fit on ``rows`` alone (``Fit.rows_relres``).

    Parameters
    ----------
    beta : ndarray of shape (n,)
        The targets.
    predictions : ndarray of shape (n,)
        The fit's ``Phi x``.
    rows : ndarray of bool, shape (n,), or None
        The rows, or None for none.

    Returns
    -------
    float or None
        ``relres`` of the rows, None without rows.
    """
    return None if rows is None else relres(beta[rows], predictions[rows])
