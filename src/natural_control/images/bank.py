"""The patch bank: gray images cropped to their usable square, and the states' patch cells on
them (``docs/guide/codes.md``, "Images"; the layout is in the package docstring).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable

import numpy as np

from ..infra.errors import InputError, echo
from .gray import to_gray

CODE_SIZE = 12
"""Side ``c`` of the code patches a code works on; an image's usable square is a multiple of it."""


class GrayImage:
    """One gray image: ``pixels`` is float64 ``L x L`` in [0, 1] (top-left square).

    Made from pixels at hand (``from_array``) or from a recipe (``drawn``): a generated
    image's size is known before it is drawn, so what a request needs can be checked first, and
    it is drawn on first use of ``pixels``.

    Parameters
    ----------
    name : str
        The image's name in messages (a file name, a builtin name or a dead-leaves recipe).
    original_size : tuple of (int, int)
        ``(height, width)`` before cropping to the top-left square.
    pixels : ndarray of shape (L, L), optional
        The gray float64 square, read-only; None for an image still to be drawn.
    draw : callable, optional
        Makes the image's pixel array, deterministically, on first use of ``pixels`` (when
        ``pixels`` is None).
    drawing_bytes : int, default 0
        Peak memory that ``draw()`` takes.
    """

    def __init__(
        self,
        name: str,
        original_size: tuple[int, int],
        pixels: np.ndarray | None = None,
        draw: Callable[[], np.ndarray] | None = None,
        drawing_bytes: int = 0,
    ) -> None:
        self.name = name
        self.original_size = original_size  # (height, width) before cropping
        self._pixels, self._draw, self._drawing_bytes, self._digest = pixels, draw, drawing_bytes, None

    @classmethod
    def from_array(cls, name: str, array: np.ndarray) -> GrayImage:
        """Gray conversion (``to_gray``) and top-left square crop of a pixel array.

        Parameters
        ----------
        name : str
            The image's name in messages.
        array : ndarray of shape (H, W) or (H, W, channels)
            Pixels as stored (see ``to_gray`` for the types and channels taken).

        Returns
        -------
        GrayImage
            The image, its pixels at hand.
        """
        gray = to_gray(array)
        return cls(name, gray.shape, _square(gray))

    @classmethod
    def drawn(cls, name: str, side: int, draw: Callable[[], np.ndarray], drawing_bytes: int) -> GrayImage:
        """A ``side x side`` image that ``draw()`` makes, deterministically, when first used, in
        ``drawing_bytes`` of memory.

        Parameters
        ----------
        name : str
            The recipe that fixes the pixels (such as ``dead-leaves:2844:0``).
        side : int
            Side of the image ``draw()`` makes, in pixels.
        draw : callable
            Takes no argument and returns the ``(side, side)`` pixel array.
        drawing_bytes : int
            Peak memory of one call of ``draw()``.

        Returns
        -------
        GrayImage
            The image, not drawn yet.
        """
        return cls(name, (side, side), draw=draw, drawing_bytes=drawing_bytes)

    def __repr__(self) -> str:
        return f"GrayImage({self.name!r}, {self.original_size[0]} x {self.original_size[1]})"

    @property
    def recipe(self) -> str | None:
        """The name that fixes a drawn image's pixels (None for an image read or given)."""
        return None if self._draw is None else self.name

    @property
    def pixels(self) -> np.ndarray:
        """The gray float64 ``L x L`` square in [0, 1], read-only (drawn on first use)."""
        if self._pixels is None:
            self._pixels = _square(to_gray(self._draw()))
        return self._pixels

    @property
    def drawing_bytes(self) -> int:
        """Memory that drawing the pixels takes (0 once they are at hand)."""
        return 0 if self._pixels is not None else self._drawing_bytes

    @property
    def side(self) -> int:
        """Side ``L`` of the top-left square: the smaller of height and width."""
        return min(self.original_size)

    @property
    def usable_side(self) -> int:
        """Side cropped to a multiple of ``CODE_SIZE`` (what every representation sees)."""
        return self.side - self.side % CODE_SIZE

    def grid(self, patch: int) -> int:
        """Number of patch cells per row and column: ``floor(usable_side / patch)``.

        Parameters
        ----------
        patch : int
            Side of a cell in pixels.

        Returns
        -------
        int
            Cells per row (and per column) of the usable square.
        """
        return self.usable_side // patch

    def tiles(self, patch: int) -> np.ndarray:
        """The ``patch x patch`` cells of the usable square as a ``(rows, patch, cols, patch)`` view.

        Parameters
        ----------
        patch : int
            Side of a cell in pixels.

        Returns
        -------
        ndarray of shape (g, patch, g, patch)
            A view of ``pixels``, ``g = grid(patch)``: element ``[r, :, c, :]`` is
            the cell at row ``r``, column ``c``.
        """
        g = self.grid(patch)
        return self.pixels[: g * patch, : g * patch].reshape(g, patch, g, patch)

    def cells(self, patch: int) -> np.ndarray:
        """Every ``patch x patch`` cell, in row-major order of the grid.

        Parameters
        ----------
        patch : int
            Side of a cell in pixels.

        Returns
        -------
        ndarray of shape (g * g, patch, patch)
            The cells' gray pixels, ``g = grid(patch)``; cell ``(r, c)`` is entry ``r g + c``.
        """
        return self.tiles(patch).transpose(0, 2, 1, 3).reshape(-1, patch, patch)

    def digest(self) -> str:
        """SHA-256 of the pixel content (shape and float64 bytes), memoised.

        It keys the cached representation images, so equal pixels share a cache file
        whatever the image's name.

        Returns
        -------
        str
            The hexadecimal digest.
        """
        if self._digest is None:
            h = hashlib.sha256(repr(self.pixels.shape).encode())
            h.update(np.ascontiguousarray(self.pixels, dtype=np.float64).tobytes())
            self._digest = h.hexdigest()
        return self._digest


def _square(gray: np.ndarray) -> np.ndarray:
    """The top-left square of a gray image, read-only (sources are shared, digests memoised)."""
    side = min(gray.shape)
    pixels = np.ascontiguousarray(gray[:side, :side])
    pixels.setflags(write=False)
    return pixels


class ImageSource:
    """The images a source spec names, and the patch bank built on them.

    A state's cell is ``(image_index, row, col)`` on the grid of ``patch x patch`` cells of its
    image's usable square; the layout is in the package docstring.

    Parameters
    ----------
    name : str
        The source spec (such as ``builtin`` or a folder's path), used in messages.
    images : list of GrayImage
        The images, in the order states fill them.
    """

    def __init__(self, name: str, images: list[GrayImage]):
        self.name = name
        self.images = images
        self._distinct: set[tuple[int, int]] = set()  # (states, patch) whose states passed check_distinct

    def __repr__(self) -> str:
        return f"ImageSource({self.name!r}, {len(self.images)} images)"

    def capacity(self, patch: int) -> int:
        """Most states the source can hold with ``patch x patch`` state patches.

        Parameters
        ----------
        patch : int
            Side ``A`` of a state patch in pixels.

        Returns
        -------
        int
            The number of cells of all images together, ``sum(grid(patch)^2)``.

        Raises
        ------
        InputError
            If ``patch`` is not a positive integer.
        """
        _check_patch(patch)
        return sum(im.grid(patch) ** 2 for im in self.images)

    def cells(self, n_states: int, patch: int) -> np.ndarray:
        """The cells of the first ``n_states`` states, in state order.

        Parameters
        ----------
        n_states : int
            Number of states.
        patch : int
            Side ``A`` of a state patch in pixels.

        Returns
        -------
        ndarray of shape (n_states, 3)
            int64 ``(image_index, row, col)`` of each state's cell.

        Raises
        ------
        InputError
            If ``n_states`` or ``patch`` is not a positive integer, or the source holds fewer
            than ``n_states`` cells (one image: ``ceil(sqrt(n_states)) * patch`` exceeds its
            usable side).
        """
        _check_patch(patch)
        if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
            raise InputError(f"the number of states must be a positive integer, not {echo(n_states)}.")
        n = int(n_states)
        if len(self.images) == 1:
            im = self.images[0]
            q = math.isqrt(n - 1) + 1  # ceil(sqrt(n))
            if q * patch > im.usable_side:
                raise InputError(
                    f"image '{im.name}' ({im.usable_side} x {im.usable_side} usable pixels) holds at most "
                    f"{self.capacity(patch)} states of {patch} x {patch} pixels, not {n}; "
                    "ask for fewer states, a smaller patch or a larger image."
                )
            k = np.arange(n)
            return np.column_stack([np.zeros(n, dtype=np.int64), k // q, k % q])
        cap = self.capacity(patch)
        if n > cap:
            raise InputError(
                f"source '{self.name}' holds at most {cap} states of {patch} x {patch} pixels, not {n}; "
                "ask for fewer states, a smaller patch or more images."
            )
        parts, left = [], n
        for i, im in enumerate(self.images):
            g = im.grid(patch)
            take = min(left, g * g)
            k = np.arange(take)
            parts.append(np.column_stack([np.full(take, i, dtype=np.int64), k // g, k % g]))
            left -= take
            if left == 0:
                break
        return np.concatenate(parts)

    def patches(self, cells: np.ndarray, patch: int) -> np.ndarray:
        """Gray pixels of the given cells.

        Parameters
        ----------
        cells : ndarray of shape (n, 3)
            ``(image_index, row, col)`` rows, as ``cells`` gives them.
        patch : int
            Side ``A`` of a state patch in pixels.

        Returns
        -------
        ndarray of shape (n, patch, patch)
            The state patches, float64 in [0, 1], in the order of ``cells``.
        """
        out = np.empty((len(cells), patch, patch))
        for i, im in enumerate(self.images):
            sel = np.flatnonzero(cells[:, 0] == i)
            if sel.size:
                out[sel] = im.tiles(patch)[cells[sel, 1], :, cells[sel, 2], :]
        return out

    def low_contrast(self, n_states: int, patch: int) -> float:
        """How flat the flattest states' patches are: the 5th percentile of the states' patch
        contrasts (pixel standard deviations) over their median.

        Near-flat patches make nearly dependent rows of a design matrix, so this is one image
        statistic that can move the condition of a least-squares fit on the states.

        Parameters
        ----------
        n_states : int
            Number of states (the first ``n_states`` in state order).
        patch : int
            Side ``A`` of a state patch in pixels.

        Returns
        -------
        float
            ``percentile(contrast, 5) / median(contrast)`` (0 where the median is 0).

        Raises
        ------
        InputError
            As ``cells`` does.
        """
        contrast = self.patches(self.cells(n_states, patch), patch).reshape(n_states, -1).std(axis=1)
        median = float(np.median(contrast))
        return float(np.percentile(contrast, 5)) / median if median else 0.0

    def state_cells(self, n_states: int, patch: int) -> np.ndarray:
        """``cells`` of the first ``n_states`` states, checked against Proposition 1 (once per
        count and patch side for this source).

        Parameters
        ----------
        n_states : int
            Number of states.
        patch : int
            Side ``A`` of a state patch in pixels.

        Returns
        -------
        ndarray of shape (n_states, 3)
            int64 ``(image_index, row, col)`` of each state's cell.

        Raises
        ------
        InputError
            As ``cells`` and ``check_distinct`` do.
        """
        cells = self.cells(n_states, patch)
        if (len(cells), patch) not in self._distinct:  # the pixels never change: once per count and side
            self.check_distinct(cells, patch)
            self._distinct.add((len(cells), patch))
        return cells

    def check_distinct(self, cells: np.ndarray, patch: int) -> None:
        """Proposition 1: every state's patch is non-flat and no two are equal.

        Proposition 1 needs unique patches so that a state's patch identifies the state.

        Parameters
        ----------
        cells : ndarray of shape (n, 3)
            ``(image_index, row, col)`` of the states' cells.
        patch : int
            Side ``A`` of a state patch in pixels.

        Raises
        ------
        InputError
            If a patch is constant or two patches are identical; the message names the first
            such cell (and its twin).
        """
        flat = self.patches(cells, patch).reshape(len(cells), -1)
        constant = np.flatnonzero(flat.max(axis=1) == flat.min(axis=1))
        if constant.size:
            i, r, c = cells[constant[0]]
            raise InputError(
                f"image '{self.images[i].name}' has a flat (constant) {patch} x {patch} patch at cell (row {r}, col {c}) "
                f"({constant.size} flat in all), but Proposition 1 needs distinct patches; use another image, "
                "fewer states or another patch size."
            )
        _, first, counts = np.unique(flat, axis=0, return_index=True, return_counts=True)
        if (counts > 1).any():
            dup = first[counts > 1][0]
            other = next(j for j in range(len(flat)) if j != dup and np.array_equal(flat[j], flat[dup]))
            (i, r, c), (i2, r2, c2) = cells[dup], cells[other]
            raise InputError(
                f"the {patch} x {patch} patches at image '{self.images[i].name}' cell (row {r}, col {c}) and image "
                f"'{self.images[i2].name}' cell (row {r2}, col {c2}) are identical, but Proposition 1 needs distinct "
                "patches; use another image, fewer states or another patch size."
            )


def _check_patch(patch: int) -> None:
    if isinstance(patch, bool) or not isinstance(patch, (int, np.integer)) or patch < 1:
        raise InputError(f"the patch side must be a positive integer number of pixels, not {echo(patch)}.")
