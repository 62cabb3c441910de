"""What a design matrix or operator needs, in memory and on disk, found from the images' sizes and
the states' cells before any image is drawn or coded; and the choice of the operator's form.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..images import GrayImage, ImageSource
from ..infra.cache import Cache
from ..infra.errors import InputError, echo
from ..infra.resources import WORK_BYTES, Needs
from .base import Representation
from .image_cache import cache_parts, coded_square, is_cached
from .raw import Raw
from .structured import StructuredShape, check_operator, structured_shape, supports_structured


def check_dtype(dtype: Any) -> np.dtype:
    """The NumPy dtype of a design matrix.

    Parameters
    ----------
    dtype : dtype-like
        Anything ``numpy.dtype`` takes, such as ``"float32"`` or ``np.float64``.

    Returns
    -------
    numpy.dtype
        float32 or float64.

    Raises
    ------
    InputError
        Unless ``dtype`` is float32 or float64.
    """
    try:
        resolved = np.dtype(dtype)
    except (TypeError, ValueError):
        resolved = None
    if resolved not in (np.float32, np.float64):
        raise InputError(f"dtype must be float32 or float64, not {echo(dtype)}.")
    return resolved


def design_needs(
    source: ImageSource,
    representation: Representation,
    n_states: int,
    *,
    patch: int = 19,
    extraction: str = "mosaic",
    dtype: Any = np.float64,
    cache: Cache | None = None,
    allocate: bool = True,
) -> Needs:
    """Memory and disk that ``design_matrix`` needs, found before any image is drawn.

    The estimate counts the matrix (``allocate``: in memory), the patch check, and per image
    used the representation image of the square its states are cut from (in ``cache``, else in
    memory; a code that codes each code patch alone needs only the top-left square that holds
    its states, rounded up to a power of two times its code size) and the larger of the
    transform's working arrays (upscaling raw pixels gathers 6 taps per output pixel) and the
    drawing of a generated image not yet drawn, which comes first. It is found from the
    images' sizes alone. The disk is keyed by cache file (a drawn image's by its recipe, not
    its pixels), so that requests sharing one can count it once.

    Parameters
    ----------
    source : ImageSource
        The images the states are cut from.
    representation : Representation
        The code.
    n_states : int
        Number of states.
    patch : int, default 19
        Side ``A`` of a state patch in pixels.
    extraction : {"mosaic", "aligned"}, default "mosaic"
        How the features are cut (aligned builds no representation image).
    dtype : float32 or float64, default float64
        Type of the design matrix.
    cache : Cache, optional
        The disk cache the representation images go to; None: they are held in memory.
    allocate : bool, default True
        Whether the matrix itself is allocated in memory (False when an ``out`` is filled).

    Returns
    -------
    Needs
        Bytes of memory, and bytes of disk per cache file.

    Raises
    ------
    InputError
        If the source holds fewer than ``n_states`` states of that patch side, or ``dtype``
        is neither float32 nor float64.
    """
    cells = source.cells(n_states, patch)
    itemsize = check_dtype(dtype).itemsize
    features = (representation.scale * patch) ** 2
    used, drawing = _images_used(source, cells)
    base = (n_states * features * itemsize if allocate else 0) + _patch_check_bytes(n_states, patch)
    upscale = 48 * representation.scale**2 if isinstance(representation, Raw) and representation.scale > 1 else 32
    if extraction == "aligned":
        return Needs(base + max(drawing, n_states * patch * patch * upscale))
    squares = {image: coded_square(image, representation, cells[cells[:, 0] == i], patch) for i, image in used.items()}
    work = base + max(drawing, max(square**2 for square in squares.values()) * upscale)
    sides = {image: representation.scale * square for image, square in squares.items()}
    if not is_cached(representation, cache):
        return Needs(work + sum(side * side for side in sides.values()) * itemsize)
    files = {
        cache.array_path(cache_parts(image, representation, estimate=True), (side, side), dtype): side**2 * itemsize
        for image, side in sides.items()
    }
    return Needs(work, files)


def _images_used(source: ImageSource, cells: np.ndarray) -> tuple[dict[int, GrayImage], int]:
    """The images that hold states at ``cells``, by index, and the memory the largest drawing
    among them takes (0 for those drawn already).
    """
    used = {i: image for i, image in enumerate(source.images) if (cells[:, 0] == i).any()}
    return used, max(image.drawing_bytes for image in used.values())


def _patch_check_bytes(n_states: int, patch: int) -> int:
    """The patch check's working memory (Proposition 1), with the fixed allowance ``WORK_BYTES``."""
    return 16 * n_states * patch * patch + WORK_BYTES


def chosen_shape(
    source: ImageSource, representation: Representation, cells: np.ndarray, patch: int, extraction: str, operator: str
) -> StructuredShape | None:
    """The shape of the structured operator ``operator`` asks for (``auto``: where it is supported
    and its cost is below the dense matrix's), None for the dense matrix; from the cells alone.

    Parameters
    ----------
    source : ImageSource
        The images the states are cut from.
    representation : Representation
        The code.
    cells : ndarray of shape (n, 3)
        The states' cells, in ``ImageSource.cells`` order.
    patch : int
        Side ``A`` of a state patch in pixels.
    extraction : {"mosaic", "aligned"}
        How the features are cut.
    operator : {"dense", "structured", "auto"}
        The form asked for, as in ``design_operator``.

    Returns
    -------
    StructuredShape or None
        The structured operator's shape, or None where the dense matrix is the form given.

    Raises
    ------
    InputError
        For an unknown ``operator``, or ``"structured"`` of a code that has no structured form.
    """
    check_operator(operator)
    if operator == "dense" or operator == "auto" and not supports_structured(representation, extraction):
        return None
    shape = structured_shape(source, representation, cells, patch, extraction)
    return shape if operator == "structured" or shape.cost() < shape.dense_cost() else None


def operator_needs(
    source: ImageSource,
    representation: Representation,
    n_states: int,
    *,
    patch: int = 19,
    extraction: str = "mosaic",
    operator: str = "auto",
    cache: Cache | None = None,
) -> Needs:
    """Memory and disk that ``design_operator`` needs, for the form it will give, found before
    any image is drawn: ``design_needs`` of the float64 matrix where that is the dense one; for
    the structured operator, no disk, and in memory its ``StructuredShape.memory_bytes``, the
    pixels of the largest image used (or its drawing, which comes first) and the patch check.

    Parameters
    ----------
    source : ImageSource
        The images the states are cut from.
    representation : Representation
        The code.
    n_states : int
        Number of states.
    patch : int, default 19
        Side ``A`` of a state patch in pixels.
    extraction : {"mosaic", "aligned"}, default "mosaic"
        How the features are cut.
    operator : {"dense", "structured", "auto"}, default "auto"
        The form asked for, as in ``design_operator``.
    cache : Cache, optional
        The disk cache of the dense form's representation images.

    Returns
    -------
    Needs
        Bytes of memory, and bytes of disk per cache file.

    Raises
    ------
    InputError
        As ``design_needs``, for an unknown ``operator``, or for ``"structured"`` of a code
        that has no structured form.
    """
    cells = source.cells(n_states, patch)
    shape = chosen_shape(source, representation, cells, patch, extraction, operator)
    if shape is None:
        return design_needs(source, representation, n_states, patch=patch, extraction=extraction, cache=cache)
    used, drawing = _images_used(source, cells)
    pixels = 8 * max(image.usable_side**2 for image in used.values())
    return Needs(_patch_check_bytes(n_states, patch) + max(drawing, pixels + shape.memory_bytes()))
