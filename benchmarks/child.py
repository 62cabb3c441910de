"""Run a benchmark's child process and say, by name, if a signal killed it.

A native crash (an OpenBLAS segfault, say) otherwise ends a benchmark with nothing printed.
"""

from __future__ import annotations

import signal
import subprocess
import sys


def run_child(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(command, **kwargs)``; exit with a one-line message unless it succeeded."""
    result = subprocess.run(command, **kwargs)
    if result.returncode == 0:
        return result
    code = result.returncode
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exited with status {code}"
    stderr = f"\n{result.stderr[-2000:]}" if isinstance(result.stderr, str) else ""
    sys.exit(f"benchmark child {how}: {' '.join(command)}{stderr}")
