"""The tracking task (``docs/guide/task.md``): a controllable Markov chain held as arrays.

A state is ``(a, b)``: ``a = c - t`` (tracker minus target) in ``D = {-R..R}^2`` and ``b``
the target's previous move. Successor indices, probabilities and costs are precomputed
once so that every solver works on whole arrays, never on one state at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..infra.errors import InputError, check_integer, check_number, echo, unknown

MOVES = np.array([(0, 1), (0, 0), (1, 1)])
"""Target moves ``T = [r, s, d]``, in the order of ``docs/guide/task.md``."""
MOVE_NAMES = ("r", "s", "d")
CONTROLS = np.array([(1, 0), (0, 1), (0, 0)])
"""Tracker controls ``U``, in the order of ``docs/guide/task.md``; argmins keep the first minimiser
in this order."""
PROBABILITY_FLOOR = 1e-10
"""Transitions with probability at or below this do not exist."""
OUTSIDE_PENALTY = 1e6
"""Reference semantics: the running sum becomes this when a successor leaves ``D``."""
BOUNDARIES = ("reference", "constrained")
OPTIMAL_START = ((0, 1), (0, 0))
GREEDY_START = ((0, 0), (0, 0))
"""The paper's standard starts: the first state of the optimal (Table t2) and greedy (t3) cycles."""
OUTSIDE = -1
"""Successor index of a move that leaves ``D``."""


def chain_matrix(p: float) -> np.ndarray:
    """The target's Markov chain over its moves ``T = [r, s, d]``: r->r p, r->s 1-p, s->d 1, d->r 1.

    Parameters
    ----------
    p : float
        Chain parameter in [0, 1]: the probability that move r is followed by r again.

    Returns
    -------
    ndarray of shape (3, 3)
        ``P[b, b2]``, the probability that move ``b2`` follows move ``b`` (indices in ``MOVES`` order).
    """
    return np.array([[p, 1.0 - p, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def n_states_for_radius(radius: int) -> int:
    """Number of states of the task of radius ``R``: ``n = 3 (2R+1)^2``.

    Parameters
    ----------
    radius : int
        ``R``: positions ``a`` range over ``D = {-R..R}^2``.

    Returns
    -------
    int
        The ``(2R+1)^2`` positions times the three previous target moves.
    """
    return 3 * (2 * radius + 1) ** 2


def radius_for_states(n_states: int) -> int:
    """The radius whose task has exactly ``n_states`` states.

    Parameters
    ----------
    n_states : int
        A state count ``3 (2R+1)^2`` with ``R >= 1`` (27, 75, 147, ...).

    Returns
    -------
    int
        The radius ``R``.

    Raises
    ------
    InputError
        If ``n_states`` is not an integer >= 1 or not such a count; the message names the nearest valid counts.
    """
    n_states = check_integer("the number of states", n_states, 1)
    radius = max(0, (math.isqrt(n_states // 3) - 1) // 2)  # exact for integers of any size
    if radius >= 1 and n_states_for_radius(radius) == n_states:
        return radius
    below = max(1, radius if n_states_for_radius(radius) < n_states else radius - 1)
    nearest = sorted({n_states_for_radius(r) for r in (below, below + 1)})
    raise InputError(
        f"{echo(n_states)} is not a valid number of states (3(2R+1)^2 with R >= 1); "
        f"the nearest valid counts are {' and '.join(map(echo, nearest))}."
    )


def validate_parameters(radius: int, p: float, boundary: str = "reference") -> None:
    """Check the parameters of a ``TrackingTask``.

    Parameters
    ----------
    radius : int
        Must be an integer >= 1 (an integral float is accepted).
    p : float
        Must be a real number in [0, 1].
    boundary : str, default "reference"
        Must be one of ``BOUNDARIES``.

    Raises
    ------
    InputError
        Naming the first parameter that is not as required.
    """
    check_integer("radius", radius, 1)
    check_number("p", p, 0.0, 1.0)
    if boundary not in BOUNDARIES:
        raise unknown("boundary mode", boundary, BOUNDARIES)


@dataclass(frozen=True)
class TrackingTask:
    """The benchmark task for radius ``R``, chain parameter ``p`` and a boundary mode.

    ``boundary="reference"`` reproduces the published code (``docs/guide/task.md``, "Boundary modes");
    ``"constrained"`` allows a control only if every successor stays in ``D``.
    The per-state arrays (``a``, ``cost``, ``successors``, ...) are computed on first use and kept.

    Attributes
    ----------
    radius : int
        ``R``: positions ``a`` (tracker minus target) range over ``D = {-R..R}^2``; an integer >= 1.
    p : float
        Chain parameter in [0, 1]: the probability that target move r is followed by r again.
    boundary : {"reference", "constrained"}, default "reference"
        What a successor that leaves ``D`` does (see ``expected_next``).

    Raises
    ------
    InputError
        On construction, if a parameter is invalid (see ``validate_parameters``).
    """

    radius: int
    p: float
    boundary: str = "reference"

    def __post_init__(self) -> None:
        validate_parameters(self.radius, self.p, self.boundary)
        object.__setattr__(self, "radius", int(self.radius))  # 2.0 and np.int64(2) are radius 2
        object.__setattr__(self, "p", float(self.p))

    @property
    def side(self) -> int:
        """Positions per axis of ``D``: ``2R + 1``."""
        return 2 * self.radius + 1

    @property
    def n_states(self) -> int:
        """Number of states ``n = 3 (2R+1)^2``."""
        return n_states_for_radius(self.radius)

    @cached_property
    def positions(self) -> np.ndarray:
        """All ``a`` in ``D``, ascending lexicographic order of ``(a_x, a_y)``: shape (side^2, 2)."""
        r = np.arange(-self.radius, self.radius + 1)
        ax, ay = np.meshgrid(r, r, indexing="ij")
        return np.column_stack([ax.ravel(), ay.ravel()])

    @cached_property
    def a(self) -> np.ndarray:
        """Position of every state, shape (n, 2)."""
        return np.repeat(self.positions, 3, axis=0)

    @cached_property
    def move(self) -> np.ndarray:
        """Index into ``MOVES`` of every state's previous target move, shape (n,)."""
        return np.tile(np.arange(3), len(self.positions))

    @property
    def b(self) -> np.ndarray:
        """Previous target move of every state, shape (n, 2)."""
        return MOVES[self.move]

    @cached_property
    def cost(self) -> np.ndarray:
        """Cost of a period ``g(i) = |a|^2``, shape (n,)."""
        return (self.a**2).sum(axis=1).astype(float)

    @cached_property
    def probabilities(self) -> np.ndarray:
        """``p(b2 | b_i)`` for every state and next move in ``T`` order, shape (n, 3)."""
        return chain_matrix(self.p)[self.move]

    @cached_property
    def exists(self) -> np.ndarray:
        """Which transitions exist (probability above the floor), shape (n, 3)."""
        return self.probabilities > PROBABILITY_FLOOR

    @cached_property
    def successors(self) -> np.ndarray:
        """Index of the next state for every (state, control, next move), OUTSIDE if it leaves D.

        Shape (n, 3 controls, 3 moves).
        """
        nxt = self.a[:, None, None, :] + CONTROLS[None, :, None, :] - MOVES[None, None, :, :]
        inside = (np.abs(nxt) <= self.radius).all(axis=-1)
        position = (nxt[..., 0] + self.radius) * self.side + (nxt[..., 1] + self.radius)
        index = position * 3 + np.arange(3)[None, None, :]
        return np.where(inside, index, OUTSIDE)

    @cached_property
    def leaves(self) -> np.ndarray:
        """Whether an existing transition leaves D, shape (n, 3 controls, 3 moves)."""
        return (self.successors == OUTSIDE) & self.exists[:, None, :]

    @cached_property
    def allowed(self) -> np.ndarray:
        """Controls allowed at each state, shape (n, 3): all of them under reference semantics."""
        if self.boundary == "reference":
            return np.ones((self.n_states, 3), dtype=bool)
        return ~self.leaves.any(axis=2)

    def index(self, a: tuple[int, int], b: tuple[int, int]) -> int:
        """Index of the state ``(a, b)``, the inverse of ``state``.

        Parameters
        ----------
        a : tuple of (int, int)
            Position ``(a_x, a_y)``, tracker minus target, in ``D``.
        b : tuple of (int, int)
            The target's previous move, one of ``MOVES``.

        Returns
        -------
        int
            ``3 * position + move``: the position's index in ``positions``, the move's in ``MOVES``.

        Raises
        ------
        InputError
            If ``b`` is not a target move or ``a`` lies outside ``D``.
        """
        matches = np.flatnonzero((MOVES == np.asarray(b)).all(axis=1))
        if len(matches) == 0:
            raise InputError(f"{echo(tuple(np.asarray(b).tolist()))} is not a target move; moves are {MOVES.tolist()}.")
        ax, ay = a
        if max(abs(ax), abs(ay)) > self.radius:
            raise InputError(
                f"position {echo(tuple(np.asarray(a).tolist()))} lies outside D = {{-{self.radius}..{self.radius}}}^2."
            )
        return int(((ax + self.radius) * self.side + (ay + self.radius)) * 3 + int(matches[0]))

    def state(self, index: int) -> tuple[tuple[int, int], tuple[int, int]]:
        """The ``(a, b)`` pair of a state index, the inverse of ``index``.

        Parameters
        ----------
        index : int
            State index in ``[0, n)``.

        Returns
        -------
        a : tuple of (int, int)
            Position, tracker minus target.
        b : tuple of (int, int)
            The target's previous move.
        """
        return tuple(int(v) for v in self.a[index]), tuple(int(v) for v in self.b[index])

    def _operator(self, weights: np.ndarray):
        """Sparse (3n x n) matrix whose row ``u*n + i`` holds the weights of state i, control u."""
        from scipy.sparse import csr_matrix

        n = self.n_states
        rows = (np.arange(3)[None, :, None] * n + np.arange(n)[:, None, None]).repeat(3, axis=2)
        keep = weights > 0
        return csr_matrix((weights[keep], (rows[keep], self.successors[keep])), shape=(3 * n, n))

    @cached_property
    def _control_operator(self) -> tuple:
        """Operator and offsets (3 controls, n) that give ``expected_next`` (the DP and FVI rule)."""
        inside = self.exists[:, None, :] & ~self.leaves
        if self.boundary == "constrained":
            offset = np.where(self.allowed, 0.0, np.inf)
        else:
            # The running sum restarts at the penalty after the last move that leaves D.
            j = np.arange(3)
            last_leave = np.where(self.leaves, j, -1).max(axis=2)
            inside &= j[None, None, :] > last_leave[:, :, None]
            offset = np.where(last_leave >= 0, OUTSIDE_PENALTY, 0.0)
        return self._operator(np.where(inside, self.probabilities[:, None, :], 0.0)), np.ascontiguousarray(offset.T)

    @cached_property
    def _evaluation_operator(self) -> tuple:
        """Operator and offsets of policy evaluation: leaving D adds nothing (reference) or inf."""
        inside = self.exists[:, None, :] & ~self.leaves
        offset = np.where(self.leaves.any(axis=2) & (self.boundary == "constrained"), np.inf, 0.0)
        return self._operator(np.where(inside, self.probabilities[:, None, :], 0.0)), offset

    def expected_next(self, values: np.ndarray) -> np.ndarray:
        """Per state and control, the expectation of ``values`` over the next state, with the leaving-D rules.

        Reference: successors are added in ``T`` order and one outside ``D`` REPLACES the running
        sum by ``OUTSIDE_PENALTY`` (later ones keep adding). Constrained: a control that can leave
        ``D`` gets ``inf``. Dynamic programming and fitted value iteration both score controls so.

        Parameters
        ----------
        values : ndarray of shape (n,)
            Cost-to-go of every state at the next period.

        Returns
        -------
        ndarray of shape (n, 3)
            One column per control in ``CONTROLS`` order: a view of a (3, n) array whose rows are the controls.
        """
        operator, offset = self._control_operator
        scores = (operator @ np.asarray(values, dtype=float)).reshape(3, -1)
        scores += offset
        return scores.T

    def policy_operator(self, controls: np.ndarray) -> tuple:
        """Transition matrix ``P_mu`` and offsets of a policy with one control per state (policy evaluation).

        A successor outside D contributes nothing under reference semantics; under constrained
        semantics the offset is inf where the control can leave D.

        Parameters
        ----------
        controls : ndarray of shape (n,)
            Control index (0, 1 or 2, into ``CONTROLS``) of every state.

        Returns
        -------
        transitions : scipy.sparse.csr_matrix of shape (n, n)
            ``P_mu[i, j]``, the probability of moving from state i to state j under the policy.
        offset : ndarray of shape (n,)
            Added to each state's expected next value: 0, or inf where the control can leave D (constrained).
        """
        operator, offset = self._evaluation_operator
        rows = np.arange(self.n_states)
        controls = np.asarray(controls, dtype=np.intp)
        return operator[controls * self.n_states + rows], offset[rows, controls]
