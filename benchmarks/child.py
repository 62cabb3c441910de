"""Run a benchmark's child process and say, by name, if a signal killed it.

A native crash (an OpenBLAS segfault, say) otherwise ends a benchmark with nothing printed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path


class Terminated(BaseException):
    """A SIGTERM to the benchmark (``stop_on_sigterm``)."""


def stop_on_sigterm() -> None:
    """Take a SIGTERM to this process as ``Terminated``, so that ``wait_stopping`` can pass it on and
    temporary folders are removed on the way out (by default a SIGTERM ends Python on the spot)."""

    def terminated(signum: int, frame: object) -> None:
        raise Terminated

    signal.signal(signal.SIGTERM, terminated)


def wait_stopping(process: subprocess.Popen) -> int:
    """``process.wait()``; on ``Terminated``, first a SIGTERM to the processes ``process`` started
    (the experiment under GNU time, which forwards no signal) and a wait for it to stop. A Ctrl-C
    needs nothing: the terminal sends it to every process of the group."""
    try:
        return process.wait()
    except Terminated:
        children = Path(f"/proc/{process.pid}/task/{process.pid}/children")
        for pid in children.read_text().split() if children.exists() else []:
            os.kill(int(pid), signal.SIGTERM)
        process.wait()
        raise


def run_child(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(command, **kwargs)``; exit with a one-line message unless it succeeded."""
    result = subprocess.run(command, **kwargs)
    if result.returncode == 0:
        return result
    code = result.returncode
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with status {code}"
    stderr = f"\n{result.stderr[-2000:]}" if isinstance(result.stderr, str) else ""
    sys.exit(f"benchmark child {how}: {' '.join(command)}{stderr}")
