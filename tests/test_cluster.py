"""Sweeps on Dask: on real processes on localhost (one `dask scheduler` and two `dask worker`
processes started here on free ports and stopped at the end, and the local clusters of
``--workers``) where processes are the point, and on an in-process cluster elsewhere.

Outputs are compared byte for byte (CSV, PNG) with a serial run's; manifests are compared
without their one timing field, ``seconds``. Floating-point results depend on the number of
BLAS threads, so the serial reference runs with one, as every worker does."""

import json
import logging
import os
import pickle
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import distributed  # the test extra installs it: CI runs these tests
import pytest
from threadpoolctl import threadpool_limits

from natural_control import __version__
from natural_control.cli import build_parser, main
from natural_control.cli.options import executor_from_args
from natural_control.engine.catalog import estimate
from natural_control.engine.checkpoints import read_checkpoint
from natural_control.engine.executors import DaskExecutor, run_unit_task
from natural_control.engine.executors import cluster as cluster_module
from natural_control.engine.executors import memory as memory_module
from natural_control.engine.executors import task as task_module
from natural_control.engine.executors.base import status
from natural_control.engine.executors.cluster import blamed_unit_key, killed_message
from natural_control.engine.executors.memory import unit_memory
from natural_control.engine.registry import get_experiment
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments import capacity, horizon, tracking_cost
from natural_control.infra.errors import InputError
from natural_control.infra.limits import BLAS_VARIABLES, Limit
from natural_control.model.task import radius_for_states

from .runs import held_env, options, outputs, swap

DASK = str(Path(sys.executable).with_name("dask"))
ENV = {**os.environ, **dict.fromkeys(BLAS_VARIABLES, "1")}
QUICK = {  # reduced sweeps; the biggest unit first, so that units finish out of order on two workers
    "capacity": {"representations": "whitened,sparse-x4", "radius": "7,1,2,3"},
    "all-initial-states": {"radius": "3", "horizon": "20"},
    "horizon": {},
}
SLOW = {"representations": "sparse-x4", "radius": "11,10,9,8,7,6", "solver": "direct"}  # ~1 s a unit
SLOW_UNITS = 6
GB = 10**9


def serial(name: str, overrides: dict, folder: Path) -> dict:
    with threadpool_limits(limits=1):
        run_experiment(get_experiment(name), folder, "quick", overrides, progress=False)
    return outputs(folder)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Serial outputs of the quick sweeps and of the slow one."""
    folder = tmp_path_factory.mktemp("serial")
    found = {name: serial(name, overrides, folder / name) for name, overrides in QUICK.items()}
    found["slow"] = serial("capacity", SLOW, folder / "slow")
    return found


class Localhost:
    """A `dask scheduler` on a free port and `dask worker` processes (no nanny: a killed
    worker stays dead), all in their own process groups."""

    def __init__(self, folder: Path):
        self.folder, self.processes, self.workers = folder, [], []
        self.gate = folder / "held" / "open"  # open unless a test closes it: see ``held_env``
        self.env = held_env(ENV, self.gate.parent, self.gate)
        self.gate.touch()
        file = folder / "scheduler.json"
        self.spawn(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
            "scheduler",
        )
        deadline = time.monotonic() + 60
        while not file.exists() or not file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        self.address = json.loads(file.read_text())["address"]
        self.client = distributed.Client(self.address, set_as_default=False, timeout=30)
        self.ensure(2)

    def spawn(self, command: list[str], name: str) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "w")
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        self.processes.append(process)
        return process

    def ensure(self, count: int) -> None:
        """Exactly ``count`` live workers."""
        self.workers = [worker for worker in self.workers if worker.poll() is None]
        while len(self.workers) < count:
            name = f"worker{len(self.processes)}"
            worker = self.spawn(
                [
                    DASK,
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                    "--name",
                    name,
                ],
                name,
            )
            worker.name = name
            self.workers.append(worker)
        deadline = time.monotonic() + 60
        while len(self.client.scheduler_info()["workers"]) != count:
            assert time.monotonic() < deadline, "the workers did not join"
            time.sleep(0.1)

    def address_of(self, process: subprocess.Popen) -> str:
        return next(a for a, w in self.client.scheduler_info()["workers"].items() if w["name"] == process.name)

    def stop(self) -> None:
        """Kill every process: they hold nothing to save, and a scheduler given SIGTERM waits for its workers."""
        self.client.close()
        for process in self.processes:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    localhost = Localhost(tmp_path_factory.mktemp("dask"))
    try:
        yield localhost
    finally:
        localhost.stop()


def client_process(cluster: Localhost, out: Path, log: Path) -> subprocess.Popen:
    """`natural-control run capacity` of the slow sweep on the cluster, as its own process."""
    command = [
        sys.executable,
        "-m",
        "natural_control.cli",
        "run",
        "capacity",
        "--out",
        str(out),
        "--scheduler",
        cluster.address,
        *options(SLOW),
    ]
    # SIGINT back to its default before exec: a test run started in the background inherits it
    # ignored, and Python then installs no KeyboardInterrupt handler, so Ctrl-C would do nothing.
    restore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)
    return subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=open(log, "w"), env=ENV, preexec_fn=restore_sigint
    )


def test_scheduler_outputs_are_byte_identical_and_only_names_and_numbers_travel(
    cluster, reference, tmp_path, monkeypatch
):
    cluster.ensure(2)
    sizes = []
    submit = distributed.Client.submit

    def recording(self, function, *args, **kwargs):
        sizes.append(len(pickle.dumps(args)))
        return submit(self, function, *args, **kwargs)

    monkeypatch.setattr(distributed.Client, "submit", recording)
    out, overrides = tmp_path / "capacity", QUICK["capacity"]
    assert (
        main(
            ["run", "capacity", "--out", str(out), "--scheduler", cluster.address, "--no-progress", *options(overrides)]
        )
        == 0
    )
    assert outputs(out) == reference["capacity"]
    assert not (out / ".capacity.checkpoint.jsonl").exists()
    units = len(capacity.units(resolve_settings(capacity.EXPERIMENT, "quick", overrides)))
    assert len(sizes) == units and max(sizes) < 4096  # one task a unit; no design matrix goes through the scheduler


def test_outputs_through_an_in_process_cluster_are_byte_identical(reference, tmp_path):
    """The sweeps the real processes above do not run, on two worker threads of this process."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0", silence_logs=logging.CRITICAL
    ) as local:
        with DaskExecutor(scheduler=local.scheduler_address) as executor:  # one client for both, as reproduce does
            for name in ("all-initial-states", "horizon"):
                out = tmp_path / name
                run_experiment(get_experiment(name), out, "quick", QUICK[name], progress=False, executor=executor)
                assert outputs(out) == reference[name]


def test_workers_2_outputs_are_byte_identical_and_each_worker_has_half_the_memory(reference, tmp_path, monkeypatch):
    monkeypatch.setattr(cluster_module, "memory_budget", lambda: Limit(4 * GB, "this machine's free memory"))
    executor = executor_from_args(build_parser().parse_args(["run", "capacity", "--out", "x", "--workers", "2"]))
    assert (executor.workers, executor.blas_threads, executor.force) == (2, 1, False)
    with executor:
        run_experiment(horizon.EXPERIMENT, tmp_path / "horizon", "quick", {}, progress=False, executor=executor)
        assert outputs(tmp_path / "horizon") == reference["horizon"]
        workers = executor.client.scheduler_info()["workers"].values()
        assert [worker["memory_limit"] for worker in workers] == [2 * GB, 2 * GB]  # not half the host's memory
        # glibc's own memory trimming and no statistical profiler (WORKER_CONFIG says why)
        seen = executor.client.run(
            lambda: (
                __import__("os").environ.get("MALLOC_TRIM_THRESHOLD_"),
                __import__("dask").config.get("distributed.worker.profile.enabled"),
                __import__("dask").config.get("distributed.worker.memory.pause"),  # the check refuses instead
            )
        )
        assert set(seen.values()) == {(None, False, False)}
    assert executor.cluster is None  # stopped on leaving


@pytest.fixture
def held(cluster):
    """The cluster's workers run the slow sweep's largest unit and hold the others until the test
    opens ``cluster.gate`` (opened after the test whatever happens)."""
    cluster.gate.unlink()
    try:
        yield cluster
    finally:
        cluster.gate.touch()


def test_a_worker_killed_mid_run_changes_nothing(held, reference, tmp_path):
    cluster = held
    cluster.ensure(2)
    out, log = tmp_path / "out", tmp_path / "client.log"
    run = client_process(cluster, out, log)
    deadline = time.monotonic() + 60
    busy = []
    while not busy:  # a worker that is running one of this run's units
        assert run.poll() is None and time.monotonic() < deadline, log.read_text()
        processing = cluster.client.processing()
        busy = [
            w
            for w in cluster.workers
            if any(str(k).startswith("capacity-") for k in processing.get(cluster.address_of(w), ()))
        ]
        time.sleep(0.02)
    victim = busy[0]
    gone = cluster.address_of(victim)
    os.kill(victim.pid, signal.SIGKILL)
    checkpoint = out / ".capacity.checkpoint.jsonl"
    assert run.poll() is None and len(checkpoint.read_text().splitlines()) - 1 < SLOW_UNITS  # mid-run
    cluster.gate.touch()
    assert run.wait(timeout=120) == 0, log.read_text()
    assert outputs(out) == reference["slow"]
    assert gone not in cluster.client.scheduler_info()["workers"]
    progress = log.read_text()
    assert f"{SLOW_UNITS}/{SLOW_UNITS}" in progress and "running: 127.0.0.1:" in progress  # who runs what


@pytest.mark.parametrize("rerun", ["serial", "scheduler"])
def test_ctrl_c_leaves_a_valid_checkpoint_and_a_rerun_resumes(held, reference, tmp_path, monkeypatch, rerun):
    cluster = held
    cluster.ensure(2)
    out, log = tmp_path / "out", tmp_path / "client.log"
    checkpoint = out / ".capacity.checkpoint.jsonl"
    run = client_process(cluster, out, log)
    deadline = time.monotonic() + 60
    while not checkpoint.exists() or '"rows"' not in checkpoint.read_text():  # one finished unit written
        assert run.poll() is None and time.monotonic() < deadline, log.read_text()
        time.sleep(0.01)
    running = [k for keys in cluster.client.processing().values() for k in keys if str(k).startswith("capacity-")]
    assert running, "the first unit reached the checkpoint only after every unit had finished"  # as units finish
    run.send_signal(signal.SIGINT)
    assert run.wait(timeout=30) == 130, log.read_text()
    cluster.gate.touch()  # only once the run has stopped may the held units end
    assert "interrupted; rerun the same command to continue" in log.read_text()
    for line in checkpoint.read_text().splitlines():
        json.loads(line)  # every line whole
    done = read_checkpoint(checkpoint, resolve_settings(capacity.EXPERIMENT, "quick", SLOW))
    assert 1 <= len(done) < SLOW_UNITS and not (out / "capacity.csv").exists()

    computed = []
    if rerun == "serial":
        original = capacity.run_unit
        swap(
            monkeypatch,
            capacity.EXPERIMENT,
            run_unit=lambda settings, **unit: (computed.append(unit), original(settings, **unit))[1],
        )
        with threadpool_limits(limits=1):
            assert (
                main(["run", "capacity", "--out", str(out), "--no-progress", "--processes", "1", *options(SLOW)]) == 0
            )
    else:
        submit = distributed.Client.submit
        monkeypatch.setattr(
            distributed.Client,
            "submit",
            lambda self, *args, **kwargs: (computed.append(args), submit(self, *args, **kwargs))[1],
        )
        assert (
            main(
                ["run", "capacity", "--out", str(out), "--scheduler", cluster.address, "--no-progress", *options(SLOW)]
            )
            == 0
        )
    assert len(computed) == SLOW_UNITS - len(done)  # finished units are not redone
    assert outputs(out) == reference["slow"]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_and_exit_2_within_10_seconds(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{free_port()}"
    started = time.monotonic()  # in this process, so a loaded machine's slow imports do not count
    assert main(["run", "capacity", "--out", str(tmp_path / "a"), "--scheduler", address]) == 2
    assert time.monotonic() - started < 10
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "cannot reach the Dask scheduler" in err
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "natural_control.cli",
            "reproduce",
            "--out",
            str(tmp_path / "b"),
            "--scheduler",
            address,
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
    )
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.splitlines()) == 1 and "cannot reach the Dask scheduler" in result.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()  # no work, no files


@pytest.mark.parametrize(
    "args,fragment",
    [
        (
            ["--processes", "1", "--threads-per-worker", "2"],
            "--threads-per-worker needs --processes N (N > 1), --workers N or --scheduler ADDRESS",
        ),
        (["--workers", "0"], "--workers must be at least 1"),
        (["--workers", "2", "--threads-per-worker", "0"], "--threads-per-worker must be at least 1"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not allowed with argument"),
        (["--workers", "two"], "invalid int value"),
    ],
)
def test_bad_cluster_options_are_one_line(tmp_path, capsys, args, fragment):
    for command in (["run", "horizon"], ["reproduce"]):
        assert main([*command, "--out", str(tmp_path), *args]) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and fragment in err


def test_without_dask_the_options_say_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    assert main(["run", "horizon", "--out", str(tmp_path), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "pip install 'natural-control[cluster]'" in err


def test_a_serial_run_does_not_import_dask(tmp_path):
    code = (
        "import sys; from natural_control.cli import main; "
        f"assert main(['run', 'horizon', '--out', {str(tmp_path)!r}, '--no-progress', '--horizon', '3']) == 0; "
        "assert 'distributed' not in sys.modules and 'dask' not in sys.modules, 'dask imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=ENV, timeout=120)


def test_progress_names_the_worker_of_each_running_unit():
    labels = {"k1": "representation=sparse-x4, states=75", "k2": "representation=whitened, states=27"}
    assert status({}, labels) == "0 running"
    assert status({"k1": "tcp://127.0.0.1:4001", "k2": "tcp://10.0.0.2:4002"}, labels) == (
        "2 running: 127.0.0.1:4001: representation=sparse-x4, states=75; "
        "10.0.0.2:4002: representation=whitened, states=27"
    )


def test_workers_alone_starts_one_worker_per_usable_cpu(monkeypatch, capsys):
    monkeypatch.setattr("natural_control.cli.options.cpu_budget", lambda: Limit(3, "the CPU affinity of this process"))
    for command in (["run", "capacity"], ["reproduce"]):
        parser = build_parser(command)
        assert parser.parse_args([*command, "--out", "x", "--workers"]).workers == 3
        assert parser.parse_args([*command, "--out", "x", "--workers", "2"]).workers == 2
        assert parser.parse_args([*command, "--out", "x"]).workers is None  # serial
        with pytest.raises(SystemExit):
            parser.parse_args([*command, "--help"])
        shown = " ".join(capsys.readouterr().out.split())
        assert "--workers [N]" in shown and "(affinity, cgroup quota: 3 here)" in shown
    forced = executor_from_args(build_parser().parse_args(["run", "capacity", "--out", "x", "--workers", "--force"]))
    assert (forced.workers, forced.force) == (3, True)


def test_workers_that_would_get_too_little_memory_are_refused_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_module, "memory_budget", lambda: Limit(GB, "this machine's free memory"))
    assert main(["run", "horizon", "--out", str(tmp_path / "out"), "--workers", "8"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "--workers 8 would give each worker 125 MB of memory, less than the " in err
    assert "(this machine has 1 GB free); use fewer workers." in err and not (tmp_path / "out").exists()


def test_a_units_memory_is_the_estimate_of_a_run_of_that_unit_alone():
    settings = resolve_settings(
        capacity.EXPERIMENT, "quick", {"representations": "whitened,sparse-x4", "radius": "7,1"}
    )
    found = {}
    for unit in capacity.units(settings):
        alone = {"representations": unit["representation"], "radius": str(radius_for_states(unit["states"]))}
        found[unit["states"], unit["representation"]] = unit_memory(capacity.EXPERIMENT, settings, unit)
        only = resolve_settings(capacity.EXPERIMENT, "quick", alone)
        assert found[unit["states"], unit["representation"]] == estimate(capacity.EXPERIMENT, only).memory
    assert found[27, "sparse-x4"] < found[675, "sparse-x4"]
    # settings that no one list narrows (one group of state counts per representation): each unit its own too
    whole = resolve_settings(tracking_cost.EXPERIMENT, "quick")
    memory = [unit_memory(tracking_cost.EXPERIMENT, whole, unit) for unit in tracking_cost.units(whole)]
    assert len(set(memory)) == len(memory) and max(memory) == estimate(tracking_cost.EXPERIMENT, whole).memory


def test_a_unit_over_the_memory_it_may_use_is_refused_before_it_starts_unless_forced(monkeypatch):
    monkeypatch.setattr(memory_module, "memory_budget", lambda: Limit(10**5, "this machine's free memory"))
    settings = resolve_settings(horizon.EXPERIMENT, "quick")
    unit = horizon.units(settings)[0]
    started = []
    monkeypatch.setattr(task_module, "announce", lambda announced: started.append(announced))
    with pytest.raises(InputError) as error:
        run_unit_task(horizon.__name__, settings, unit, 1, __version__)
    assert str(error.value).startswith(
        f"this process may use 100 KB (this machine has 100 KB free), but unit p={unit['p']} of horizon needs about "
    )
    assert not started  # refused before the client heard it started (no 'stopped during unit' warning on a rerun)
    assert run_unit_task(horizon.__name__, settings, unit, 1, __version__, force=True) and started


def test_a_worker_refuses_a_unit_over_its_memory_limit_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cluster_module, "memory_budget", lambda: Limit(8 * 10**8, "this machine's free memory"))
    big = {"representations": "sparse-x64", "radius": "20", "solver": "direct"}  # its Gram product and factor: 1.2 GB
    started = time.monotonic()
    assert main(["run", "capacity", "--out", str(tmp_path), "--workers", "1", "--no-progress", *options(big)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert "natural-control: error: worker tcp://127.0.0.1:" in err
    assert "may use " in err and "(its --memory-limit of 800 MB, less the " in err
    needs = re.search(
        r"but unit representation=sparse-x64, image=builtin, states=5043 of capacity needs about ([\d.]+ [MG]B)", err
    )
    may = re.search(r"may use ([\d.]+ [MG]B)", err)
    size = lambda text: float(text.split()[0]) * (1e9 if text.endswith("GB") else 1e6)  # noqa: E731
    assert needs and may and size(needs[1]) > size(may[1]), err
    assert time.monotonic() - started < 120  # refused, not rerun


KILLER = """
import os
import signal

from natural_control.engine.contract import Experiment
from natural_control.experiments.shared.needs import no_estimate


def run_unit(settings, radius):
    os.kill(os.getpid(), signal.SIGKILL)  # what the OOM killer does


EXPERIMENT = Experiment(
    name="killer",
    module=__name__,
    paper="killer",
    title="killer",
    columns=["radius"],
    schema={},
    units=lambda settings: [{"radius": 42}],
    run_unit=run_unit,
    plot=lambda rows, settings: None,
    caption=lambda tables, settings: "",
    cost=lambda settings, unit: 1.0,
    needs=no_estimate,
)
"""
KILLER_RUN = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[1])  # the workers' processes start with this path
    import killer_unit
    from natural_control.cli import main
    from natural_control.experiments import MODULES
    sys.modules["natural_control.experiments.killer"] = killer_unit
    MODULES["killer"] = "killer"
    sys.exit(main(["run", "killer", "--out", sys.argv[2], "--workers", "1", "--no-progress"]))
    """
)


def test_a_unit_that_kills_its_worker_twice_stops_the_run_in_one_line(tmp_path):
    (tmp_path / "killer_unit.py").write_text(KILLER)
    run = subprocess.Popen(
        [sys.executable, "-c", KILLER_RUN, str(tmp_path), str(tmp_path / "out")],
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        start_new_session=True,
    )
    try:
        _, err = run.communicate(timeout=120)  # Dask's nanny restarts the worker once, then gives up
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
    assert run.returncode == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(
        "natural-control: error: unit radius=42 of killer killed its Dask worker twice (worker memory limit "
    )


def test_dask_logs_nothing_in_either_process_of_a_local_cluster_and_the_client_gets_its_level_back():
    """Dask's ``silence_logs`` quiets a log handler only while a worker runs: a worker restarted as
    the cluster closed wrote an INFO line beside the one line of the test above."""
    log = logging.getLogger("distributed")
    before = log.level
    with DaskExecutor(workers=1) as executor:
        client = executor.connect()
        (worker_level,) = client.run(lambda: logging.getLogger("distributed.core").getEffectiveLevel()).values()
        assert (worker_level, logging.getLogger("distributed.core").getEffectiveLevel()) == (logging.CRITICAL,) * 2
    assert log.level == before


def test_the_unit_blamed_for_killed_workers_is_the_one_the_last_worker_ran():
    worker = SimpleNamespace(address="tcp://10.0.0.2:4002", executing={}, memory_limit=2 * GB)
    error = distributed.KilledWorker("queued", worker, 1)  # Dask names any task the dead worker held
    assert blamed_unit_key(error, {worker.address: "running"}, {"queued", "running"}) == "running"
    assert blamed_unit_key(error, {worker.address: "finished"}, {"queued"}) == "queued"
    worker.executing = {"executing": 3.0}  # its last heartbeat
    assert blamed_unit_key(error, {}, {"queued", "executing"}) == "executing"
    assert killed_message("capacity", {"representation": "whitened", "states": 27}, error) == (
        "unit representation=whitened, states=27 of capacity killed its Dask worker twice (worker memory limit 2 GB); "
        "if it was killed for memory, give each worker more (fewer --workers, a larger --memory-limit) or ask for less."
    )
    assert "killed its Dask worker 4 times (no worker memory limit)" in killed_message(
        "capacity", {}, distributed.KilledWorker("queued", SimpleNamespace(address="?", memory_limit=None), 3)
    )


def test_closing_a_local_cluster_first_waits_for_its_nanny_to_restart_a_killed_worker():
    """A worker process still starting as the cluster closes prints a traceback to our stderr."""
    with DaskExecutor(workers=1) as executor:
        client = executor.connect()
        (pid,) = client.run(os.getpid).values()
        os.kill(pid, signal.SIGKILL)
        deadline = time.monotonic() + 60
        while client.scheduler_info()["workers"]:  # until the scheduler has seen it die
            assert time.monotonic() < deadline
            time.sleep(0.01)
        seen = []

        def close():  # what the scheduler has when the executor closes its client
            seen.append(len(client.scheduler_info()["workers"]))
            del client.close  # the class's own again, for the actual close and for __del__
            client.close()

        client.close = close
    assert seen == [1]
