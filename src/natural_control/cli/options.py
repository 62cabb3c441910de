"""The options several sub-commands share: ``--force``, and where the units run (``--processes``,
``--workers``, ``--scheduler``, ``--threads-per-worker``) with the executor they ask for.
"""

from __future__ import annotations

import argparse

from ..infra.limits import cpu_budget


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """``--force``: run even where the estimate says memory or disk will not suffice."""
    parser.add_argument(
        "--force", action="store_true", help="try even if the memory or disk estimate exceeds what is free"
    )


def add_cluster_options(parser: argparse.ArgumentParser) -> None:
    """``--processes``, ``--workers``, ``--scheduler`` and ``--threads-per-worker`` on a sub-command."""
    from ..engine.executors.cluster import INSTALL_HINT
    from ..engine.executors.pool import POOL_MIN_SECONDS

    group = parser.add_argument_group(
        "parallel",
        "where the units run; default: as many at once on local worker processes as the CPUs this process may use "
        f"(affinity, cgroup quota: {cpu_budget().amount} here) and its memory allow, or in this process for a run "
        f"expected to take under {POOL_MIN_SECONDS:.0f} s",
    )
    where = group.add_mutually_exclusive_group()
    where.add_argument(
        "--processes",
        type=int,
        metavar="N",
        help="at most N units at once on local worker processes; 1: one after another in this process",
    )
    where.add_argument(
        "--workers",
        type=int,
        nargs="?",
        const=cpu_budget().amount,
        metavar="N",
        help=f"start a local Dask cluster ({INSTALL_HINT}) of N worker processes, each with 1/N of the memory this "
        "process may use; --workers alone: one per CPU this process may run on (%(const)s here)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"use the running Dask cluster ({INSTALL_HINT}) whose scheduler is at ADDRESS (e.g. tcp://host:8786)",
    )
    group.add_argument(
        "--threads-per-worker",
        type=int,
        metavar="T",
        help="BLAS threads per worker (default: the CPUs shared among local workers, 1 with --workers; "
        "the worker's own with --scheduler)",
    )


def executor_from_args(args: argparse.Namespace):
    """The executor the parallel options ask for."""
    from ..engine.executors import make_executor

    return make_executor(
        getattr(args, "workers", None),
        getattr(args, "scheduler", None),
        getattr(args, "threads_per_worker", None),
        force=getattr(args, "force", False),
        processes=getattr(args, "processes", None),
    )
