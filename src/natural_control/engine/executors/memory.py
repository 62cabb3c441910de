"""Memory where a unit runs: its experiment's estimate (``needs``) against what its worker may still use,
and the largest unit's, by which a pool sizes itself.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from ...infra.errors import InputError
from ...infra.limits import Limit, memory_budget
from ...infra.resources import describe as budget_words
from ...infra.resources import human
from ..units import describe

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from ..contract import Experiment

MIN_WORKER_MEMORY = 1 << 28
"""Least memory limit a local cluster's worker is given (256 MiB): a started worker holds about
200 MB, and one over 95% of its limit is restarted by its nanny, again and again."""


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
    from ..catalog import estimate  # the catalog's imports are not for --help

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
