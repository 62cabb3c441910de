"""Experiment settings as a declared schema (as scikit-learn's ``_parameter_constraints``).

Each experiment declares its ``schema``: one ``Setting`` per name, with its kind (``kinds``: type
and allowed range or choices), its help text, and its quick and paper values. Everything else is
derived from it: the plain settings per scale (``scales``), reading and checking an override
(``Setting.read``, from a command-line string or a Python value), the options of ``run NAME`` and
their help, the report's "what quick leaves out" and the catalog. Checks that join several
settings stay in the experiment's ``validate``. The settings several experiments share are
declared once, in ``experiments/shared/settings.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from ..infra.errors import InputError, echo
from ..reporting.claims import SettingText, format_setting
from ..representations import REPRESENTATIONS, representation_identity, representation_with
from .compound import ListOf
from .kinds import Choice, Kind, RepresentationName, Text

AS_QUICK = object()
"""A paper value equal to the quick one."""


@dataclass(frozen=True)
class Setting:
    """One setting: its kind, help text, and its values at quick and paper scale.

    Attributes
    ----------
    kind : Kind
        Its type and allowed range or choices.
    help : str
        What it is, for the option's help line.
    quick : Any, default None
        Its value at quick scale.
    paper : Any, default AS_QUICK
        Its value at paper scale. Values are given with ``at``, which turns ``AS_QUICK`` into the
        quick value.
    """

    kind: Kind
    help: str
    quick: Any = None
    paper: Any = AS_QUICK

    def at(self, quick: Any, paper: Any = AS_QUICK) -> Setting:
        """A copy of the setting with an experiment's values (``paper`` defaults to ``quick``).

        Parameters
        ----------
        quick : Any
            The value at quick scale.
        paper : Any, default AS_QUICK
            The value at paper scale; ``AS_QUICK`` for ``quick``.

        Returns
        -------
        Setting
            A copy with those values.
        """
        return replace(self, quick=quick, paper=quick if paper is AS_QUICK else paper)

    def many(self, help: str | None = None) -> Setting:
        """The comma-separated list of this setting's values (a sweep over them).

        Parameters
        ----------
        help : str, optional
            Help text of the list; default this setting's.

        Returns
        -------
        Setting
            A copy whose kind is a ``ListOf`` this setting's kind.
        """
        return replace(self, kind=ListOf(self.kind), help=help or self.help)

    def read(self, key: str, value: Any) -> Any:
        """``value`` (a command-line string or a Python value) checked against the kind.

        A string is parsed first, unless the kind is ``Text`` or ``Choice``.

        Parameters
        ----------
        key : str
            The setting's name, with underscores; messages name the option ``--key``.
        value : Any
            A command-line string or a Python value.

        Returns
        -------
        Any
            The value, parsed where it was a string.

        Raises
        ------
        InputError
            Naming the option ``--key`` and what it must be, if the value cannot be parsed, is not
            accepted, or is a list that gives a value twice.
        """
        option = f"--{key.replace('_', '-')}"
        given = value
        if isinstance(value, str) and not isinstance(self.kind, (Text, Choice)):
            try:
                value = self.kind.parse(value)
            except ValueError:
                raise InputError(f"{option} must be {self.kind.words}, got {echo(given)}.") from None
        if not self.kind.accepts(value):
            shown = given if isinstance(value, list) else value  # a list as written, a number as read
            raise InputError(f"{option} must be {self.kind.words}, got {echo(shown)}{self.kind.hint(value)}.")
        twice = self.kind.repeated(value)
        if twice is not None:
            raise InputError(
                f"{option} lists {echo(twice)} more than once; give each value once (a sweep runs each unit once)."
            )
        return value

    def describe(self) -> str:
        """The help line of the setting's option: what it is, what it takes, and its quick and paper values.

        Returns
        -------
        str
            One line of help.
        """
        values = f"quick: {self.kind.text(self.quick)}; paper: {self.kind.text(self.paper)}"
        return f"{self.help}; {self.kind.words} ({values})"


Schema = dict[str, Setting]


def scales(schema: Schema) -> dict[str, dict[str, Any]]:
    """The plain settings of each scale: ``{"quick": {name: value}, "paper": {name: value}}``.

    Parameters
    ----------
    schema : Schema
        Setting name to declaration.

    Returns
    -------
    dict of str to dict
        The values of each scale by setting name, the experiment's ``SETTINGS``.
    """
    return {scale: {name: getattr(setting, scale) for name, setting in schema.items()} for scale in ("quick", "paper")}


def check_schema(schema: Schema) -> None:
    """Check that every declared value is accepted by its own kind (a test calls it).

    Parameters
    ----------
    schema : Schema
        Setting name to declaration.

    Raises
    ------
    InputError
        For the first quick or paper value its setting's kind does not accept.
    """
    for name, setting in schema.items():
        for scale in ("quick", "paper"):
            setting.read(name, getattr(setting, scale))


REPRESENTATION_PARAMS = {"nonzeros": "nonzeros", "lasso_penalty": "alpha"}
"""Settings passed to the representations that take them, and their parameter names there."""


def setting_text(schema: Schema) -> SettingText:
    """``text(key, value)`` for the report and the claims: each setting as its kind writes it.

    Parameters
    ----------
    schema : Schema
        An experiment's declared settings.

    Returns
    -------
    SettingText
        Writes a declared setting by its kind, any other key as ``format_setting`` does.
    """
    return lambda key, value: schema[key].kind.text(value) if key in schema else format_setting(value)


def representation_identities(schema: Schema, settings: dict) -> dict[str, Any]:
    """The identities (``representation_identity``) of the codes of one's own that ``settings`` name.

    Parameters
    ----------
    schema : Schema
        An experiment's declared settings; those of kind ``RepresentationName`` (or lists of it) name codes.
    settings : dict
        Its resolved settings.

    Returns
    -------
    dict of str to dict
        Code name to identity, for the codes that are not the package's; empty when all are.
    """
    names = []
    for key, setting in schema.items():
        kind = setting.kind.item if isinstance(setting.kind, ListOf) else setting.kind
        if isinstance(kind, RepresentationName) and key in settings:
            names += settings[key] if isinstance(settings[key], list) else [settings[key]]
    params = {p: settings[k] for k, p in REPRESENTATION_PARAMS.items() if k in settings}
    found = {}
    for name in dict.fromkeys(names):
        if name in REPRESENTATIONS:
            continue
        try:
            found[name] = representation_identity(representation_with(name, settings.get("seed", 0), **params))
        except InputError:  # a name the experiment itself stands for (deep-baseline's pixels), not a code
            continue
    return {name: identity for name, identity in found.items() if identity is not None}
