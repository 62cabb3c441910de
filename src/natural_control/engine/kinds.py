"""The kinds of a setting: its type and allowed range or choices, how the command line reads it
and how the report writes it (``schema.Setting`` holds one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..infra.errors import InputError, check_integer, check_number, did_you_mean, interval
from ..reporting.claims import format_setting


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

    def hint(self, value: Any) -> str:
        """What the user may have meant by a value this kind refuses (" (did you mean 'X'?)"), or "".

        Parameters
        ----------
        value : Any
            The refused value, as given.

        Returns
        -------
        str
            The hint, empty where none is close (and for kinds without names).
        """
        return ""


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
        """'an integer >= low', in the words of an error message."""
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
        """The interval, in the words of an error message ('a number in (0, 1]')."""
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
        """'one of' the options, in the words of an error message."""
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

    def hint(self, value: Any) -> str:
        """The closest of ``options`` to a refused ``value`` (``did_you_mean``).

        Parameters
        ----------
        value : Any
            The refused value, as given.

        Returns
        -------
        str
            " (did you mean 'X'?)", or "" where none is close.
        """
        return did_you_mean(value, self.options)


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
        """``what``, the words of an error message for what the string holds."""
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
class RepresentationName(Text):
    """A representation: a built-in or entry-point name, or ``module:attribute``.

    Attributes
    ----------
    what : str, default "a representation name or module:attribute"
        What the string holds, in the words of an error message.
    """

    what: str = "a representation name or module:attribute"
