"""Tests never touch the user's cache folder: representation images go to one temporary cache,
which the run that made it removes at its end (its xdist workers and subprocesses inherit it)."""

import os
import shutil
import tempfile

import pytest

OWN_CACHE = None if "NATURAL_CONTROL_CACHE" in os.environ else tempfile.mkdtemp(prefix="natural-control-test-cache-")
if OWN_CACHE:
    os.environ["NATURAL_CONTROL_CACHE"] = OWN_CACHE
os.environ.setdefault("NATURAL_CONTROL_REUSE", "0")  # every run computes its units; tests/test_reuse.py reads them

SHARED = ("reproduced", "paper_image", "scorecard_run")
"""Session fixtures worth building once: under pytest-xdist their tests share one worker."""


def pytest_unconfigure(config):
    """The temporary cache goes with the run that made it: each run of the suite once left one
    behind, up to 0.7 GB each."""
    if OWN_CACHE:
        shutil.rmtree(OWN_CACHE, ignore_errors=True)


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per CPU this process may use (affinity, cgroup quota), as the package counts them."""
    from natural_control.infra.limits import cpu_budget

    return cpu_budget().amount


def pytest_configure(config):
    """Under pytest-xdist, each worker gets its share of the CPUs as BLAS threads, not all of them."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        import numpy  # noqa: F401  (threadpoolctl limits the libraries already loaded)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_limits

        from natural_control.infra.limits import cpu_budget

        config._blas_limit = threadpool_limits(max(1, cpu_budget().amount // workers))


def pytest_collection_modifyitems(config, items):
    """Long tests first, so that under pytest-xdist one worker runs each while the others run the
    rest, instead of a long test starting late and running alone; the tests of a shared session
    fixture as one group on one worker."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)  # stable: the rest keep their order
    for item in items:
        shared = [name for name in SHARED if name in getattr(item, "fixturenames", ())]
        if shared:
            item.add_marker(pytest.mark.xdist_group(shared[0]))


SMALL = {  # quick settings trimmed where no exact claim depends on them, so the suite stays in minutes
    "iterations": {"radius": [1, 2], "representations": ["whitened", "sparse-x4"]},
    "capacity": {"radius": [4, 5], "representations": ["whitened"]},
    "table1-images": {
        "representations": ["whitened"],
        "states": [[243, 363]],
        "images": ["builtin", "dead-leaves:800:1"],
    },
    "tracking-cost": {"representations": ["whitened"], "states": [[27, 75]]},
    "all-initial-states": {"radius": 2},
    "partial-training": {"images": ["builtin", "dead-leaves:800:1"]},  # Figure 9 on the figure's image and a trial
    "paper-solver": {"representations": ["whitened"], "states": [[243]], "partial_radius": 4, "partial_horizon": 30},
    "mechanism": {"radius": [5], "representations": ["whitened", "omp-x4"]},  # two findings; test_mechanism: all
    "generalisation": {"radius": 2, "horizon": 20, "representations": ["sparse-x4"], "fractions": [0.78, 1.0]},
    "deep-baseline": {"states": [27], "dqn_steps": 2000, "learning_starts": 200, "seeds": [0, 1]},  # deep extra only
}


@pytest.fixture(scope="session")
def paper_image():
    """``dead-leaves:2844``, the paper-scale source, drawn once per test run (five seconds a draw)."""
    from natural_control.images import load_source

    return load_source("dead-leaves:2844")


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """The output folder of one ``reproduce --scale quick`` with the sweeps of ``SMALL`` trimmed
    (every exact claim, partial-training and the R=42 sweep at quick scale)."""
    from natural_control.cli import main
    from natural_control.engine.registry import EXPERIMENTS

    out = tmp_path_factory.mktemp("reproduce-quick")
    with pytest.MonkeyPatch.context() as patch:
        for name, trimmed in SMALL.items():
            patch.setitem(EXPERIMENTS[name].settings, "quick", {**EXPERIMENTS[name].settings["quick"], **trimmed})
        assert main(["reproduce", "--scale", "quick", "--out", str(out), "--no-progress"]) == 0
    return out
