"""Sweeps on Dask, with real processes on localhost: one `dask scheduler` and two
`dask worker` processes started here on free ports and stopped at the end.

Outputs are compared byte for byte (CSV, PNG) with a serial run's; manifests are compared
without their one timing field, ``seconds``. Floating-point results depend on the number of
BLAS threads, so the serial reference runs with one, as every worker does."""

import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed  # the test extra installs it: CI runs these tests
import pytest
from threadpoolctl import threadpool_limits

from natural_control.cli import build_parser, executor_from_args, main
from natural_control.experiments import capacity, get_experiment
from natural_control.experiments.executors import BLAS_VARIABLES, status
from natural_control.experiments.runner import read_checkpoint, resolve_settings, run_experiment

DASK = str(Path(sys.executable).with_name("dask"))
ENV = {**os.environ, **dict.fromkeys(BLAS_VARIABLES, "1")}
QUICK = {  # reduced sweeps; the biggest unit first, so that units finish out of order on two workers
    "capacity": {"representations": "whitened,sparse-x4", "radius": "7,1,2,3"},
    "all-initial-states": {"radius": "5", "horizon": "30"},
}
SLOW = {"representations": "sparse-x4", "radius": "11,10,9,8,7,6", "solver": "direct"}  # ~1 s a unit
SLOW_UNITS = 6


def options(overrides: dict) -> list[str]:
    return [part for key, value in overrides.items() for part in (f"--{key}", value)]


def outputs(folder: Path) -> dict:
    """Every output file: bytes, or for a manifest its JSON without the timing."""
    found = {}
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        if path.suffix == ".json":
            found[path.name] = {k: v for k, v in json.loads(path.read_text()).items() if k != "seconds"}
        else:
            found[path.name] = path.read_bytes()
    return found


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
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=ENV, start_new_session=True)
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
        self.client.close()
        for process in reversed(self.processes):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in self.processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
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
    for name, overrides in QUICK.items():
        out = tmp_path / name
        assert (
            main(["run", name, "--out", str(out), "--scheduler", cluster.address, "--no-progress", *options(overrides)])
            == 0
        )
        assert outputs(out) == reference[name]
        assert not (out / f".{name}.checkpoint.jsonl").exists()
    units = sum(
        len(get_experiment(name).units(resolve_settings(get_experiment(name), "quick", overrides)))
        for name, overrides in QUICK.items()
    )
    assert len(sizes) == units and max(sizes) < 4096  # one task a unit; no design matrix goes through the scheduler


def test_workers_2_outputs_are_byte_identical(reference, tmp_path):
    executor = executor_from_args(build_parser().parse_args(["run", "capacity", "--out", "x", "--workers", "2"]))
    assert (executor.workers, executor.blas_threads) == (2, 1)
    with executor:  # one local cluster for both sweeps, as reproduce does
        for name, overrides in QUICK.items():
            out = tmp_path / name
            run_experiment(get_experiment(name), out, "quick", overrides, progress=False, executor=executor)
            assert outputs(out) == reference[name]
        assert len(executor.client.scheduler_info()["workers"]) == 2
        # glibc's own memory trimming and no statistical profiler (WORKER_CONFIG says why)
        seen = executor.client.run(
            lambda: (
                __import__("os").environ.get("MALLOC_TRIM_THRESHOLD_"),
                __import__("dask").config.get("distributed.worker.profile.enabled"),
            )
        )
        assert set(seen.values()) == {(None, False)}
    assert executor.cluster is None  # stopped on leaving


def test_a_worker_killed_mid_run_changes_nothing(cluster, reference, tmp_path):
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
    assert run.wait(timeout=120) == 0, log.read_text()
    assert outputs(out) == reference["slow"]
    assert gone not in cluster.client.scheduler_info()["workers"]
    progress = log.read_text()
    assert f"{SLOW_UNITS}/{SLOW_UNITS}" in progress and "running: 127.0.0.1:" in progress  # who runs what


@pytest.mark.parametrize("rerun", ["serial", "scheduler"])
def test_ctrl_c_leaves_a_valid_checkpoint_and_a_rerun_resumes(cluster, reference, tmp_path, monkeypatch, rerun):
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
    assert "interrupted; rerun the same command to continue" in log.read_text()
    for line in checkpoint.read_text().splitlines():
        json.loads(line)  # every line whole
    done = read_checkpoint(checkpoint, resolve_settings(capacity, "quick", SLOW))
    assert 1 <= len(done) < SLOW_UNITS and not (out / "capacity.csv").exists()

    computed = []
    if rerun == "serial":
        original = capacity.run_unit
        monkeypatch.setattr(
            capacity, "run_unit", lambda settings, **unit: (computed.append(unit), original(settings, **unit))[1]
        )
        with threadpool_limits(limits=1):
            assert main(["run", "capacity", "--out", str(out), "--no-progress", *options(SLOW)]) == 0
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
        (["--threads-per-worker", "2"], "--threads-per-worker needs --workers N or --scheduler ADDRESS"),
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
