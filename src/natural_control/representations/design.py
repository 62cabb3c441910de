"""The design matrix of the first states of an image source, cut from representation images
(``mosaic``) or coded patch by patch (``aligned``), dense or as a structured operator for LSQR.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..images import ImageSource, load_source
from ..infra.cache import Cache
from ..infra.errors import InputError, echo
from ..infra.files import give_back_pages
from .base import Representation, fit_to_image
from .image_cache import call_into, coded_square, representation_image
from .needs import check_dtype, chosen_shape, design_needs
from .registry import REPRESENTATIONS, check_extraction, get_representation
from .structured import StructuredDesign, check_operator, structured_design

_DEFAULT = object()  # "use the default disk cache"


def _check_aligned_form(rep: Representation) -> None:
    if not callable(getattr(rep, "transform_patches", None)):
        raise InputError(f"{rep!r} has no transform_patches, so it has no aligned form; use extraction 'mosaic'.")


def check_states(
    source: ImageSource, representation: Representation, n_states: int, *, patch: int = 19, extraction: str = "mosaic"
) -> None:
    """What a design matrix needs of its states, checked before any representation is computed.

    Parameters
    ----------
    source : ImageSource
        The images the states are cut from.
    representation : Representation
        The code; for aligned extraction it must have ``transform_patches``, and the image
        statistics it fits (``fit_cells``) must exist for every image the states use.
    n_states : int
        Number of states (the first ``n_states`` in state order).
    patch : int
        Side of a state patch in pixels.
    extraction : str
        ``"mosaic"`` or ``"aligned"``.

    Raises
    ------
    InputError
        If the source holds too few states, two patches are equal or one is flat
        (Proposition 1), or an aligned code cannot be fitted on an image.
    """
    check_extraction(extraction)
    cells = source.state_cells(n_states, patch)
    if extraction == "aligned":
        _check_aligned_form(representation)
        for i in np.unique(cells[:, 0]):
            fit_to_image(representation, source.images[i], patch)


def _resolve(representation: str | Representation, seed: int) -> Representation:
    if isinstance(representation, str):
        return get_representation(representation, random_state=seed)
    if not isinstance(getattr(representation, "scale", None), (int, np.integer)) or not callable(
        getattr(representation, "transform_image", None)
    ):
        names = ", ".join(REPRESENTATIONS)
        raise InputError(
            f"{echo(representation)} is not a representation; give a name ({names}, or module:attribute) or an object with an integer scale and transform_image(gray)."
        )
    return representation


def _resolve_inputs(
    source: str | ImageSource, representation: str | Representation, extraction: str, seed: int
) -> tuple[ImageSource, Representation]:
    """The checked source and representation of a design matrix or operator."""
    src = load_source(source) if isinstance(source, str) else source
    if not isinstance(src, ImageSource):
        raise InputError(
            f"{echo(source)} is not an image source; give a spec string such as 'builtin' or an ImageSource."
        )
    check_extraction(extraction)
    return src, _resolve(representation, seed)


def design_matrix(
    source: str | ImageSource,
    representation: str | Representation,
    n_states: int,
    *,
    patch: int = 19,
    extraction: str = "mosaic",
    seed: int = 0,
    dtype: Any = np.float64,
    cache: Cache | None | object = _DEFAULT,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Features of the first ``n_states`` states, one row per state in state order.

    Checks Proposition 1 (distinct, non-flat patches) on the states used, and the memory and
    disk it needs (``design_needs``) before computing anything.

    Parameters
    ----------
    source : str or ImageSource
        A spec string (see ``natural_control.images.load_source``) or an ImageSource.
    representation : str or Representation
        A name (``REPRESENTATIONS``, ``module:attribute`` or an installed plug-in's, see
        ``get_representation``) or an object following ``Representation``.
    n_states : int
        Number of states (the first ``n_states`` in state order).
    patch : int, default 19
        Side ``A`` of a state patch in pixels.
    extraction : {"mosaic", "aligned"}, default "mosaic"
        ``"mosaic"``: a state's ``s A x s A`` block of its image's representation image;
        ``"aligned"``: the code of the state's own ``A x A`` patch.
    seed : int, default 0
        The ``random_state`` of a representation given by name (it seeds the Gabor
        dictionaries and random projections).
    dtype : float32 or float64, default float64
        Type of the matrix and of the representation images.
    cache : Cache or None, optional
        Disk cache of representation images; None for none; by default the user cache folder.
    out : ndarray of shape (n_states, (s A)^2), optional
        Array to fill (e.g. a memory-mapped ``.npy``).

    Returns
    -------
    ndarray of shape (n_states, (s A)^2)
        The design matrix: row ``i`` holds state ``i``'s features, ``s`` the representation's
        scale (``out`` when given).

    Raises
    ------
    InputError
        If an argument is bad, the source holds too few states, two state patches are equal
        or one is flat, ``out`` has the wrong shape, or memory or disk falls short.
    """
    dtype = check_dtype(dtype)
    src, rep = _resolve_inputs(source, representation, extraction, seed)
    return _fill(src, rep, n_states, patch, extraction, dtype, cache, out)


def design_operator(
    source: str | ImageSource,
    representation: str | Representation,
    n_states: int,
    *,
    patch: int = 19,
    extraction: str = "mosaic",
    seed: int = 0,
    operator: str = "auto",
    cache: Cache | None | object = _DEFAULT,
) -> np.ndarray | StructuredDesign:
    """The design matrix, dense or as a structured operator, for LSQR.

    ``operator="dense"``: the float64 design matrix; ``"structured"``: its
    ``StructuredDesign`` (for representations with ``linear_code``; no representation
    image is built); ``"auto"``: the structured one where supported and its cost model says it
    is faster, else the dense one, decided from the states' cells before either is built
    (``StructuredShape``).

    Parameters
    ----------
    source : str or ImageSource
        A spec string or an ImageSource, as in ``design_matrix``.
    representation : str or Representation
        A name (as in ``design_matrix``) or a representation object.
    n_states : int
        Number of states (the first ``n_states`` in state order).
    patch : int, default 19
        Side ``A`` of a state patch in pixels.
    extraction : {"mosaic", "aligned"}, default "mosaic"
        How the features are cut, as in ``design_matrix``.
    seed : int, default 0
        The ``random_state`` of a representation given by name.
    operator : {"dense", "structured", "auto"}, default "auto"
        Which form to return.
    cache : Cache or None, optional
        Disk cache of representation images for the dense form, as in ``design_matrix``.

    Returns
    -------
    ndarray of shape (n_states, (s A)^2) or StructuredDesign
        The design matrix (rows = states) or an operator with the same products.

    Raises
    ------
    InputError
        If ``operator`` is unknown, ``"structured"`` is asked of a representation that has
        no structured form, or as ``design_matrix``.
    """
    check_operator(operator)
    src, rep = _resolve_inputs(source, representation, extraction, seed)
    if chosen_shape(src, rep, src.cells(n_states, patch), patch, extraction, operator) is not None:
        return structured_design(src, rep, src.state_cells(n_states, patch), patch, extraction)
    return _fill(src, rep, n_states, patch, extraction, np.dtype(np.float64), cache, None)


def _fill(
    src: ImageSource,
    rep: Representation,
    n_states: int,
    patch: int,
    extraction: str,
    dtype: np.dtype,
    cache: Cache | None | object,
    out: np.ndarray | None,
) -> np.ndarray:
    """The design matrix of the first ``n_states`` states, written into ``out`` when given."""
    if cache is _DEFAULT:
        cache = Cache()
    design_needs(
        src, rep, n_states, patch=patch, extraction=extraction, dtype=dtype, cache=cache, allocate=out is None
    ).check(f"a design matrix of {n_states} states ({echo(rep)})")
    cells = src.state_cells(n_states, patch)
    block = rep.scale * patch
    shape = (len(cells), block * block)
    if out is None:
        out = np.empty(shape, dtype=dtype)
    elif out.shape != shape:
        raise InputError(f"out has shape {out.shape} but {len(cells)} states of {rep!r} need {shape}.")
    for i, image in enumerate(src.images):
        sel = np.flatnonzero(cells[:, 0] == i)  # contiguous: states fill images in order
        if sel.size == 0:
            continue
        rows = slice(sel[0], sel[-1] + 1)
        if extraction == "aligned":
            _check_aligned_form(rep)
            fit_to_image(rep, image, patch)
            what = f"the {len(sel)} state patches of image {image.name}"
            call_into(rep.transform_patches, src.patches(cells[rows], patch), out[rows], what)
            continue
        rep_image = representation_image(
            image, rep, dtype=dtype, cache=cache, square=coded_square(image, rep, cells[rows], patch)
        )
        for r in np.unique(cells[rows, 1]):  # one band of the representation image at a time
            k = sel[cells[sel, 1] == r]
            out[k] = _window_rows(rep_image, block, r, cells[k, 2], 0, block)
    return out


def _window_rows(rep_image: np.ndarray, block: int, r: int, columns: np.ndarray, y0: int, y1: int) -> np.ndarray:
    """Rows ``y0:y1`` of the ``block x block`` windows at tile row ``r`` and tile columns ``columns``
    of a mosaic representation image, each window's rows flattened: features ``y0 block`` to
    ``y1 block`` of those states.
    """
    width = rep_image.shape[0] // block * block
    band = rep_image[r * block + y0 : r * block + y1, :width].reshape(y1 - y0, width // block, block)
    return band[:, columns, :].transpose(1, 0, 2).reshape(len(columns), -1)


class DesignRows:
    """The mosaic design matrix of an image source's first states, never held whole: each read
    cuts its entries from the representation images (the bytes ``design_matrix`` gives), whose
    pages a cached image gives back after the read (``give_back_pages``).

    For a fit that needs only the matrix's Gram product and its bytes (the direct solver on every
    state with no more states than features, ``least_squares.DirectSolver``): at paper scale the
    x64 matrix is 2 GB that would otherwise be held beside its 3.8 GB Gram matrix and factor.
    Reads are by rows, ``D[i:j]`` or ``D[indices]``, with a slice of columns after them if wanted
    (``D[:, j:k]``), as ``tiled.gram`` and the solver's hashing read them.

    Parameters
    ----------
    src : ImageSource
        The images the states are cut from.
    rep : Representation
        The code.
    n_states : int
        Number of states (the first ``n_states`` in state order).
    patch : int
        Side ``A`` of a state patch in pixels.
    dtype : float32 or float64
        Type of the entries and of the representation images.
    cache : Cache or None
        Disk cache of representation images.
    """

    def __init__(self, src: ImageSource, rep: Representation, n_states: int, patch: int, dtype, cache) -> None:
        self._cells = src.state_cells(n_states, patch)
        self._block = rep.scale * patch
        self._images = {
            i: representation_image(
                src.images[i], rep, dtype=dtype, cache=cache, square=coded_square(src.images[i], rep, mine, patch)
            )
            for i in np.unique(self._cells[:, 0])
            for mine in [self._cells[self._cells[:, 0] == i]]
        }
        self.dtype = np.dtype(dtype)
        self.shape = (len(self._cells), self._block * self._block)
        self.ndim, self.itemsize = 2, self.dtype.itemsize
        for image in self._images.values():
            give_back_pages(image)

    def __getitem__(self, key) -> np.ndarray:
        rows, columns = key if isinstance(key, tuple) else (key, slice(None))
        rows = np.arange(self.shape[0])[rows]
        j0, j1, step = columns.indices(self.shape[1])
        if step != 1:
            raise IndexError("DesignRows reads a contiguous slice of columns.")
        b = self._block
        y0, y1 = j0 // b, -(-j1 // b)
        cells = self._cells[rows]
        out = np.empty((len(rows), j1 - j0), dtype=self.dtype)
        for i, rep_image in self._images.items():
            on = np.flatnonzero(cells[:, 0] == i)
            for r in np.unique(cells[on, 1]):
                k = on[cells[on, 1] == r]
                out[k] = _window_rows(rep_image, b, r, cells[k, 2], y0, y1)[:, j0 - y0 * b : j1 - y0 * b]
            give_back_pages(rep_image)
        return out


def design_rows(
    source: str | ImageSource,
    representation: str | Representation,
    n_states: int,
    *,
    patch: int = 19,
    seed: int = 0,
    dtype: Any = np.float64,
    cache: Cache | None | object = _DEFAULT,
) -> DesignRows:
    """``design_matrix`` with mosaic extraction as ``DesignRows``: the same entries, read a block at a
    time, after the same checks (with the memory of its representation images, not of the matrix).

    Parameters
    ----------
    source, representation, n_states, patch, seed, dtype, cache
        As in ``design_matrix``.

    Returns
    -------
    DesignRows
        Of shape (n_states, (s A)^2).

    Raises
    ------
    InputError
        As ``design_matrix``.
    """
    dtype = check_dtype(dtype)
    src, rep = _resolve_inputs(source, representation, "mosaic", seed)
    if cache is _DEFAULT:
        cache = Cache()
    design_needs(src, rep, n_states, patch=patch, extraction="mosaic", dtype=dtype, cache=cache, allocate=False).check(
        f"the representation images of {n_states} states ({echo(rep)})"
    )
    return DesignRows(src, rep, n_states, patch, dtype, cache)
