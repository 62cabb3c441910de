"""Where an experiment's units run: serially in this process (the default) or on a Dask cluster.

An executor's ``run(module, settings, units, total, begin)`` calls ``begin(unit)`` as a unit
starts and yields ``(unit, rows)`` as units finish, in any order. The runner writes each finished unit to the checkpoint as it comes and
assembles the outputs in unit order, so a distributed run writes the same files as a serial
one and an interrupted one resumes like any other.

The Dask executor follows Dask's own examples: the client submits a plain function of plain
arguments (the experiment module's name, its settings, one unit); each worker computes its
own design matrices from the image source (through its own representation cache), so no
large array goes through the scheduler; only the client writes the checkpoint and the
outputs. ``dask.distributed`` is imported only when a cluster is asked for
(``--workers`` / ``--scheduler``).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterator
from contextlib import nullcontext
from types import ModuleType

from .. import __version__
from ..infra.errors import InputError
from ..infra.limits import BLAS_VARIABLES
from ..infra.progress import bar, shown
from ..infra.resources import forced
from ..reporting.results import plain

TOPIC = "natural-control-unit-started"
"""Dask event topic on which a worker announces the unit it starts (for the progress bar)."""
CONNECT_SECONDS = 3
"""How long to try reaching a ``--scheduler`` before giving up with one line."""
REFUSED_SECONDS = 1.0
"""How long a refused connection to a ``--scheduler`` is retried (one that is starting up)."""
INSTALL_HINT = "pip install 'natural-control[cluster]'"
WORKER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
}
"""Dask settings of a local cluster's workers: glibc's own memory trimming (Dask sets
``MALLOC_TRIM_THRESHOLD_``, which also fixes glibc's mmap threshold, so every NumPy temporary
over 128 KiB is a fresh mapping, faulted in page by page) and no statistical profiler (it
samples the task's stack every 10 ms, holding the GIL); with Dask's defaults a worker ran a
dead-leaves draw about twice as slowly as the client (``benchmarks/bench_cluster.py``)."""


def first_line(error: BaseException) -> str:
    return str(error).splitlines()[0] if str(error) else type(error).__name__


def describe(unit: dict) -> str:
    return ", ".join(f"{key}={value}" for key, value in unit.items())


class SerialExecutor:
    """Every unit in this process, one after another (the default)."""

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        pass

    def run(
        self,
        module: ModuleType,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list]]:
        with bar(total=total, initial=total - len(units), desc=module.NAME, unit="unit") as units_bar:
            for unit in units:
                units_bar.set_postfix_str(describe(unit), refresh=True)
                begin(unit)
                rows = module.run_unit(settings, **unit)
                units_bar.update()
                yield unit, rows


def import_distributed(option: str) -> ModuleType:
    """``dask.distributed``, or one line saying how to install it."""
    try:
        return importlib.import_module("distributed")
    except ImportError:
        raise InputError(f"{option} needs Dask (dask.distributed), which is not installed: {INSTALL_HINT}.") from None


class DaskExecutor:
    """Units as tasks on a Dask cluster: a local one of ``workers`` processes, or the one whose
    scheduler is at ``scheduler``. Entering checks that the scheduler answers; the local
    cluster is started, and the client connected, when the first unit is due; ``close``
    stops the local cluster (an existing one is left running)."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, threads_per_worker: int | None = None):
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
        self.cluster = None
        self.client = None

    def __enter__(self) -> DaskExecutor:
        if self.scheduler is not None:  # a wrong address is told before any work
            self.check_scheduler()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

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
            with dask.config.set(WORKER_CONFIG):  # the nannies pass their config to the workers they start
                self.cluster = self.distributed.LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    silence_logs=logging.ERROR,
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
        module: ModuleType,
        settings: dict,
        units: list[dict],
        total: int,
        begin: Callable[[dict], None] = lambda unit: None,
    ) -> Iterator[tuple[dict, list]]:
        if not units:
            return
        client = self.connect()
        from dask.base import tokenize

        futures = {}
        for unit in units:  # plain arguments only: names, settings, one unit (a few hundred bytes)
            key = f"{module.NAME}-{tokenize(module.__name__, settings, unit, self.blas_threads, __version__)}"
            future = client.submit(
                run_unit_task, module.__name__, settings, unit, self.blas_threads, __version__, key=key
            )
            futures[future] = unit
        labels = {future.key: describe(unit) for future, unit in futures.items()}
        of_key = {future.key: unit for future, unit in futures.items()}
        begun: set[str] = set()
        running: dict[str, str] = {}  # key -> worker address, as workers announce what they start

        def started(event: tuple[float, dict]) -> None:
            message = event[1]
            if isinstance(message, dict) and message.get("key") in labels:
                running[message["key"]] = message.get("worker", "?")

        client.subscribe_topic(TOPIC, started)
        finished = self.distributed.as_completed(list(futures), loop=client.loop)
        left = len(futures)
        checked_at = 0.0
        try:
            with bar(total=total, initial=total - len(units), desc=module.NAME, unit="unit") as units_bar:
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
                        rows = future.result()  # a unit's error is raised here, as in a serial run
                        running.pop(future.key, None)
                        left -= 1
                        units_bar.set_postfix_str(status(running, labels), refresh=False)
                        units_bar.update()
                        yield futures[future], rows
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


def run_unit_task(module_name: str, settings: dict, unit: dict, blas_threads: int | None, version: str) -> list[dict]:
    """One unit on a Dask worker: the rows ``run_unit`` returns, as plain Python values.

    Everything it needs is computed here (task, images, design matrix); only names, numbers
    and the rows travel."""
    if version != __version__:
        raise RuntimeError(
            f"this Dask worker has natural-control {__version__} but the client has {version}; "
            "install the same version everywhere."
        )
    announce()

    module = importlib.import_module(module_name)
    with blas_limit(blas_threads), shown(False), forced():  # the client checked the unit's memory and disk
        return [plain(row) for row in module.run_unit(settings, **unit)]


def announce() -> None:
    """Tell the client which worker starts which task (an event; nothing waits for it)."""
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
    workers: int | None = None, scheduler: str | None = None, threads_per_worker: int | None = None
) -> SerialExecutor | DaskExecutor:
    """The executor asked for: serial without ``workers`` or ``scheduler`` (nothing starts until the
    first unit is due)."""
    if workers is None and scheduler is None:
        if threads_per_worker is not None:
            raise InputError("--threads-per-worker needs --workers N or --scheduler ADDRESS.")
        return SerialExecutor()
    return DaskExecutor(workers=workers, scheduler=scheduler, threads_per_worker=threads_per_worker)


__all__ = ["SerialExecutor", "DaskExecutor", "make_executor", "run_unit_task"]
