"""Units on local worker processes, as many at once as the CPUs and the memory allow (the command line's default)."""

from __future__ import annotations

import json
import multiprocessing
import os
import queue
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING

from ... import __version__
from ...infra.errors import InputError
from ...infra.limits import cpu_budget, memory_budget
from ...infra.progress import bar
from ...infra.resources import describe as budget_words
from ...infra.resources import human
from ..units import describe
from .base import Executor, Overdue, SerialExecutor, status
from .memory import MIN_WORKER_MEMORY, largest_request, request_key
from .task import pool_task, result_of, start_worker, unpack

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from ..contract import Experiment

POOL_MIN_SECONDS = 20.0
"""A run expected to take less (``catalog.expected_seconds``) runs in this process unless
``--processes`` is given: starting two workers and importing the package takes about 1.3 s on
two cores, and each worker loads again what its units share (images, dynamic programmes)."""


class PoolExecutor(Executor):
    """Units on local worker processes at once, as many as the CPUs this process may use and its
    memory allow, or ``processes``; serially in this process where fewer than two would run, or,
    unless ``processes`` is given, where the run is expected to take under POOL_MIN_SECONDS.
    Unless ``processes`` is given, no more run at once than keeps the largest unit within an
    equal share of the work (the experiment's ``cost``). The longest start first
    (``catalog.longest_first``), so that the last to finish are short ones.

    The workers start when the first parallel run is due and serve every run until ``close``
    (``reproduce``'s experiments share them). Each unit gets ``threads_per_worker`` BLAS threads
    (default: its share of the CPUs among the units running at once). Ctrl-C, SIGTERM or an error
    stops the workers (each removes its temporary files as it stops) and leaves the checkpoint
    of the units that finished; a worker whose parent dies stops too. Unless ``force``, each
    worker refuses a unit its memory cannot hold (``check_worker_memory``), and ``processes``
    that the memory cannot hold at once are refused by ``check`` before any work.
    """

    def __init__(self, processes: int | None = None, threads_per_worker: int | None = None, force: bool = False):
        if processes is not None and processes < 1:
            raise InputError(f"--processes must be at least 1, got {processes}.")
        if threads_per_worker is not None and threads_per_worker < 1:
            raise InputError(f"--threads-per-worker must be at least 1, got {threads_per_worker}.")
        self.processes, self.threads_per_worker, self.force = processes, threads_per_worker, force
        self.pool: ProcessPoolExecutor | None = None
        self.started = None  # the queue on which workers announce the units they start
        self.others: set = set()  # this process's children that are not the pool's
        self.requests: dict[str, int] = {}  # largest request per experiment and settings: check and run share it

    def close(self) -> None:
        """Stop the workers once their units are done."""
        self.stop(graceful=True)

    def stop(self, graceful: bool) -> None:
        """Shut the workers down: after their units (``graceful``), or now, by SIGTERM."""
        if self.pool is None:
            return
        # shutdown(wait=False) forgets the pool's manager thread; left running, it closes its wakeup
        # pipe while the interpreter's exit hook writes to it (an EBADF traceback after our one line)
        manager = self.pool._executor_manager_thread
        self.pool.shutdown(wait=graceful, cancel_futures=True)
        if not graceful:
            for process in set(multiprocessing.active_children()) - self.others:
                process.terminate()
            if manager is not None:
                manager.join()
        self.started.close()
        self.started.join_thread()
        self.pool = None

    def workers(self) -> ProcessPoolExecutor:
        """The pool, started on first use with one worker per CPU (or ``processes``)."""
        if self.pool is None:
            context = multiprocessing.get_context("spawn")  # no fork of a process that runs BLAS threads
            self.started = context.Queue()
            self.others = set(multiprocessing.active_children())
            self.pool = ProcessPoolExecutor(
                self.processes or cpu_budget().amount,
                mp_context=context,
                initializer=start_worker,
                initargs=(self.started, os.getpid()),
            )
        return self.pool

    def size(self, experiment: Experiment, settings: dict, units: list[dict]) -> int:
        """How many of ``units`` run at once (1: in this process, one after another).

        Raises
        ------
        InputError
            ``processes`` were asked for that the memory this process may use cannot hold at once.
        """
        from ..catalog import expected_seconds  # the catalog's imports are not for --help

        count = min(self.processes or cpu_budget().amount, len(units))
        if count < 2:
            return count
        if self.processes is None:
            if expected_seconds(experiment, settings, units) < POOL_MIN_SECONDS:
                return 1
            # no more at once than keeps the largest unit within an equal share of the work: it runs
            # on its share of the CPUs from start to end (paper-scale tracking-cost's largest unit,
            # 87% of its work, ran 1.2x slower so on one of two threads than serially on both)
            work = [experiment.cost(settings, unit) for unit in units]
            count = min(count, max(1, int(sum(work) // max(work)))) if max(work) > 0 else count
            if count < 2:
                return 1
        if self.force:
            return count
        key = request_key(experiment, settings)
        if key not in self.requests:  # every unit's needs: about a second at paper scale
            self.requests[key] = largest_request(experiment, settings)
        each = self.requests[key] + MIN_WORKER_MEMORY
        budget = memory_budget()
        fits = max(1, budget.amount // each)
        if self.processes is not None and fits < count:
            raise InputError(
                f"--processes {count} would need about {human(count * each)} at once ({human(each)} per process: "
                f"its largest unit of {experiment.name} and the process itself), but this process may use "
                f"{human(budget.amount)} ({budget_words(budget)}); use --processes {fits} or ask for less."
            )
        return min(count, fits)

    def check(self, experiment: Experiment, settings: dict, largest: int | None = None) -> None:
        """Refuse, before any work, ``processes`` the memory cannot hold at once (see ``size``);
        ``largest`` (see ``Executor.check``) is kept for ``size`` and ``run``.
        """
        if largest is not None:
            self.requests[request_key(experiment, settings)] = largest
        if self.processes is not None:
            self.size(experiment, settings, experiment.units(settings))

    def run(
        self,
        experiment: Experiment,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list, float]]:
        """The units on the pool's workers, the longest first, each with its share of BLAS threads; serially, in
        this process, where fewer than two would run at once.
        """
        from ..catalog import longest_first

        count = self.size(experiment, settings, units)
        if count < 2:
            yield from SerialExecutor().run(experiment, settings, units, total, begin)
            return
        threads = self.threads_per_worker or max(1, cpu_budget().amount // count)
        pool = self.workers()
        waiting = longest_first(experiment, settings, units)[::-1]  # outputs are in unit order all the same
        position = {json.dumps(unit, sort_keys=True): i for i, unit in enumerate(units)}
        labels = {i: describe(unit) for i, unit in enumerate(units)}
        futures: dict = {}  # at most ``count`` at once
        running: dict[int, str] = {}  # unit index -> 'process PID', as workers announce what they start
        begun: set[int] = set()
        overdue = Overdue(experiment, settings)

        def starts(i: int) -> None:
            if i not in begun:
                begun.add(i)
                begin(units[i])

        try:
            with bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar:
                while waiting or futures:
                    while waiting and len(futures) < count:
                        i = waiting.pop()
                        arguments = (
                            experiment.module,
                            settings,
                            units[i],
                            threads,
                            __version__,
                            self.force,
                        )
                        futures[pool.submit(pool_task, *arguments)] = i
                    done, _ = wait(futures, timeout=0.2, return_when=FIRST_COMPLETED)
                    while True:  # the announcements so far (another pipe than the results')
                        try:
                            pid, text = self.started.get_nowait()
                        except queue.Empty:
                            break
                        if text in position:  # not a unit of an earlier run that was stopped
                            running[position[text]] = f"process {pid}"
                            overdue.start(labels[position[text]], units[position[text]])
                            starts(position[text])
                    for future in sorted(done, key=futures.__getitem__):
                        i = futures.pop(future)
                        starts(i)
                        try:
                            # a unit's warnings and error are raised here, as in a serial run
                            result = result_of(future)
                        except BrokenProcessPool:  # the units in flight: a killed worker may not have announced its own
                            flight = sorted([i, *futures.values()])
                            raise InputError(broken_message(experiment.name, [units[j] for j in flight])) from None
                        running.pop(i, None)
                        overdue.stop(labels[i])
                        units_bar.update()
                        yield units[i], unpack(result), result["seconds"]
                    units_bar.set_postfix_str(status(running, labels) + overdue.note(), refresh=True)
        except BaseException:  # Ctrl-C, an error, a killed worker: stop the others where they are
            self.stop(graceful=False)
            raise


def broken_message(name: str, running: list[dict]) -> str:
    """The one line for a pool run of experiment ``name`` whose worker process died while the
    units ``running`` were on the workers.
    """
    units = "; ".join(describe(unit) for unit in running)
    return (
        f"a worker process of {name} died while it ran one of {units} (killed from outside, perhaps for memory); "
        "rerun the same command to continue, with fewer --processes or asking for less if it was memory."
    )
