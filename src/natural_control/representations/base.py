"""The representation protocol, a scikit-learn-like base class and code-patch tiling helpers."""

from __future__ import annotations

import inspect
import math
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..infra.errors import InputError, check_integer
from ..infra.limits import blas_held_to_one

CHUNK_BYTES = 32 * 2**20
"""Float64 codes an overcomplete code computes at once (bounds its working memory)."""


@runtime_checkable
class Representation(Protocol):
    """What ``design_matrix`` needs from a representation (built-in or your own).

    ``scale`` (s): the representation image of an ``L x L`` gray image is ``s L x s L``, and a
    state's feature vector has ``(s A)^2`` entries for ``A x A`` state patches.

    ``transform_image(gray, out=None)``: the representation image of a gray float64 image
    whose side is a multiple of 12 (used by ``extraction="mosaic"``); when ``out`` (an
    ``s L x s L`` float32/float64 array, possibly a memory map) is given, write into it and
    return it. Accepting ``out`` is optional.

    ``transform_patches(patches)`` (only for ``extraction="aligned"``): ``(n, A, A)`` gray
    patches to ``(n, (s A)^2)`` features, each computed from its own patch.

    ``fit_cells(cells)`` (optional): statistics a code takes from the whole image, such as a
    whitening; before the aligned codes of an image's ``A x A`` state patches (and before
    ``linear_code`` of its code patches) it is given every ``A x A`` cell (code patch) of that image.

    ``get_params()`` (optional, as in scikit-learn): the constructor arguments; with it the
    representation images are cached on disk, keyed by the class name and these values.

    ``linear`` (optional): True if the code is linear (or affine) in the patch; without it a code
    counts as nonlinear.

    ``linear_code(patches)`` and ``code_size`` (optional, for ``operator="structured"``):
    ``(inputs, matrix)`` with ``inputs @ matrix`` the codes of ``(n, side, side)`` patches;
    ``transform_image`` tiles the codes of its ``code_size`` patches (None: it does not), each
    patch's code depending on that patch alone and on what ``fit_cells`` took from the image.
    With ``code_size`` and no ``fit_cells``, a design matrix of few states is cut from the
    representation image of the top-left square of the image that holds them.
    """

    scale: int

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The representation image of a gray image, which ``extraction="mosaic"`` cuts states from.

        Parameters
        ----------
        gray : ndarray of shape (L, L)
            Gray float64 pixels in [0, 1] (an image's usable square: ``L`` is a multiple of
            the code-patch side 12).
        out : ndarray of shape (s L, s L), optional
            A float32 or float64 array, possibly a memory map, to write into. Accepting
            ``out`` is optional: without it, the result is copied into the caller's array.

        Returns
        -------
        ndarray of shape (s L, s L)
            The representation image (``out`` when given); state ``k`` at grid cell
            ``(row, col)`` gets the ``s A x s A`` block at rows ``[row s A, (row+1) s A)`` and
            the same columns.
        """
        ...


class BaseRepresentation:
    """Constructor arguments are stored as given; ``get_params`` lists them (scikit-learn style).

    The built-in representations derive from it; a representation of your own need not (see
    ``Representation``).
    """

    scale: int

    def get_params(self) -> dict[str, Any]:
        """The constructor arguments, which key the disk cache of representation images.

        Returns
        -------
        dict of str to Any
            Each constructor parameter's name and the value stored under it.
        """
        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {name: getattr(self, name) for name in names}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def transform_patches(self, patches: np.ndarray) -> np.ndarray:
        """The aligned codes of state patches; a representation with no aligned form refuses.

        Parameters
        ----------
        patches : ndarray of shape (n, A, A)
            Gray state patches.

        Returns
        -------
        ndarray of shape (n, (s A)^2)
            One row of features per patch, in a subclass that has an aligned form.

        Raises
        ------
        InputError
            Always, here: subclasses with an aligned form override this method.
        """
        raise InputError(f"{type(self).__name__} has no aligned form; use extraction 'mosaic'.")


class OvercompleteCode(BaseRepresentation):
    """A code with ``overcompleteness`` coefficients per pixel of each ``code_size`` code patch:
    its representation image is ``scale = sqrt(overcompleteness)`` times the image's side.

    Subclasses define ``encode(patches, out=None)`` (flat ``side x side`` patches to their codes)
    and may override ``check()`` (InputError for bad parameters) and ``chunk_patches``.
    """

    overcompleteness: int
    code_size: int

    @property
    def scale(self) -> int:
        """How many times the image's side its representation image is, ``sqrt(overcompleteness)``; InputError
        unless that is whole.
        """
        s = math.isqrt(self.overcompleteness)
        if s < 1 or s * s != self.overcompleteness:
            raise InputError(
                f"overcompleteness must be a perfect square (4, 16, 64, ...), not {self.overcompleteness!r}."
            )
        return s

    def check(self) -> None:
        """Check the parameters before coding; subclasses raise InputError for bad ones (none here)."""

    def atoms(self, side: int | None = None) -> int:
        """Number of atoms for ``side x side`` patches (default: the code patch).

        Parameters
        ----------
        side : int, optional
            Side of the patches in pixels; ``code_size`` when None.

        Returns
        -------
        int
            ``K side^2``.
        """
        side = self.code_size if side is None else side
        return self.overcompleteness * side * side

    def chunk_patches(self) -> int:
        """Code patches ``transform_image`` encodes per call: 32 MiB of float64 codes.

        Returns
        -------
        int
            Patches per ``encode`` call, which bounds the working memory.
        """
        return CHUNK_BYTES // (8 * self.overcompleteness * self.code_size**2)

    def encode(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Codes of flattened ``side x side`` patches; subclasses define it.

        Parameters
        ----------
        patches : ndarray of shape (n, side^2)
            Flat gray patches, one per row.
        out : ndarray of shape (n, K side^2), optional
            Array to write the codes into.

        Returns
        -------
        ndarray of shape (n, K side^2)
            One code per patch, ``K`` the overcompleteness (``out`` when given).

        Raises
        ------
        NotImplementedError
            Always, here.
        """
        raise NotImplementedError

    def transform_image(self, gray: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Codes of every code patch, each tiled in place as an ``s c x s c`` block, a band of code rows at a time.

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
        """
        c, s = self.code_size, self.scale
        self.check()
        gray = crop_to_codes(gray, c)
        g = gray.shape[0] // c
        out = output_array((s * gray.shape[0], s * gray.shape[0]), out)
        rows = max(1, self.chunk_patches() // g)
        for r in range(0, g, rows):
            r1 = min(g, r + rows)
            place_codes(self.encode(code_patches(gray, c, r, r1)), out[r * s * c : r1 * s * c], s * c)
        return out

    def transform_patches(self, patches: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Codes of ``(n, A, A)`` patches, each on the code built for side ``A``.

        Parameters
        ----------
        patches : ndarray of shape (n, A, A)
            Gray state patches.
        out : ndarray of shape (n, K A^2), optional
            Array to write into.

        Returns
        -------
        ndarray of shape (n, K A^2)
            One code per patch (``out`` when given).
        """
        return self.encode(np.reshape(patches, (len(patches), -1)), out)


def fit_to_image(representation: Any, image: Any, side: int) -> None:
    """Fit a code that takes statistics from the image (``fit_cells``) on every ``side x side``
    cell of ``image`` (a ``natural_control.images.GrayImage``); InputError naming the image
    if they cannot be fitted. With BLAS held to one thread, so that the statistics are the same
    bytes whatever the threads of the process that fits them.
    """
    fit = getattr(representation, "fit_cells", None)
    if callable(fit):
        try:
            with blas_held_to_one():
                fit(image.cells(side))
        except InputError as error:
            raise InputError(f"image '{image.name}': {error}") from None


def check_seed(seed: int) -> int:
    """The seed of a random representation, checked.

    Parameters
    ----------
    seed : int
        The ``random_state``.

    Returns
    -------
    int
        ``seed`` as an int.

    Raises
    ------
    InputError
        If ``seed`` is not an integer >= 0.
    """
    return check_integer("the seed (random_state)", seed, 0)


def output_array(shape: tuple[int, ...], out: np.ndarray | None) -> np.ndarray:
    """``out`` checked against ``shape``, or a new float64 array."""
    if out is None:
        return np.empty(shape)
    if out.shape != shape:
        raise ValueError(f"out has shape {out.shape}, expected {shape}")
    return out


def crop_to_codes(gray: np.ndarray, code_size: int) -> np.ndarray:
    """Top-left part of a square gray image whose side is a multiple of ``code_size``."""
    gray = np.asarray(gray, dtype=np.float64)
    if gray.ndim != 2 or gray.shape[0] != gray.shape[1]:
        raise InputError(f"a representation needs a square gray image, not one of shape {gray.shape}.")
    side = gray.shape[0] - gray.shape[0] % code_size
    if side == 0:
        raise InputError(
            f"a {gray.shape[0]} x {gray.shape[0]} image is smaller than one {code_size} x {code_size} code patch; give a larger image."
        )
    return gray[:side, :side]


def code_patches(gray: np.ndarray, code_size: int, row0: int = 0, row1: int | None = None) -> np.ndarray:
    """Code patches of code rows ``[row0, row1)`` as rows ``(n, c*c)``, row-major over the grid."""
    g = gray.shape[0] // code_size
    row1 = g if row1 is None else row1
    block = gray[row0 * code_size : row1 * code_size, : g * code_size]
    tiles = block.reshape(row1 - row0, code_size, g, code_size).transpose(0, 2, 1, 3)
    return tiles.reshape(-1, code_size * code_size)


def place_codes(codes: np.ndarray, out_rows: np.ndarray, tile: int) -> None:
    """Write codes ``(rows*g, tile*tile)`` as ``tile x tile`` tiles into image rows ``out_rows``."""
    rows = out_rows.shape[0] // tile
    g = out_rows.shape[1] // tile
    out_rows.reshape(rows, tile, g, tile)[...] = codes.reshape(rows, g, tile, tile).transpose(0, 2, 1, 3)
