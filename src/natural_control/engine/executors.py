"""Where an experiment's units run: serially in this process, on local worker processes (the
command line's default) or on a Dask cluster.

An executor's ``run(experiment, settings, units, total, begin)`` calls ``begin(unit)`` as a unit
starts and yields ``(unit, rows, seconds)`` (the unit's wall time where it ran) as units finish,
in any order. The runner writes each finished unit to the checkpoint as it comes and
assembles the outputs in unit order, so a parallel or distributed run writes the same files as a
serial one and an interrupted one resumes like any other.

The pool and Dask executors follow Dask's own examples: the client submits a plain function of
plain arguments (the experiment's name, its settings, one unit); each worker computes its
own design matrices from the image source (through the representation cache, which builds each
entry once), so no large array goes between processes; only the client writes the checkpoint
and the outputs, and re-issues the warnings each unit gave. ``dask.distributed`` is imported
only when a cluster is asked for (``--workers`` / ``--scheduler``).

The pool runs as many units at once as the CPUs this process may use and its memory allow (each
unit by its experiment's estimate, plus what a worker process holds), each on an equal share of
the CPUs as BLAS threads: on two cores, eight capacity units on the structured operator ran
1.29x faster so than one after another on two threads (``benchmarks/bench_cluster.py``), and
two dense ones as fast. Where fewer than two units would run at once, or the run is short, it
runs them serially in this process.

Memory is checked where the unit runs: before a unit starts, its worker compares the
experiment's own estimate for that unit with what the worker may still use (its
``--memory-limit`` less what it holds, its cgroup, its machine's free memory) and refuses it
in one line. A unit that kills its worker anyway (the OOM killer, the nanny's memory limit)
stops a pool run with one line naming the units in flight; on Dask it is rerun
elsewhere, and when that keeps happening Dask gives up (``KilledWorker``: on a local cluster at
the second death) and the run stops with one line naming the unit.
"""

from __future__ import annotations

import importlib
import json
import multiprocessing
import os
import queue
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import nullcontext
from types import ModuleType
from typing import TYPE_CHECKING

from .. import __version__
from ..infra.errors import InputError
from ..infra.limits import BLAS_VARIABLES, UNLIMITED, Limit, cpu_budget, memory_budget
from ..infra.progress import bar, shown
from ..infra.resources import describe as budget_words
from ..infra.resources import forced, human
from ..reporting.results import plain
from .units import describe

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from .contract import Experiment

TOPIC = "natural-control-unit-started"
"""Dask event topic on which a worker announces the unit it starts (for the progress bar)."""
CONNECT_SECONDS = 3
"""How long to try reaching a ``--scheduler`` before giving up with one line."""
REFUSED_SECONDS = 1.0
"""How long a refused connection to a ``--scheduler`` is retried (one that is starting up)."""
RESTART_SECONDS = 30
"""How long closing a local cluster waits for its nannies to finish restarting killed workers."""
INSTALL_HINT = "pip install 'natural-control[cluster]'"
WORKER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.pause": False,
    "distributed.nanny.pre-spawn-environ.DASK_LOGGING__DISTRIBUTED": "critical",
}
"""Dask settings of a local cluster's workers: glibc's own memory trimming (Dask sets
``MALLOC_TRIM_THRESHOLD_``, which also fixes glibc's mmap threshold, so every NumPy temporary
over 128 KiB is a fresh mapping, faulted in page by page) and no statistical profiler (it
samples the task's stack every 10 ms, holding the GIL); with Dask's defaults a worker ran a
dead-leaves draw about twice as slowly as the client (``benchmarks/bench_cluster.py``). No
pausing at 80% of the memory limit either: a worker that keeps what it holds would wait
forever, while the check before each unit refuses what no longer fits, in one line. And quiet
logs from the moment a worker process imports Dask: ``silence_logs`` quiets the log handler only
while a worker runs, and a worker that the nanny restarts as the cluster closes logged an INFO
line to the user's terminal."""
QUIET = "CRITICAL"
"""Level of Dask's ``distributed`` logger while a local cluster runs: a failure reaches the user
as one line, not also as a log. Set on the logger, since ``silence_logs`` sets the handler's level
and gives it back when the cluster closes, while the cluster's last messages are still logged."""
POOL_MIN_SECONDS = 20.0
"""A run expected to take less (``catalog.expected_seconds``) runs in this process unless
``--processes`` is given: starting two workers and importing the package takes about 1.3 s on
two cores, and each worker loads again what its units share (images, dynamic programmes)."""
MIN_WORKER_MEMORY = 1 << 28
"""Least memory limit a local cluster's worker is given (256 MiB): a started worker holds about
200 MB, and one over 95% of its limit is restarted by its nanny, again and again."""
SCHEDULER_CONFIG = {"distributed.scheduler.allowed-failures": 1}
"""Dask settings of a local cluster's scheduler: a task whose worker dies a second time fails
(``KilledWorker``) instead of being rerun on more workers (Dask allows three deaths)."""


def first_line(error: BaseException) -> str:
    return str(error).splitlines()[0] if str(error) else type(error).__name__


class Executor:
    """Where units run: a context manager whose ``close`` gives back what it started, whose
    ``check`` refuses, before any work, what it could not run, and whose ``run`` yields each
    unit with its rows and wall seconds as it finishes."""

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
        with bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar:
            for unit in units:
                units_bar.set_postfix_str(describe(unit), refresh=True)
                begin(unit)
                started = time.perf_counter()
                rows = experiment.run_unit(settings, **unit)
                units_bar.update()
                yield unit, rows, time.perf_counter() - started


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
    that the memory cannot hold at once are refused by ``check`` before any work."""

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
        from .catalog import expected_seconds  # the catalog's imports are not for --help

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
        ``largest`` (see ``Executor.check``) is kept for ``size`` and ``run``."""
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
        from .catalog import longest_first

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
                        units_bar.update()
                        yield units[i], unpack(result), result["seconds"]
                    units_bar.set_postfix_str(status(running, labels), refresh=True)
        except BaseException:  # Ctrl-C, an error, a killed worker: stop the others where they are
            self.stop(graceful=False)
            raise


def broken_message(name: str, running: list[dict]) -> str:
    """The one line for a pool run of experiment ``name`` whose worker process died while the
    units ``running`` were on the workers."""
    units = "; ".join(describe(unit) for unit in running)
    return (
        f"a worker process of {name} died while it ran one of {units} (killed from outside, perhaps for memory); "
        "rerun the same command to continue, with fewer --processes or asking for less if it was memory."
    )


_started = None
"""In a pool worker: the queue on which it announces each unit it starts (``start_worker``)."""


def start_worker(started, parent: int) -> None:
    """Set up a pool worker: its announcement queue; Ctrl-C left to the parent, which stops its
    workers by SIGTERM, raised as ``SystemExit`` so that the unit's temporary files are removed;
    and a watch that stops this worker when its parent ``parent`` dies."""
    global _started
    _started = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop_worker)
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()


def stop_worker(signum: int, frame) -> None:
    raise SystemExit(128 + signum)


def pool_task(*arguments) -> dict:
    """``run_unit_task`` on a pool worker, which ends the process once a SIGTERM has unwound
    the unit (its temporary files removed): the pool would otherwise send the ``SystemExit``
    back as the unit's error and wait for the next unit."""
    try:
        return run_unit_task(*arguments)
    except SystemExit:
        os._exit(1)


def watch_parent(parent: int) -> None:
    """SIGTERM to this process's main thread once its parent is gone (it is then adopted by
    another). Sent to that thread, and blocked in this one, so that it interrupts the main
    thread's wait for a unit: a signal taken by this thread would leave that wait blocked."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    while os.getppid() == parent:
        time.sleep(1.0)
    signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)


def import_distributed(option: str) -> ModuleType:
    """``dask.distributed``, or one line saying how to install it."""
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise InputError(f"{option} needs Dask (dask.distributed), which is not installed: {INSTALL_HINT}.") from None


class DaskExecutor(Executor):
    """Units as tasks on a Dask cluster: a local one of ``workers`` processes, each with an equal
    share of the memory this process may use as its memory limit, or the one whose scheduler
    is at ``scheduler``. Entering checks that the scheduler answers; the local cluster is
    started, and the client connected, when the first unit is due; ``close`` stops the local
    cluster (an existing one is left running). Unless ``force``, each worker refuses a unit
    its memory cannot hold (``check_worker_memory``)."""

    def __init__(
        self,
        workers: int | None = None,
        scheduler: str | None = None,
        threads_per_worker: int | None = None,
        force: bool = False,
    ):
        if (workers is None) == (scheduler is None):
            raise InputError("give one of --workers N or --scheduler ADDRESS.")
        if workers is not None and workers < 1:
            raise InputError(f"--workers must be at least 1, got {workers}.")
        if threads_per_worker is not None and threads_per_worker < 1:
            raise InputError(f"--threads-per-worker must be at least 1, got {threads_per_worker}.")
        self.distributed = import_distributed("--workers" if workers is not None else "--scheduler")
        self.workers, self.scheduler = workers, scheduler
        # a local cluster's workers get one BLAS thread each unless told otherwise; the workers of
        # an existing cluster keep their own setting (Dask's nanny sets 1) unless told otherwise
        self.blas_threads = threads_per_worker if threads_per_worker is not None else (1 if workers else None)
        self.force = force  # --force: workers do not refuse units for memory either
        self.memory_limit: int | str = "auto"  # each local worker's: Dask's would split the host's memory
        budget = memory_budget() if workers is not None else Limit(UNLIMITED, "no local cluster")
        if budget.amount < UNLIMITED:
            self.memory_limit = budget.amount // workers
            if self.memory_limit < MIN_WORKER_MEMORY:
                raise InputError(
                    f"--workers {workers} would give each worker {human(self.memory_limit)} of memory, less than the "
                    f"{human(MIN_WORKER_MEMORY)} a worker needs ({budget_words(budget)}); use fewer workers."
                )
        self.cluster = None
        self.client = None
        self.log_level = 0  # the client process's level of Dask's logger before the cluster, given back on close

    def __enter__(self) -> DaskExecutor:
        if self.scheduler is not None:  # a wrong address is told before any work
            self.check_scheduler()
        return self

    def close(self) -> None:
        if self.client is not None:
            if self.cluster is not None:
                self.settle()
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None
            import logging

            logging.getLogger("distributed").setLevel(self.log_level)

    def settle(self) -> None:
        """Wait until every local worker runs again: a nanny restarts a killed worker, and one
        still starting as the cluster closes prints a traceback (``ConnectionPool is closed``) to
        this process's stderr. A worker that does not come back within RESTART_SECONDS is left."""
        try:
            self.client.wait_for_workers(self.workers, timeout=RESTART_SECONDS)
        except TimeoutError:
            pass

    def connect(self):
        """The client, connecting (or starting the local cluster) on first use."""
        if self.client is not None:
            return self.client
        import logging  # this and asyncio, socket below: only a cluster needs them (the command line starts faster)

        if self.scheduler is not None:
            self.client = self.distributed.Client(self.scheduler, timeout=CONNECT_SECONDS, set_as_default=False)
        else:
            import dask

            threads = str(self.blas_threads)
            log = logging.getLogger("distributed")
            self.log_level = log.level
            log.setLevel(QUIET)
            # the nannies pass their config to the workers they start; the scheduler reads its own
            with dask.config.set({**WORKER_CONFIG, **SCHEDULER_CONFIG}):
                self.cluster = self.distributed.LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    memory_limit=self.memory_limit,
                    dashboard_address=":0",
                    silence_logs=QUIET,
                    env=dict.fromkeys(BLAS_VARIABLES, threads),
                )
            self.client = self.distributed.Client(self.cluster, set_as_default=False)
        return self.client

    def check_scheduler(self) -> None:
        """One line (InputError) unless a Dask scheduler answers at ``self.scheduler`` within
        CONNECT_SECONDS; a refused connection is retried for REFUSED_SECONDS only (a scheduler
        that is starting up). A failed ``Client`` would take longer to give up and clean up."""
        import asyncio
        import socket

        from distributed.comm.addressing import get_address_host_port, parse_address
        from distributed.core import rpc

        def unreachable(reason: str) -> InputError:
            return InputError(
                f"cannot reach the Dask scheduler at {self.scheduler!r} ({reason}); start one with "
                "'dask scheduler' or check the address."
            )

        started = time.monotonic()
        try:
            scheme, _ = parse_address(self.scheduler)
            host, port = get_address_host_port(self.scheduler) if scheme == "tcp" else (None, None)
        except Exception as error:
            raise unreachable(first_line(error)) from None
        while host is not None:
            try:
                socket.create_connection((host, port), timeout=CONNECT_SECONDS).close()
                break
            except ConnectionRefusedError:
                if time.monotonic() - started > REFUSED_SECONDS:
                    raise unreachable("connection refused") from None
                time.sleep(0.2)
            except OSError as error:  # timed out, no route, unknown host
                raise unreachable(first_line(error) if str(error) else "timed out") from None

        async def identity() -> dict:
            async with rpc(self.scheduler, timeout=CONNECT_SECONDS) as scheduler:
                return await scheduler.identity()

        try:
            info = asyncio.run(asyncio.wait_for(identity(), CONNECT_SECONDS + 1))
        except Exception as error:  # timed out, TLS without a context, not speaking Dask: all one line
            raise unreachable(f"no answer in Dask's protocol: {first_line(error)}") from None
        if not isinstance(info, dict) or info.get("type") != "Scheduler":
            raise InputError(f"{self.scheduler!r} answers but is not a Dask scheduler; check the address.")

    def run(
        self,
        experiment: Experiment,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list, float]]:
        if not units:
            return
        client = self.connect()
        from dask.base import tokenize

        futures = {}
        for unit in units:  # plain arguments only: names, settings, one unit (a few hundred bytes)
            arguments = (experiment.module, settings, unit, self.blas_threads, __version__, self.force)
            key = f"{experiment.name}-{tokenize(*arguments)}"
            future = client.submit(run_unit_task, *arguments, key=key)
            futures[future] = unit
        labels = {future.key: describe(unit) for future, unit in futures.items()}
        of_key = {future.key: unit for future, unit in futures.items()}
        begun: set[str] = set()
        done: set[str] = set()
        running: dict[str, str] = {}  # key -> worker address, as workers announce what they start
        last_started: dict[str, str] = {}  # worker address -> key of the unit it started last

        def started(event: tuple[float, dict]) -> None:
            message = event[1]
            if isinstance(message, dict) and message.get("key") in labels:
                worker = message.get("worker", "?")
                running[message["key"]], last_started[worker] = worker, message["key"]

        client.subscribe_topic(TOPIC, started)
        finished = self.distributed.as_completed(list(futures), loop=client.loop)
        left = len(futures)
        checked_at = 0.0
        try:
            with bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar:
                while left:
                    for key in list(running):  # workers announce on another thread; only this one writes
                        if key not in begun:
                            begun.add(key)
                            begin(of_key[key])
                    batch = finished.next_batch(block=False)
                    if not batch:
                        if time.monotonic() - checked_at >= 1.0:
                            self.forget_lost(client, running)
                            units_bar.set_postfix_str(status(running, labels), refresh=True)
                            checked_at = time.monotonic()
                        time.sleep(0.05)
                        continue
                    for future in batch:
                        try:
                            # a unit's warnings and error are raised here, as in a serial run
                            result = result_of(future)
                        except self.distributed.KilledWorker as error:  # Dask gave up rerunning a unit
                            key = culprit(error, last_started, set(of_key) - done)
                            raise InputError(killed_message(experiment.name, of_key[key], error)) from None
                        done.add(future.key)
                        running.pop(future.key, None)
                        left -= 1
                        units_bar.set_postfix_str(status(running, labels), refresh=False)
                        units_bar.update()
                        yield futures[future], unpack(result), result["seconds"]
                        future.release()
        finally:
            client.unsubscribe_topic(TOPIC)
            client.cancel([future for future in futures if not future.done()])

    @staticmethod
    def forget_lost(client, running: dict[str, str]) -> None:
        """Drop the units of workers that have left the cluster (they are rescheduled)."""
        try:
            alive = set(client.scheduler_info()["workers"])  # every worker (n_workers=-1 is the default)
        except Exception:  # a slow scheduler only delays the progress display
            return
        for key, worker in list(running.items()):
            if worker not in alive:
                running.pop(key, None)


def status(running: dict[str, str], labels: dict[str, str]) -> str:
    """'2 running: WORKER: UNIT; WORKER: UNIT' for the units that workers have started."""
    if not running:
        return "0 running"
    units = "; ".join(f"{worker.removeprefix('tcp://')}: {labels[key]}" for key, worker in running.items())
    return f"{len(running)} running: {units}"


def culprit(error: Exception, last_started: dict[str, str], unfinished: set[str]) -> str:
    """The key of the unit that most likely killed the worker of a ``KilledWorker`` ``error``.

    Dask counts a death against every task the worker held, queued ones too, so the one it
    names may be a bystander: a unit of ``unfinished`` that the worker was executing (its
    last heartbeat) or had started last (``last_started``: worker address -> key) comes first.

    Parameters
    ----------
    error : distributed.KilledWorker
        What Dask raised for a task.
    last_started : dict
        Worker address -> key of the unit it announced it started last.
    unfinished : set of str
        Keys of this run's units that have not finished.

    Returns
    -------
    str
        The key of the unit to blame.
    """
    worker = error.last_worker
    for key in [*getattr(worker, "executing", {}), last_started.get(getattr(worker, "address", None))]:
        if key in unfinished:
            return key
    return error.task


def killed_message(name: str, unit: dict, error: Exception) -> str:
    """The one line for a unit of experiment ``name`` whose workers kept dying (``KilledWorker``).

    Parameters
    ----------
    name : str
        The experiment's name.
    unit : dict
        The unit to blame (``culprit``).
    error : distributed.KilledWorker
        What Dask raised: how many deaths it allowed, and the last worker.

    Returns
    -------
    str
        One sentence naming the unit, the deaths and the last worker's memory limit.
    """
    deaths = error.allowed_failures + 1
    times = "twice" if deaths == 2 else f"{deaths} times"
    limit = getattr(error.last_worker, "memory_limit", None)
    memory = f"worker memory limit {human(limit)}" if limit else "no worker memory limit"
    return (
        f"unit {describe(unit)} of {name} killed its Dask worker {times} ({memory}); if it was killed for memory, "
        "give each worker more (fewer --workers, a larger --memory-limit) or ask for less."
    )


def unit_memory(experiment: Experiment, settings: dict, unit: dict) -> int:
    """Bytes of memory ``unit`` needs by the experiment's own estimate (its ``needs``).

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    settings : dict
        The run's resolved settings.
    unit : dict
        One of ``experiment.units(settings)``.

    Returns
    -------
    int
        Bytes.
    """
    return experiment.needs(settings, unit).memory


def request_key(experiment: Experiment, settings: dict) -> str:
    """The key of an experiment's resolved settings among the largest requests a pool keeps."""
    return json.dumps([experiment.name, settings], sort_keys=True, default=str)


def largest_request(experiment: Experiment, settings: dict) -> int:
    """Bytes of memory of the largest unit of ``experiment`` with ``settings`` (``catalog.estimate``)."""
    from .catalog import estimate  # the catalog's imports are not for --help

    return estimate(experiment, settings).memory


def worker_budget() -> tuple[str, Limit, str]:
    """Where this task runs, the memory it may still take there and what sets that: the least of
    this process's budget (cgroup, ``ulimit``, the machine's free memory) and, on a Dask worker
    with a memory limit, that limit less what the worker process holds.

    Returns
    -------
    tuple of (str, Limit, str)
        'worker ADDRESS' (or 'this process' off a worker), the budget, and the budget in words.
    """
    own = memory_budget()
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker
        return "this process", own, budget_words(own)
    limit = worker.memory_manager.memory_limit
    if limit:
        held = worker.monitor.get_process_memory()
        if limit - held < own.amount:
            words = f"its --memory-limit of {human(limit)}, less the {human(held)} it holds"
            return f"worker {worker.address}", Limit(max(limit - held, 0), "its --memory-limit", limit), words
    return f"worker {worker.address}", own, budget_words(own)


def check_worker_memory(experiment: Experiment, settings: dict, unit: dict) -> None:
    """Refuse ``unit`` unless its estimate (``unit_memory``) fits what this worker may still
    use (``worker_budget``).

    Parameters
    ----------
    experiment : Experiment
        The experiment.
    settings : dict
        The run's resolved settings.
    unit : dict
        The unit about to start.

    Raises
    ------
    InputError
        One sentence naming the worker, its limit, the unit and its estimate.
    """
    need = unit_memory(experiment, settings, unit)
    where, budget, words = worker_budget()
    if need > budget.amount:
        raise InputError(
            f"{where} may use {human(budget.amount)} ({words}), but unit {describe(unit)} of {experiment.name} needs "
            f"about {human(need)}; give each worker more memory (fewer --workers, a larger --memory-limit), "
            "ask for less, or use --force to try anyway."
        )


def run_unit_task(
    module_name: str, settings: dict, unit: dict, blas_threads: int | None, version: str, force: bool = False
) -> list[dict]:
    """One unit on a Dask worker: the rows ``run_unit`` returns, as plain Python values.

    Everything it needs is computed here (task, images, design matrix); only names, numbers
    and the rows travel. Unless ``force``, the unit is first checked against this worker's
    memory (``check_worker_memory``); a refusal is an error of the task, which Dask does
    not retry.

    Parameters
    ----------
    module_name : str
        The import name of the module whose ``EXPERIMENT`` the unit belongs to.
    settings : dict
        The run's resolved settings.
    unit : dict
        One of the experiment's units.
    blas_threads : int or None
        BLAS threads for the unit (None: the worker's own).
    version : str
        The client's natural-control version, which must be this worker's.
    force : bool
        Skip the memory check (``--force``).

    Returns
    -------
    dict
        ``rows``: the unit's rows; ``warnings``: ``(category, message)`` of each warning it gave,
        for the client to re-issue (``unpack``); ``seconds``: the wall time of ``run_unit``.

    Raises
    ------
    InputError
        The unit needs more memory than this worker may use.
    RuntimeError
        The worker's natural-control version differs from the client's.
    """
    if version != __version__:
        raise RuntimeError(
            f"this Dask worker has natural-control {__version__} but the client has {version}; "
            "install the same version everywhere."
        )
    experiment = importlib.import_module(module_name).EXPERIMENT
    if not force:
        check_worker_memory(experiment, settings, unit)  # before the announcement: a refused unit never started
    announce(unit)
    with blas_limit(blas_threads), shown(False), forced(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # the client's filters decide
        started = time.perf_counter()
        try:
            rows = [
                plain(row) for row in experiment.run_unit(settings, **unit)
            ]  # memory checked above, disk by the client
        except Exception as error:  # the warnings travel with the error (``result_of``)
            error.unit_warnings = told(caught)
            raise
        seconds = time.perf_counter() - started
    return {
        "rows": rows,
        "warnings": told(caught),
        "seconds": seconds,
    }


def told(caught: list[warnings.WarningMessage]) -> list[tuple[type[Warning], str]]:
    """The warnings caught on a worker as ``(category, message)``, for the client to re-issue."""
    return [(warning.category, str(warning.message)) for warning in caught]


def reissue(given: list[tuple[type[Warning], str]]) -> None:
    """Issue here the warnings ``(category, message)`` a unit gave on a worker."""
    for category, message in given:
        warnings.warn(message, category, stacklevel=3)


def result_of(future) -> dict:
    """A ``run_unit_task`` future's result; if the unit failed, its warnings are issued here before
    its error is raised, as in a serial run."""
    try:
        return future.result()
    except Exception as error:
        reissue(getattr(error, "unit_warnings", []))
        raise


def unpack(result: dict) -> list[dict]:
    """The rows of a ``run_unit_task`` result, re-issuing here the warnings the unit gave there."""
    reissue(result["warnings"])
    return result["rows"]


def announce(unit: dict) -> None:
    """Tell the client which worker starts ``unit`` (an event, or a message on a pool's queue;
    nothing waits for it)."""
    if _started is not None:
        _started.put((os.getpid(), json.dumps(unit, sort_keys=True)))
        return
    try:
        from distributed import get_worker

        worker = get_worker()
        worker.log_event(TOPIC, {"key": worker.get_current_task(), "worker": worker.address})
    except (ImportError, ValueError):  # not on a Dask worker
        pass


def blas_limit(threads: int | None):
    """At most ``threads`` BLAS/OpenMP threads inside the block (None: leave them)."""
    if threads is None:
        return nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=threads)


def make_executor(
    workers: int | None = None,
    scheduler: str | None = None,
    threads_per_worker: int | None = None,
    force: bool = False,
    processes: int | None = None,
) -> Executor:
    """The executor asked for: a Dask one with ``workers`` or ``scheduler``, else a pool of
    ``processes`` local workers (None: as many as the CPUs and memory allow; 1: serially in this
    process). Nothing starts until the first unit is due; ``force`` (``--force``) keeps workers
    from refusing units for memory."""
    if workers is None and scheduler is None:
        if processes == 1:
            if threads_per_worker is not None:
                raise InputError(
                    "--threads-per-worker needs --processes N (N > 1), --workers N or --scheduler ADDRESS."
                )
            return SerialExecutor()
        return PoolExecutor(processes, threads_per_worker=threads_per_worker, force=force)
    return DaskExecutor(workers=workers, scheduler=scheduler, threads_per_worker=threads_per_worker, force=force)


__all__ = ["Executor", "SerialExecutor", "PoolExecutor", "DaskExecutor", "make_executor", "run_unit_task"]
