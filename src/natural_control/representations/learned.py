"""The field's learned codes, fitted by scikit-learn on each image's own patches: ``pca-complete``
(PCA), ``ica-complete`` (FastICA) and ``dictionary-omp-x4`` (a dictionary learned by
``MiniBatchDictionaryLearning``, coded by orthogonal matching pursuit).

Like ``whitened``, each is fitted afresh on every image: the representation image on the image's
12 x 12 code patches, the aligned code of ``A x A`` state patches on the image's ``A x A`` cells
(``fit_cells``). To keep the fit cheap it sees at most ``fit_patches`` of them (default 4096, a
subsample drawn with ``random_state``; the builtin photographs have at most 1764 code patches, so
they are fitted on all of them), with BLAS held to one thread so that the fit is the same bytes
whatever the threads. Mosaic extraction tiles each code patch's code in place, as the other codes do.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from ..images import CODE_SIZE
from ..infra.errors import InputError, check_integer
from ..infra.limits import blas_held_to_one
from .base import OvercompleteCode, check_seed, code_patches, crop_to_codes, output_array
from .dictionary_codes import NonzerosCode

if TYPE_CHECKING:  # scikit-learn is imported where a code is fitted, not for the command line's help
    from sklearn.decomposition import PCA, FastICA, MiniBatchDictionaryLearning

FIT_PATCHES = 4096
"""The most patches of an image a learned code is fitted on (a seeded subsample of them beyond)."""


class LearnedCode(OvercompleteCode):
    """A scikit-learn estimator fitted on an image's own patches; a patch's code is its ``transform``.

    Subclasses define ``estimator(side)``. ``fitted_`` holds the last fit. A complete code fitted
    on fewer patches than pixels has fewer components than pixels; the missing coefficients are 0.
    """

    fit_patches: int
    random_state: int

    def estimator(self, side: int) -> Any:
        """The unfitted estimator for ``side x side`` patches; subclasses define it.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        estimator
            A scikit-learn transformer with ``components_`` once fitted.

        Raises
        ------
        NotImplementedError
            Always, here.
        """
        raise NotImplementedError

    def check(self) -> None:
        """Check ``fit_patches`` (and the seed) before fitting.

        Raises
        ------
        InputError
            Unless ``fit_patches`` is an integer >= 1 and ``random_state`` one >= 0.
        """
        check_integer("fit_patches", self.fit_patches, 1)
        check_seed(self.random_state)
        super().check()

    def fit_cells(self, cells: np.ndarray) -> LearnedCode:
        """Fit the estimator on ``(m, side, side)`` patches of an image, at most ``fit_patches`` of them.

        Parameters
        ----------
        cells : ndarray of shape (m, side, side)
            The image's patches: its code patches, or its state cells for aligned extraction.

        Returns
        -------
        LearnedCode
            ``self``, fitted.

        Raises
        ------
        InputError
            If the parameters are bad, or the fit is not finite (patches too few or too uniform).
        """
        self.check()
        cells = np.asarray(cells, dtype=np.float64)
        rows = cells.reshape(len(cells), -1)
        if len(rows) > self.fit_patches:
            rng = np.random.default_rng(self.random_state)
            rows = rows[np.sort(rng.choice(len(rows), self.fit_patches, replace=False))]
        with blas_held_to_one(), warnings.catch_warnings():
            from sklearn.exceptions import ConvergenceWarning

            warnings.simplefilter("ignore", ConvergenceWarning)  # an unconverged fit is still a code of the patch
            warnings.simplefilter("ignore", RuntimeWarning)  # a degenerate fit is refused below
            fitted = self.estimator(cells.shape[1]).fit(rows)
        if not np.all(np.isfinite(fitted.components_)):
            raise InputError(
                f"{type(self).__name__} cannot be fitted on {len(rows)} patches of {rows.shape[1]} pixels: "
                "they are too few or too uniform; give a larger, less uniform image."
            )
        self.fitted_ = fitted
        return self

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Fit on the image's own code patches, then tile each code patch's code in place.

        Parameters
        ----------
        gray : ndarray of shape (L, L)
            Gray image, cropped to a multiple of ``code_size`` first.
        out : ndarray of shape (s L, s L), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (s L, s L)
            The representation image (``out`` when given).

        Raises
        ------
        InputError
            If the image is not square, is smaller than one code patch, or its code patches
            cannot be fitted.
        """
        c = self.code_size
        gray = crop_to_codes(gray, c)
        self.fit_cells(code_patches(gray, c).reshape(-1, c, c))
        return super().transform_image(gray, out)

    def encode(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Codes of flattened ``side x side`` patches by the last fit.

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
            If the code was not last fitted on ``side x side`` patches.
        """
        patches = np.asarray(patches, dtype=np.float64)
        fitted = getattr(self, "fitted_", None)
        if fitted is None or fitted.n_features_in_ != patches.shape[1]:
            side = math.isqrt(patches.shape[1])
            raise InputError(
                f"{type(self).__name__} of {side} x {side} patches is fitted on an image's own {side} x {side} cells; "
                "call fit_cells on them first (design_matrix does)."
            )
        out = output_array((len(patches), self.overcompleteness * patches.shape[1]), out)
        codes = fitted.transform(patches)
        out[:, : codes.shape[1]] = codes
        out[:, codes.shape[1] :] = 0.0
        return out


class PCACode(LearnedCode):
    """Complete PCA: each patch minus the mean, in the principal components of the image's patches.

    Components in order of decreasing variance (the first one's coefficient top left of its
    block), by the full SVD, their signs fixed by scikit-learn: with no more patches than
    ``fit_patches`` the code does not depend on ``random_state``.

    Parameters
    ----------
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    fit_patches : int, default 4096
        Most patches of an image the components are fitted on.
    random_state : int, default 0
        Seed of the subsample of an image with more patches.
    """

    overcompleteness = 1
    linear = True  # affine in the patch: (p - mean) @ components.T

    def __init__(self, code_size: int = CODE_SIZE, fit_patches: int = FIT_PATCHES, random_state: int = 0):
        self.code_size = code_size
        self.fit_patches = fit_patches
        self.random_state = random_state

    def estimator(self, side: int) -> PCA:
        """PCA with every component, by the full SVD.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        PCA
            Unfitted.
        """
        from sklearn.decomposition import PCA

        return PCA(svd_solver="full")


class ICACode(LearnedCode):
    """Complete ICA: scikit-learn's ``FastICA`` (``logcosh``, parallel, whitened to unit variance)
    with as many components as pixels, seeded by ``random_state``.

    It is affine in the patch, ``(p - mean) @ W.T`` with ``W`` the unmixing matrix (the whitening
    included). Its components come in FastICA's order and signs, not by variance. An unmixing that
    has not converged in ``max_iter`` iterations is used as it is.

    Parameters
    ----------
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    fit_patches : int, default 4096
        Most patches of an image the unmixing is fitted on.
    max_iter : int, default 200
        Most FastICA iterations (about 170 on builtin:camera's code patches, 5 s).
    random_state : int, default 0
        Seed of FastICA's initial unmixing and of the subsample.
    """

    overcompleteness = 1
    linear = True

    def __init__(
        self, code_size: int = CODE_SIZE, fit_patches: int = FIT_PATCHES, max_iter: int = 200, random_state: int = 0
    ):
        self.code_size = code_size
        self.fit_patches = fit_patches
        self.max_iter = max_iter
        self.random_state = random_state

    def estimator(self, side: int) -> FastICA:
        """FastICA with every component.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        FastICA
            Unfitted, seeded.
        """
        from sklearn.decomposition import FastICA

        return FastICA(
            whiten="unit-variance", max_iter=check_integer("max_iter", self.max_iter, 1), random_state=self.random_state
        )


class DictionaryCode(LearnedCode, NonzerosCode):
    """A learned overcomplete dictionary, truly sparse codes: ``MiniBatchDictionaryLearning`` with
    ``K side^2`` atoms, then orthogonal matching pursuit with at most ``nonzeros`` atoms per code patch.

    The dictionary is learned on the image's patches (batches of 256, at most ``max_iter`` passes,
    scikit-learn's early stopping; about 5 s on builtin:camera's 1764 code patches at x4), seeded by
    ``random_state``; an aligned ``A x A`` patch keeps the density of ``nonzeros`` (``nonzeros_for``).
    The atoms used depend on the patch, so the code is not linear.

    Parameters
    ----------
    overcompleteness : int, default 4
        Atoms per pixel, ``K``: a perfect square, ``scale = sqrt(K)``.
    nonzeros : int, default 36
        Most atoms per code patch, from 1 to its ``K c^2`` atoms (as ``omp-x4``).
    code_size : int, default 12
        Side ``c`` of the code patches of the representation image.
    fit_patches : int, default 4096
        Most patches of an image the dictionary is learned on.
    max_iter : int, default 10
        Most passes over them.
    random_state : int, default 0
        Seed of the dictionary's initialisation, its batches and the subsample.
    """

    linear = False

    def __init__(
        self,
        overcompleteness: int = 4,
        nonzeros: int = 36,
        code_size: int = CODE_SIZE,
        fit_patches: int = FIT_PATCHES,
        max_iter: int = 10,
        random_state: int = 0,
    ):
        self.overcompleteness = overcompleteness
        self.nonzeros = nonzeros
        self.code_size = code_size
        self.fit_patches = fit_patches
        self.max_iter = max_iter
        self.random_state = random_state

    def estimator(self, side: int) -> MiniBatchDictionaryLearning:
        """The dictionary learner, its transform OMP with ``nonzeros_for(side)`` atoms.

        Parameters
        ----------
        side : int
            Side of the patches in pixels.

        Returns
        -------
        MiniBatchDictionaryLearning
            Unfitted, seeded.
        """
        from sklearn.decomposition import MiniBatchDictionaryLearning

        return MiniBatchDictionaryLearning(
            n_components=self.atoms(side),
            batch_size=256,
            max_iter=check_integer("max_iter", self.max_iter, 1),
            transform_algorithm="omp",
            transform_n_nonzero_coefs=self.nonzeros_for(side),
            random_state=self.random_state,
        )
