"""Experiment settings as a declared schema (as scikit-learn's ``_parameter_constraints``).

Each experiment declares ``SCHEMA``: one ``Setting`` per name, with its kind (type and
allowed range or choices), its help text, and its quick and paper values. Everything else is
derived from it: the plain ``SETTINGS`` per scale (``scales``), reading and checking an
override (``Setting.read``, from a command-line string or a Python value), the options of
``run NAME`` and their help, the report's "what quick leaves out" and the catalog. Checks that
join several settings stay in the experiment's ``validate``.

A setting has one meaning everywhere: those shared by several experiments are defined once
below and given each experiment's values with ``Setting.at``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..infra.errors import InputError, check_integer, check_number, echo, interval
from ..model import task
from ..reporting.claims import SettingText, format_setting, state_label
from ..representations import REPRESENTATIONS, Representation, code_identity, code_with

SAME = object()
"""A paper value equal to the quick one."""


class Kind:
    """How a setting's value is written on the command line and what values it accepts."""

    words: str
    """What it holds, in the words of an error message ('an integer >= 1')."""

    def parse(self, text: str) -> Any:
        """The value a command-line string stands for, before ``accepts`` checks it.

        Parameters
        ----------
        text : str
            The option's value as written on the command line.

        Returns
        -------
        Any
            The value.

        Raises
        ------
        ValueError
            If ``text`` stands for no value of this kind.
        NotImplementedError
            In this base class; each kind defines it.
        """
        raise NotImplementedError

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a value of this kind, within its range or among its choices.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.

        Raises
        ------
        NotImplementedError
            In this base class; each kind defines it.
        """
        raise NotImplementedError

    def text(self, value: Any) -> str:
        """``value`` as the report, the help and the notes write it.

        Parameters
        ----------
        value : Any
            An accepted value.

        Returns
        -------
        str
            Plain text (``format_setting``'s unless the kind writes its values its own way).
        """
        return format_setting(value)

    def repeated(self, value: Any) -> Any | None:
        """A value a list repeats, which would make a sweep run a unit twice.

        Parameters
        ----------
        value : Any
            An accepted value.

        Returns
        -------
        Any or None
            The value given twice; None when none is, or the kind is not a list.
        """
        return None


@dataclass(frozen=True)
class Integer(Kind):
    """A whole number of at least ``low``.

    Attributes
    ----------
    low : int, default 0
        The least value accepted.
    """

    low: int = 0

    @property
    def words(self) -> str:
        return f"an integer >= {self.low}"

    def parse(self, text: str) -> int:
        """The integer a command-line string is written as.

        Parameters
        ----------
        text : str
            A decimal integer, such as ``"12"``.

        Returns
        -------
        int
            The integer, not yet checked against ``low``.

        Raises
        ------
        ValueError
            If ``text`` is not an integer.
        """
        return int(text)

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a Python or NumPy integer (not a bool, not an integral float) >= ``low``.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        try:
            check_integer("", value, self.low)
        except InputError:
            return False
        return isinstance(value, (int, np.integer))  # check_integer also takes an integral float


@dataclass(frozen=True)
class Number(Kind):
    """A real number in the interval from ``low`` to ``high``.

    Attributes
    ----------
    low : float, default -inf
        The interval's lower end.
    high : float, default inf
        The interval's upper end.
    open_low : bool, default False
        Whether ``low`` itself is refused.
    open_high : bool, default False
        Whether ``high`` itself is refused.
    """

    low: float = float("-inf")
    high: float = float("inf")
    open_low: bool = False
    open_high: bool = False

    @property
    def words(self) -> str:
        return interval(self.low, self.high, self.open_low, self.open_high)

    def parse(self, text: str) -> float:
        """The number a command-line string is written as.

        Parameters
        ----------
        text : str
            A decimal or scientific number, such as ``"0.5"`` or ``"1e-6"``.

        Returns
        -------
        float
            The number, not yet checked against the interval.

        Raises
        ------
        ValueError
            If ``text`` is not a number.
        """
        return float(text)

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a real number (not a bool) in the interval.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        try:
            check_number("", value, self.low, self.high, open_low=self.open_low, open_high=self.open_high)
        except InputError:
            return False
        return True


@dataclass(frozen=True)
class Choice(Kind):
    """One of a fixed set of names.

    Attributes
    ----------
    options : tuple of str
        The names accepted.
    """

    options: tuple[str, ...]

    @property
    def words(self) -> str:
        return f"one of {', '.join(self.options)}"

    def parse(self, text: str) -> str:
        """The name as written: a choice needs no parsing.

        Parameters
        ----------
        text : str
            The option's value as written on the command line.

        Returns
        -------
        str
            ``text`` unchanged.
        """
        return text

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a string among ``options``.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        return isinstance(value, str) and value in self.options


@dataclass(frozen=True)
class Text(Kind):
    """A non-empty string, such as an image source or a representation name.

    Attributes
    ----------
    what : str, default "a string"
        What the string holds, in the words of an error message.
    """

    what: str = "a string"

    @property
    def words(self) -> str:
        return self.what

    def parse(self, text: str) -> str:
        """The string as written.

        Parameters
        ----------
        text : str
            The option's value as written on the command line.

        Returns
        -------
        str
            ``text`` unchanged.
        """
        return text

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a non-empty string.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        return isinstance(value, str) and bool(value)


@dataclass(frozen=True)
class CodeName(Text):
    """A representation: a built-in or entry-point name, or ``module:attribute``.

    Attributes
    ----------
    what : str, default "a representation name or module:attribute"
        What the string holds, in the words of an error message.
    """

    what: str = "a representation name or module:attribute"


@dataclass(frozen=True)
class State(Kind):
    """A state ``[[ax, ay], [bx, by]]``, written ``ax,ay,bx,by`` (parentheses allowed)."""

    words = "a state 'ax,ay,bx,by'"

    def text(self, value: Any) -> str:
        """The state as the paper writes it, ``((ax,ay),(bx,by))``.

        Parameters
        ----------
        value : list of two [x, y] pairs
            An accepted state.

        Returns
        -------
        str
        """
        return state_label(value)

    def parse(self, text: str) -> list[list[int]]:
        """The state that ``ax,ay,bx,by`` (commas, spaces or parentheses between the numbers) stands for.

        Parameters
        ----------
        text : str
            Four integers, such as ``"0,1,0,0"`` or ``"(0, 1), (0, 0)"``.

        Returns
        -------
        list of list of int
            ``[[ax, ay], [bx, by]]``: position and the target's previous move.

        Raises
        ------
        ValueError
            If ``text`` does not hold exactly four integers.
        """
        numbers = [int(part) for part in text.replace("(", " ").replace(")", " ").replace(",", " ").split()]
        if len(numbers) != 4:
            raise ValueError(text)
        return [numbers[:2], numbers[2:]]

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a pair of pairs of integers (lists or tuples).

        Whether the state lies in the task is checked by the experiment, which knows the radius.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        pairs = value if isinstance(value, (list, tuple)) and len(value) == 2 else [None]
        return all(
            isinstance(pair, (list, tuple)) and len(pair) == 2 and all(Integer(-(2**62)).accepts(c) for c in pair)
            for pair in pairs
        )


@dataclass(frozen=True)
class ListOf(Kind):
    """One or more values of ``item``, separated by ``sep``; with ``unique``, none given twice
    (a sweep runs each unit once).

    Attributes
    ----------
    item : Kind
        The kind of every value.
    sep : str, default ","
        What separates the values on the command line.
    unique : bool, default True
        Whether a value given twice is refused (see ``repeated``).
    """

    item: Kind
    sep: str = ","
    unique: bool = True

    @property
    def words(self) -> str:
        how = "a comma-separated list" if self.sep == "," else f"a list separated by '{self.sep}'"
        return f"{how} of one or more values, each {self.item.words}"

    def text(self, value: Any) -> str:
        """The values, each as ``item`` writes it: ``'; '`` between states, else ``format_setting``'s list.

        Parameters
        ----------
        value : list
            An accepted list.

        Returns
        -------
        str
        """
        if isinstance(self.item, State):
            return "; ".join(self.item.text(v) for v in value)
        return format_setting(value)

    def parse(self, text: str) -> list:
        """The values of a ``sep``-separated command-line string, each parsed by ``item``.

        Parameters
        ----------
        text : str
            The values, such as ``"1,2,3"``. A part ``a..b`` of integers stands for ``a`` to
            ``b``, as ``text`` writes a run of consecutive integers.

        Returns
        -------
        list
            The parsed values, in order.

        Raises
        ------
        ValueError
            If a part is empty (``1,,2``, a trailing separator) or stands for no value of
            ``item``, or a run ends below its start.
        """
        values = []
        for part in (part.strip() for part in text.split(self.sep)):
            if not part:
                raise ValueError(f"an empty value between separators {self.sep!r}")
            low, run, high = part.partition("..")
            if run and isinstance(self.item, Integer):
                first, last = self.item.parse(low), self.item.parse(high)
                if last < first:
                    raise ValueError(f"the run {part} ends below its start")
                values += range(first, last + 1)
            else:
                values.append(self.item.parse(part))
        return values

    def accepts(self, value: Any) -> bool:
        """Whether ``value`` is a non-empty list whose every entry ``item`` accepts.

        Parameters
        ----------
        value : Any
            A Python value, or one ``parse`` gave.

        Returns
        -------
        bool
            Whether the setting may take ``value``.
        """
        return isinstance(value, list) and len(value) > 0 and all(self.item.accepts(v) for v in value)

    def repeated(self, value: Any) -> Any | None:
        """The first value a list repeats (or that a value in it repeats, for a list of lists).

        Parameters
        ----------
        value : list
            An accepted list.

        Returns
        -------
        Any or None
            The value given twice; None when none is, or when ``unique`` is false.
        """
        if not self.unique:
            return None
        inner = (self.item.repeated(v) for v in value)
        found = next((item for item in inner if item is not None), None)
        return found if found is not None else next((v for i, v in enumerate(value) if v in value[:i]), None)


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
    paper : Any, default SAME
        Its value at paper scale. Values are given with ``at``, which turns ``SAME`` into the
        quick value.
    """

    kind: Kind
    help: str
    quick: Any = None
    paper: Any = SAME

    def at(self, quick: Any, paper: Any = SAME) -> Setting:
        """This setting with an experiment's values (``paper`` defaults to ``quick``).

        Parameters
        ----------
        quick : Any
            The value at quick scale.
        paper : Any, default SAME
            The value at paper scale; ``SAME`` for ``quick``.

        Returns
        -------
        Setting
            A copy with those values.
        """
        return replace(self, quick=quick, paper=quick if paper is SAME else paper)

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
            raise InputError(f"{option} must be {self.kind.words}, got {echo(shown)}.")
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


# Settings with one meaning wherever they appear.
RADIUS = Setting(Integer(1), "R: positions {-R..R}^2, n = 3(2R+1)^2 states")
P = Setting(Number(0, 1), "target chain parameter p")
HORIZON = Setting(Integer(1), "number of periods N")
BOUNDARY = Setting(Choice(("reference", "constrained")), "leaving-D rules: reference (the paper's) or constrained")
PATCH = Setting(Integer(1), "state patch side A in pixels")
SEED = Setting(Integer(0), "seed of random codes (the Gabor dictionary) and random training sets")
IMAGES = Setting(Text("a source spec"), "image source: builtin, a file or folder, dead-leaves:SIDE")
CODE = Setting(CodeName(), "image representation of the fitted network")
CODES = Setting(ListOf(CodeName()), "image representations compared")
EXTRACTION = Setting(Choice(("mosaic", "aligned")), "state features: mosaic (the paper's) or aligned")
SOLVER = Setting(Choice(("lsqr", "direct")), "least-squares solver: lsqr or direct")
TOL = Setting(Number(0, 1), "LSQR tolerance")
MAXIT = Setting(Integer(1), "most LSQR iterations per period")
DTYPE = Setting(Choice(("float64", "float32")), "floating type of the design matrix")
OPTIMAL_START = Setting(State(), "start state 'ax,ay,bx,by' of the optimal and fitted policies").at(
    [list(task.OPTIMAL_START[0]), list(task.OPTIMAL_START[1])]
)
GREEDY_START = Setting(State(), "start state 'ax,ay,bx,by' of the greedy policy").at(
    [list(task.GREEDY_START[0]), list(task.GREEDY_START[1])]
)
STATE_GROUPS = Setting(
    ListOf(ListOf(Integer(1)), sep=";"),
    "state counts, one comma-separated group per representation, groups separated by ';'",
)
FRACTION = Setting(Number(0, 1, open_low=True), "share of the states in the training set")
NONZEROS = Setting(Integer(1), "nonzeros k per code patch of the omp-xK codes")
LASSO_PENALTY = Setting(Number(0, open_low=True), "penalty of the lasso-xK codes (scikit-learn's alpha)")
CODE_PARAMS = {"nonzeros": "nonzeros", "lasso_penalty": "alpha"}
"""Settings passed to the representations that take them, and their parameter names there."""


def code_for(name: str, settings: dict) -> Representation:
    """The representation ``name`` with an experiment's seed, nonzeros and lasso penalty, checked.

    Parameters
    ----------
    name : str
        A representation name, such as ``omp-x4``, or ``module:attribute`` (a plug-in gets
        those settings its factory takes).
    settings : dict
        Resolved settings holding ``seed`` and the keys of ``CODE_PARAMS``.

    Returns
    -------
    Representation
        The code, its parameters checked (``check``) where it has any to check.

    Raises
    ------
    InputError
        If a parameter is out of the code's range.
    """
    code = code_with(name, settings["seed"], **{p: settings[k] for k, p in CODE_PARAMS.items()})
    getattr(code, "check", lambda: None)()
    return code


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


def code_identities(schema: Schema, settings: dict) -> dict[str, Any]:
    """The identities (``code_identity``) of the codes of one's own that ``settings`` name.

    Parameters
    ----------
    schema : Schema
        An experiment's declared settings; those of kind ``CodeName`` (or lists of it) name codes.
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
        if isinstance(kind, CodeName) and key in settings:
            names += settings[key] if isinstance(settings[key], list) else [settings[key]]
    params = {p: settings[k] for k, p in CODE_PARAMS.items() if k in settings}
    found = {}
    for name in dict.fromkeys(names):
        if name in REPRESENTATIONS:
            continue
        try:
            found[name] = code_identity(code_with(name, settings.get("seed", 0), **params))
        except InputError:  # a name the experiment itself stands for (deep-baseline's pixels), not a code
            continue
    return {name: identity for name, identity in found.items() if identity is not None}
