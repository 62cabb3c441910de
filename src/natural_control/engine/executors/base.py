"""What every executor is (``Executor``), the serial one, and the progress line of the units running on workers."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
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
        with bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar:
            for unit in units:
                units_bar.set_postfix_str(describe(unit), refresh=True)
                begin(unit)
                started = time.perf_counter()
                rows = experiment.run_unit(settings, **unit)
                units_bar.update()
                yield unit, rows, time.perf_counter() - started


def status(running: dict[str, str], labels: dict[str, str]) -> str:
    """'2 running: WORKER: UNIT; WORKER: UNIT' for the units that workers have started."""
    if not running:
        return "0 running"
    units = "; ".join(f"{worker.removeprefix('tcp://')}: {labels[key]}" for key, worker in running.items())
    return f"{len(running)} running: {units}"
