"""Where things are written: only regular files are replaced, a full disk is one line, killed
runs leave nothing behind for long, and two runs into one folder do not collide."""

import errno
import fnmatch
import os
import signal
import socket
import stat
import subprocess
import sys
import time

import pytest

from natural_control.cli import main

VALUES = ["values", "--radius", "1", "--horizon", "2", "--p", "0"]
CLI = [sys.executable, "-m", "natural_control.cli"]


def one_line(capsys, fragment):
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err, err


def special_file(path, kind):
    """Make ``path`` a character device (like /dev/full), FIFO, socket or folder."""
    if kind == "device":
        if os.geteuid() != 0:
            pytest.skip("making a character device needs root")
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 7))
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "socket":
        with socket.socket(socket.AF_UNIX) as server:
            server.bind(str(path))
    else:
        path.mkdir()
    return os.lstat(path).st_mode


@pytest.mark.parametrize("kind", ["device", "fifo", "socket", "folder"])
@pytest.mark.parametrize("which", ["v.csv", "v.json"])
def test_values_replaces_only_regular_files(tmp_path, capsys, kind, which):
    mode = special_file(tmp_path / which, kind)
    assert main([*VALUES, "--out", str(tmp_path / "v.csv")]) == 2
    one_line(capsys, "not a regular file")
    assert os.lstat(tmp_path / which).st_mode == mode
    assert [p.name for p in tmp_path.iterdir()] == [which]  # nothing written, no temporary file


@pytest.mark.parametrize("name", ["phi.npy", "phi.json"])
def test_represent_replaces_only_regular_files(tmp_path, capsys, name):
    mode = special_file(tmp_path / name, "fifo")
    assert (
        main(
            [
                "represent",
                "--images",
                "builtin:camera",
                "--representation",
                "whitened",
                "--states",
                "75",
                "--no-cache",
                "--out",
                str(tmp_path / "phi.npy"),
            ]
        )
        == 2
    )
    one_line(capsys, "is a FIFO, not a regular file")
    assert os.lstat(tmp_path / name).st_mode == mode and [p.name for p in tmp_path.iterdir()] == [name]


def test_run_replaces_only_regular_files(tmp_path, capsys):
    special_file(tmp_path / "horizon.png", "socket")
    assert main(["run", "horizon", "--out", str(tmp_path), "--no-progress"]) == 2
    one_line(capsys, "is a socket")
    assert [p.name for p in tmp_path.iterdir()] == ["horizon.png"]  # no checkpoint either


@pytest.mark.parametrize(
    "args",
    [
        [*VALUES, "--out", "/proc/natural-control-test.csv"],
        [*VALUES, "--out", "/sys/natural-control-test/v.csv"],
        [*VALUES, "--out", "/proc/self/cwd/" + "../" * 64 + "proc/x.csv"],  # enough ".." to reach / from any cwd
        ["run", "horizon", "--no-progress", "--out", "/proc/natural-control-test"],
        ["represent", "--representation", "whitened", "--states", "75", "--out", "/sys/x.npy"],
        ["represent", "--representation", "whitened", "--states", "75", "--cache-dir", "/proc", "--out", "OUT/x.npy"],
    ],
)
def test_kernel_folders_are_refused(tmp_path, capsys, args):
    args = [arg.replace("OUT", str(tmp_path)) for arg in args]
    assert main(args) == 2
    one_line(capsys, "which holds no files")
    assert not list(tmp_path.iterdir())


def test_cache_folder_under_proc_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", "/proc")
    assert main(["represent", "--representation", "whitened", "--states", "75", "--out", str(tmp_path / "x.npy")]) == 2
    one_line(capsys, "the cache path '/proc' is under /proc")
    assert main(["run", "capacity", "--no-progress", "--out", str(tmp_path)]) == 2
    one_line(capsys, "use --no-cache")
    assert not list(tmp_path.iterdir())


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a 1 MB tmpfs (needs root and mount)."""
    folder = tmp_path / "small"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs: {mounted.stderr.decode().strip()}")
    yield folder
    subprocess.run(["umount", str(folder)], check=True)


def fill(folder):
    """Write a file into ``folder`` until its disk is full."""
    with open(folder / "filler", "wb", buffering=0) as file:
        try:
            while True:
                file.write(b"x" * 4096)
        except OSError as error:
            assert error.errno == errno.ENOSPC


@pytest.mark.parametrize("out,cache", [("small/phi.npy", "cache"), ("phi.npy", "small")])
def test_represent_on_a_full_disk_says_how_much_space_it_needs(tmp_path, small_disk, out, cache):
    # a subprocess: before the space was reserved, the memory-mapped write died of SIGBUS
    command = [
        *CLI,
        "represent",
        "--images",
        "builtin:camera",
        "--representation",
        "whitened",
        "--states",
        "675",
        "--out",
        str(tmp_path / out),
        "--cache-dir",
        str(tmp_path / cache),
    ]
    estimated = subprocess.run(command, capture_output=True, text=True)  # refused up front by the estimate
    assert estimated.returncode == 2 and f"of disk under {small_disk}" in estimated.stderr, estimated.stderr
    result = subprocess.run([*command, "--force"], capture_output=True, text=True)  # then by the reservation
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    target = tmp_path / out if cache == "cache" else small_disk / "*.npy"
    needed = "1.9 MB" if cache == "cache" else "2.0 MB"  # 675 x 361 doubles; the 504 x 504 image
    assert fnmatch.fnmatch(
        result.stderr, f"*no space left on the device for {target}: it needs {needed} in {small_disk}*"
    )
    assert not list(small_disk.iterdir()) and not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "args", [[*VALUES, "--out", "SMALL/v.csv"], ["run", "horizon", "--no-progress", "--out", "SMALL"]]
)
def test_writing_to_a_full_disk_is_one_line(small_disk, capsys, args):
    fill(small_disk)
    args = [arg.replace("SMALL", str(small_disk)) for arg in args]
    assert main(args) == 2  # refused by the estimate where there is one, else when writing
    one_line(capsys, "0 bytes free")
    assert main([*args, "--force"]) == 2  # the estimate passed over: refused when writing
    one_line(capsys, f"in {small_disk}, which has 0 bytes free")
    assert [p.name for p in small_disk.iterdir()] == ["filler"]


REPRESENT = ["represent", "--images", "builtin:camera", "--representation", "sparse-x4", "--states", "675"]

BLOCKED = """
import sys, time
from pathlib import Path
from natural_control.representations.base import OvercompleteCode

def blocked(self, gray, out=None):  # both temporary files exist now: say so, then wait to be killed
    Path(sys.argv[1]).write_text("writing")
    time.sleep(3600)

OvercompleteCode.transform_image = blocked
from natural_control.cli import main
sys.exit(main(sys.argv[2:]))
"""


def represent_arguments(tmp_path):
    return [*REPRESENT, "--out", str(tmp_path / "out" / "phi.npy"), "--cache-dir", str(tmp_path / "cache")]


def start_represent(tmp_path):
    return subprocess.Popen([*CLI, *represent_arguments(tmp_path)], stderr=subprocess.PIPE, text=True)


def temporaries(tmp_path):
    return sorted(p.name for folder in ("out", "cache") for p in (tmp_path / folder).glob(".*.tmp"))


def kill_while_writing(tmp_path, signum):
    """Start ``represent`` held inside the code's transform, where its output and cache files are
    both open under temporary names, and send ``signum`` once it says it is there."""
    marker = tmp_path / "writing"
    marker.unlink(missing_ok=True)
    child = subprocess.Popen(
        [sys.executable, "-c", BLOCKED, str(marker), *represent_arguments(tmp_path)], stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not marker.exists():
        assert child.poll() is None and time.monotonic() < deadline, child.stderr.read()
        time.sleep(0.05)
    assert all(list((tmp_path / f).glob(f".*.natural-control-{child.pid}-*.tmp")) for f in ("out", "cache"))
    child.send_signal(signum)
    _, err = child.communicate(timeout=60)
    return child, err


def test_killed_represent_leaves_no_temporary_file_after_the_next_run(tmp_path):
    child, _ = kill_while_writing(tmp_path, signal.SIGKILL)
    assert child.returncode == -signal.SIGKILL and len(temporaries(tmp_path)) == 2  # the leftovers
    child, err = kill_while_writing(tmp_path, signal.SIGTERM)
    assert child.returncode == 143 and err.strip().endswith(
        "interrupted (SIGTERM); rerun the same command to continue."
    )
    assert "Traceback" not in err and not [name for name in temporaries(tmp_path) if f"-{child.pid}-" in name]
    child = start_represent(tmp_path)
    assert child.wait(timeout=120) == 0
    assert temporaries(tmp_path) == []
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["phi.json", "phi.npy"]


def test_two_identical_runs_at_once_do_not_collide(tmp_path):
    runs = [
        subprocess.Popen(
            [*CLI, "run", "horizon", "--no-progress", "--out", str(tmp_path / "out")],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    results = [run.communicate(timeout=120) + (run.returncode,) for run in runs]
    assert [rc for _, _, rc in results] == [0, 0], results
    assert not any("Traceback" in err for _, err, _ in results)
    assert main(["run", "horizon", "--no-progress", "--out", str(tmp_path / "fresh")]) == 0
    assert (tmp_path / "out" / "horizon.csv").read_text() == (tmp_path / "fresh" / "horizon.csv").read_text()
    written = sorted(p.name for p in (tmp_path / "out").iterdir())  # no lock, checkpoint or temporary left
    assert written == sorted(p.name for p in (tmp_path / "fresh").iterdir()) and "horizon.png" in written


@pytest.mark.parametrize("fallocate", [True, False], ids=["posix_fallocate", "zeros (macOS, Windows)"])
def test_outputs_and_memory_maps_are_written_whole_with_or_without_posix_fallocate(tmp_path, monkeypatch, fallocate):
    import numpy as np

    from natural_control.infra.files import atomic_write, reserved_memmap

    if not fallocate:
        monkeypatch.delattr(os, "posix_fallocate", raising=False)
    atomic_write(tmp_path / "out.csv", lambda file: file.write("a,b\n1,2\n"))
    assert (tmp_path / "out.csv").read_text() == "a,b\n1,2\n"
    matrix = reserved_memmap(tmp_path / "m.npy", np.float64, (3, 5), extra=100)
    matrix[:] = np.arange(15).reshape(3, 5)
    matrix.flush()
    del matrix
    assert np.array_equal(np.load(tmp_path / "m.npy")[:, :5], np.arange(15).reshape(3, 5))
    assert os.stat(tmp_path / "m.npy").st_blocks * 512 >= 15 * 8  # allocated, not a sparse file
