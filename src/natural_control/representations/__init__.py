"""Image representations and the design matrix built from them (SPEC sections 2 and 3).

Names: ``raw``, ``raw-x4``, ``whitened``, ``sparse-x4``, ``sparse-x16``, ``sparse-x64``; and
``omp-xK``, ``lasso-xK``, ``random-linear-xK``, ``random-relu-xK`` for K = 4, 16.
Extraction ``mosaic`` (the paper's, default): a state's features are its ``s A x s A`` block
of its image's representation image, at rows and columns ``[k s A, (k+1) s A)`` of its cell.
Extraction ``aligned``: the code of the state's own ``A x A`` patch (``transform_patches``; a code
with image statistics, such as the whitened one, takes them from every ``A x A`` cell of the image).
Your own representation: any object following ``Representation``, e.g.::

    import numpy as np
    from natural_control.representations import design_matrix

    class Contrast:                      # the gray image minus its mean
        scale = 1                        # representation image as large as the image
        def transform_image(self, gray):
            return gray - gray.mean()
        def transform_patches(self, patches):   # optional: extraction="aligned"
            return (patches - patches.mean(axis=(1, 2), keepdims=True)).reshape(len(patches), -1)
        def get_params(self):            # optional: enables the disk cache
            return {}

    X = design_matrix("builtin:camera", Contrast(), 675)   # (675, 19 * 19)

By name, from anywhere: ``"module:attribute"`` (a class or factory Python can import, such as
``"mycode:Contrast"`` with ``mycode.py`` on ``PYTHONPATH``) or the name an installed distribution
gives it in the entry-point group ``natural_control.representations`` (see ``plugins``); each is
probed on a small synthetic image before it is used. ``describe_representations`` lists them all.
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..images import CODE_SIZE, GrayImage, ImageSource, load_source
from ..infra.cache import Cache
from ..infra.entry_points import PluginWarning
from ..infra.errors import InputError, echo
from ..infra.limits import blas_held_to_one
from ..infra.resources import WORK_BYTES, Needs
from . import identity, plugins
from .base import BaseRepresentation, Representation, check_seed, fit_to_image
from .dictionary_codes import LassoCode, OMPCode
from .plugins import GROUP, Origin
from .random_features import RandomFeatures
from .raw import Raw
from .sparse import SparseCode
from .structured import (
    OPERATORS,
    StructuredDesign,
    StructuredShape,
    check_operator,
    structured_design,
    structured_shape,
    supports_structured,
)
from .whitened import Whitened

__all__ = [
    "REPRESENTATIONS",
    "EXTRACTIONS",
    "Representation",
    "BaseRepresentation",
    "Raw",
    "Whitened",
    "SparseCode",
    "check_dtype",
    "check_extraction",
    "OMPCode",
    "LassoCode",
    "RandomFeatures",
    "check_representation",
    "code_identity",
    "describe_representations",
    "representation_origin",
    "GROUP",
    "Origin",
    "PluginWarning",
    "check_states",
    "code_with",
    "is_linear",
    "check_seed",
    "get_representation",
    "representation_image",
    "design_matrix",
    "design_needs",
    "OPERATORS",
    "StructuredDesign",
    "check_operator",
    "design_operator",
    "operator_needs",
    "supports_structured",
]

_REGISTRY: dict[str, tuple[type, dict[str, Any]]] = {
    "raw": (Raw, {"upscale": 1}),
    "raw-x4": (Raw, {"upscale": 2}),
    "whitened": (Whitened, {}),
    "sparse-x4": (SparseCode, {"overcompleteness": 4}),
    "sparse-x16": (SparseCode, {"overcompleteness": 16}),
    "sparse-x64": (SparseCode, {"overcompleteness": 64}),
    **{
        f"{family}-x{k}": (cls, {"overcompleteness": k, **fixed})
        for family, cls, fixed in (
            ("omp", OMPCode, {}),
            ("lasso", LassoCode, {}),
            ("random-linear", RandomFeatures, {"activation": "linear"}),
            ("random-relu", RandomFeatures, {"activation": "relu"}),
        )
        for k in (4, 16)
    },
}
REPRESENTATIONS: tuple[str, ...] = tuple(_REGISTRY)
"""The registered representation names, which ``get_representation`` takes."""
EXTRACTIONS: tuple[str, ...] = ("mosaic", "aligned")
"""How a state's features are cut: from the representation image, or by coding its own patch."""

_DEFAULT = object()  # "use the default disk cache"


def check_representation(name: str, *, others: Sequence[str] = ()) -> None:
    """Check that ``name`` is a representation that can be used.

    A built-in name passes; a plug-in (``module:attribute``, or an installed entry point's name)
    is imported and probed on a small synthetic image (``plugins.probe``), once per process.

    Parameters
    ----------
    name : str
        A built-in name, ``module:attribute`` or an entry point's name.
    others : sequence of str, optional
        Further names the caller takes (such as the environment's ``pixels``), listed in the
        message for an unknown name; the caller checks them before calling this.

    Raises
    ------
    InputError
        If ``name`` is none of these, or the plug-in it names cannot be imported or made, or
        breaks the protocol.
    """
    _plugin(name, others)


def _plugin(name: str, others: Sequence[str] = (), probed: bool = True) -> plugins.Plugin | None:
    """The plug-in ``name`` stands for, probed with its defaults unless ``probed`` is false;
    None for a built-in name (InputError for an unknown one)."""
    if not isinstance(name, str) or not name:
        raise InputError(_unknown(name, others))
    installed = plugins.entry_points(_REGISTRY)  # a clash with a built-in name is reported, whatever name is used
    if name in _REGISTRY:
        return None
    plugin = plugins.find_plugin(name, _REGISTRY) if plugins.is_import_path(name) or name in installed else None
    if plugin is None:
        raise InputError(_unknown(name, others))
    if probed:
        plugins.probe(plugin, {})
    return plugin


def _unknown(name: Any, others: Sequence[str]) -> str:
    installed = list(plugins.entry_points(_REGISTRY))
    named = f"an installed plug-in ({', '.join(installed)})" if installed else "an installed plug-in's name"
    return (
        f"unknown representation {echo(name)}; choose one of {', '.join((*REPRESENTATIONS, *others))}, "
        f"{named} or module:attribute for a code of your own (natural-control representations lists them)."
    )


def representation_origin(name: str) -> Origin:
    """Where a representation name comes from: built-in, an entry point, or an import path.

    Parameters
    ----------
    name : str
        A name ``check_representation`` accepts.

    Returns
    -------
    Origin
        Its kind, the import path it is loaded from, and the distribution and version
        that provide it.

    Raises
    ------
    InputError
        As ``check_representation``.
    """
    plugin = _plugin(name)
    return Origin("built-in") if plugin is None else plugin.origin


def describe_representations(names: Sequence[str] = ()) -> list[dict[str, Any]]:
    """What every usable representation is: the built-in ones, the installed plug-ins and ``names``.

    Parameters
    ----------
    names : sequence of str, optional
        Further names to describe, such as ``module:attribute`` codes of your own.

    Returns
    -------
    list of dict
        One per representation, built-in ones first: ``name``, ``origin`` (an ``Origin``),
        ``scale``, ``linear``, ``structured`` (the extractions with a structured operator),
        ``params`` (``get_params()``, None without it) and ``error``: None, or for an installed
        plug-in that cannot be used, why (its other fields None).

    Raises
    ------
    InputError
        If one of ``names`` is unknown, cannot be imported or made, or breaks the protocol.
    """
    installed = plugins.entry_points(_REGISTRY)
    rows = []
    for name in dict.fromkeys((*REPRESENTATIONS, *installed, *names)):
        try:
            origin = representation_origin(name)
            rep = get_representation(name)
        except InputError as error:
            if name in names:
                raise
            rows.append({"name": name, "origin": plugins.entry_origin(installed[name]), "error": str(error)})
            continue
        get_params = getattr(rep, "get_params", None)
        rows.append(
            {
                "name": name,
                "origin": origin,
                "scale": int(rep.scale),
                "linear": is_linear(rep),
                "structured": [extraction for extraction in EXTRACTIONS if supports_structured(rep, extraction)],
                "params": get_params() if callable(get_params) else None,
                "error": None,
            }
        )
    for row in rows:
        for key in ("scale", "linear", "structured", "params"):
            row.setdefault(key, None)
    return rows


def check_extraction(extraction: str) -> None:
    """Check that ``extraction`` names an extraction.

    Parameters
    ----------
    extraction : str
        An extraction name.

    Raises
    ------
    InputError
        Unless ``extraction`` is one of ``EXTRACTIONS``.
    """
    if not isinstance(extraction, str) or extraction not in EXTRACTIONS:
        raise InputError(f"unknown extraction {echo(extraction)}; choose one of {', '.join(EXTRACTIONS)}.")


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


def get_representation(name: str, **params: Any) -> Representation:
    """A new representation object for a name; ``params`` go to its constructor.

    Parameters
    ----------
    name : str
        One of ``REPRESENTATIONS``, ``module:attribute`` or an installed entry point's name
        (a plug-in, probed with ``params`` first: see ``check_representation``).
    **params : Any
        Constructor arguments other than those the name fixes (such as ``overcompleteness``
        for ``sparse-x4``). ``random_state`` is accepted, checked and ignored by
        representations that are not random.

    Returns
    -------
    Representation
        The representation (a ``BaseRepresentation`` for a built-in name).

    Raises
    ------
    InputError
        If ``name`` is unknown, a parameter is one the representation does not take or one
        its name fixes, an ignored ``random_state`` is not an integer >= 0, or a plug-in cannot
        be imported or made or breaks the protocol.
    """
    plugin = _plugin(name, probed=False)  # probed below, with the parameters it is made with
    if plugin is not None:
        return _make_plugin(plugin, params)
    cls, fixed = _REGISTRY[name]
    accepted = inspect.signature(cls).parameters
    if "random_state" not in accepted and "random_state" in params:
        check_seed(params.pop("random_state"))
    unknown = sorted(set(params) - set(accepted) | set(params) & set(fixed))
    if unknown:
        raise InputError(
            f"representation '{name}' takes no parameter {', '.join(unknown)}; it takes {', '.join(p for p in accepted if p not in fixed)}."
        )
    return cls(**fixed, **params)


def _make_plugin(plugin: plugins.Plugin, params: dict[str, Any]) -> Any:
    """A new object of a plug-in, made with those of ``params`` it takes, probed with them first."""
    accepted = plugin.parameters()
    if "random_state" not in accepted and "random_state" in params:
        check_seed(params.pop("random_state"))
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        takes = f"it takes {', '.join(accepted)}" if accepted else "it takes none"
        raise InputError(f"{plugin.label} takes no parameter {', '.join(unknown)}; {takes}.")
    plugins.probe(plugin, params)
    return plugin.make(**params)


def code_with(name: str, seed: int, **params: Any) -> Representation:
    """The registered representation ``name`` with the seed and those of ``params`` it takes.

    An experiment's code settings, such as the nonzeros of OMP, apply to the codes that have
    them and are left out for the others.

    Parameters
    ----------
    name : str
        A name ``get_representation`` takes.
    seed : int
        The ``random_state`` (for a plug-in, only if its factory takes one).
    **params : Any
        Code settings; those the representation does not take are dropped.

    Returns
    -------
    Representation
        The representation.

    Raises
    ------
    InputError
        If ``name`` is unknown or the representation refuses ``seed``.
    """
    plugin = _plugin(name, probed=False)
    accepted = get_representation(name).get_params() if plugin is None else plugin.parameters()
    return get_representation(name, random_state=seed, **{k: v for k, v in params.items() if k in accepted})


def code_identity(representation: Representation) -> dict[str, Any] | None:
    """What a result computed with a code of your own depends on beyond the code's name.

    A run's checkpoint and manifest carry it, so that a plug-in edited, upgraded or given other
    parameters is not taken for the one an earlier run used.

    Parameters
    ----------
    representation : Representation
        A representation object.

    Returns
    -------
    dict or None
        None for one of the package's codes (its name and the package version say it all); for
        another, its import path, its distribution's version (or its source file's digest) and
        its ``get_params()`` (None without one).
    """
    if type(representation).__module__.split(".")[0] == __name__.split(".")[0]:
        return None
    params = representation.get_params() if hasattr(representation, "get_params") else None
    return {**identity.cache_identity(representation), "params": params}


def is_linear(representation: Any) -> bool:
    """Whether a code declares itself linear (or affine) in the patch (``linear``).

    Parameters
    ----------
    representation : Representation
        Any representation; one without a ``linear`` attribute counts as nonlinear.

    Returns
    -------
    bool
        The truth of its ``linear`` attribute, False without one.
    """
    return bool(getattr(representation, "linear", False))


def _call(method: Any, arg: np.ndarray, out: np.ndarray) -> None:
    """``method(arg, out=out)`` if the method takes ``out``, else copy its result into ``out``; with
    BLAS held to one thread, since floating-point sums depend on the thread count: a cached
    representation image is then the same bytes whichever run (serial on every thread, or a
    pool's worker on one) built it."""
    with blas_held_to_one():
        if "out" in inspect.signature(method).parameters:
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
    build = lambda out: _call(representation.transform_image, gray, out)  # noqa: E731
    if not _cached(representation, cache):
        out = np.empty((side, side), dtype=dtype)
        build(out)
        return out
    return cache.get_or_build(_image_parts(image, representation), (side, side), dtype, build)


def _square(image: GrayImage, representation: Representation, cells: np.ndarray, patch: int) -> int:
    """The side of the top-left square of ``image`` whose representation image the states at
    ``cells`` (this image's) are cut from. For a code that codes each code patch alone
    (``code_size``, no image statistics), the smallest ``m 2^k`` that holds them, ``m`` the
    least common multiple of its code size and 12; else, and where that is not smaller, the whole
    usable square. Powers of two, so that the units of a sweep share a few cached squares, at
    most 4/3 of the whole one's disk."""
    code = getattr(representation, "code_size", None)
    if code is None or callable(getattr(representation, "fit_cells", None)) or not len(cells):
        return image.usable_side
    need, side = (int(cells[:, 1:].max()) + 1) * patch, math.lcm(code, CODE_SIZE)
    while side < need:
        side *= 2
    return min(side, image.usable_side)


def _image_parts(image: GrayImage, representation: Representation, estimate: bool = False) -> dict[str, Any]:
    """What a cached representation image is keyed by: the pixels, the class and its parameters,
    for a class of the package the distributions of the packages it computes with (its
    ``solvers``) and their versions, and for a class from outside the package its import path and its distribution's
    version (``estimate``: a drawn image by its recipe, a stand-in name for the same file that
    needs no drawing), and the one BLAS thread it is built on (``_call``), which entries built on
    the threads of whichever run came first do not share."""
    own = type(representation).__module__.split(".")[0] == __name__.split(".")[0]
    solvers = {top: identity.distribution_of(top) for top in getattr(representation, "solvers", ())} if own else {}
    return {
        "image": image.recipe if estimate and image.recipe else image.digest(),
        **({"representation": type(representation).__qualname__} if own else identity.cache_identity(representation)),
        **({"solvers": solvers} if solvers else {}),
        "params": representation.get_params(),
        "blas_threads": 1,
    }


_UNCACHED: set[str] = set()  # classes already said to have no get_params in this process


def _cached(representation: Representation, cache: Cache | None) -> bool:
    """Whether representation images go to ``cache``: not without one, nor for a code without
    ``get_params``, which is said once per class with a ``PluginWarning``."""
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
    squares = {image: _square(image, representation, cells[cells[:, 0] == i], patch) for i, image in used.items()}
    work = base + max(drawing, max(square**2 for square in squares.values()) * upscale)
    sides = {image: representation.scale * square for image, square in squares.items()}
    if not _cached(representation, cache):
        return Needs(work + sum(side * side for side in sides.values()) * itemsize)
    files = {
        cache.array_path(_image_parts(image, representation, estimate=True), (side, side), dtype): side**2 * itemsize
        for image, side in sides.items()
    }
    return Needs(work, files)


def _images_used(source: ImageSource, cells: np.ndarray) -> tuple[dict[int, GrayImage], int]:
    """The images that hold states at ``cells``, by index, and the memory the largest drawing
    among them takes (0 for those drawn already)."""
    used = {i: image for i, image in enumerate(source.images) if (cells[:, 0] == i).any()}
    return used, max(image.drawing_bytes for image in used.values())


def _patch_check_bytes(n_states: int, patch: int) -> int:
    """The patch check's working memory (Proposition 1), with the fixed allowance ``WORK_BYTES``."""
    return 16 * n_states * patch * patch + WORK_BYTES


def _structured_shape(
    source: ImageSource, representation: Representation, cells: np.ndarray, patch: int, extraction: str, operator: str
) -> StructuredShape | None:
    """The shape of the structured operator ``operator`` asks for (``auto``: where it is supported
    and its cost is below the dense matrix's), None for the dense matrix; from the cells alone."""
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
    shape = _structured_shape(source, representation, cells, patch, extraction, operator)
    if shape is None:
        return design_needs(source, representation, n_states, patch=patch, extraction=extraction, cache=cache)
    used, drawing = _images_used(source, cells)
    pixels = 8 * max(image.usable_side**2 for image in used.values())
    return Needs(_patch_check_bytes(n_states, patch) + max(drawing, pixels + shape.memory_bytes()))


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
    if _structured_shape(src, rep, src.cells(n_states, patch), patch, extraction, operator) is not None:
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
            _call(rep.transform_patches, src.patches(cells[rows], patch), out[rows])
            continue
        rep_image = representation_image(
            image, rep, dtype=dtype, cache=cache, square=_square(image, rep, cells[rows], patch)
        )
        g = rep_image.shape[0] // block
        tiles = rep_image[: g * block, : g * block].reshape(g, block, g, block)
        for r in np.unique(cells[rows, 1]):  # one band of the representation image at a time
            k = sel[cells[sel, 1] == r]
            out[k] = tiles[r][:, cells[k, 2], :].transpose(1, 0, 2).reshape(len(k), -1)
    return out
