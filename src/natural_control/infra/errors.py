"""The one exception type for bad user input, and the checks that raise it.

The CLI prints an InputError's message and exits 2. Every message that echoes a value the user
gave shows it through ``echo``, so NumPy scalars read as plain numbers and a huge value is cut.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from numbers import Real
from typing import Any

import numpy as np

ECHO_LIMIT = 80
"""Most characters of a value echoed in a message."""
PLUGIN_LIMIT = 200
"""Most characters of a plug-in's own error message quoted in a one-line message."""


class InputError(ValueError):
    """Bad input, with a one-sentence message saying what was wrong and what would be right."""


def echo(value: Any) -> str:
    """``value`` as a message shows it: strings quoted, NumPy scalars as Python ones, at most
    ``ECHO_LIMIT`` characters (a longer one is cut and its length given).
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, int) and value.bit_length() > 4 * ECHO_LIMIT:  # str() of a huge int is slow or refused
        return f"a number of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    text = repr(value) if isinstance(value, str) else str(value)
    if len(text) <= ECHO_LIMIT:
        return text
    tail = f"... ({len(text)} characters)"
    return text[: ECHO_LIMIT - len(tail)] + tail


def unknown(what: str, given: Any, choices: Iterable[str], others: str = "") -> InputError:
    """The error for a name that is none of ``choices``: what it is, the closest choice where one
    is close (``did_you_mean``), and the choices (then ``others``, words for what else it may be).

    Parameters
    ----------
    what : str
        What the name names ("experiment", "representation").
    given : Any
        The name given.
    choices : iterable of str
        The names it may be.
    others : str, default ""
        What else it may be, after the choices (", or module:attribute for ...").

    Returns
    -------
    InputError
        One sentence, for the caller to raise.
    """
    choices = list(choices)
    return InputError(
        f"unknown {what} {echo(given)}{did_you_mean(given, choices)}; choose one of {', '.join(choices)}{others}."
    )


def did_you_mean(given: Any, choices: Iterable[str]) -> str:
    """`` (did you mean 'X'?)`` where one of ``choices`` is close to ``given`` (difflib's ratio of
    at least 0.6), else the empty string.
    """
    close = difflib.get_close_matches(given, list(choices), n=1) if isinstance(given, str) else []
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_integer(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int if it is an integer (not a bool, not a string) >= ``minimum``, else InputError."""
    integral = isinstance(value, (int, np.integer)) or (
        isinstance(value, (float, np.floating)) and float(value).is_integer()
    )
    if isinstance(value, (bool, np.bool_)) or not integral or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {echo(value)}.")
    return int(value)


def check_number(
    name: str, value: Any, low: float, high: float, *, open_low: bool = False, open_high: bool = False
) -> float:
    """``value`` as a float if it is a real number in ``[low, high]`` (open at an end with
    ``open_low`` / ``open_high``), else InputError.
    """
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, Real)
        or not ((low < value if open_low else low <= value) and (value < high if open_high else value <= high))
    ):
        raise InputError(f"{name} must be {interval(low, high, open_low, open_high)}, got {echo(value)}.")
    return float(value)


def interval(low: float, high: float, open_low: bool = False, open_high: bool = False) -> str:
    """The words for numbers between ``low`` and ``high``: 'a number in (0, 1]', 'a number > 0'."""
    if math.isinf(high):
        return f"a number {'>' if open_low else '>='} {low:g}"
    return f"a number in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"


def one_line(error: BaseException, plugin: bool = False) -> str:
    """An exception as one line of a report: its message, an unexpected one prefixed by its type.

    Parameters
    ----------
    error : BaseException
        What a run or a part of it raised.
    plugin : bool, default False
        Whether a user's own code raised it: then always with its type, even an InputError or a
        MemoryError, and cut at ``PLUGIN_LIMIT`` characters (a plug-in's message may be a page).

    Returns
    -------
    str
        One line; ``"ran out of memory"`` for a ``MemoryError`` of the package's own.
    """
    if isinstance(error, MemoryError) and not plugin:
        return "ran out of memory"
    text = " ".join(str(error).split()) or "no message"
    if plugin:
        return f"{type(error).__name__}: {text[:PLUGIN_LIMIT]}{'...' if len(text) > PLUGIN_LIMIT else ''}"
    return text if isinstance(error, InputError) else f"{type(error).__name__}: {text}"
