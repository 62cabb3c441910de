"""Exact solvers on the tracking task: dynamic programming, greedy, policy evaluation.

Everything works on whole arrays of states; the only Python loops run over periods and
over the three target moves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..infra.errors import InputError, check_integer, echo
from ..infra.resources import Needs, value_tables
from .task import CONTROLS, MOVES, OUTSIDE, TrackingTask

DEAD = -1
"""Control recorded for a state with no allowed control (constrained mode); its value is inf."""

Policy = np.ndarray | Callable[[int], np.ndarray]
"""A policy: controls per state ``(n,)`` (stationary), per period and state ``(N, n)``, or a
function of the period returning ``(n,)``."""


@dataclass(frozen=True)
class DynamicProgram:
    """Finite-horizon optimum found by backward induction.

    Attributes
    ----------
    values : ndarray of shape (N + 1, n)
        ``values[k]`` is the optimal cost-to-go of every state from period k on (``values[N] = 0``);
        inf where no control is allowed (constrained mode).
    controls : ndarray of int8, shape (N, n)
        ``controls[k]`` is the optimal control index at period k (``DEAD`` where none is allowed).
    """

    values: np.ndarray
    controls: np.ndarray


def validate_horizon(horizon: int) -> None:
    """Check a number of periods.

    Parameters
    ----------
    horizon : int
        Number of periods ``N``.

    Raises
    ------
    InputError
        If ``horizon`` is not an integer >= 1.
    """
    check_integer("horizon", horizon, 1)


def choose(scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First minimiser over the controls of every state, and its value.

    Ties go to the first control in ``CONTROLS`` order. Three whole-column comparisons
    (``argmin`` over rows of three runs a loop per state).

    Parameters
    ----------
    scores : ndarray of shape (n, 3)
        A score (expected cost-to-go) per state and control; inf for a control that is not allowed.

    Returns
    -------
    controls : ndarray of int, shape (n,)
        Index of the minimising control, ``DEAD`` where every score is inf.
    best : ndarray of shape (n,)
        The least score of each state.
    """
    first, second, third = scores.T
    best = np.minimum(first, second)
    np.minimum(best, third, out=best)
    controls = np.where(second == best, 1, 2)
    controls[first == best] = 0
    controls[best == np.inf] = DEAD
    return controls, best


def dynamic_programming(task: TrackingTask, horizon: int) -> DynamicProgram:
    """Optimal policy and cost-to-go by backward induction over ``horizon`` periods, terminal cost 0.

    Parameters
    ----------
    task : TrackingTask
        The task; its boundary mode sets the leaving-D rules (see ``TrackingTask.expected_next``).
    horizon : int
        Number of periods ``N`` >= 1.

    Returns
    -------
    DynamicProgram
        Cost-to-go ``values`` of shape (N + 1, n) and optimal ``controls`` of shape (N, n).

    Raises
    ------
    InputError
        If ``horizon`` is not an integer >= 1, or the value tables need more memory than is free
        (outside ``natural_control.infra.resources.without_refusals``).
    """
    validate_horizon(horizon)
    Needs(value_tables(task.n_states, horizon)).check(
        f"dynamic programming on {echo(task.n_states)} states over {horizon} periods"
    )
    values = np.zeros((horizon + 1, task.n_states))
    controls = np.empty((horizon, task.n_states), dtype=np.int8)
    for k in range(horizon - 1, -1, -1):
        controls[k], best = choose(task.expected_next(values[k + 1]))
        np.add(task.cost, best, out=values[k])
    return DynamicProgram(values, controls)


def greedy_scores(task: TrackingTask) -> np.ndarray:
    """The expected next-period cost ``E|a + u - b2|^2`` of every state and control.

    Parameters
    ----------
    task : TrackingTask
        The task; ``D`` plays no part (a successor outside it is scored like any other).

    Returns
    -------
    ndarray of shape (n, 3)
        One column per control in ``CONTROLS`` order.
    """
    nxt = task.a[:, None, None, :] + CONTROLS[None, :, None, :] - MOVES[None, None, :, :]
    return (task.probabilities[:, None, :] * (nxt**2).sum(axis=-1)).sum(axis=2)


def greedy_controls(task: TrackingTask) -> np.ndarray:
    """The greedy policy: at every state, the control that minimises ``greedy_scores``.

    Reference semantics ignore D altogether; constrained mode chooses among allowed controls.

    Parameters
    ----------
    task : TrackingTask
        The task.

    Returns
    -------
    ndarray of int, shape (n,)
        Control index per state (ties to the first in ``CONTROLS`` order); ``DEAD`` where none is allowed.
    """
    return choose(np.where(task.allowed, greedy_scores(task), np.inf))[0]


def policy_table(policy: Policy, horizon: int, n_states: int) -> np.ndarray:
    """Controls per period and state from any accepted policy form.

    Parameters
    ----------
    policy : Policy
        Controls per state ``(n,)`` (stationary), per period and state ``(N, n)``, or a function of
        the period ``k`` returning ``(n,)``.
    horizon : int
        Number of periods ``N``.
    n_states : int
        Number of states ``n``.

    Returns
    -------
    ndarray of shape (N, n)
        ``table[k, i]``, the control index at period k in state i (a read-only view for a stationary policy).

    Raises
    ------
    InputError
        If the table does not have shape (N, n), or holds a control other than 0, 1, 2 or ``DEAD``.
    """
    if callable(policy):
        table = np.stack([np.asarray(policy(k)) for k in range(horizon)])
    else:
        table = np.asarray(policy)
        if table.ndim == 1:
            table = np.broadcast_to(table, (horizon, len(table)))
    if table.shape != (horizon, n_states):
        raise InputError(
            f"a policy must give one control per state ({n_states}) for each of {horizon} periods, "
            f"got shape {table.shape}."
        )
    if table.size and (table.min() < DEAD or table.max() > 2):
        raise InputError("policy controls must be indices 0, 1, 2 into the control list (or -1 for dead).")
    return table


def crosses(task: TrackingTask, controls: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Which states a policy can move across the border of ``region`` in one period.

    Parameters
    ----------
    task : TrackingTask
        The task.
    controls : ndarray of int, shape (N, n)
        Control index per period and state (``DynamicProgram.controls``, or ``policy_table``'s).
    region : ndarray of bool, shape (n,)
        A set of states.

    Returns
    -------
    ndarray of bool, shape (n,)
        True where, in some period, the state's control has a target move of positive
        probability to a state of D on the other side (a state in ``region`` to one outside it,
        or one outside to one in it). Leaving D does not count.
    """
    n = task.n_states
    after = task.successors[np.arange(n)[None, :], np.where(controls < 0, 0, controls)]  # (N, n, moves)
    possible = task.exists[None, :, :] & (after != OUTSIDE) & (controls >= 0)[:, :, None]
    other = region[np.where(after == OUTSIDE, 0, after)] != region[None, :, None]
    return (possible & other).any(axis=(0, 2))


def evaluate_policy(task: TrackingTask, policy: Policy, horizon: int) -> np.ndarray:
    """Expected total cost of a policy over ``horizon`` periods, by backward recursion.

    A successor outside D contributes nothing under reference semantics and makes the value
    inf under constrained semantics; so does a DEAD control.

    Parameters
    ----------
    task : TrackingTask
        The task.
    policy : Policy
        The controls, in any form ``policy_table`` accepts.
    horizon : int
        Number of periods ``N`` >= 1.

    Returns
    -------
    ndarray of shape (N + 1, n)
        ``values[k]``, the expected cost of every state from period k on (``values[N] = 0``).

    Raises
    ------
    InputError
        If ``horizon`` or ``policy`` is invalid, or the value tables need more memory than is free.
    """
    validate_horizon(horizon)
    Needs(value_tables(task.n_states, horizon)).check(
        f"policy evaluation on {echo(task.n_states)} states over {horizon} periods"
    )
    table = policy_table(policy, horizon, task.n_states)
    values = np.zeros((horizon + 1, task.n_states))
    for k in range(horizon - 1, -1, -1):
        if k == horizon - 1 or not np.array_equal(table[k], table[k + 1]):
            transitions, offset = task.policy_operator(np.maximum(table[k], 0))
            fixed = np.where(table[k] == DEAD, np.inf, task.cost + offset)  # the period's cost, inf where dead
        np.add(fixed, transitions @ values[k + 1], out=values[k])
    return values


def evaluate_discounted(task: TrackingTask, controls: np.ndarray, alpha: float) -> np.ndarray:
    """Discounted infinite-horizon cost of a stationary policy: the solution of ``(I - alpha P_mu) J = g``.

    Leaving-D mass is dropped under reference semantics. Under constrained semantics a state
    whose policy can leave D, is DEAD, or reaches such a state has value inf.

    Parameters
    ----------
    task : TrackingTask
        The task.
    controls : ndarray of shape (n,)
        Control index of every state (``DEAD`` allowed).
    alpha : float
        Discount factor in (0, 1).

    Returns
    -------
    ndarray of shape (n,)
        ``J``, the discounted cost from every start state.

    Raises
    ------
    InputError
        If ``alpha`` is not in (0, 1).
    """
    from scipy.sparse import identity
    from scipy.sparse.linalg import spsolve  # only this solver needs it; it takes as long to import as scipy.sparse

    if not 0.0 < alpha < 1.0:
        raise InputError(f"the discount factor alpha must lie in (0, 1), got {alpha}.")
    controls = np.asarray(controls)
    transitions, offset = task.policy_operator(np.maximum(controls, 0))
    system = (identity(task.n_states, format="csc") - alpha * transitions).tocsc()
    values = spsolve(system, task.cost)
    if task.boundary == "constrained":
        bad = (controls == DEAD) | np.isinf(offset)
        while True:
            grown = bad | (transitions @ bad.astype(float) > 0)
            if (grown == bad).all():
                break
            bad = grown
        values = np.where(bad, np.inf, values)
    return values


def discounted_ratio(p: float, alpha: float) -> float:
    """The greedy policy's discounted cost over the optimal one, in Appendix A3's closed form.

    Parameters
    ----------
    p : float
        Chain parameter of the task.
    alpha : float
        Discount factor in (0, 1).

    Returns
    -------
    float
        ``alpha + alpha^2 / (1 - alpha p)``.
    """
    return alpha + alpha**2 / (1.0 - alpha * p)
