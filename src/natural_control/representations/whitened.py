"""Whitened complete code: ZCA whitening of an image's own patches (``docs/guide/codes.md``)."""

from __future__ import annotations

import numpy as np

from ..images import CODE_SIZE
from ..infra.errors import InputError
from .base import BaseRepresentation, code_patches, crop_to_codes, output_array, place_codes


class Whitened(BaseRepresentation):
    """Patches minus their mean, times ``U diag(w)^-1/2 U^T`` of their covariance ``U diag(w) U^T``.

    The statistics come from every non-overlapping patch of the image: its ``code_size`` code
    patches for the representation image, its ``A x A`` cells (``fit_cells``) for the
    aligned code of ``A x A`` state patches. A state's patch is one of those cells, so the
    aligned code is one fixed map of the image, defined at every state count, also at fewer
    than ``A^2 + 1`` states. ``mean_`` and ``whitening_`` hold the last fit.

    Parameters
    ----------
    code_size : int, default 12
        Side ``c`` of the code patches the representation image is whitened on.
    """

    scale = 1
    linear = True  # affine: the mean is subtracted

    def __init__(self, code_size: int = CODE_SIZE):
        self.code_size = code_size

    def _fit(self, x: np.ndarray, what: str) -> None:
        """Fit ``mean_`` and ``whitening_`` on the rows of ``x``."""
        n, d = x.shape
        self.mean_ = x.mean(axis=0)
        xc = x - self.mean_
        w, u = np.linalg.eigh(xc.T @ xc / (n - 1) if n > 1 else np.zeros((d, d)))
        if w[0] <= 1e-12 * max(w[-1], 1e-300):
            raise InputError(
                f"the {n} {what} of {d} pixels have a singular covariance, so they cannot be whitened; "
                f"give a larger, less uniform image (at least {d + 1} patches)."
            )
        self.whitening_ = (u / np.sqrt(w)) @ u.T

    def fit_cells(self, cells: np.ndarray) -> Whitened:
        """Fit the whitening on ``(m, side, side)`` patches: every non-overlapping cell of an image.

        Parameters
        ----------
        cells : ndarray of shape (m, side, side)
            The image's patches the statistics are estimated from.

        Returns
        -------
        Whitened
            ``self``, fitted.

        Raises
        ------
        InputError
            If their covariance is singular (fewer than ``side^2 + 1`` cells, or too uniform ones).
        """
        cells = np.asarray(cells, dtype=np.float64)
        self._fit(cells.reshape(len(cells), -1), "cells")
        return self

    def _fitted_for(self, patches: np.ndarray) -> np.ndarray:
        """``patches`` as flat rows, checked against the side of the last fit."""
        flat = np.asarray(patches, dtype=np.float64).reshape(len(patches), -1)
        if getattr(self, "mean_", np.empty(0)).shape != flat.shape[1:]:
            side = np.shape(patches)[1]
            raise InputError(
                f"the whitened code of {side} x {side} patches is fitted on an image's own {side} x {side} cells; "
                "call fit_cells on them first (design_matrix does)."
            )
        return flat

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Whiten every code patch on the statistics of the image's own code patches, in place.

        Parameters
        ----------
        gray : ndarray of shape (L, L)
            Gray image, cropped to a multiple of ``code_size`` first.
        out : ndarray of shape (L, L), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (L, L)
            The representation image (``out`` when given); it also leaves ``mean_`` and
            ``whitening_`` fitted on the code patches.

        Raises
        ------
        InputError
            If the image is not square or smaller than one code patch, or its code patches'
            covariance is singular.
        """
        gray = crop_to_codes(gray, self.code_size)
        out = output_array(gray.shape, out)
        patches = code_patches(gray, self.code_size)
        self._fit(patches, "code patches")
        place_codes((patches - self.mean_) @ self.whitening_, out, self.code_size)
        return out

    def transform_patches(self, patches: np.ndarray) -> np.ndarray:
        """Codes of ``(n, A, A)`` patches with the whitening of the last ``fit_cells``.

        Parameters
        ----------
        patches : ndarray of shape (n, A, A)
            Gray state patches of the image the whitening was fitted on.

        Returns
        -------
        ndarray of shape (n, A^2)
            The whitened patches, one per row.

        Raises
        ------
        InputError
            If the whitening was not last fitted on ``A x A`` patches.
        """
        return (self._fitted_for(patches) - self.mean_) @ self.whitening_

    def linear_code(self, patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Codes of ``(n, side, side)`` patches as ``inputs @ matrix`` with the whitening of the
        last ``fit_cells``: the centred flat patches and ``whitening_``.

        Parameters
        ----------
        patches : ndarray of shape (n, side, side)
            Gray patches.

        Returns
        -------
        inputs : ndarray of shape (n, side^2)
            The flat patches minus ``mean_``.
        matrix : ndarray of shape (side^2, side^2)
            ``whitening_``.

        Raises
        ------
        InputError
            If the whitening was not last fitted on ``side x side`` patches.
        """
        return self._fitted_for(patches) - self.mean_, self.whitening_
