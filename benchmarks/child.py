"""Run a benchmark's child process and say, by name, if a signal killed it.

A native crash (an OpenBLAS segfault, say) otherwise ends a benchmark with nothing printed.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys


def run_child(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(command, **kwargs)``; exit with a one-line message unless it succeeded."""
    result = subprocess.run(command, **kwargs)
    check(command, result.returncode, result.stderr)
    return result


def run_child_usage(command: list[str], **kwargs) -> resource.struct_rusage:
    """Run ``command`` (``subprocess.Popen`` keywords) and return its resource usage (peak
    resident set included); exit with a one-line message unless it succeeded."""
    process = subprocess.Popen(command, **kwargs)
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    check(command, process.returncode, None)
    return usage


def check(command: list[str], code: int, stderr: str | None) -> None:
    """Exit with a one-line message unless ``code`` is 0."""
    if code == 0:
        return
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with status {code}"
    tail = f"\n{stderr[-2000:]}" if isinstance(stderr, str) else ""
    sys.exit(f"benchmark child {how}: {' '.join(command)}{tail}")
