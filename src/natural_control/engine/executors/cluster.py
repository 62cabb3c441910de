"""Units as tasks on a Dask cluster: a local one (``--workers``) or a running one (``--scheduler``).
``dask.distributed`` is imported only when one is asked for.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import TYPE_CHECKING

from ... import __version__
from ...infra.errors import InputError
from ...infra.limits import BLAS_VARIABLES, UNLIMITED, Limit, memory_budget
from ...infra.progress import bar
from ...infra.resources import describe as budget_words
from ...infra.resources import human
from ..units import describe
from .base import Executor, Overdue, status
from .memory import MIN_WORKER_MEMORY
from .task import TOPIC, result_of, run_unit_task, unpack

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from ..contract import Experiment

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

SCHEDULER_CONFIG = {"distributed.scheduler.allowed-failures": 1}
"""Dask settings of a local cluster's scheduler: a task whose worker dies a second time fails
(``KilledWorker``) instead of being rerun on more workers (Dask allows three deaths)."""


def first_line(error: BaseException) -> str:
    """The first line of ``error``'s message, or its type's name if it has none: errors are told in one line."""
    return str(error).splitlines()[0] if str(error) else type(error).__name__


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
    its memory cannot hold (``check_worker_memory``).
    """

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
        """Close the client and stop a local cluster (its workers settled first, Dask's log level given back);
        a ``scheduler``'s cluster is left running.
        """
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
        this process's stderr. A worker that does not come back within RESTART_SECONDS is left.
        """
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
        that is starting up). A failed ``Client`` would take longer to give up and clean up.
        """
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
        """Every unit as a task on the cluster, yielded as it completes, the progress bar naming each running
        unit's worker; a unit that killed its worker is one InputError.
        """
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
        overdue = Overdue(experiment, settings)
        try:
            with bar(total=total, initial=total - len(units), desc=experiment.name, unit="unit") as units_bar:
                while left:
                    for key in list(running):  # workers announce on another thread; only this one writes
                        if key not in begun:
                            begun.add(key)
                            begin(of_key[key])
                            overdue.start(labels[key], of_key[key])
                    batch = finished.next_batch(block=False)
                    if not batch:
                        if time.monotonic() - checked_at >= 1.0:
                            self.forget_lost(client, running)
                            units_bar.set_postfix_str(status(running, labels) + overdue.note(), refresh=True)
                            checked_at = time.monotonic()
                        time.sleep(0.05)
                        continue
                    for future in batch:
                        try:
                            # a unit's warnings and error are raised here, as in a serial run
                            result = result_of(future)
                        except self.distributed.KilledWorker as error:  # Dask gave up rerunning a unit
                            key = blamed_unit_key(error, last_started, set(of_key) - done)
                            raise InputError(killed_message(experiment.name, of_key[key], error)) from None
                        done.add(future.key)
                        running.pop(future.key, None)
                        overdue.stop(labels[future.key])
                        left -= 1
                        units_bar.set_postfix_str(status(running, labels) + overdue.note(), refresh=False)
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


def blamed_unit_key(error: Exception, last_started: dict[str, str], unfinished: set[str]) -> str:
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
        The unit to blame (``blamed_unit_key``).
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
