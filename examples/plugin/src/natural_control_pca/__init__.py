"""A PCA code for natural-control, registered as the representation ``pca``.

The code of a gray image: its side cropped to a multiple of ``code_size``, cut into
non-overlapping ``code_size x code_size`` code patches; scikit-learn's ``PCA`` is fitted on those
patches, and each patch is replaced, in place, by its coefficients on the components (the first
component's coefficient top left, row by row). Everything is deterministic: the full SVD has no
randomness and scikit-learn fixes the components' signs.
"""

from __future__ import annotations

import numpy as np
from sklearn.decomposition import PCA

__version__ = "0.1.0"


def _fit(rows: np.ndarray) -> PCA:
    """PCA of the rows (full SVD: every component, deterministic)."""
    return PCA(svd_solver="full").fit(rows)


def _codes(pca: PCA, rows: np.ndarray) -> np.ndarray:
    """Coefficients of the rows, one column per pixel: components the rows cannot span
    (fewer rows than pixels) have coefficient 0.
    """
    codes = np.zeros_like(rows)
    fitted = pca.transform(rows)
    codes[:, : fitted.shape[1]] = fitted
    return codes


class PCACode:
    """Each code patch of an image in the principal components of the image's own code patches.

    Parameters
    ----------
    code_size : int, default 12
        Side of the code patches, in pixels.
    """

    scale = 1  # one coefficient per pixel: the representation image is as large as the image
    linear = True  # affine in the patch: (patch - mean) @ components.T

    def __init__(self, code_size: int = 12):
        self.code_size = code_size

    def get_params(self) -> dict:
        """The constructor's arguments (natural-control keys its disk cache by them)."""
        return {"code_size": self.code_size}

    def transform_image(self, gray: np.ndarray) -> np.ndarray:
        """The representation image of a square gray image: the same side, codes in place.

        Pixels beyond the largest multiple of ``code_size`` (none for the images natural-control
        gives) are 0.
        """
        gray = np.asarray(gray, dtype=np.float64)
        c = self.code_size
        g = gray.shape[0] // c
        tiles = gray[: g * c, : g * c].reshape(g, c, g, c).transpose(0, 2, 1, 3).reshape(g * g, c * c)
        codes = _codes(_fit(tiles), tiles)
        out = np.zeros_like(gray)
        out[: g * c, : g * c] = codes.reshape(g, g, c, c).transpose(0, 2, 1, 3).reshape(g * c, g * c)
        return out

    def fit_cells(self, cells: np.ndarray) -> PCACode:
        """Fit the components of the aligned code on an image's ``(m, A, A)`` state cells."""
        cells = np.asarray(cells, dtype=np.float64)
        self.aligned_ = _fit(cells.reshape(len(cells), -1))
        return self

    def transform_patches(self, patches: np.ndarray) -> np.ndarray:
        """The aligned code of ``(n, A, A)`` state patches, on the components of ``fit_cells``."""
        rows = np.asarray(patches, dtype=np.float64).reshape(len(patches), -1)
        return _codes(self.aligned_, rows)
