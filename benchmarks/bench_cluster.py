"""A sweep of 8 equal units: threads against processes, and a Dask cluster against a process pool.

The sweep is `capacity` on eight dead-leaves images of the same size (seeds 1-8), one code
and one state count (sparse-x16, 3675 states, on the structured operator `auto` picks: about
9 to 17 s a unit, within the paper-scale sweep's range of 1 s to 5 min), with LSQR held to exactly
MAXIT iterations (tol 0; checked), so every unit does the same work. Any representation images
the units need are cached first, so neither timed run builds them. Each cluster is started and
its workers have imported the package before the clock starts; the serial in-process run (one
BLAS thread) is printed as well. Target: 2 workers at least 1.7x faster than 1 worker on 2 cores.

Threads against processes (which the command line's default keeps): the same run serially in this
process on as many BLAS threads as it may use, against the default ``PoolExecutor`` (one worker
per CPU, one BLAS thread each), whose outputs must equal the one-thread serial run's.

Per unit: the mean seconds of a unit on a Dask worker (its task's compute span) against those of
the same unit in a plain process of the pool below (target: within 1.15x).

Baseline, same run: the same units on 1 and on 2 plain worker processes (a process pool, one
BLAS thread each, no scheduler). Their ratio is what this machine's two cores give to two
such units at once (memory bandwidth and shared caches included); the Dask speed-up is
printed against it.

Run: python benchmarks/bench_cluster.py
"""

import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from multiprocessing import get_context

UNITS = 8
OVERRIDES = {
    "representations": "sparse-x16",
    "images": ",".join(f"dead-leaves:1164:{seed}" for seed in range(1, UNITS + 1)),
    "radius": "17",
    "solver": "lsqr",
    "tol": "0",
    "maxit": "1000",
}


def timed(executor, out: str) -> float:
    from natural_control.engine.runner import run_experiment
    from natural_control.experiments import capacity

    started = time.perf_counter()
    run_experiment(capacity, out, "quick", OVERRIDES, progress=False, executor=executor)
    return time.perf_counter() - started


def on_cluster(workers: int, out: str) -> tuple[float, float, float]:
    """The whole run's seconds, those of its unit phase (first unit started to last ended) and
    the mean seconds of a unit's compute."""
    from distributed import get_task_stream

    from natural_control.engine.executors import DaskExecutor

    with DaskExecutor(workers=workers) as executor:
        client = executor.connect()
        client.run(lambda: __import__("natural_control.experiments.capacity"))  # warm workers, outside the clock
        with get_task_stream(client) as stream:
            seconds = timed(executor, out)
    spans = [(span["start"], span["stop"]) for task in stream.data for span in task["startstops"]]
    computes = [
        span["stop"] - span["start"]
        for task in stream.data
        for span in task["startstops"]
        if span["action"] == "compute"
    ]
    return seconds, max(stop for _, stop in spans) - min(start for start, _ in spans), sum(computes) / len(computes)


def plain_unit(settings: dict, unit: dict) -> float:
    """Seconds of one unit in this process, on one BLAS thread."""
    from threadpoolctl import threadpool_limits

    from natural_control.experiments import capacity

    with threadpool_limits(limits=1):
        started = time.perf_counter()
        capacity.run_unit(settings, **unit)
        return time.perf_counter() - started


def warm(_: int) -> None:
    """Import the package in a pool process; the pause makes each process take one."""
    __import__("natural_control.experiments.capacity")
    time.sleep(1.0)


def on_processes(workers: int, settings: dict) -> tuple[float, float]:
    """Seconds of the units on a pool of ``workers`` plain processes, and the mean seconds of a unit."""
    from natural_control.experiments import capacity

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        list(pool.map(warm, range(workers)))
        started = time.perf_counter()
        each = list(pool.map(partial(plain_unit, settings), capacity.units(settings)))
        return time.perf_counter() - started, sum(each) / len(each)


def main() -> None:
    scratch = tempfile.mkdtemp(prefix="bench-cluster-")
    os.environ["NATURAL_CONTROL_CACHE"] = os.path.join(scratch, "cache")  # inherited by the workers
    from threadpoolctl import threadpool_limits

    from natural_control.engine.executors import PoolExecutor
    from natural_control.engine.runner import resolve_settings
    from natural_control.experiments import capacity
    from natural_control.infra.limits import cpu_budget
    from natural_control.representations import design_operator

    settings = resolve_settings(capacity, "quick", OVERRIDES)
    started = time.perf_counter()
    for unit in capacity.units(settings):  # whatever the units' operators read from the cache, untimed
        design_operator(
            unit["image"],
            unit["representation"],
            unit["states"],
            patch=settings["patch"],
            extraction=settings["extraction"],
            seed=settings["seed"],
        )
    print(f"cache of {UNITS} images prepared in {time.perf_counter() - started:.1f} s (not timed)")
    with threadpool_limits(limits=1):
        serial = timed(None, os.path.join(scratch, "serial"))
    threads = timed(None, os.path.join(scratch, "threads"))
    processes = timed(PoolExecutor(), os.path.join(scratch, "processes"))
    one, one_units, on_worker = on_cluster(1, os.path.join(scratch, "one"))
    two, two_units, _ = on_cluster(2, os.path.join(scratch, "two"))
    (pool_one, in_process), (pool_two, _) = on_processes(1, settings), on_processes(2, settings)
    with open(os.path.join(scratch, "serial", "capacity.csv")) as rows:
        iterations = {line.split(",")[5] for line in list(rows)[1:]}
    assert iterations == {OVERRIDES["maxit"]}, f"units did unequal work: LSQR iterations {iterations}"
    same = all(
        open(os.path.join(scratch, d, "capacity.csv"), "rb").read()
        == open(os.path.join(scratch, "serial", "capacity.csv"), "rb").read()
        for d in ("one", "two", "processes")
    )
    print(
        f"{UNITS} equal units: serial {serial:.1f} s, 1 worker {one:.1f} s, 2 workers {two:.1f} s "
        f"(os.cpu_count() = {os.cpu_count()}, load average {os.getloadavg()[0]:.1f})"
    )
    print(
        f"speed-up 2 workers / 1 worker: {one / two:.2f}x (target >= 1.7x); 1 worker / serial: {serial / one:.2f}x; "
        f"outputs identical: {same}"
    )
    cpus = cpu_budget().amount
    print(
        f"threads against processes on {cpus} CPUs: serial on {cpus} BLAS threads {threads:.1f} s, the default pool "
        f"({cpus} processes, 1 thread each) {processes:.1f} s: processes {threads / processes:.2f}x faster"
    )
    print(
        f"per unit: {on_worker:.2f} s on a Dask worker, {in_process:.2f} s in a plain process: "
        f"{on_worker / in_process:.2f}x (target <= 1.15x)"
    )
    ceiling = pool_one / pool_two
    print(
        f"baseline, plain processes: 1 process {pool_one:.1f} s, 2 processes {pool_two:.1f} s: "
        f"{ceiling:.2f}x, what two cores give here; the whole Dask run gets {one / two / ceiling:.0%} of it"
    )
    print(
        f"unit phase on Dask (first unit started to last ended): 1 worker {one_units:.1f} s, 2 workers "
        f"{two_units:.1f} s: {one_units / two_units:.2f}x, {one_units / two_units / ceiling:.0%} of the baseline; "
        f"the rest of each run ({one - one_units:.1f} s, {two - two_units:.1f} s) is the client's validation and outputs"
    )


if __name__ == "__main__":
    sys.exit(main())
