"""Raw pixels, and the raw image upscaled bicubically as MATLAB's ``imresize`` does."""

from __future__ import annotations

import numpy as np

from ..images import CODE_SIZE
from .base import BaseRepresentation, output_array


def keys_cubic(x: np.ndarray) -> np.ndarray:
    """Keys' cubic convolution kernel with ``a = -0.5`` (MATLAB's bicubic)."""
    ax = np.abs(x)
    return np.where(
        ax <= 1, 1.5 * ax**3 - 2.5 * ax**2 + 1, np.where(ax < 2, -0.5 * ax**3 + 2.5 * ax**2 - 4 * ax + 2, 0.0)
    )


def _contributions(n_in: int, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Input indices and weights of each output sample (MATLAB ``imresize`` ``contributions``)."""
    x = np.arange(1, n_in * scale + 1)
    u = x / scale + 0.5 * (1 - 1 / scale)
    left = np.floor(u - 2)
    idx = left[:, None] + np.arange(6)  # 1-based, kernel width 4 plus 2
    w = keys_cubic(u[:, None] - idx)
    w /= w.sum(axis=1, keepdims=True)
    mirror = np.concatenate([np.arange(n_in), np.arange(n_in)[::-1]])  # MATLAB's symmetric edge
    idx = mirror[(idx.astype(np.int64) - 1) % (2 * n_in)]
    keep = w.any(axis=0)
    return idx[:, keep], w[:, keep]


def imresize_bicubic(image: np.ndarray, scale: int) -> np.ndarray:
    """Upscale the last two axes by an integer factor as MATLAB's ``imresize(I, scale)``."""
    out = np.asarray(image, dtype=np.float64)
    for axis in (-2, -1):
        idx, w = _contributions(out.shape[axis], scale)
        moved = np.moveaxis(out, axis, -1)
        out = np.moveaxis(np.einsum("...ok,ok->...o", moved[..., idx], w), -1, axis)
    return out


class Raw(BaseRepresentation):
    """Gray pixels, upscaled ``upscale`` times per side (``upscale=2`` is the paper's raw x4).

    Upscaling is bicubic as MATLAB's ``imresize``; the code is linear in the pixels.

    Parameters
    ----------
    upscale : int, default 1
        Upscaling factor per side, the representation's ``scale``.
    """

    linear = True

    def __init__(self, upscale: int = 1):
        self.upscale = upscale

    @property
    def scale(self) -> int:
        """The representation image's side over the image's: ``upscale``."""
        return self.upscale

    @property
    def code_size(self) -> int | None:
        """Any tile of the image is its own code when not upscaled; upscaling mixes tiles (None)."""
        return CODE_SIZE if self.upscale == 1 else None

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The gray image, upscaled as a whole.

        Parameters
        ----------
        gray : ndarray of shape (L, L)
            Gray image.
        out : ndarray of shape (s L, s L), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (s L, s L)
            The (upscaled) pixels, ``out`` when given.
        """
        side = np.shape(gray)[0]
        out = output_array((self.upscale * side, self.upscale * side), out)
        out[...] = gray if self.upscale == 1 else imresize_bicubic(gray, self.upscale)
        return out

    def transform_patches(self, patches: np.ndarray) -> np.ndarray:
        """Each patch on its own (upscaled alone, with MATLAB's edge handling).

        Parameters
        ----------
        patches : ndarray of shape (n, A, A)
            Gray state patches.

        Returns
        -------
        ndarray of shape (n, (s A)^2)
            The flat (upscaled) pixels of each patch, float64.
        """
        up = patches if self.upscale == 1 else imresize_bicubic(patches, self.upscale)
        return np.asarray(up, dtype=np.float64).reshape(len(patches), -1)

    def linear_code(self, patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Upscaled ``(n, side, side)`` patches as ``inputs @ matrix``: the flat patches and
        the upscaling of each pixel's unit patch.

        Parameters
        ----------
        patches : ndarray of shape (n, side, side)
            Gray patches.

        Returns
        -------
        inputs : ndarray of shape (n, side^2)
            The flat patches.
        matrix : ndarray of shape (side^2, (s side)^2)
            Row ``j``: the upscaled patch that is 1 at pixel ``j`` and 0 elsewhere (memoised per
            side in ``matrices_``, so that the images of a source share one).
        """
        patches = np.asarray(patches, dtype=np.float64)
        side = patches.shape[1]
        cache = self.__dict__.setdefault("matrices_", {})
        if side not in cache:
            cache[side] = self.transform_patches(np.eye(side * side).reshape(-1, side, side))
        return patches.reshape(len(patches), -1), cache[side]
