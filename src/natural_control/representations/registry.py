"""The codes by name: the built-in ones, plug-ins (an import path ``module:attribute`` or an
installed entry point's name, found and probed by ``plugins``), and the extractions.

``get_representation`` makes a code from its name, ``representation_with`` with an experiment's seed and
code settings; ``describe_representations`` lists every usable one; ``representation_identity`` is what a
result computed with a plug-in depends on beyond its name.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

from ..infra.errors import InputError, unknown
from . import identity, plugins
from .base import Representation, check_seed
from .dictionary_codes import LassoCode, OMPCode
from .learned import DictionaryCode, ICACode, PCACode
from .plugins import Origin
from .random_features import RandomFeatures
from .raw import Raw
from .sparse import SparseCode
from .structured import supports_structured
from .whitened import Whitened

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
    "pca-complete": (PCACode, {}),
    "ica-complete": (ICACode, {}),
    "dictionary-omp-x4": (DictionaryCode, {"overcompleteness": 4}),
}
REPRESENTATIONS: tuple[str, ...] = tuple(_REGISTRY)
"""The registered representation names, which ``get_representation`` takes."""
EXTRACTIONS: tuple[str, ...] = ("mosaic", "aligned")
"""How a state's features are cut: from the representation image, or by coding its own patch."""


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
    None for a built-in name (InputError for an unknown one).
    """
    if not isinstance(name, str) or not name:
        raise _unknown(name, others)
    installed = plugins.entry_points(_REGISTRY)  # a clash with a built-in name is reported, whatever name is used
    if name in _REGISTRY:
        return None
    plugin = plugins.find_plugin(name, _REGISTRY) if plugins.is_import_path(name) or name in installed else None
    if plugin is None:
        raise _unknown(name, others)
    if probed:
        plugins.probe(plugin, {})
    return plugin


def _unknown(name: Any, others: Sequence[str]) -> InputError:
    installed = list(plugins.entry_points(_REGISTRY))
    named = f"an installed plug-in ({', '.join(installed)})" if installed else "an installed plug-in's name"
    return unknown(
        "representation",
        name,
        [*REPRESENTATIONS, *others],
        f", {named} or module:attribute for a code of your own (natural-control representations lists them)",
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


def feature_count(name: str, patch: int) -> int:
    """Number of features of a code's design matrix: ``(scale x patch)^2``.

    Parameters
    ----------
    name : str
        A representation name.
    patch : int
        Side of a state patch in pixels.

    Returns
    -------
    int
        The features per state.
    """
    return (int(get_representation(name).scale) * patch) ** 2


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
        raise unknown("extraction", extraction, EXTRACTIONS)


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


def representation_with(name: str, seed: int, **params: Any) -> Representation:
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


def representation_identity(representation: Representation) -> dict[str, Any] | None:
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
