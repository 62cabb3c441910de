"""True sparse codes on the Gabor dictionary of ``sparse-xK``: orthogonal matching pursuit
(``omp-xK``) and the lasso (``lasso-xK``), on the dictionary's precomputed Gram matrix, a batch of
patches at a time, without a Python loop over the patches. OMP's codes are scikit-learn's
``orthogonal_mp_gram``'s, to rounding (``natural_control.representations.sparse_coding``); the
lasso's are SPAMS's LARS homotopy (``spams.lasso``), the lasso's minimisers to rounding.

Unlike the minimum-norm code ``W^+ p`` of ``natural_control.representations.SparseCode``,
these codes are nonlinear in the patch ``p``: which atoms are used depends on the patch. The
dictionary is the same seeded Gabor dictionary (``gabor_dictionary(side, K side^2, random_state)``),
with each atom scaled to unit norm, as OMP and the lasso assume; a code's coefficients are those of
the unit-norm atoms (a per-feature scaling of the ``W`` coefficients, which changes neither the
support nor the rank of a design matrix).

Mosaic (``transform_image``): every 12 x 12 code patch is coded on its 144 x ``144 K`` dictionary
and its code is tiled in place as an ``s 12 x s 12`` block, as ``sparse-xK`` does. Aligned
(``transform_patches``): each state's own ``A x A`` patch is coded on the dictionary built for side
``A``.
"""

from __future__ import annotations

import math

import numpy as np

from ..images import CODE_SIZE
from ..infra.errors import InputError
from ..infra.limits import blas_threads_now
from .base import CHUNK_BYTES, OvercompleteCode, check_seed, output_array
from .gabor import gabor_dictionary
from .sparse_coding import omp_gram, omp_gram_bytes


class NonzerosCode(OvercompleteCode):
    """A code with at most ``nonzeros`` atoms per code patch (``omp-xK``, ``dictionary-x4``), and the
    same density on an aligned patch of another side.
    """

    nonzeros: int

    def check(self) -> None:
        """Check ``nonzeros`` before coding.

        Raises
        ------
        InputError
            Unless ``nonzeros`` is an integer from 1 to the code patch's atoms.
        """
        atoms = self.atoms()
        if (
            isinstance(self.nonzeros, bool)
            or not isinstance(self.nonzeros, (int, np.integer))
            or not 1 <= self.nonzeros <= atoms
        ):
            raise InputError(
                f"--nonzeros must be an integer from 1 to the {atoms} atoms of a code patch at x{self.overcompleteness}, not {self.nonzeros!r}."
            )
        super().check()

    def nonzeros_for(self, side: int) -> int:
        """Atoms per ``side x side`` patch: ``nonzeros`` scaled by the patch's area, at least 1.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        int
            ``round(nonzeros side^2 / c^2)``, from 1 to the ``K side^2`` atoms.
        """
        return int(min(self.atoms(side), max(1, round(self.nonzeros * side * side / self.code_size**2))))


class _GaborSparseCode(OvercompleteCode):
    """Shared by ``OMPCode`` and ``LassoCode``: the unit-norm Gabor dictionary per
    patch side (memoised in ``dictionaries_`` and ``grams_``), chunked coding, and both
    extractions. Subclasses define ``_batch(side)``, ``_encode(patches, dictionary, gram, side, out)``
    and ``check()``.
    """

    linear = False  # the atoms used depend on the patch

    def dictionary(self, side: int) -> np.ndarray:
        """Unit-norm atoms as rows, ``(K side^2, side^2)``: the ``sparse-xK`` dictionary's columns, normalised.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        ndarray of shape (K side^2, side^2)
            The atoms, memoised with their Gram matrix.
        """
        cache = self.__dict__.setdefault("dictionaries_", {})
        if side not in cache:
            w = gabor_dictionary(side, self.atoms(side), check_seed(self.random_state))
            norms = np.linalg.norm(w, axis=0)
            cache[side] = np.ascontiguousarray((w / np.where(norms > 0, norms, 1.0)).T)
            self.__dict__.setdefault("grams_", {})[side] = cache[side] @ cache[side].T
        return cache[side]

    def encode(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Sparse codes of flattened ``side x side`` patches on the unit-norm atoms.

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

        Raises
        ------
        InputError
            If the parameters are bad (see ``check``).
        """
        self.check()
        patches = np.asarray(patches, dtype=np.float64)
        side = math.isqrt(patches.shape[1])
        d = self.dictionary(side)
        out = output_array((len(patches), d.shape[0]), out)
        step, gram = self._batch(side), self.grams_[side]
        for k in range(0, len(patches), step):
            self._encode(patches[k : k + step], d, gram, side, out[k : k + step])
        return out

    def _batch(self, side: int) -> int:
        """Patches coded per batch for ``side x side`` patches (bounds the working memory)."""
        raise NotImplementedError

    def _encode(self, x: np.ndarray, d: np.ndarray, gram: np.ndarray, side: int, out: np.ndarray) -> None:
        """Write the codes of patches ``x`` on atoms ``d`` (Gram matrix ``gram``) into ``out``."""
        raise NotImplementedError


class OMPCode(_GaborSparseCode, NonzerosCode):
    """Orthogonal matching pursuit: at most ``nonzeros`` atoms per 12 x 12 code patch.

    Default ``nonzeros = 36`` of the 576 atoms of x4 (6.25 %, a quarter of the patch's 144
    pixels): on builtin:camera it reconstructs the median code patch to about 2.3 % relative
    error (95th percentile 7 %, worst 11 %), so the code keeps the patch while being 16 times sparser
    than the dictionary; with ``nonzeros >= 144`` the reconstruction is exact. An aligned
    ``A x A`` patch keeps the same density: ``round(nonzeros A^2 / 144)`` atoms (90 for A = 19),
    see ``nonzeros_for``. The coefficients of the chosen atoms are the least-squares fit of
    the patch on them, so the residual is orthogonal to every chosen atom.

    Parameters
    ----------
    overcompleteness : int, default 4
        Atoms per pixel, ``K``: a perfect square, ``scale = sqrt(K)``.
    nonzeros : int, default 36
        Most atoms per code patch, from 1 to its ``K c^2`` atoms.
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    random_state : int, default 0
        Seed of the Gabor dictionary.
    """

    def __init__(
        self, overcompleteness: int = 4, nonzeros: int = 36, code_size: int = CODE_SIZE, random_state: int = 0
    ):
        self.overcompleteness = overcompleteness
        self.nonzeros = nonzeros
        self.code_size = code_size
        self.random_state = random_state

    def _batch(self, side: int) -> int:
        atoms = self.atoms(side)
        per_patch = omp_gram_bytes(atoms, self.nonzeros_for(side), side * side) + 8 * atoms  # and the correlations
        return max(1, CHUNK_BYTES // per_patch)

    def _encode(self, x: np.ndarray, d: np.ndarray, gram: np.ndarray, side: int, out: np.ndarray) -> None:
        omp_gram(gram, (d @ x.T).T, self.nonzeros_for(side), out=out)


LASSO_PATH_STEPS = 2000
"""The most steps of a patch's LARS path (SPAMS's default, four per pixel, is 576 for a 12 x 12 patch)."""


class LassoCode(_GaborSparseCode):
    """The lasso: ``argmin_a 0.5 |p - a D|^2 + alpha |a|_1`` per patch, exact, by SPAMS's LARS
    homotopy on the Gram matrix (``spams.lasso``, Mairal et al.), on the threads BLAS may use.

    Its codes meet the lasso's optimality conditions to rounding. scikit-learn's LARS does not
    always: on patches with near-degenerate active atoms it drops one and stops early, leaving
    correlations up to twice ``alpha`` (one dead-leaves patch in ten to twenty at x4); its coordinate
    descent runs into its iteration limit on these correlated atoms.

    Default ``alpha = 0.02`` (pixels in [0, 1], unit-norm atoms): on the builtin photographs it
    gives a median of about 43 nonzeros of 576 per code patch at x4 on builtin:camera, close to
    ``omp-x4``'s 36, with a median relative reconstruction error of about 2.6 % (worst 34 %); ``alpha`` trades reconstruction for
    sparsity (0.01: about 56 nonzeros, 0.8 %; 0.05: about 27, 2.6 %). The penalty does not depend
    on the patch size, so aligned patches use the same ``alpha``.

    Parameters
    ----------
    overcompleteness : int, default 4
        Atoms per pixel, ``K``: a perfect square, ``scale = sqrt(K)``.
    alpha : float, default 0.02
        The L1 penalty, > 0.
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    random_state : int, default 0
        Seed of the Gabor dictionary.
    """

    solvers = ("spams",)  # its version keys the cached codes

    def __init__(
        self, overcompleteness: int = 4, alpha: float = 0.02, code_size: int = CODE_SIZE, random_state: int = 0
    ):
        self.overcompleteness = overcompleteness
        self.alpha = alpha
        self.code_size = code_size
        self.random_state = random_state

    def check(self) -> None:
        """Check ``alpha`` before coding.

        Raises
        ------
        InputError
            Unless ``alpha`` is a finite number > 0.
        """
        if (
            isinstance(self.alpha, bool)
            or not isinstance(self.alpha, (int, float, np.number))
            or not self.alpha > 0
            or not math.isfinite(self.alpha)
        ):
            raise InputError(f"the lasso penalty (alpha) must be a positive number, not {self.alpha!r}.")

    def _batch(self, side: int) -> int:
        pixels, atoms = side * side, self.atoms(side)
        return max(
            1, CHUNK_BYTES // (8 * (pixels + 3 * atoms))
        )  # the patches, the correlations, and the codes twice (sparse, then dense)

    def _encode(self, x: np.ndarray, d: np.ndarray, gram: np.ndarray, side: int, out: np.ndarray) -> None:
        import spams  # half a second to load, so only when a lasso code is computed

        codes = spams.lasso(
            np.asfortranarray(x.T),
            Q=np.asfortranarray(gram),
            q=(x @ d.T).T,  # Fortran order, as SPAMS reads it
            lambda1=float(self.alpha),
            mode=2,  # 0.5 |p - a D|^2 + lambda1 |a|_1
            max_length_path=LASSO_PATH_STEPS,
            numThreads=blas_threads_now(),
        )
        out[...] = codes.T.toarray()
