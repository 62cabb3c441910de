"""Fitted value iteration with a linear network ``J_k(phi) = r_k . phi`` (``docs/guide/task.md``).

Backwards from ``r_N = 0``: the targets are ``beta_i = g(i) + min_u |E[J_{k+1}(phi(next))]|``
(the published code's absolute value, with the task's leaving-D rules), and ``r_k`` is the
least-squares fit of the training states' targets. The fitted policy takes
``argmin_u E[J_{k+1}(phi(next))]`` (no absolute value) at every state.

A target of ``OUTSIDE_PENALTY`` or more (a state whose every control can leave D) dominates the
norm of the targets, and with it the relative residual the fit is judged by. With
``feasible=True`` every period also reports the fit of its feasible targets (those below
``OUTSIDE_PENALTY``) alone: their relative residual and, for LSQR, the iterations until it is
within ``tol``, run on in the same pass as the period's fit (which stays the paper's).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import LinearOperator

from ..infra.cache import Cache
from ..infra.errors import InputError, check_integer, check_number, echo
from ..model.solvers import choose, evaluate_policy, validate_horizon
from ..model.task import OUTSIDE_PENALTY, TrackingTask
from .least_squares import check_solver, make_solver
from .tiled import all_finite, matvec

PARTIAL_FRACTION = 0.78


@dataclass(frozen=True)
class FittedValues:
    """Result of fitted value iteration over ``N`` periods.

    Attributes
    ----------
    controls : ndarray of int8, shape (N, n)
        ``controls[k]``: the fitted policy at period k (control indices, all states).
    values : ndarray of shape (N + 1, n)
        ``values[k]``: the network's cost-to-go ``Phi_k r_k`` at every state (``values[N] = 0``).
    iterations : ndarray of int64, shape (N,), or None
        ``iterations[k]``: LSQR iterations at period k (None for the direct solver, which has none, as
        the least-squares fit says).
    relres : ndarray of shape (N,)
        ``relres[k]``: ``|beta - Phi r| / |beta|`` on the training states.
    training : ndarray of int
        Sorted indices of the training states.
    relres_feasible : ndarray of shape (N,), or None
        With ``feasible``: ``relres_feasible[k]``, the relative residual on the training states' feasible
        targets (below ``OUTSIDE_PENALTY``) of the fit to them (LSQR: stopped by its residual rule on
        those targets); None without.
    iterations_feasible : ndarray of int64, shape (N,), or None
        With ``feasible`` and LSQR: ``iterations_feasible[k]``, the LSQR iterations of that fit; None
        for the direct solver or without ``feasible``.
    acond : ndarray of shape (N,), or None
        With LSQR: ``acond[k]``, LSQR's running estimate of the condition number of that period's
        design matrix on the training states (Frobenius norms, from below); None for the direct solver.
    """

    controls: np.ndarray
    values: np.ndarray
    iterations: np.ndarray | None
    relres: np.ndarray
    training: np.ndarray
    relres_feasible: np.ndarray | None = None
    iterations_feasible: np.ndarray | None = None
    acond: np.ndarray | None = None

    @property
    def total_iterations(self) -> int | None:
        """LSQR iterations over every period (None for the direct solver)."""
        return None if self.iterations is None else int(self.iterations.sum())

    @property
    def total_iterations_feasible(self) -> int | None:
        """LSQR iterations over every period of the fits to the feasible targets (None for the direct
        solver or without ``feasible``).
        """
        return None if self.iterations_feasible is None else int(self.iterations_feasible.sum())

    def policy_cost(self, task: TrackingTask) -> np.ndarray:
        """Expected total cost of the fitted policy from every start, by exact policy evaluation.

        Parameters
        ----------
        task : TrackingTask
            The task the policy was fitted on.

        Returns
        -------
        ndarray of shape (n,)
            Expected cost over all ``N`` periods of every start state at period 0.
        """
        return evaluate_policy(task, self.controls, len(self.controls))[0]


def check_fraction(fraction: float) -> float:
    """Check the share of the states that a training set takes.

    Parameters
    ----------
    fraction : float
        The training fraction.

    Returns
    -------
    float
        ``fraction`` as a Python float.

    Raises
    ------
    InputError
        Unless ``fraction`` is a number in (0, 1].
    """
    return check_number("the training fraction", fraction, 0.0, 1.0, open_low=True)


def check_fit_options(solver: str, tol: float, maxit: int) -> None:
    """Check the least-squares options of fitted value iteration.

    Parameters
    ----------
    solver : str
        Name of the least-squares solver, ``"lsqr"`` or ``"direct"``.
    tol : float
        LSQR tolerance.
    maxit : int
        Most LSQR iterations per period.

    Raises
    ------
    InputError
        For an unknown solver, ``tol`` outside [0, 1] or ``maxit`` below 1.
    """
    check_solver(solver)
    check_number("tol", tol, 0.0, 1.0)
    check_integer("maxit", maxit, 1)


def partial_training_set(task: TrackingTask, fraction: float = PARTIAL_FRACTION) -> np.ndarray:
    """The published code's partial training set of ``floor(fraction n)`` states.

    The first such states in state order among those with ``a_x >= 0 or a_y >= 0``, topped up in
    state order from the others.

    Parameters
    ----------
    task : TrackingTask
        The task whose states are chosen.
    fraction : float, default 0.78
        Share of the ``n`` states to take, in (0, 1].

    Returns
    -------
    ndarray of int, shape (floor(fraction n),)
        The chosen state indices, sorted.

    Raises
    ------
    InputError
        If ``fraction`` is not a number in (0, 1].
    """
    size = int(np.floor(check_fraction(fraction) * task.n_states))
    ahead = (task.a >= 0).any(axis=1)
    order = np.concatenate([np.flatnonzero(ahead), np.flatnonzero(~ahead)])
    return np.sort(order[:size])


def training_indices(training: Sequence[int] | np.ndarray, n_states: int) -> np.ndarray:
    """The training states as sorted unique state indices.

    Parameters
    ----------
    training : sequence of int or ndarray of int
        State indices, in any order, repeats allowed.
    n_states : int
        Number of states ``n`` of the task.

    Returns
    -------
    ndarray of int
        The indices, sorted, each once.

    Raises
    ------
    InputError
        If ``training`` is empty or holds anything but integers in [0, n).
    """
    train = np.unique(np.asarray(training))
    if train.size == 0 or not np.issubdtype(train.dtype, np.integer) or train[0] < 0 or train[-1] >= n_states:
        raise InputError(
            f"training must list state indices in [0, {n_states}), got {echo(np.asarray(training).tolist())}."
        )
    return train


def targets(task: TrackingTask, next_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The regression targets of one period of fitted value iteration, and the scores of its controls.

    Parameters
    ----------
    task : TrackingTask
        The task.
    next_values : ndarray of shape (n,)
        The network's cost-to-go ``J_{k+1}`` of every state at the next period.

    Returns
    -------
    beta : ndarray of shape (n,)
        The targets ``g + min_u |E[J_{k+1}(next)]|`` of every state.
    expected : ndarray of shape (n, 3)
        ``E[J_{k+1}(next)]`` per state and control, leaving-D rules applied (the fitted policy takes its argmin).
    """
    expected = task.expected_next(next_values)
    return task.cost + np.abs(expected).min(axis=1), expected


def check_design(task: TrackingTask, phi: np.ndarray | LinearOperator) -> None:
    """Check a design matrix (or operator) for ``task``: one row per state, finite entries.

    Parameters
    ----------
    task : TrackingTask
        The task whose states the rows stand for.
    phi : ndarray of shape (n, m), or LinearOperator
        The design matrix or operator.

    Raises
    ------
    InputError
        If ``phi`` is not 2-D with ``task.n_states`` rows, or is an array with entries that are not finite.
    """
    if phi.ndim != 2 or phi.shape[0] != task.n_states:
        raise InputError(f"a design matrix must have one row per state ({task.n_states}), got shape {phi.shape}.")
    if isinstance(phi, np.ndarray) and not all_finite(phi):
        raise InputError("the design matrix has entries that are not finite (NaN or inf); give finite features.")


def fitted_value_iteration(
    task: TrackingTask,
    features: np.ndarray | Sequence[np.ndarray],
    horizon: int,
    *,
    solver: str = "lsqr",
    training: np.ndarray | None = None,
    tol: float = 1e-6,
    maxit: int = 50000,
    progress: Callable[[int], None] | None = None,
    feasible: bool = False,
    cache: Cache | None = None,
) -> FittedValues:
    """Run fitted value iteration over ``horizon`` periods, backwards from ``r_N = 0``.

    Parameters
    ----------
    task : TrackingTask
        The task.
    features : ndarray of shape (n, m), or sequence of them
        The design matrix of all states (one row of m features per state, in state order), or a
        sequence of ``horizon`` of them, one image per period (``features[k]`` represents period k).
        With every state trained on and ``solver="lsqr"``, a float64 linear operator may stand for a matrix.
    horizon : int
        Number of periods ``N`` >= 1.
    solver : {"lsqr", "direct"}, default "lsqr"
        Least-squares solver of every period's fit: the paper's LSQR, or the factorise-once direct solver.
    training : sequence of int or ndarray of int, optional
        The states whose targets are fitted (default: all; under constrained semantics dead states are
        always left out).
    tol : float, default 1e-6
        LSQR tolerance, in [0, 1].
    maxit : int, default 50000
        Most LSQR iterations per period.
    progress : callable, optional
        Called as ``progress(1)`` after each period.
    feasible : bool, default False
        Also fit each period's feasible targets (below ``OUTSIDE_PENALTY``) to ``tol`` and report
        ``relres_feasible`` (and ``iterations_feasible`` for LSQR, which runs on in the same pass);
        the fit that sets the cost-to-go is the same either way.
    cache : Cache, optional
        Where the direct solver keeps a large Gram matrix and its factor, for the next fit of the same design
        matrix (``least_squares.gram_and_factor``); None: nothing is stored.

    Returns
    -------
    FittedValues
        The fitted policy, the network's cost-to-go, and the iterations and residuals of every period.

    Raises
    ------
    InputError
        For an invalid horizon or option, a number of design matrices other than ``horizon``, a design
        matrix without one row per state or with entries that are not finite, invalid training indices,
        or a design operator with training states that are not all the states.
    """
    validate_horizon(horizon)
    check_fit_options(solver, tol, maxit)
    per_period = features if isinstance(features, Sequence) else [features] * horizon
    if len(per_period) != horizon:
        raise InputError(f"give one design matrix per period ({horizon}), got {len(per_period)}.")
    for phi in {id(phi): phi for phi in per_period}.values():  # each distinct matrix once
        check_design(task, phi)
    train = np.arange(task.n_states) if training is None else training_indices(training, task.n_states)
    train = train[task.allowed[train].any(axis=1)]
    solvers: dict[int, object] = {}
    n = task.n_states
    controls = np.empty((horizon, n), dtype=np.int8)
    values = np.zeros((horizon + 1, n))
    iterations = np.zeros(horizon, dtype=np.int64)
    acond = np.zeros(horizon)
    relres = np.zeros(horizon)
    relres_feasible = np.zeros(horizon) if feasible else None
    iterations_feasible = np.zeros(horizon, dtype=np.int64) if feasible else None
    for k in range(horizon - 1, -1, -1):
        beta, expected = targets(task, values[k + 1])
        controls[k] = choose(expected)[0]
        phi = per_period[k]
        if id(phi) not in solvers:
            if len(train) != n and not isinstance(phi, np.ndarray):
                raise InputError("a design operator cannot be restricted to training states; use operator 'dense'.")
            rows = phi if len(train) == n else phi[train]  # no copy of a full design matrix
            solvers[id(phi)] = make_solver(solver, rows, tol=tol, maxit=maxit, cache=cache)
        result = solvers[id(phi)].solve(beta[train], beta[train] < OUTSIDE_PENALTY if feasible else None)
        values[k] = result.predictions if len(train) == n else matvec(phi, result.x)
        iterations[k] = result.iterations or 0
        acond[k] = result.acond or 0.0
        relres[k] = result.relres
        if feasible:
            relres_feasible[k] = result.rows_relres
            iterations_feasible[k] = result.rows_iterations or 0
        if progress is not None:
            progress(1)
    lsqr_counts = solver == "lsqr"
    return FittedValues(
        controls,
        values,
        iterations if lsqr_counts else None,
        relres,
        train,
        relres_feasible,
        iterations_feasible if lsqr_counts else None,
        acond if lsqr_counts else None,
    )
