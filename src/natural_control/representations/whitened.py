"""Whitened complete code: ZCA whitening of the code patches (SPEC section 3)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..images import CODE_SIZE
from .base import BaseRepresentation, code_patches, crop_to_codes, output_array, place_codes


class Whitened(BaseRepresentation):
    """Code patches minus their mean, times ``U diag(w)^-1/2 U^T`` of their covariance ``U diag(w) U^T``.

    Fitted per image: ``mean_`` and ``whitening_`` hold the last image's statistics.
    """

    scale = 1

    def __init__(self, code_size: int = CODE_SIZE):
        self.code_size = code_size

    def _fit(self, x: np.ndarray, what: str) -> np.ndarray:
        """Fit ``mean_`` and ``whitening_`` on the rows of ``x``; return ``x`` centred."""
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
        return xc

    def _fit_transform(self, x: np.ndarray, what: str) -> np.ndarray:
        return self._fit(x, what) @ self.whitening_

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        gray = crop_to_codes(gray, self.code_size)
        out = output_array(gray.shape, out)
        place_codes(self._fit_transform(code_patches(gray, self.code_size), "code patches"), out, self.code_size)
        return out

    def transform_patches(self, patches: np.ndarray) -> np.ndarray:
        """Whitening fitted on the given patches themselves (the states' own A x A patches)."""
        return self._fit_transform(np.asarray(patches, dtype=np.float64).reshape(len(patches), -1), "state patches")

    def linear_code(self, patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Codes of ``(n, side, side)`` patches, whitened on themselves, as ``inputs @ matrix``:
        the centred flat patches and ``whitening_``."""
        patches = np.asarray(patches, dtype=np.float64)
        what = "code patches" if patches.shape[1] == self.code_size else "state patches"
        return self._fit(patches.reshape(len(patches), -1), what), self.whitening_
