"""Units on local worker processes, the command line's default: outputs, progress, Ctrl-C, a
killed worker, a dead parent, memory, warnings, and the cache entry two workers need at once.

Outputs are compared byte for byte (CSV, PNG) with a serial run on one BLAS thread, as each of
two workers on two CPUs has; manifests without their one timing field, ``seconds``."""

import collections
import dataclasses
import io
import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from natural_control.cli import main
from natural_control.engine import catalog
from natural_control.engine.checkpoints import read_checkpoint
from natural_control.engine.executors import PoolExecutor, SerialExecutor, make_executor
from natural_control.engine.executors import base as base_module
from natural_control.engine.executors import memory as executor_memory
from natural_control.engine.executors import pool as pool_module
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.engine.units import describe
from natural_control.experiments import capacity
from natural_control.infra.cache import Cache
from natural_control.infra.errors import InputError
from natural_control.infra.limits import BLAS_VARIABLES, Limit
from natural_control.infra.progress import progress_shown

from .runs import held_env, options, outputs, swap

ENV = {**os.environ, **dict.fromkeys(BLAS_VARIABLES, "1")}
QUICK = {"representations": "whitened,sparse-x4", "radius": "1,2,3,7"}  # the largest unit starts first
SLOW = {"representations": "sparse-x4", "radius": "6,7,8,9,10,11", "solver": "direct"}  # ~1 s a unit
SLOW_UNITS = 6
GB = 10**9


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Serial outputs on one BLAS thread of the quick sweep and of the slow one."""
    folder = tmp_path_factory.mktemp("serial")
    with threadpool_limits(limits=1):
        for name, overrides in (("quick", QUICK), ("slow", SLOW)):
            run_experiment(capacity.EXPERIMENT, folder / name, "quick", overrides, progress=False)
    return {name: outputs(folder / name) for name in ("quick", "slow")}


def test_two_processes_write_the_one_thread_serial_bytes(reference, tmp_path):
    assert main(["run", "capacity", "--out", str(tmp_path), "--processes", "2", "--no-progress", *options(QUICK)]) == 0
    assert outputs(tmp_path) == reference["quick"]


def test_the_default_runs_as_many_processes_as_cpus_and_memory_allow_where_the_run_is_long_enough(monkeypatch):
    images = [f"dead-leaves:300:{seed}" for seed in range(1, 5)]
    settings = resolve_settings(
        capacity.EXPERIMENT, "quick", {"representations": ["sparse-x4"], "radius": [3], "images": images}
    )
    units = capacity.units(settings)  # four equal units
    monkeypatch.setattr(pool_module, "cpu_budget", lambda: Limit(8, "the CPU affinity of this process"))
    monkeypatch.setattr(pool_module, "memory_budget", lambda: Limit(100 * GB, "the free memory of this machine"))
    pool = make_executor()
    assert isinstance(pool, PoolExecutor)
    expected = catalog.expected_seconds(capacity.EXPERIMENT, settings, units)
    assert expected < pool_module.POOL_MIN_SECONDS  # a small run: starting workers would cost more
    assert pool.size(capacity.EXPERIMENT, settings, units) == 1
    assert PoolExecutor(processes=8).size(capacity.EXPERIMENT, settings, units) == 4  # asked for: one per unit
    monkeypatch.setattr(pool_module, "POOL_MIN_SECONDS", expected / 2)
    assert pool.size(capacity.EXPERIMENT, settings, units) == 4
    each = executor_memory.largest_request(capacity.EXPERIMENT, settings) + executor_memory.MIN_WORKER_MEMORY
    monkeypatch.setattr(pool_module, "memory_budget", lambda: Limit(3 * each, "the free memory of this machine"))
    assert pool.size(capacity.EXPERIMENT, settings, units) == 3
    monkeypatch.setattr(pool_module, "cpu_budget", lambda: Limit(1, "the CPU affinity of this process"))
    assert pool.size(capacity.EXPERIMENT, settings, units) == 1  # serially, in this process


def test_no_more_run_at_once_than_keeps_the_largest_unit_within_an_equal_share_of_the_work(monkeypatch):
    monkeypatch.setattr(pool_module, "cpu_budget", lambda: Limit(8, "the CPU affinity of this process"))
    monkeypatch.setattr(pool_module, "memory_budget", lambda: Limit(100 * GB, "the free memory of this machine"))
    monkeypatch.setattr(pool_module, "POOL_MIN_SECONDS", 0.0)
    settings = resolve_settings(capacity.EXPERIMENT, "quick", {"representations": ["sparse-x4"], "radius": [5, 6, 7]})
    units = [*capacity.units(settings), capacity.units(settings)[1]]  # 363, 507, 675 and 507 states again
    assert make_executor().size(capacity.EXPERIMENT, settings, units) == 3  # 2052 states / 675 = 3.04
    assert make_executor().size(capacity.EXPERIMENT, settings, units[1:3]) == 1  # 675 of 1182: one unit is most of it
    assert PoolExecutor(processes=4).size(capacity.EXPERIMENT, settings, units) == 4  # asked for


def test_processes_the_memory_cannot_hold_are_refused_before_any_work(tmp_path, capsys, monkeypatch):
    settings = resolve_settings(capacity.EXPERIMENT, "quick", {})
    each = executor_memory.largest_request(capacity.EXPERIMENT, settings) + executor_memory.MIN_WORKER_MEMORY
    monkeypatch.setattr(pool_module, "memory_budget", lambda: Limit(3 * each, "the free memory of this machine"))
    out = tmp_path / "out"
    assert main(["run", "capacity", "--out", str(out), "--processes", "4"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("natural-control: error: --processes 4 would need about ") and "--processes 3" in err
    assert len(err.splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_a_pool_refusal_comes_from_the_checks_that_resolved_the_settings_not_from_validating_again(
    tmp_path, capsys, monkeypatch
):
    settings = resolve_settings(capacity.EXPERIMENT, "quick", {})
    each = executor_memory.largest_request(capacity.EXPERIMENT, settings) + executor_memory.MIN_WORKER_MEMORY
    monkeypatch.setattr(pool_module, "memory_budget", lambda: Limit(3 * each, "the free memory of this machine"))
    validated = collections.Counter()
    validate = capacity.EXPERIMENT.validate
    swap(
        monkeypatch, capacity.EXPERIMENT, validate=lambda settings: validated.update(["capacity"]) or validate(settings)
    )
    assert main(["run", "capacity", "--out", str(tmp_path / "out"), "--processes", "4"]) == 2
    assert "--processes 4 would need about " in capsys.readouterr().err  # refused by the same estimate
    assert validated == {"capacity": 1}  # paper scale: minutes each time (reproduce: test_reproduce_failures)


def test_the_units_that_took_longest_when_the_benchmark_ran_them_start_first(tmp_path, monkeypatch):
    settings = resolve_settings(capacity.EXPERIMENT, "quick", {"representations": ["sparse-x4"], "radius": [3, 4, 5]})
    units = capacity.units(settings)  # 147, 243 and 363 states: the most work last
    measured = tmp_path / "measured.json"
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(measured))
    took = [{**units[0], "seconds": 30.0}, {**units[1], "seconds": 10.0}, {**units[2], "seconds": 20.0}]
    for ran, order in ((took, [0, 2, 1]), (took[:2], [2, 1, 0])):  # one not measured: all by their work
        entry = {"paper": {"unit_seconds": json.loads(json.dumps(ran))}}  # as the benchmark stores them
        measured.write_text(json.dumps({"experiments": {"capacity": entry}}))
        assert catalog.longest_first(capacity.EXPERIMENT, settings, units) == order


def test_processes_1_runs_in_this_process():
    assert type(make_executor(processes=1)).__name__ == "SerialExecutor"
    with pytest.raises(InputError, match="--processes must be at least 1"):
        make_executor(processes=0)


def test_a_unit_running_past_three_times_its_estimate_says_so_on_its_progress_line(monkeypatch):
    """The serial bar changes only as units end, so a thread refreshes it while one runs; the unit
    (expected, as patched, in a hundredth of a second) waits for the note, not for a time, then ends."""
    shown = io.StringIO()
    monkeypatch.setattr(base_module, "bar", lambda **kwargs: tqdm(file=shown, **kwargs))
    monkeypatch.setattr(catalog, "expected_seconds", lambda experiment, settings, units=None: 0.01)

    def run_unit(settings: dict, **unit) -> list:
        deadline = time.monotonic() + 60
        while "past its estimate" not in shown.getvalue():
            assert time.monotonic() < deadline, shown.getvalue()
            time.sleep(0.05)
        return []

    experiment = dataclasses.replace(capacity.EXPERIMENT, run_unit=run_unit)
    settings = resolve_settings(experiment, "quick")
    units = experiment.units(settings)[:1]
    with progress_shown(True):
        assert [unit for unit, _, _ in SerialExecutor().run(experiment, settings, units, 1)] == units
    assert re.search(
        rf"unit {re.escape(describe(units[0]))} past its estimate \([\d.]+ s, expected 0.01 s\)", shown.getvalue()
    )
    assert not [thread for thread in threading.enumerate() if thread.name == "natural-control progress"]


def child_pids(pid: int) -> list[int]:
    return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1].startswith("Z")  # a zombie has stopped
    except FileNotFoundError:
        return True


def start(out: Path, log: Path, hold_largest: bool = False) -> subprocess.Popen:
    """The slow sweep on two worker processes, which finish its largest unit (once the test opens
    ``largest_gate(out)``, where ``hold_largest``) and then wait for the test to open ``gate(out)``:
    the run is still going, however loaded the machine, when the test stops it."""
    command = [sys.executable, "-m", "natural_control.cli", "run", "capacity", "--out", str(out), "--processes", "2"]
    command += options(SLOW)
    first = largest_gate(out) if hold_largest else None
    env = held_env(ENV, gate(out).parent, gate(out), first)  # the run and each worker it spawns
    return subprocess.Popen(command, stdout=log.open("w"), stderr=subprocess.STDOUT, env=env, preexec_fn=default_sigint)


def gate(out: Path) -> Path:
    """The file whose creation lets ``start``'s held units run."""
    return out.parent / "held" / "open"


def largest_gate(out: Path) -> Path:
    """The file whose creation lets ``start``'s largest unit run, where it holds that too."""
    return out.parent / "held" / "largest"


def default_sigint() -> None:
    """Ctrl-C as from a terminal: a pytest-xdist worker ignores SIGINT, and its children inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def pool_workers(run: subprocess.Popen, log: Path, count: int = 2) -> list[int]:
    """The pids of the run's ``count`` worker processes, once it has them all: a worker between its
    fork and its exec does not show ``spawn_main`` yet, so the test waits for that, not for a time."""
    deadline = time.monotonic() + 120
    while True:
        workers = []
        for pid in child_pids(run.pid):
            try:
                if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    workers.append(pid)
            except FileNotFoundError:  # a child that has just ended
                continue
        if len(workers) >= count:
            assert len(workers) == count, workers
            return workers
        assert run.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.01)


def wait_for_a_finished_unit(run: subprocess.Popen, checkpoint: Path, log: Path) -> None:
    deadline = time.monotonic() + 120
    while not checkpoint.exists() or '"rows"' not in checkpoint.read_text():
        assert run.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.01)


def test_ctrl_c_stops_the_workers_leaves_a_valid_checkpoint_and_a_rerun_resumes(reference, tmp_path, monkeypatch):
    out, log = tmp_path / "out", tmp_path / "run.log"
    checkpoint = out / ".capacity.checkpoint.jsonl"
    run = start(out, log, hold_largest=True)
    shown = re.compile(r"running: .*process (\d+): representation=sparse-x4, image=builtin, states=1587")
    deadline = time.monotonic() + 60
    while not shown.search(log.read_text()):  # who runs what, the largest unit first, shown while it is held
        assert run.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.01)
    largest_gate(out).touch()
    wait_for_a_finished_unit(run, checkpoint, log)
    workers = pool_workers(run, log)
    assert int(shown.search(log.read_text())[1]) in workers
    run.send_signal(signal.SIGINT)
    gate(out).touch()  # only once the signal is sent may the other units end
    assert run.wait(timeout=60) == 130, log.read_text()
    assert "interrupted; rerun the same command to continue" in log.read_text()
    assert all(gone(pid) for pid in workers)
    for line in checkpoint.read_text().splitlines():
        json.loads(line)  # every line whole
    done = read_checkpoint(checkpoint, resolve_settings(capacity.EXPERIMENT, "quick", SLOW))
    assert 1 <= len(done) < SLOW_UNITS and not (out / "capacity.csv").exists()
    computed = []
    original = capacity.run_unit
    swap(
        monkeypatch,
        capacity.EXPERIMENT,
        run_unit=lambda settings, **unit: (computed.append(unit), original(settings, **unit))[1],
    )
    with threadpool_limits(limits=1):
        assert main(["run", "capacity", "--out", str(out), "--no-progress", "--processes", "1", *options(SLOW)]) == 0
    assert len(computed) == SLOW_UNITS - len(done)  # finished units are not redone
    assert outputs(out) == reference["slow"]


def test_workers_stop_when_their_parent_is_killed(tmp_path):
    out, log = tmp_path / "out", tmp_path / "run.log"
    run = start(out, log)
    wait_for_a_finished_unit(run, out / ".capacity.checkpoint.jsonl", log)
    workers = pool_workers(run, log)
    run.kill()
    run.wait()
    gate(out).touch()
    deadline = time.monotonic() + 60
    while not all(gone(pid) for pid in workers):
        assert time.monotonic() < deadline, "a worker outlived its parent"
        time.sleep(0.1)


IDLE = textwrap.dedent(
    """
    import multiprocessing, os, signal, sys
    from natural_control.experiments import capacity
    from natural_control.engine.executors import PoolExecutor
    from natural_control.engine.runner import run_experiment
    pool = PoolExecutor(processes=2)
    overrides = {"representations": "sparse-x4", "radius": "1,2"}
    run_experiment(capacity.EXPERIMENT, sys.argv[1], "quick", overrides, progress=False, executor=pool)
    print(" ".join(str(process.pid) for process in multiprocessing.active_children()), flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_idle_workers_stop_when_their_parent_is_killed(tmp_path):
    log = tmp_path / "pids"
    with log.open("w") as out:  # a file, not a pipe: a worker that outlives its parent would hold a pipe open
        done = subprocess.run([sys.executable, "-c", IDLE, str(tmp_path)], stdout=out, env=ENV, timeout=120)
    assert done.returncode == -signal.SIGKILL
    workers = [int(pid) for pid in log.read_text().split()]
    assert len(workers) == 2
    deadline = time.monotonic() + 60
    while not all(gone(pid) for pid in workers):  # each waited for its next unit
        assert time.monotonic() < deadline, "an idle worker outlived its parent"
        time.sleep(0.1)


PLUGIN = """
import os
import re
import signal
import warnings

from matplotlib.figure import Figure

from natural_control.engine.contract import Experiment
from natural_control.experiments.shared.needs import no_estimate


def plot(rows, settings):
    return Figure()


def caption(tables, settings):
    return ""


def units(settings):
    return [{{"radius": 1}}, {{"radius": 2}}]


def run_unit(settings, radius):
    {body}


EXPERIMENT = Experiment(
    name="{name}",
    module=__name__,
    paper="{name}",
    title="{name}",
    columns=["radius"],
    schema={{}},
    units=units,
    run_unit=run_unit,
    plot=plot,
    caption=caption,
    cost=lambda settings, unit: unit["radius"],
    needs=no_estimate,
)
"""
RUN = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[1])  # the workers start with this path
    import {name}
    from natural_control.cli import main
    from natural_control.experiments import MODULES
    sys.modules["natural_control.experiments.{name}"] = {name}
    MODULES["{name}"] = "{name}"
    status = main(["run", "{name}", "--out", sys.argv[2], "--no-progress", "--processes", "2"])
    {after}
    sys.exit(status)
    """
)


def run_plugin(folder: Path, name: str, body: str, before: str = "", after: str = "") -> subprocess.CompletedProcess:
    """Run plug-in experiment ``name`` (whose units run ``body``) on two worker processes, with
    the code ``before`` and ``after`` the command line's ``main``."""
    (folder / f"{name}.py").write_text(PLUGIN.format(name=name, body=body))
    command = [sys.executable, "-c", before + RUN.format(name=name, after=after), str(folder), str(folder / "out")]
    return subprocess.run(command, capture_output=True, text=True, env=ENV, timeout=120)


def test_a_killed_worker_stops_the_run_in_one_line_naming_its_units(tmp_path):
    done = run_plugin(tmp_path, "killer", "os.kill(os.getpid(), signal.SIGKILL)  # what the OOM killer does")
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.splitlines()) == 1, done.stderr
    assert done.stderr.startswith(
        "natural-control: error: a worker process of killer died while it ran one of radius=1; radius=2 "
    )


SLOW_MANAGER = """
import time
from concurrent.futures import process
internals = process._ExecutorManagerThread.join_executor_internals
def slowly(thread):  # a manager thread on a loaded machine
    time.sleep(0.5)
    internals(thread)
process._ExecutorManagerThread.join_executor_internals = slowly
"""
LIVE_MANAGERS = (
    """print(sum(t.is_alive() and not w._closed for t, w in process._threads_wakeups.items()), file=sys.stderr)"""
)


def test_a_killed_worker_leaves_no_manager_thread_for_the_exit_hook_to_race(tmp_path):
    # a pool manager thread still closing its wakeup pipe when the interpreter exits races the
    # exit hook that writes to it: an EBADF traceback after the one line, at random under load
    done = run_plugin(tmp_path, "killer", "os.kill(os.getpid(), signal.SIGKILL)", SLOW_MANAGER, LIVE_MANAGERS)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines()[1:] == ["0"], done.stderr


def test_a_workers_warnings_reach_the_command_line_as_one_line_each(tmp_path):
    body = 'warnings.warn(f"unit {radius} of " + str(os.getpid()), UserWarning)\n    return [{"radius": radius}]'
    done = run_plugin(tmp_path, "warner", body)
    assert done.returncode == 0, done.stderr
    lines = sorted(line for line in done.stderr.splitlines() if "warning" in line)
    assert [line.split(" of ")[0] for line in lines] == [
        "natural-control: warning: unit 1",
        "natural-control: warning: unit 2",
    ]
    assert str(os.getpid()) not in done.stderr  # raised in the workers, told by the client


def test_a_failed_units_warnings_reach_the_command_line_before_its_error(tmp_path):
    body = (
        "from natural_control.infra.errors import InputError\n"
        '    warnings.warn(f"unit {radius} warned", UserWarning)\n'
        "    if radius == 2:\n"
        '        raise InputError("unit 2 failed.")\n'
        '    return [{"radius": radius}]'
    )
    done = run_plugin(tmp_path, "failer", body)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert "natural-control: warning: unit 2 warned" in lines
    assert lines[-1] == "natural-control: error: unit 2 failed."
    assert lines.index("natural-control: warning: unit 2 warned") < len(lines) - 1


def build_slowly(root: str, building, release, log: str, waiting=None) -> None:
    """Build a cache entry, waiting for ``release`` while it builds; ``waiting`` (an event) is set
    when this process finds the entry's lock held."""
    if waiting is not None:
        import filelock

        class Telling(filelock.FileLock):
            def acquire(self, *args, **kwargs):
                try:
                    return super().acquire(*args, **kwargs)
                except filelock.Timeout:
                    waiting.set()
                    raise

        filelock.FileLock = Telling  # exclusive_lock imports it when it locks

    def build(out: np.ndarray) -> None:
        with open(log, "a") as file:
            file.write("built\n")
        building.set()
        assert release.wait(60)
        out[:] = 7

    Cache(root).get_or_build({"what": "test"}, (3,), np.float64, build)


def test_processes_that_need_one_missing_entry_at_once_build_it_once(tmp_path):
    context = multiprocessing.get_context("spawn")
    building, release, waiting = context.Event(), context.Event(), context.Event()
    log = tmp_path / "log"
    first = context.Process(target=build_slowly, args=(str(tmp_path / "cache"), building, release, str(log)))
    first.start()
    assert building.wait(60)
    second = context.Process(target=build_slowly, args=(str(tmp_path / "cache"), building, release, str(log), waiting))
    second.start()
    deadline = time.monotonic() + 60
    while not (waiting.is_set() or log.read_text().count("built") > 1):  # where each would be
        assert time.monotonic() < deadline
        time.sleep(0.01)
    release.set()
    first.join(60)
    second.join(60)
    assert first.exitcode == second.exitcode == 0
    assert log.read_text() == "built\n"
    assert np.array_equal(Cache(tmp_path / "cache").get_or_build({"what": "test"}, (3,), np.float64, None), [7, 7, 7])


def test_the_workers_serve_every_run_until_the_executor_closes(reference, tmp_path):
    with PoolExecutor(processes=2) as pool:
        run_experiment(capacity.EXPERIMENT, tmp_path / "first", "quick", QUICK, progress=False, executor=pool)
        workers = set(multiprocessing.active_children())
        run_experiment(capacity.EXPERIMENT, tmp_path / "second", "quick", QUICK, progress=False, executor=pool)
        assert set(multiprocessing.active_children()) == workers and len(workers) >= 2
    assert not any(process.is_alive() for process in workers)
    assert outputs(tmp_path / "first") == outputs(tmp_path / "second") == reference["quick"]


def test_a_sigterm_that_lands_in_a_finaliser_still_stops_the_worker_quietly():
    """The SIGTERM by which a pool stops its workers raises SystemExit, which Python only prints
    ("Exception ignored") when it lands in a ``__del__``: it is sent again, so that the worker
    stops with SIGTERM's status and says nothing. The worker waits on nothing but that signal."""
    code = textwrap.dedent(
        """
        import os, signal, time
        from natural_control.engine.executors.task import start_worker

        start_worker(None, os.getppid())

        class Finalised:
            def __del__(self):
                signal.raise_signal(signal.SIGTERM)
                sum(range(1000))  # the handler runs here, inside __del__

        Finalised()
        while True:  # until the signal stops it: without the hook it never does, and the run times out
            time.sleep(1)
        """
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (128 + signal.SIGTERM, "", "")
