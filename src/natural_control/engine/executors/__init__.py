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

The executors by job: ``base`` (what every executor does, and the serial one), ``pool`` (local
worker processes), ``cluster`` (Dask), ``memory`` (each unit's estimate against what its worker
may use) and ``task`` (what runs on a worker, and how its warnings come back).
"""

from __future__ import annotations

from ...infra.errors import InputError
from .base import Executor, SerialExecutor
from .cluster import DaskExecutor
from .pool import PoolExecutor
from .task import run_unit_task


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
    from refusing units for memory.
    """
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
