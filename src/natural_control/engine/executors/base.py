"""What every executor is (``Executor``), the serial one, and the progress line of the units running on workers."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ...infra.progress import bar
from ..units import describe

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from ..contract import Experiment


class Executor:
    """Where units run: a context manager whose ``close`` gives back what it started, whose
    ``check`` refuses, before any work, what it could not run, and whose ``run`` yields each
    unit with its rows and wall seconds as it finishes.
    """

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Nothing started, nothing to give back."""

    def check(self, experiment: Experiment, settings: dict, largest: int | None = None) -> None:
        """Nothing to check beyond the experiment's ``validate``, which checked every unit.

        ``largest``: the memory of the largest unit (``catalog.estimate``), where the caller has
        it, so that no executor estimates it again.
        """

    def run(
        self,
        experiment: Experiment,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list, float]]:
        """Run ``units`` (those left of ``total``, for the progress bar), calling ``begin`` as each starts, and
        yield each with its rows and wall seconds as it finishes; each executor defines it.
        """
        raise NotImplementedError


class SerialExecutor(Executor):
    """Every unit in this process, one after another (the Python API's default)."""

    def run(
        self,
        experiment: Experiment,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list, float]]:
        """Each unit in turn, in this process, the progress bar naming the one running."""
        overdue = Overdue(experiment, settings)
        label = ""

        def show() -> None:
            units_bar.set_postfix_str(label + overdue.note(), refresh=True)

        with (
            bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar,
            ticking(show),
        ):
            for unit in units:
                label = describe(unit)
                overdue.start(label, unit)
                show()
                begin(unit)
                started = time.perf_counter()
                rows = experiment.run_unit(settings, **unit)
                overdue.stop(label)
                units_bar.update()
                yield unit, rows, time.perf_counter() - started


OVERDUE = 3.0
"""How many times its expected seconds a unit runs before its progress line says so. The
expectation scales a quick run's measured time by the unit's work (``catalog.expected_seconds``),
which leaves out image preparation, the growth of LSQR's iterations and a code's own transform, so
a unit at twice its estimate is ordinary; at three times the code or the machine is far from the
measured ones, and the user is better told than left to wonder whether it hangs."""


class Overdue:
    """The running units of one experiment, each with when it started and its expected seconds,
    for the progress line's note on those past ``OVERDUE`` times their estimate.

    Parameters
    ----------
    experiment : Experiment
        The experiment the units are of.
    settings : dict
        Its resolved settings.
    """

    def __init__(self, experiment: Experiment, settings: dict):
        self.experiment, self.settings = experiment, settings
        self.running: dict[str, tuple[float, float]] = {}  # label -> (monotonic start, expected seconds)

    def start(self, label: str, unit: dict) -> None:
        """Note that the unit ``label`` names has started now.

        Parameters
        ----------
        label : str
            The unit in words (``describe``).
        unit : dict
            The unit.
        """
        from ..catalog import expected_seconds

        self.running[label] = (time.monotonic(), expected_seconds(self.experiment, self.settings, [unit]))

    def stop(self, label: str) -> None:
        """Forget the unit ``label`` names: it has finished.

        Parameters
        ----------
        label : str
            The unit in words, as given to ``start``.
        """
        self.running.pop(label, None)

    def note(self) -> str:
        """What the progress line adds for the units past ``OVERDUE`` times their expected seconds.

        Returns
        -------
        str
            ``"; unit X past its estimate (N s, expected M s)"`` for each such unit; empty where
            none is, or where the experiment was never measured (expected ``inf``).
        """
        from ..catalog import duration

        now = time.monotonic()
        running = dict(self.running)  # a copy: the ticking thread reads while the runner's thread writes
        return "".join(
            f"; unit {label} past its estimate ({duration(now - started)}, expected {duration(expected)})"
            for label, (started, expected) in running.items()
            if now - started > OVERDUE * expected
        )


@contextmanager
def ticking(refresh: Callable[[], None], every: float = 1.0) -> Iterator[None]:
    """Call ``refresh`` every ``every`` seconds on a thread of its own while the block runs, for a
    progress bar that would otherwise change only when a unit ends; the thread is joined at the end.

    Parameters
    ----------
    refresh : callable
        What to call, without arguments.
    every : float, default 1.0
        Seconds between calls.

    Yields
    ------
    None
    """
    stop = threading.Event()

    def loop() -> None:
        while not stop.wait(every):
            refresh()

    thread = threading.Thread(target=loop, name="natural-control progress", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def status(running: dict[str, str], labels: dict[str, str]) -> str:
    """'2 running: WORKER: UNIT; WORKER: UNIT' for the units that workers have started."""
    if not running:
        return "0 running"
    units = "; ".join(f"{worker.removeprefix('tcp://')}: {labels[key]}" for key, worker in running.items())
    return f"{len(running)} running: {units}"
