"""A sweep of 8 equal units on a local Dask cluster: 1 worker against 2 workers, same run.

The sweep is `capacity` on eight dead-leaves images of the same size (seeds 1-8), one code
and one state count, with LSQR held to exactly MAXIT iterations (tol 0), so every unit does
the same work. The representation images are built into a fresh cache first, so neither
timed run builds them. Each cluster is started and its workers have imported the package
before the clock starts; the serial in-process run (one BLAS thread) is printed as well.
Target: 2 workers at least 1.7x faster than 1 worker on 2 cores.

Run: python benchmarks/bench_cluster.py
"""

import os
import sys
import tempfile
import time

UNITS = 8
OVERRIDES = {
    "representations": "sparse-x4",
    "images": ",".join(f"dead-leaves:600:{seed}" for seed in range(1, UNITS + 1)),
    "radius": "8",
    "solver": "lsqr",
    "tol": "0",
    "maxit": "1500",
}


def timed(executor, out: str) -> float:
    from natural_control.experiments import capacity
    from natural_control.experiments.runner import run_experiment

    started = time.perf_counter()
    run_experiment(capacity, out, "quick", OVERRIDES, progress=False, executor=executor)
    return time.perf_counter() - started


def on_cluster(workers: int, out: str) -> float:
    from natural_control.experiments.executors import DaskExecutor

    with DaskExecutor(workers=workers) as executor:
        client = executor.connect()
        client.run(lambda: __import__("natural_control.experiments.capacity"))  # warm workers, outside the clock
        return timed(executor, out)


def main() -> None:
    scratch = tempfile.mkdtemp(prefix="bench-cluster-")
    os.environ["NATURAL_CONTROL_CACHE"] = os.path.join(scratch, "cache")  # inherited by the workers
    from threadpoolctl import threadpool_limits

    from natural_control.experiments import capacity
    from natural_control.experiments.runner import resolve_settings
    from natural_control.representations import design_matrix
    from natural_control.task import n_states_for_radius

    settings = resolve_settings(capacity, "quick", OVERRIDES)
    started = time.perf_counter()
    for image in settings["images"]:  # build the representation images once, untimed
        design_matrix(
            image,
            "sparse-x4",
            n_states_for_radius(8),
            patch=settings["patch"],
            extraction=settings["extraction"],
            seed=settings["seed"],
        )
    print(f"cache of {UNITS} sparse-x4 codes built in {time.perf_counter() - started:.1f} s (not timed)")
    with threadpool_limits(limits=1):
        serial = timed(None, os.path.join(scratch, "serial"))
    one = on_cluster(1, os.path.join(scratch, "one"))
    two = on_cluster(2, os.path.join(scratch, "two"))
    same = all(
        open(os.path.join(scratch, d, "capacity.csv"), "rb").read()
        == open(os.path.join(scratch, "serial", "capacity.csv"), "rb").read()
        for d in ("one", "two")
    )
    print(
        f"{UNITS} equal units: serial {serial:.1f} s, 1 worker {one:.1f} s, 2 workers {two:.1f} s "
        f"(os.cpu_count() = {os.cpu_count()}, load average {os.getloadavg()[0]:.1f})"
    )
    print(
        f"speed-up 2 workers / 1 worker: {one / two:.2f}x (target >= 1.7x); 1 worker / serial: {serial / one:.2f}x; "
        f"outputs identical: {same}"
    )


if __name__ == "__main__":
    sys.exit(main())
