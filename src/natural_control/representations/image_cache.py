"""Representation images: a code applied to an image's usable square (or its top-left part), with
BLAS held to one thread, and kept in the disk cache under the image, the code and its parameters.
"""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any

import numpy as np

from ..images import CODE_SIZE, GrayImage
from ..infra.cache import Cache
from ..infra.entry_points import PluginWarning
from ..infra.limits import blas_held_to_one
from . import identity
from .base import Representation
from .guard import call_plugin


def call_into(method: Any, arg: np.ndarray, out: np.ndarray, what: str) -> None:
    """``method(arg, out=out)`` if the method takes ``out``, else copy its result into ``out``; a
    code of one's own through ``guard.call_plugin``, which turns whatever it does wrong into one line.

    BLAS is held to one thread, since floating-point sums depend on the thread count: a cached
    representation image is then the same bytes whichever run (serial on every thread, or a
    pool's worker on one) built it.

    Parameters
    ----------
    method : callable
        A code's ``transform_image`` or ``transform_patches``, bound to the code.
    arg : ndarray
        What it codes: a gray image, or a stack of patches.
    out : ndarray
        Where its result goes.
    what : str
        What ``arg`` is, for a message ("image builtin:camera (504 x 504 pixels)").
    """
    with blas_held_to_one():
        if not identity.is_own(method.__self__):
            call_plugin(method, arg, out, what)
        elif "out" in inspect.signature(method).parameters:
            result = method(arg, out=out)
            if result is not out:
                out[...] = result
        else:
            out[...] = method(arg)


def representation_image(
    image: GrayImage,
    representation: Representation,
    *,
    dtype: Any = np.float64,
    cache: Cache | None = None,
    square: int | None = None,
) -> np.ndarray:
    """The representation image of ``image`` (its usable square), from ``cache`` when given.

    With a cache it is a read-only memory map of the cached file (no copy in memory).

    Parameters
    ----------
    image : GrayImage
        The image; its usable square (side ``L``, a multiple of 12) is transformed.
    representation : Representation
        The code; without ``get_params`` it is not cached.
    dtype : float32 or float64, default float64
        Type of the representation image.
    cache : Cache, optional
        Disk cache to read the representation image from, or to build it in.
    square : int, optional
        Transform only the top-left ``square x square`` pixels (a multiple of 12, at most ``L``;
        cached apart from the whole): for a code that codes each code patch alone, the top-left
        block of the whole image's representation. Default ``L``.

    Returns
    -------
    ndarray of shape (s L, s L)
        The representation image, ``s`` the representation's scale (``s square`` on a side with ``square``).
    """
    square = image.usable_side if square is None else square
    gray = image.pixels[:square, :square]
    side = representation.scale * square
    what = f"image {image.name} ({square} x {square} pixels)"
    build = lambda out: call_into(representation.transform_image, gray, out, what)  # noqa: E731
    if not is_cached(representation, cache):
        out = np.empty((side, side), dtype=dtype)
        build(out)
        return out
    return cache.get_or_build(cache_parts(image, representation), (side, side), dtype, build)


def coded_square(image: GrayImage, representation: Representation, cells: np.ndarray, patch: int) -> int:
    """The side of the top-left square of ``image`` whose representation image the states at
    ``cells`` (this image's) are cut from.

    For a code that codes each code patch alone (``code_size``, no image statistics), the
    smallest ``m 2^k`` that holds them, ``m`` the least common multiple of its code size and 12;
    else, and where that is not smaller, the whole usable square. Powers of two, so that the
    units of a sweep share a few cached squares, at most 4/3 of the whole one's disk.

    Parameters
    ----------
    image : GrayImage
        The image.
    representation : Representation
        The code.
    cells : ndarray of shape (k, 3)
        The cells ``(image, row, column)`` of this image's states.
    patch : int
        Side ``A`` of a state patch in pixels.

    Returns
    -------
    int
        The side in pixels, at most the usable side ``L``.
    """
    if not len(cells):
        return image.usable_side
    need = (int(cells[:, 1:].max()) + 1) * patch
    return next((side for side in coded_squares(image, representation) if side >= need), image.usable_side)


def coded_squares(image: GrayImage, representation: Representation) -> list[int]:
    """The sides of the top-left squares of ``image`` that ``coded_square`` can give, smallest first.

    Parameters
    ----------
    image : GrayImage
        The image.
    representation : Representation
        The code.

    Returns
    -------
    list of int
        ``m 2^k`` below the usable side ``L`` (``m`` the least common multiple of the code size
        and 12) for a code that codes each code patch alone, then ``L``.
    """
    code = getattr(representation, "code_size", None)
    if code is None or callable(getattr(representation, "fit_cells", None)):
        return [image.usable_side]
    sides, side = [], math.lcm(code, CODE_SIZE)
    while side < image.usable_side:
        sides.append(side)
        side *= 2
    return [*sides, image.usable_side]


def cache_parts(image: GrayImage, representation: Representation, estimate: bool = False) -> dict[str, Any]:
    """What a cached representation image is keyed by.

    The pixels, the class and its parameters, for a class of the package the distributions of
    the packages it computes with (its ``solvers``) and their versions, and for a class from
    outside the package its import path and its distribution's version; and the one BLAS thread
    it is built on (``call_into``), which entries built on the threads of whichever run came
    first do not share.

    Parameters
    ----------
    image : GrayImage
        The image.
    representation : Representation
        The code, with ``get_params``.
    estimate : bool, default False
        Key a drawn image by its recipe, a stand-in name for the same file that needs no drawing.

    Returns
    -------
    dict of str to Any
        The parts of the cache key (``Cache.array_path``).
    """
    own = identity.is_own(representation)
    solvers = {top: identity.distribution_of(top) for top in getattr(representation, "solvers", ())} if own else {}
    return {
        "image": image.recipe if estimate and image.recipe else image.digest(),
        **({"representation": type(representation).__qualname__} if own else identity.cache_identity(representation)),
        **({"solvers": solvers} if solvers else {}),
        "params": representation.get_params(),
        "blas_threads": 1,
    }


_UNCACHED: set[str] = set()  # classes already said to have no get_params in this process


def is_cached(representation: Representation, cache: Cache | None) -> bool:
    """Whether representation images go to ``cache``: not without one, nor for a code without
    ``get_params``, which is said once per class with a ``PluginWarning``.

    Parameters
    ----------
    representation : Representation
        The code.
    cache : Cache or None
        The disk cache, or None.

    Returns
    -------
    bool
        True when the representation images are read from and written to ``cache``.
    """
    if cache is None:
        return False
    if callable(getattr(representation, "get_params", None)):
        return True
    path = identity.import_path(representation)
    if path not in _UNCACHED:
        _UNCACHED.add(path)
        warnings.warn(
            f"{path} has no get_params(), so its representation images are not cached on disk and are computed "
            "again in every run; give it a get_params() that returns its constructor arguments to cache them.",
            PluginWarning,
            stacklevel=3,
        )
    return False
