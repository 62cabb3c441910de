"""Orthogonal matching pursuit of many signals at once on a precomputed Gram matrix.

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

import numpy as np
import scipy.sparse

_EPS = float(np.finfo(np.float64).eps)  # scikit-learn's ``min_float`` for float64
_ROUNDOFF32 = float(np.finfo(np.float32).eps) / 2  # float32's unit roundoff
_FIRST_CAPACITY = 64  # OMP steps with room in a batch's factors before they grow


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
        column), and whether the signal stops there.
        """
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
    array of magnitudes.
    """
    high, low = residual.argmax(axis=1), residual.argmin(axis=1)
    r = np.arange(len(high))
    top, bottom = residual[r, high], -residual[r, low]
    chosen = np.where(top > bottom, high, np.where(bottom > top, low, np.minimum(high, low)))
    return chosen, np.maximum(top, bottom)


def _ties_a_chosen_atom(residual: np.ndarray, support: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Signals whose largest correlation magnitude is also that of a chosen atom.

    scikit-learn keeps the chosen atoms first, so it picks one of them and stops there.
    """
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
    index): only where one of those ties the largest magnitude is the swapped order replayed.
    """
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
