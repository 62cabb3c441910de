"""Kinds made of several values: a state (four integers) and a list of values of one kind."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..reporting.claims import format_setting, state_label
from .kinds import Integer, Kind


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
        """What the list holds, in the words of an error message: its separator and its item's words."""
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

    def hint(self, value: Any) -> str:
        """The hint of the first item ``item`` refuses (``Kind.hint``).

        Parameters
        ----------
        value : Any
            The refused value, as read (a list where it is one).

        Returns
        -------
        str
            That item's hint, or "".
        """
        if not isinstance(value, list):
            return ""
        return next((self.item.hint(item) for item in value if not self.item.accepts(item)), "")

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
