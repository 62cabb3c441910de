"""Overcomplete sparse codes: minimum-norm least-squares codes on a Gabor dictionary."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..images import CODE_SIZE
from .base import CHUNK_BYTES, OvercompleteCode, check_seed, output_array
from .gabor import gabor_dictionary


class SparseCode(OvercompleteCode):
    """Codes ``a = W^+ p`` of each patch ``p`` on ``overcompleteness * side^2`` Gabor functions.

    ``W^+`` (the pseudo-inverse, from one QR factorisation of ``W^T``) gives the same minimum-norm
    least-squares solution as LSQR run to convergence, for all patches by matrix products.
    Mosaic: ``transform_image`` codes every ``code_size`` code patch and tiles each code as an
    ``s c x s c`` block (row-major) in place. Aligned: ``transform_patches`` codes each state
    patch on a dictionary built for the patch's own side. Dictionaries are seeded by
    ``random_state`` alone (one fresh generator per side); ``dictionaries_`` and ``solvers_``
    memoise them per side.

    Parameters
    ----------
    overcompleteness : int, default 4
        Coefficients per pixel, ``K``: a perfect square (4, 16, 64), ``scale = sqrt(K)``.
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    random_state : int, default 0
        Seed of the Gabor dictionaries (>= 0).

    Raises
    ------
    InputError
        If ``random_state`` is not an integer >= 0.
    """

    linear = True

    def __init__(self, overcompleteness: int = 4, code_size: int = CODE_SIZE, random_state: int = 0):
        self.overcompleteness = overcompleteness
        self.code_size = code_size
        self.random_state = random_state

    def dictionary(self, side: int) -> np.ndarray:
        """The Gabor dictionary ``W`` for ``side x side`` patches, memoised.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        ndarray of shape (side^2, K side^2)
            One Gabor function per column, pixel ``(i, j)`` at row ``i side + j``.
        """
        cache = self.__dict__.setdefault("dictionaries_", {})
        if side not in cache:
            cache[side] = gabor_dictionary(side, self.overcompleteness * side * side, check_seed(self.random_state))
        return cache[side]

    def _solver(self, side: int) -> np.ndarray:
        """``W^+`` transposed, so that codes are ``patches @ solver`` (rows are patches)."""
        cache = self.__dict__.setdefault("solvers_", {})
        if side not in cache:
            w = self.dictionary(side)
            q, r = np.linalg.qr(w.T)  # W^T = Q R, so W^+ = Q R^-T when W has full row rank
            d = np.abs(np.diag(r))
            if d.min() > 1e-10 * d.max():
                cache[side] = scipy.linalg.solve_triangular(r, q.T)
            else:  # rank-deficient dictionary: the SVD pseudo-inverse
                cache[side] = np.ascontiguousarray(scipy.linalg.pinv(w).T)
        return cache[side]

    def encode(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Minimum-norm codes ``W^+ p`` of flattened ``side x side`` patches.

        Parameters
        ----------
        patches : ndarray of shape (n, side^2)
            Flat gray patches, one per row.
        out : ndarray of shape (n, K side^2), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (n, K side^2)
            One code per patch (``out`` when given).
        """
        patches = np.asarray(patches, dtype=np.float64)
        solver = self._solver(math.isqrt(patches.shape[1]))
        out = output_array((len(patches), solver.shape[1]), out)
        step = max(1, CHUNK_BYTES // (8 * solver.shape[1]))
        for k in range(0, len(patches), step):
            out[k : k + step] = patches[k : k + step] @ solver
        return out

    def linear_code(self, patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Codes of ``(n, side, side)`` patches as ``inputs @ matrix``: the flat patches and ``W^+`` transposed.

        Parameters
        ----------
        patches : ndarray of shape (n, side, side)
            Gray patches.

        Returns
        -------
        inputs : ndarray of shape (n, side^2)
            The flat patches.
        matrix : ndarray of shape (side^2, K side^2)
            ``W^+`` transposed.
        """
        patches = np.asarray(patches, dtype=np.float64)
        return patches.reshape(len(patches), -1), self._solver(patches.shape[1])
