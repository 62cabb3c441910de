"""Representations from outside the package: by import path or by an installed entry point.

A name with a colon, ``module:attribute``, names a class or a factory function in any module
Python can import (a folder on ``PYTHONPATH``, or an installed package). An installed
distribution can give its codes short names with an entry point in the group ``GROUP``, which
``importlib.metadata`` finds (as pytest, Dask and Gymnasium find their plug-ins); a built-in
name always wins over an entry point, and the clash is reported once, as a ``PluginWarning``.

Before a plug-in is used, a probe codes a small synthetic image with it (``probe``), so that
a code that breaks the protocol is refused in one sentence before any work. What a plug-in's
results are keyed by, its import path and its distribution's version, is ``identity``'s.
"""

from __future__ import annotations

import inspect
import json
import re
import sys
import warnings
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..infra.entry_points import REPRESENTATIONS_GROUP, PluginWarning
from ..infra.entry_points import entry_points as installed_entry_points
from ..infra.errors import InputError, echo, one_line
from .guard import PluginExit, exit_call, guarded, output_problem
from .identity import distribution_of

GROUP = REPRESENTATIONS_GROUP
"""The entry-point group in which an installed distribution registers its representations."""
PROBE_SIDE = 48
"""Side of the synthetic gray image a plug-in is probed on (a multiple of the code-patch side 12)."""

_IDENTIFIER = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*"
_IMPORT_PATH = re.compile(rf"({_IDENTIFIER}):({_IDENTIFIER})")
_PLUGINS: dict[tuple[str, tuple[str, ...]], Plugin] = {}
_PROBED: set[tuple[str, int, str]] = set()


@dataclass(frozen=True)
class Origin:
    """Where a representation comes from.

    Attributes
    ----------
    kind : {"built-in", "entry point", "import path"}
        How its name was found.
    target : str
        The ``module:attribute`` it is loaded from (empty for a built-in).
    distribution : str or None
        The installed distribution that provides it, when one does.
    version : str or None
        That distribution's version.
    """

    kind: str
    target: str = ""
    distribution: str | None = None
    version: str | None = None

    def describe(self) -> str:
        """Where it comes from, in words: ``built-in``, ``entry point of DIST VERSION (TARGET)``, ...

        Returns
        -------
        str
            One short phrase.
        """
        package = f"{self.distribution} {self.version}" if self.distribution else None
        if self.kind == "entry point":
            return f"entry point of {package} ({self.target})"
        if self.kind == "import path":
            return f"import path, {package}" if package else "import path"
        return self.kind


@dataclass(frozen=True)
class Plugin:
    """A representation found by name outside the built-in registry.

    Attributes
    ----------
    name : str
        The name it was asked for (``module:attribute`` or an entry point's name).
    origin : Origin
        Where it comes from.
    factory : callable
        The class or function that makes the representation.
    """

    name: str
    origin: Origin
    factory: Callable[..., Any]

    @property
    def label(self) -> str:
        """The plug-in as messages name it: its name, and an entry point's distribution."""
        if self.origin.kind == "entry point":
            return f"representation {echo(self.name)} ({self.origin.describe()})"
        return f"representation {echo(self.name)}"

    def parameters(self) -> tuple[str, ...]:
        """The keyword parameters its factory takes by name (none if they cannot be read).

        Returns
        -------
        tuple of str
            Parameter names, in order, without ``*args`` and ``**kwargs``.
        """
        try:
            signature = inspect.signature(self.factory)
        except (TypeError, ValueError):
            return ()
        kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        return tuple(name for name, p in signature.parameters.items() if p.kind in kinds)

    def make(self, **params: Any) -> Any:
        """A new representation from the factory, called with ``params``.

        Parameters
        ----------
        **params : Any
            Keyword arguments of the factory.

        Returns
        -------
        Any
            What the factory returns (``probe`` checks it follows the protocol).

        Raises
        ------
        InputError
            Naming the plug-in, if the factory raises.
        """
        try:
            return self.factory(**params)
        except InputError as error:
            raise InputError(f"{self.label}: {error}") from None
        except Exception as error:
            call = f"{self.origin.target or self.name}({', '.join(f'{k}={v!r}' for k, v in params.items())})"
            raise InputError(
                f"{self.label} cannot be made: {call} raised {one_line(error, plugin=True)}; a plug-in must be callable with keyword arguments only (its defaults)."
            ) from None


def is_import_path(name: Any) -> bool:
    """Whether ``name`` is written as an import path ``module:attribute`` (it holds a colon).

    Parameters
    ----------
    name : Any
        A representation name.

    Returns
    -------
    bool
        True for a string with a colon; whether it imports is for ``find_plugin`` to say.
    """
    return isinstance(name, str) and ":" in name


def _import(target: str, label: str) -> Callable[..., Any]:
    """The class or factory at ``module:attribute``; InputError naming ``label`` if it cannot be imported."""
    import importlib

    match = _IMPORT_PATH.fullmatch(target)
    if match is None:
        raise InputError(
            f"{label}: {echo(target)} is not an import path; write module:attribute (dotted names, such as mycode:Code or mypackage.codes:make_code)."
        )
    module_name, attribute = match.groups()
    try:
        value: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        missing = error.name or module_name
        where = "" if module_name.split(".")[0] == missing.split(".")[0] else f" (which {module_name} imports)"
        raise InputError(
            f"{label}: module {missing!r}{where} is not found; put the folder that holds it on PYTHONPATH or install its package."
        ) from None
    except BaseException as error:  # the plug-in's own code: any failure is its fault, not ours
        if isinstance(error, KeyboardInterrupt):
            raise
        raise InputError(
            f"{label}: importing {module_name} raised {one_line(error, plugin=True)}; fix the module."
        ) from None
    for part in attribute.split("."):
        if not hasattr(value, part):
            raise InputError(
                f"{label}: {module_name} has no attribute {attribute!r}; name a class or factory function it defines."
            )
        value = getattr(value, part)
    if not callable(value):
        raise InputError(
            f"{label}: {target} is of type {type(value).__name__}, not a class or function; name a class or a factory function that returns a representation."
        )
    return value


def entry_points(builtin: Collection[str]) -> dict[str, Any]:
    """The installed representations' entry points of ``GROUP`` by name (``infra.entry_points``).

    Parameters
    ----------
    builtin : collection of str
        The built-in representation names, which an entry point cannot take.

    Returns
    -------
    dict of str to importlib.metadata.EntryPoint
        Entry-point name to entry point, in the order ``importlib.metadata`` finds them.
    """
    return installed_entry_points(builtin, GROUP, "representation")


def find_plugin(name: str, builtin: Collection[str]) -> Plugin | None:
    """The plug-in ``name`` stands for: an import path, or an installed entry point's name.

    Parameters
    ----------
    name : str
        ``module:attribute``, or the name of an entry point of ``GROUP``.
    builtin : collection of str
        The built-in names, which an entry point cannot take.

    Returns
    -------
    Plugin or None
        The plug-in, its factory imported; None when ``name`` is neither an import path nor an
        installed entry point's name.

    Raises
    ------
    InputError
        Naming the plug-in, if its module cannot be imported, lacks the attribute, or the
        attribute is neither a class nor a function.
    """
    key = (name, tuple(sys.path))  # an entry point's name means what the folders on sys.path install
    if key in _PLUGINS:
        return _PLUGINS[key]
    if is_import_path(name):
        factory = _import(name, f"representation {echo(name)}")
        dist = distribution_of(name.split(":")[0].split(".")[0])
        plugin = Plugin(name, Origin("import path", name, *(dist or (None, None))), factory)
    else:
        point = entry_points(builtin).get(name)
        if point is None:
            return None
        origin = entry_origin(point)
        label = Plugin(name, origin, object).label
        target = f"{point.module}:{point.attr}" if point.attr else point.module  # a module alone is refused
        plugin = Plugin(name, origin, _import(target, label))
    _PLUGINS[key] = plugin
    return plugin


def entry_origin(point: Any) -> Origin:
    """The origin of an installed entry point: its value and its distribution.

    Parameters
    ----------
    point : importlib.metadata.EntryPoint
        An entry point of ``GROUP``.

    Returns
    -------
    Origin
        Of kind ``"entry point"``.
    """
    dist = getattr(point, "dist", None)
    return Origin("entry point", point.value, dist.name if dist else None, dist.version if dist else None)


def probe(plugin: Plugin, params: dict[str, Any]) -> None:
    """Check that the plug-in follows the protocol on a small synthetic image, once per parameters.

    A fresh object from ``plugin.make(**params)`` must have an integer ``scale`` >= 1, a
    ``transform_image`` that turns a ``PROBE_SIDE x PROBE_SIDE`` gray image into a finite
    ``s L x s L`` array, and, if it has ``get_params``, one that returns a dict. The object
    probed is not the one used, so a code that learns from the images it sees starts afresh.

    Parameters
    ----------
    plugin : Plugin
        The plug-in.
    params : dict of str to Any
        The factory's keyword arguments.

    Raises
    ------
    InputError
        One sentence naming the plug-in and what was wrong, if it breaks the protocol.
    """
    key = (plugin.name, id(plugin.factory), repr(sorted(params.items())))
    if key in _PROBED:
        return
    try:
        with guarded():
            rep = plugin.make(**params)
            what = _protocol_problem(rep)
            if not what:
                _warn_if_params_vary(plugin, params, rep)
    except (SystemExit, PluginExit) as error:
        what = f"it called {exit_call(error)}, which would end natural-control; a code returns its array or raises"
    if what:
        raise InputError(f"{plugin.label} does not follow the representation protocol: {what}.")
    _PROBED.add(key)


def _warn_if_params_vary(plugin: Plugin, params: dict[str, Any], rep: Any) -> None:
    """Say once (a ``PluginWarning``) where ``get_params()`` gives something else on a second call
    or on a second object made alike: the disk cache keys by it, so each run would add an entry.
    """
    if not callable(getattr(rep, "get_params", None)):
        return
    try:
        seen = [rep.get_params(), rep.get_params(), plugin.make(**params).get_params()]
        texts = [json.dumps(found, sort_keys=True, default=str) for found in seen]  # as the cache's key writes them
    except Exception:  # the probe judged the first object's get_params; a second one's failure shows in the run
        return
    if len(set(texts)) > 1:
        first, other = texts[0], next(text for text in texts if text != texts[0])
        warnings.warn(
            f"{plugin.label}: get_params() gives {echo(first)}, then {echo(other)} for the same arguments, so every "
            "run makes a new cache entry of its representation images; return only the constructor arguments.",
            PluginWarning,
            stacklevel=4,
        )


def _protocol_problem(rep: Any) -> str | None:
    """What ``rep`` does wrong on the probe image, as the end of a sentence; None if nothing."""
    scale = getattr(rep, "scale", None)
    if scale is None:
        return f"the {type(rep).__name__} it returns has no scale; give it an integer scale s >= 1 (its representation image is s L x s L)"
    if isinstance(scale, (bool, np.bool_)) or not isinstance(scale, (int, np.integer)) or scale < 1:
        return f"its scale is {echo(scale)}, not an integer >= 1"
    if not callable(getattr(rep, "transform_image", None)):
        return f"the {type(rep).__name__} it returns has no transform_image(gray) method; give it one that returns the s L x s L representation image"
    side, want = PROBE_SIDE, int(scale) * PROBE_SIDE
    rows = np.linspace(0.0, 1.0, side)
    gray = 0.25 * np.add.outer(rows, rows**2) + 0.5 * np.random.default_rng(0).random((side, side))  # in [0, 1]
    right = f"an s L x s L = {want} x {want} array (scale {int(scale)} times the side {side})"
    try:
        with warnings.catch_warnings():  # the probe's verdict is the one line; the real work warns again
            warnings.simplefilter("ignore")
            result = rep.transform_image(gray)
    except Exception as error:
        return f"transform_image of a {side} x {side} test image raised {one_line(error, plugin=True)}"
    what = f"transform_image of a {side} x {side} test image"
    problem = output_problem(result, (want, want), what, right)
    if problem:
        return problem
    get_params = getattr(rep, "get_params", None)
    if callable(get_params):
        try:
            params = get_params()
        except Exception as error:
            return f"get_params() raised {one_line(error, plugin=True)}"
        if not isinstance(params, dict):
            return f"get_params() returned a {type(params).__name__}, not a dict of its constructor arguments"
    return None
