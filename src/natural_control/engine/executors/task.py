"""What runs on a worker: one unit from plain arguments (``run_unit_task``), its memory checked first,
its start announced and its warnings sent back for the client to issue again; and a pool worker's
setup, by which Ctrl-C, SIGTERM and its parent's death stop it, quietly even when SIGTERM lands
in a finaliser.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys
import threading
import time
import warnings
from contextlib import nullcontext

from ... import __version__
from ...infra.progress import progress_shown
from ...infra.resources import without_refusals
from ...reporting.results import plain
from .memory import check_worker_memory

TOPIC = "natural-control-unit-started"
"""Dask event topic on which a worker announces the unit it starts (for the progress bar)."""

_started = None
"""In a pool worker: the queue on which it announces each unit it starts (``start_worker``)."""


def start_worker(started, parent: int) -> None:
    """Set up a pool worker: its announcement queue; Ctrl-C left to the parent, which stops its
    workers by SIGTERM, raised as ``SystemExit`` so that the unit's temporary files are removed;
    and a watch that stops this worker when its parent ``parent`` dies.
    """
    global _started
    _started = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, stop_worker)
    sys.unraisablehook = stop_unraisable
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()


def stop_worker(signum: int, frame) -> None:
    """A pool worker's SIGTERM handler: ``SystemExit`` (``STOPPED``), so that the unit unwinds and
    removes its temporary files.
    """
    raise SystemExit(STOPPED)


STOPPED = 128 + signal.SIGTERM
"""A stopped pool worker's exit status, as the shell gives one that SIGTERM ended."""


def stop_unraisable(unraisable) -> None:
    """A pool worker's ``sys.unraisablehook``. A SIGTERM whose ``SystemExit`` landed in a finaliser
    (a ``__del__`` the garbage collector ran), where Python would print "Exception ignored" and go
    on, is raised again a millisecond later by SIGALRM, out of the finaliser, where the unit can
    unwind (without timers, as on Windows, the worker ends at once); anything else is reported as
    Python reports it.
    """
    error = unraisable.exc_value
    if not (isinstance(error, SystemExit) and error.code == STOPPED):
        sys.__unraisablehook__(unraisable)
    elif hasattr(signal, "setitimer"):
        signal.signal(signal.SIGALRM, stop_worker)
        signal.setitimer(signal.ITIMER_REAL, 1e-3)
    else:
        os._exit(STOPPED)


def pool_task(*arguments) -> dict:
    """``run_unit_task`` on a pool worker, which ends the process once a SIGTERM has unwound
    the unit (its temporary files removed): the pool would otherwise send the ``SystemExit``
    back as the unit's error and wait for the next unit.
    """
    try:
        return run_unit_task(*arguments)
    except SystemExit:
        os._exit(1)


def watch_parent(parent: int) -> None:
    """SIGTERM to this process's main thread once its parent is gone (it is then adopted by
    another). Sent to that thread, and blocked in this one, so that it interrupts the main
    thread's wait for a unit: a signal taken by this thread would leave that wait blocked.
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    while os.getppid() == parent:
        time.sleep(1.0)
    signal.pthread_kill(threading.main_thread().ident, signal.SIGTERM)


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
    with (
        blas_limit(blas_threads),
        progress_shown(False),
        without_refusals(),
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")  # the client's filters decide
        started = time.perf_counter()
        try:
            rows = [
                plain(row) for row in experiment.run_unit(settings, **unit)
            ]  # memory checked above, disk by the client
        except Exception as error:  # the warnings travel with the error (``result_of``)
            error.unit_warnings = caught_warnings(caught)
            raise
        seconds = time.perf_counter() - started
    return {
        "rows": rows,
        "warnings": caught_warnings(caught),
        "seconds": seconds,
    }


def caught_warnings(caught: list[warnings.WarningMessage]) -> list[tuple[type[Warning], str]]:
    """The warnings caught on a worker as ``(category, message)``, for the client to re-issue."""
    return [(warning.category, str(warning.message)) for warning in caught]


def reissue(given: list[tuple[type[Warning], str]]) -> None:
    """Issue here the warnings ``(category, message)`` a unit gave on a worker."""
    for category, message in given:
        warnings.warn(message, category, stacklevel=3)


def result_of(future) -> dict:
    """A ``run_unit_task`` future's result; if the unit failed, its warnings are issued here before
    its error is raised, as in a serial run.
    """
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
    nothing waits for it).
    """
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
