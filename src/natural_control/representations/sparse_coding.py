"""Sparse coding of many signals at once on a precomputed Gram matrix.

``omp_gram`` is orthogonal matching pursuit over a batch of signals (Batch-OMP: Rubinstein,
Zibulevsky and Elad 2008, "Efficient implementation of the K-SVD algorithm using batch orthogonal
matching pursuit"), vectorised across the signals: each step is one sparse-times-dense product
for the correlations of all signals with their residuals, one argmax per signal, and small
triangular updates of each signal's Cholesky factor. It reproduces scikit-learn's
``orthogonal_mp_gram``: the same atom at every step (the same argmax, ties broken in the same
order), the same stopping rules, and the coefficients of the same Cholesky solve, up to rounding.
The correlations are found in float32 and checked against a bound on its rounding error; only
signals whose two largest correlations are too close for float32 are recomputed in float64.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse

_EPS = float(np.finfo(np.float64).eps)  # scikit-learn's ``min_float`` for float64
_ROUNDOFF32 = float(np.finfo(np.float32).eps) / 2  # float32's unit roundoff
_FIRST_CAPACITY = 64  # steps (OMP) or active atoms (LARS) with room in a batch's factors before they grow
_TINY32 = float(np.finfo(np.float32).tiny)  # scikit-learn's guard against division by zero
_EQUALITY = float(np.finfo(np.float32).eps)  # scikit-learn's tolerance on the final penalty
_DEGENERATE = 1e-7  # scikit-learn's smallest Cholesky pivot of an atom it adds
_BLOCK = 64  # signals whose factors are updated together, up to the most atoms among them
_RESORT = 16  # steps between sorts of the signals by their number of atoms


def omp_gram_bytes(atoms: int, nonzeros: int, pixels: int) -> int:
    """Working memory of ``omp_gram`` per signal, in bytes.

    Parameters
    ----------
    atoms : int
        Atoms in the dictionary.
    nonzeros : int
        Most atoms per signal.
    pixels : int
        Length of a signal: no more than ``pixels + 1`` steps run on a dictionary of full rank.

    Returns
    -------
    int
        Bytes per signal, at most: its correlations in float64 and float32, their update, and
        its factors.
    """
    steps = min(nonzeros, atoms, pixels + 1)
    return 8 * (4 * atoms + steps * steps + 3 * steps) + atoms


def omp_gram(gram: np.ndarray, cov: np.ndarray, nonzeros: int, out: np.ndarray | None = None) -> np.ndarray:
    """Orthogonal matching pursuit of many signals on a precomputed Gram matrix.

    Parameters
    ----------
    gram : ndarray of shape (K, K)
        Gram matrix of the atoms, ``D D^T`` for atoms as the rows of ``D``.
    cov : ndarray of shape (n, K)
        Correlations of each signal with the atoms, ``x D^T`` (one signal per row).
    nonzeros : int
        Most atoms per signal, from 1 to ``K``.
    out : ndarray of shape (n, K), optional
        Array to write the codes into.

    Returns
    -------
    ndarray of shape (n, K)
        One code per signal (``out`` when given): the coefficients that
        ``sklearn.linear_model.orthogonal_mp_gram(gram, cov.T, n_nonzero_coefs=nonzeros).T``
        gives, to rounding. A signal stops early, as there, when its largest remaining
        correlation squared is below the float64 epsilon, when that atom is already chosen,
        or when it depends on the chosen atoms.

    Raises
    ------
    ValueError
        If the shapes do not match or ``nonzeros`` is not from 1 to ``K``.
    """
    gram = np.asarray(gram, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    n, atoms = cov.shape
    if gram.shape != (atoms, atoms):
        raise ValueError(
            f"the Gram matrix is {gram.shape}, not ({atoms}, {atoms}) for correlations of shape {cov.shape}."
        )
    if not 1 <= nonzeros <= atoms:
        raise ValueError(f"nonzeros must be from 1 to the {atoms} atoms, not {nonzeros}.")
    if out is None:
        out = np.zeros((n, atoms))
    else:
        out[...] = 0.0
    if n == 0:
        return out
    _Batch(gram, cov, nonzeros).run(out)
    return out


class _Batch:
    """The state of the signals still being coded: one row each, or one column in the factors.

    ``factor_inverse[:t, :t, i]`` is the inverse of signal ``i``'s Cholesky factor ``L`` of the
    Gram matrix of its chosen atoms ``support[i, :t]``; ``forward[:t, i]`` solves
    ``L forward = cov[i, support[i, :t]]``, so the coefficients are ``L^-T forward``.

    The correlations with the residual, ``cov - G_S gamma``, come negated from one sparse
    product with ``[G; cov]``: each signal's row of the sparse factor holds its coefficients and
    a -1 at its own row of ``cov`` (last, so the sum is rounded as ``cov - G_S gamma`` is). The
    product runs in float32 first: where a signal's largest float32 magnitude beats its second
    by more than twice the float32 error bound, the float64 argmax is the same atom, without
    ties; the other signals are recomputed in float64 and chosen among exactly.
    """

    def __init__(self, gram: np.ndarray, cov: np.ndarray, nonzeros: int):
        n, atoms = cov.shape
        self.nonzeros, self.atoms = nonzeros, atoms
        self.gram = gram
        self.flat_gram = np.ascontiguousarray(gram).ravel()
        self.diagonal = np.ascontiguousarray(np.diagonal(gram))
        self.stack = np.concatenate([gram, cov])
        with np.errstate(over="ignore"):  # beyond float32: inf, and those signals are chosen in float64
            self.stack32 = self.stack.astype(np.float32)
        self.cov = self.stack[atoms:]
        # a correlation's float32 error is below a multiple of scale * (sum |gamma| + cov_max)
        self.scale = max(float(np.abs(gram).max()), 1e-300)
        self.cov_max = np.abs(self.cov).max(axis=1) / self.scale
        capacity = min(nonzeros, _FIRST_CAPACITY)
        self.rows = np.arange(n)
        self.low = np.zeros((n, min(nonzeros, atoms)), dtype=bool)  # chosen atoms of index < nonzeros
        self.support = np.empty((n, capacity + 1), dtype=np.int32)  # one more column for the -1's place
        self.factor_inverse = np.zeros((capacity, capacity, n))
        self.forward = np.empty((capacity, n))
        self.coefficients = np.empty((0, n))

    def run(self, out: np.ndarray) -> None:
        """Code every signal and write the codes into ``out`` (zeros beforehand)."""
        for t in range(self.nonzeros):
            if t == 0:
                chosen, best = _choose(self.cov)
                stop = best * best < _EPS
                pivot, row = self.diagonal[chosen], None
            else:
                chosen, column, stop = self.choose_next(t)
                row = np.einsum("ijn,jn->in", self.factor_inverse[:t, :t], column)
                pivot = self.diagonal[chosen] - np.einsum("in,in->n", row, row)
                stop |= pivot <= _EPS
            if stop.any():
                self.finish(np.flatnonzero(stop), t, out)
                keep = ~stop
                self.keep(keep)
                if len(self.rows) == 0:
                    return
                chosen, pivot = chosen[keep], pivot[keep]
                row = None if row is None else row[:, keep]
            self.add(t, chosen, row, np.sqrt(pivot))
            if t + 1 == self.nonzeros:
                break
        self.finish(np.arange(len(self.rows)), self.coefficients.shape[0], out)

    def factor(self, size: int, which: np.ndarray | None = None, dtype: type = np.float64) -> scipy.sparse.csr_array:
        """The sparse factor of signals ``which`` (all when None): ``gamma`` at the chosen atoms, -1 at ``cov``."""
        support = self.support if which is None else self.support[which]
        coefficients = self.coefficients if which is None else self.coefficients[:, which]
        rows = self.rows if which is None else self.rows[which]
        n = len(rows)
        support[:, size] = self.atoms + rows
        data = np.empty((n, size + 1), dtype=dtype)
        data[:, :size] = coefficients.T
        data[:, size] = -1.0
        return scipy.sparse.csr_array(
            (data.ravel(), support[:, : size + 1].ravel(), np.arange(0, n * (size + 1) + 1, size + 1)),
            shape=(n, len(self.stack)),
        )

    def choose_next(self, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The next atom of each signal, its Gram entries with the chosen atoms (one signal a
        column), and whether the signal stops there."""
        with np.errstate(over="ignore", invalid="ignore"):
            magnitude = self.factor(t, dtype=np.float32) @ self.stack32
        np.abs(magnitude, out=magnitude)
        r = np.arange(len(magnitude))
        chosen = magnitude.argmax(axis=1)
        first = magnitude[r, chosen].astype(np.float64)
        magnitude[r, chosen] = -1.0
        second = magnitude[r, magnitude.argmax(axis=1)].astype(np.float64)
        # each correlation sums t + 1 float32 products (gamma_i G, and -cov) of rounded inputs: its
        # error from the float64 one is below (t + 4) u (scale sum |gamma| + max |cov|), u the roundoff
        bound = (t + 5) * _ROUNDOFF32 * self.scale * (np.abs(self.coefficients).sum(axis=0) + self.cov_max[self.rows])
        column = self.flat_gram.take(self.support[:, :t].T + (chosen * self.atoms)[None, :])  # G[chosen, support]
        best = np.abs(self.cov[self.rows, chosen] - np.einsum("in,in->n", self.coefficients, column))
        stop = (best * best < _EPS) | (self.support[:, :t] == chosen[:, None]).any(axis=1)
        with np.errstate(invalid="ignore"):
            unclear = np.flatnonzero(~(first - second > 2 * bound))  # and where float32 overflowed (NaN)
        if len(unclear):
            residual = self.factor(t, unclear) @ self.stack
            exact, exact_best = _choose(residual)
            exact_stop = exact_best * exact_best < _EPS
            support, low = self.support[unclear, :t], self.low[unclear]
            exact_stop |= _ties_a_chosen_atom(residual, support, exact_best)
            exact, exact_stop = _break_ties(residual, support, low, t, exact, exact_best, exact_stop)
            chosen[unclear], stop[unclear] = exact, exact_stop
            column[:, unclear] = self.flat_gram.take(support.T + (exact * self.atoms)[None, :])
        return chosen, column, stop

    def add(self, t: int, chosen: np.ndarray, row: np.ndarray | None, pivot: np.ndarray) -> None:
        """Append atom ``chosen`` to each signal: the factor's new row and the coefficients."""
        if t == self.factor_inverse.shape[0]:
            self.grow()
        inverse, r = self.factor_inverse, np.arange(len(chosen))
        if row is None:
            inverse[0, 0] = 1.0 / pivot
            self.forward[0] = self.cov[self.rows, chosen] / pivot
        else:
            inverse[t, :t] = -np.einsum("in,ijn->jn", row, inverse[:t, :t]) / pivot
            inverse[t, t] = 1.0 / pivot
            residual = self.cov[self.rows, chosen] - np.einsum("in,in->n", row, self.forward[:t])
            self.forward[t] = residual / pivot
        self.support[:, t] = chosen
        low = chosen < self.low.shape[1]
        self.low[r[low], chosen[low]] = True
        # gamma = L^-T forward; the new row of L^-1 adds forward[t] times itself to it
        coefficients = np.empty((t + 1, len(chosen)))
        coefficients[:t] = self.coefficients + self.forward[t] * inverse[t, :t]
        coefficients[t] = self.forward[t] * inverse[t, t]
        self.coefficients = coefficients

    def grow(self) -> None:
        """Room for twice as many steps (at most ``nonzeros``)."""
        old = self.factor_inverse.shape[0]
        capacity = min(self.nonzeros, 2 * old)
        n = len(self.rows)
        support = np.empty((n, capacity + 1), dtype=np.int32)
        support[:, : old + 1] = self.support
        inverse = np.zeros((capacity, capacity, n))
        inverse[:old, :old] = self.factor_inverse
        forward = np.empty((capacity, n))
        forward[:old] = self.forward
        self.support, self.factor_inverse, self.forward = support, inverse, forward

    def finish(self, which: np.ndarray, t: int, out: np.ndarray) -> None:
        """Write the codes of signals ``which`` (``t`` atoms each) into ``out``."""
        if t > 0 and len(which):
            out[self.rows[which, None], self.support[which, :t]] = self.coefficients[:, which].T

    def keep(self, keep: np.ndarray) -> None:
        """Drop the signals that stopped."""
        self.rows, self.low, self.support = self.rows[keep], self.low[keep], self.support[keep]
        self.factor_inverse, self.forward = self.factor_inverse[..., keep], self.forward[:, keep]
        self.coefficients = self.coefficients[:, keep]


def _choose(residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The atom of largest correlation magnitude of each signal (the first by index among equals).

    The largest and the smallest correlation, each with its first index, give it without an
    array of magnitudes."""
    high, low = residual.argmax(axis=1), residual.argmin(axis=1)
    r = np.arange(len(high))
    top, bottom = residual[r, high], -residual[r, low]
    chosen = np.where(top > bottom, high, np.where(bottom > top, low, np.minimum(high, low)))
    return chosen, np.maximum(top, bottom)


def _ties_a_chosen_atom(residual: np.ndarray, support: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Signals whose largest correlation magnitude is also that of a chosen atom.

    scikit-learn keeps the chosen atoms first, so it picks one of them and stops there."""
    return (np.abs(np.take_along_axis(residual, support, axis=1)) == best[:, None]).any(axis=1)


def _break_ties(
    residual: np.ndarray,
    support: np.ndarray,
    low: np.ndarray,
    t: int,
    chosen: np.ndarray,
    best: np.ndarray,
    stop: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The atom scikit-learn chooses among equal magnitudes, where it differs from the first by index.

    scikit-learn swaps each chosen atom into the next leading slot of its arrays, so its argmax
    takes the first of equal magnitudes in that swapped order. After ``t`` steps, that order
    differs from the atoms' own only for the chosen atoms (first) and for the atoms of index
    below ``t`` that were swapped out of the leading slots (``low`` marks the chosen atoms of low
    index): only where one of those ties the largest magnitude is the swapped order replayed."""
    atoms = residual.shape[1]
    width = min(t, low.shape[1])
    displaced = (np.abs(residual[:, :width]) == best[:, None]) & ~low[:, :width]
    suspects = np.flatnonzero(displaced.any(axis=1) & ~stop)
    if len(suspects) == 0:
        return chosen, stop
    tied = np.abs(residual[suspects]) == best[suspects, None]
    several = tied.sum(axis=1) > 1
    suspects, tied = suspects[several], tied[several]
    if len(suspects) == 0:
        return chosen, stop
    order = np.tile(np.arange(atoms), (len(suspects), 1))  # order[i, slot]: the atom there
    slot = order.copy()  # slot[i, atom]: where that atom is
    r = np.arange(len(suspects))
    for i in range(t):
        atom = support[suspects, i].astype(np.intp)
        leaving, target = order[r, i], slot[r, atom]
        order[r, i], order[r, target] = atom, leaving
        slot[r, atom], slot[r, leaving] = i, target
    first = np.where(tied, slot, atoms).argmin(axis=1)  # the equal magnitude in the first slot
    chosen, stop = chosen.copy(), stop.copy()
    chosen[suspects] = first
    stop[suspects] |= slot[r, first] < t
    return chosen, stop


def lasso_lars_gram_bytes(atoms: int, pixels: int) -> int:
    """Working memory of ``lasso_lars_gram`` per signal, in bytes, at most.

    Parameters
    ----------
    atoms : int
        Atoms in the dictionary.
    pixels : int
        Length of a signal: the active set stays below ``pixels + 1`` atoms on a dictionary of full rank.

    Returns
    -------
    int
        Bytes per signal: its correlations, their update, two codes, and the inverse Gram matrix of its atoms.
    """
    steps = min(atoms, pixels + 1) + 1
    return 8 * (8 * atoms + steps * steps + 4 * steps)


def lasso_lars_gram(
    gram: np.ndarray,
    cov: np.ndarray,
    alpha: float,
    n_samples: int,
    max_iter: int = 500,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The lasso of many signals by LARS on a precomputed Gram matrix, all signals a step at a time.

    Each signal follows scikit-learn's LARS path (``lars_path_gram`` with ``method="lasso"``): the
    same atom enters or leaves at each step, with the same step length and the same stopping
    rules, including the interpolation to ``alpha`` at the end. The inverse of the Gram matrix of
    each signal's atoms replaces scikit-learn's Cholesky factor. The few signals where the path
    needs scikit-learn's rarer rules (equal correlations, two atoms leaving at once, a direction it
    must regularise, more active atoms than samples, ``max_iter``) are coded by scikit-learn itself.

    Parameters
    ----------
    gram : ndarray of shape (K, K)
        Gram matrix of the atoms, ``D D^T`` for atoms as the rows of ``D``.
    cov : ndarray of shape (n, K)
        Correlations of each signal with the atoms, ``x D^T`` (one signal per row).
    alpha : float
        The penalty of ``(1 / (2 n_samples)) |x - a D|^2 + alpha |a|_1``, > 0.
    n_samples : int
        Length of a signal.
    max_iter : int, default 500
        Most steps per signal.
    out : ndarray of shape (n, K), optional
        Array to write the codes into.

    Returns
    -------
    ndarray of shape (n, K)
        One code per signal (``out`` when given): the coefficients of
        ``lars_path_gram(Xy=cov[i], Gram=gram, n_samples=n_samples, alpha_min=alpha,
        method="lasso", max_iter=max_iter, return_path=False)``, to rounding.

    Raises
    ------
    ValueError
        If the shapes do not match or ``alpha`` is not > 0.
    """
    gram = np.asarray(gram, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    n, atoms = cov.shape
    if gram.shape != (atoms, atoms):
        raise ValueError(
            f"the Gram matrix is {gram.shape}, not ({atoms}, {atoms}) for correlations of shape {cov.shape}."
        )
    if not alpha > 0:
        raise ValueError(f"alpha must be > 0, not {alpha}.")
    out = np.zeros((n, atoms)) if out is None else out
    if n:
        _Lars(gram, cov, float(alpha), n_samples, max_iter).run(out)
    return out


def _min_positive(x: np.ndarray) -> np.ndarray:
    """scikit-learn's ``min_pos`` of each row: the smallest value > 0, or the largest float if none."""
    return np.min(x, axis=1, where=x > 0, initial=np.finfo(np.float64).max)


class _Lars:
    """The LARS state of the signals still on their path, one row each (``inverse``: one column each).

    Signal ``i``'s active atoms sit in the slots ``occupied[i]`` of ``support`` (a slot freed by
    an atom that leaves takes the next atom that enters; the order of the active set changes
    only the rounding), with their signs in ``signs`` (0 in free slots) and the inverse of their
    Gram matrix in ``inverse[:, :, i]`` (0 in free slots' rows and columns). ``coef`` and
    ``previous`` are the dense codes of this and the previous step, ``correlations`` the
    correlations of the inactive atoms with the residual (0 for the active ones), as
    scikit-learn's ``Cov``. Signals whose codes are written stay in the arrays (``alive`` False)
    until a quarter of them are done; the signals are sorted by their number of slots in use, so
    that a block of them shares the size of its factors.
    """

    def __init__(self, gram: np.ndarray, cov: np.ndarray, alpha: float, n_samples: int, max_iter: int):
        n, atoms = cov.shape
        self.gram, self.cov, self.alpha, self.n_samples, self.max_iter = gram, cov, alpha, n_samples, max_iter
        self.diagonal = np.ascontiguousarray(np.diagonal(gram))
        self.atoms = atoms
        capacity = min(atoms, _FIRST_CAPACITY, n_samples + 1)
        self.rows = np.arange(n)
        self.alive = np.ones(n, dtype=bool)
        self.correlations = cov.copy()
        self.coef, self.previous = np.zeros((n, atoms)), np.zeros((n, atoms))
        self.support = np.zeros((n, capacity), dtype=np.int32)
        self.occupied = np.zeros((n, capacity + 1), dtype=bool)  # one more slot, always free
        self.signs = np.zeros((n, capacity))
        self.extent = np.zeros(n, dtype=np.intp)  # one past the last slot in use
        self.inverse = np.zeros((capacity + 1, capacity + 1, n))
        self.dropped = np.zeros(n, dtype=bool)  # an atom left at the last step, so none enters at this one
        self.previous_alpha = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.intp)

    def run(self, out: np.ndarray) -> None:
        """Follow every signal's path to ``alpha`` and write the codes into ``out``."""
        self.out = out
        step = 0
        while self.alive.any():
            if 4 * np.count_nonzero(self.alive) <= 3 * len(self.alive) or step % _RESORT == 0:
                live = np.flatnonzero(self.alive)
                self.keep(live[np.argsort(self.extent[live], kind="stable")])
            step += 1
            chosen, largest, signed = _choose_signed(self.correlations)
            alpha = largest / self.n_samples
            done = self.alive & (alpha <= self.alpha + _EQUALITY)
            self.finish(done, alpha, out)
            ties = (np.abs(self.correlations) == largest[:, None]).sum(axis=1) > 1
            self.hand_over(self.alive & (ties | (self.steps >= self.max_iter)), out)
            moving = self.add(chosen, signed)  # False where the atom was degenerate: that signal waits
            early = moving & (self.steps > 0) & (self.previous_alpha < alpha)  # scikit-learn stops there
            if early.any():
                out[self.rows[early]] = self.coef[early]
                self.alive &= ~early
                moving &= ~early
            if moving.any():
                self.step(largest, alpha, moving, out)

    def blocks(self):
        """Contiguous blocks of ``_BLOCK`` signals, each with one past its last slot in use."""
        for start in range(0, len(self.rows), _BLOCK):
            rows = slice(start, min(len(self.rows), start + _BLOCK))
            yield rows, int(self.extent[rows].max())

    def add(self, chosen: np.ndarray, signed: np.ndarray) -> np.ndarray:
        """Add atom ``chosen`` to the live signals that dropped none at the last step (scikit-learn's
        Cholesky update, as a block update of the inverse).

        Returns the signals that move on: not those whose atom's pivot is below scikit-learn's
        1e-7, whose correlation is then set to 0, as there, to choose again at the next step."""
        adding = self.alive & ~self.dropped
        moving = self.alive.copy()
        if not adding.any():
            return moving
        capacity = self.support.shape[1]
        if int(self.extent[adding].max()) == capacity:
            if capacity < min(self.atoms, self.n_samples + 1):
                self.grow()
            else:  # no free slot: more atoms than scikit-learn could keep independent; leave these to it
                full = adding & self.occupied[:, :capacity].all(axis=1)
                self.hand_over(full, self.out)
                adding &= ~full
                moving &= ~full
        for rows, top in self.blocks():
            self.add_block(rows, top, chosen[rows], signed[rows], adding[rows], moving[rows])
        return moving

    def add_block(
        self, rows: slice, top: int, chosen: np.ndarray, signed: np.ndarray, adding: np.ndarray, moving: np.ndarray
    ) -> None:
        """``add`` for the signals ``rows`` (no slot in use from ``top``); ``moving`` is updated in place."""
        valid = self.occupied[rows, :top] & adding[:, None]
        column = np.where(valid, self.gram[chosen[:, None], self.support[rows, :top]], 0.0).T  # (top, m)
        inverse = self.inverse[: top + 1, : top + 1, rows]
        v = np.einsum("ijn,jn->in", inverse[:top, :top], column)
        pivot = np.maximum(np.sqrt(np.abs(self.diagonal[chosen] - np.einsum("in,in->n", column, v))), _EPS)
        degenerate = adding & (pivot < _DEGENERATE)
        start = rows.start
        if degenerate.any():
            which = np.flatnonzero(degenerate)
            self.correlations[start + which, chosen[which]] = 0.0
            moving[which] = False
            adding = adding & ~degenerate
            v[:, which] = 0.0
        s = np.where(adding, pivot * pivot, 1.0)
        inverse[:top, :top] += np.einsum("in,jn->ijn", v, v / s)
        a = np.flatnonzero(adding)
        slot = np.argmin(self.occupied[start + a, : top + 1], axis=1)  # the first free slot
        inverse[slot, :top, a] = -(v[:, a] / s[a]).T
        inverse[:top, slot, a] = -v[:, a] / s[a]
        inverse[slot, slot, a] = 1.0 / s[a]
        rows_a = start + a
        self.support[rows_a, slot] = chosen[a]
        self.signs[rows_a, slot] = np.sign(signed[a])
        self.occupied[rows_a, slot] = True
        self.extent[rows_a] = np.maximum(self.extent[rows_a], slot + 1)
        self.correlations[rows_a, chosen[a]] = 0.0

    def step(self, largest: np.ndarray, alpha: np.ndarray, moving: np.ndarray, out: np.ndarray) -> None:
        """Move the signals ``moving`` along their equiangular directions to their next events.

        Every row is computed (those done hold values nobody reads); the few live signals that
        wait (a degenerate atom) get their state back afterwards."""
        waiting = np.flatnonzero(self.alive & ~moving)
        saved = [(a, a[waiting].copy()) for a in (self.coef, self.previous, self.correlations)]
        saved_alpha, saved_steps, saved_dropped = (
            self.previous_alpha[waiting],
            self.steps[waiting],
            self.dropped[waiting],
        )
        top = int(self.extent.max())
        n = len(self.rows)
        valid = self.occupied[:, :top]
        signs = self.signs[:, :top]
        direction = np.zeros((top, n))
        for rows, block_top in self.blocks():
            direction[:block_top, rows] = np.einsum(
                "ijn,jn->in", self.inverse[:block_top, :block_top, rows], signs[rows, :block_top].T
            )
        with np.errstate(divide="ignore", invalid="ignore"):
            aa = 1.0 / np.sqrt(np.einsum("in,in->n", direction, signs.T))
        bad = moving & ~np.isfinite(aa)
        if bad.any():  # scikit-learn regularises the factor here: leave these signals to it
            self.hand_over(bad, out)
        with np.errstate(invalid="ignore"):  # signals already done may have no atoms
            direction = direction.T * aa[:, None]  # (n, top), 0 in free slots
        rows_valid, slots_valid = np.nonzero(valid)
        atoms_valid = self.support[rows_valid, slots_valid]
        counts = np.count_nonzero(valid, axis=1)
        factor = scipy.sparse.csr_array(
            (direction[rows_valid, slots_valid], atoms_valid, np.concatenate([[0], np.cumsum(counts)])),
            shape=(n, self.atoms),
        )
        equiangular = factor @ self.gram
        np.around(equiangular, decimals=np.finfo(np.float64).precision, out=equiangular)
        equiangular[rows_valid, atoms_valid] = np.inf  # the active atoms take no part in the minima
        c, aa_ = largest[:, None], aa[:, None]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g1 = _min_positive((c - self.correlations) / (aa_ - equiangular + _TINY32))
            g2 = _min_positive((c + self.correlations) / (aa_ + equiangular + _TINY32))
            gamma = np.minimum(np.minimum(g1, g2), largest / aa)
            coef_active = np.where(valid, self.coef[np.arange(n)[:, None], self.support[:, :top]], 0.0)
            z = -coef_active / (direction + _TINY32)
        z_min = _min_positive(z)
        dropping = self.alive & moving & (z_min < gamma)
        several = dropping & ((z == z_min[:, None]).sum(axis=1) > 1)
        gamma = np.where(dropping, z_min, gamma)
        # scikit-learn's coef[active] = prev_coef[active] + gamma_ * least_squares
        self.previous, self.coef = self.coef, self.previous
        self.coef[...] = 0.0
        self.previous_alpha[...] = alpha
        self.steps += 1
        self.coef[rows_valid, atoms_valid] = (
            self.previous[rows_valid, atoms_valid] + gamma[rows_valid] * direction[rows_valid, slots_valid]
        )
        equiangular[rows_valid, atoms_valid] = 0.0
        with np.errstate(invalid="ignore", over="ignore"):
            np.multiply(equiangular, gamma[:, None], out=equiangular)
        self.correlations -= equiangular
        self.dropped[...] = False
        for old, values in saved:
            new = self.coef if old is self.previous else self.previous if old is self.coef else old
            new[waiting] = values
        self.previous_alpha[waiting], self.steps[waiting], self.dropped[waiting] = (
            saved_alpha,
            saved_steps,
            saved_dropped,
        )
        if several.any():
            self.hand_over(several, out)
            dropping &= ~several
        which = np.flatnonzero(dropping)
        if len(which):
            self.drop(which, (z[which] == z_min[which, None]).argmax(axis=1))

    def drop(self, which: np.ndarray, slot: np.ndarray) -> None:
        """Remove the atom in ``slot`` of signals ``which``: its correlation comes back from the
        code, as scikit-learn's ``Cov_copy[drop] - Gram_copy[drop] @ coef``, and the inverse loses
        it by a Schur downdate."""
        atom = self.support[which, slot]
        self.correlations[which, atom] = self.cov[self.rows[which], atom] - np.einsum(
            "nk,nk->n", self.gram[atom], self.coef[which]
        )
        blocks = which // _BLOCK
        for block in np.unique(blocks):
            rows, slots = which[blocks == block], slot[blocks == block]
            top = int(self.extent[rows].max())
            inverse = self.inverse[:top, :top, rows]
            r = np.arange(len(rows))
            column = inverse[:, slots, r]  # (top, m)
            inverse -= np.einsum("in,jn->ijn", column, column / inverse[slots, slots, r])
            inverse[slots, :, r] = 0.0
            inverse[:, slots, r] = 0.0
            self.inverse[:top, :top, rows] = inverse
        self.occupied[which, slot] = False
        self.signs[which, slot] = 0.0
        self.dropped[which] = True

    def finish(self, done: np.ndarray, alpha: np.ndarray, out: np.ndarray) -> None:
        """Write the codes of the signals whose penalty reached ``alpha``, interpolated to it as scikit-learn does."""
        which = np.flatnonzero(done)
        if len(which) == 0:
            return
        coef = self.coef[which]
        interpolate = (np.abs(alpha[which] - self.alpha) > _EQUALITY) & (self.steps[which] > 0)
        if interpolate.any():
            i = which[interpolate]
            previous, prev_alpha = self.previous[i], self.previous_alpha[i]
            ss = (prev_alpha - self.alpha) / (prev_alpha - alpha[i])
            coef[interpolate] = previous + ss[:, None] * (self.coef[i] - previous)
        out[self.rows[which]] = coef
        self.alive[which] = False

    def hand_over(self, which: np.ndarray, out: np.ndarray) -> None:
        """Code the signals ``which`` with scikit-learn's own path (its rarer rules)."""
        if not which.any():
            return
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.linear_model import lars_path_gram

        for i in np.flatnonzero(which):
            with warnings.catch_warnings(), np.errstate(all="ignore"):  # as scikit-learn's LassoLars
                warnings.simplefilter("ignore", ConvergenceWarning)
                out[self.rows[i]] = lars_path_gram(
                    Xy=self.cov[self.rows[i]],
                    Gram=self.gram,
                    n_samples=self.n_samples,
                    alpha_min=self.alpha,
                    method="lasso",
                    max_iter=self.max_iter,
                    return_path=False,
                )[2]
        self.alive &= ~which

    def grow(self) -> None:
        """Room for twice as many active atoms, up to one more than the samples (the most that
        are independent, and one that is not)."""
        old = self.support.shape[1]
        capacity = min(self.atoms, 2 * old, self.n_samples + 1)
        n = len(self.rows)
        support = np.zeros((n, capacity), dtype=np.int32)
        support[:, :old] = self.support
        occupied = np.zeros((n, capacity + 1), dtype=bool)
        occupied[:, :old] = self.occupied[:, :old]
        signs = np.zeros((n, capacity))
        signs[:, :old] = self.signs
        inverse = np.zeros((capacity + 1, capacity + 1, n))
        inverse[:old, :old] = self.inverse[:old, :old]
        self.support, self.occupied, self.signs, self.inverse = support, occupied, signs, inverse

    def keep(self, keep: np.ndarray) -> None:
        """Keep the signals ``keep`` (an index or a mask), in that order."""
        for name in ("rows", "alive", "correlations", "coef", "previous", "support", "occupied", "signs"):
            setattr(self, name, getattr(self, name)[keep])
        for name in ("extent", "dropped", "previous_alpha", "steps"):
            setattr(self, name, getattr(self, name)[keep])
        self.inverse = self.inverse[:, :, keep]


def _choose_signed(correlations: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``choose`` with the signed correlation of the chosen atom."""
    chosen, largest = _choose(correlations)
    return chosen, largest, correlations[np.arange(len(chosen)), chosen]
