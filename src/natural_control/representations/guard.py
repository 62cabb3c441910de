"""A code of one's own, run so that whatever it does is one line: an exception (a ``MemoryError``
too), ``sys.exit`` or ``os._exit``, an output that is not a finite real array of the right shape,
a write into its input; what it prints goes to stderr, so the package's stdout stays its own.
``plugins.probe`` checks a code this way on a small image before any work, ``call_plugin`` on
every real one.
"""

from __future__ import annotations

import inspect
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from typing import Any

import numpy as np

from ..infra.errors import InputError, one_line
from .identity import import_path


def output_problem(result: Any, shape: tuple[int, ...], what: str, right: str) -> str | None:
    """What is wrong with a code's output where a finite real array of ``shape`` was due, as the end
    of a sentence; None if nothing.

    Parameters
    ----------
    result : Any
        What the code returned.
    shape : tuple of int
        The shape due.
    what : str
        What returned it ("transform_image of image builtin:camera (504 x 504 pixels)").
    right : str
        The array due, in words.

    Returns
    -------
    str or None
        The problem: not an array of real numbers (complex, bool, text and objects are not), another
        shape, NaN or infinite values.
    """
    try:
        array = np.asarray(result)
    except (TypeError, ValueError):
        return f"{what} returned a {type(result).__name__}, not {right} of numbers"
    if array.dtype.kind not in "iuf":
        kinds = {"b": "booleans", "c": "complex numbers", "O": "Python objects", "U": "strings", "S": "bytes"}
        found = kinds.get(array.dtype.kind, f"{array.dtype} values")
        return f"{what} returned an array of {found}, not {right} of real numbers"
    if array.ndim != len(shape):
        return f"{what} returned an array of shape {array.shape}, not {right}"
    if array.shape != shape:
        return f"{what} returned {' x '.join(map(str, array.shape))}, not {right}"
    bad = int((~np.isfinite(array)).sum())
    if bad:
        return f"{what} returned {bad} NaN or infinite values of {array.size}; a representation image must be finite"
    return None


class PluginError(InputError):
    """A code of one's own did something wrong on a real image (``call_plugin``): bad input, named
    in one line, and a reason to stop asking that code for more.
    """


class PluginExit(BaseException):
    """A code of one's own called ``os._exit``, which ``call_plugin`` turns into this (a
    BaseException, so that the code's own ``except Exception`` does not swallow it).
    """


@contextmanager
def guarded() -> Iterator[None]:
    """Run a code of one's own inside: what it prints goes to stderr (the package's stdout, such as
    ``representations --json``, stays its own) and ``os._exit(n)`` raises ``PluginExit``
    (``sys.exit`` raises ``SystemExit`` anyway).

    Yields
    ------
    None
    """
    real = os._exit

    def refused(status: int) -> None:
        raise PluginExit(f"os._exit({status})")

    os._exit = refused
    try:
        with redirect_stdout(sys.stderr):
            yield
    finally:
        os._exit = real


def exit_call(error: SystemExit | PluginExit) -> str:
    """The call that tried to end the process.

    Parameters
    ----------
    error : SystemExit or PluginExit
        What the code raised, or what ``guarded`` raised for it.

    Returns
    -------
    str
        ``sys.exit(0)``, ``os._exit(3)``.
    """
    return f"sys.exit({error.code!r})" if isinstance(error, SystemExit) else str(error)


def call_plugin(method: Any, arg: np.ndarray, out: np.ndarray, what: str) -> None:
    """Run a code of one's own (``method(arg)``, or ``method(arg, out=out)`` where it takes ``out``)
    into ``out``, and turn whatever it does wrong into one ``InputError`` naming it and ``what``:
    an exception (a ``MemoryError`` too), ``sys.exit`` or ``os._exit``, an output that is not a
    finite real array of ``out``'s shape. What it prints goes to stderr, so the package's stdout
    (``representations --json``) stays its own.

    Parameters
    ----------
    method : callable
        The code's ``transform_image`` or ``transform_patches``, bound to the code.
    arg : ndarray
        What it codes (read-only: a code that writes into it is told so).
    out : ndarray
        Where its result goes.
    what : str
        What ``arg`` is ("image builtin:camera (504 x 504 pixels)").

    Raises
    ------
    PluginError
        One sentence: the code, the image, what went wrong.
    """
    label = f"representation {import_path(method.__self__)!r}"
    doing = f"{method.__name__} of {what}"
    try:
        with guarded():
            takes_out = "out" in inspect.signature(method).parameters
            result = method(arg, out=out) if takes_out else method(arg)
    except (SystemExit, PluginExit) as error:
        raise PluginError(
            f"{label}: {doing} called {exit_call(error)}, which would end natural-control; a code returns its array or raises."
        ) from None
    except MemoryError as error:
        raise PluginError(
            f"{label}: {doing} ran out of memory ({one_line(error, plugin=True)}); give it more memory or a smaller image."
        ) from None
    except Exception as error:
        hint = (
            "; it wrote into the image it was given, which is read-only: copy it first"
            if "read-only" in str(error)
            else ""
        )
        raise PluginError(f"{label}: {doing} raised {one_line(error, plugin=True)}{hint}.") from None
    problem = output_problem(result, out.shape, doing, f"an array of shape {' x '.join(map(str, out.shape))}")
    if problem:
        raise PluginError(f"{label}: {problem}.")
    if result is not out:
        out[...] = result
