"""Native crashes are reported: the CLI turns on faulthandler, benchmarks name the signal."""

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def test_cli_enables_faulthandler():
    script = (
        "import faulthandler\nfrom natural_control import cli\n"
        "try:\n    cli.main(['--version'])\nexcept SystemExit:\n    pass\n"
        "print(faulthandler.is_enabled())"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "True"


def test_benchmark_child_killed_by_a_signal_is_named():
    crash = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"
    script = f"import sys\nfrom child import run_child\nrun_child([sys.executable, '-c', {crash!r}])"
    result = subprocess.run([sys.executable, "-c", script], cwd=BENCHMARKS, capture_output=True, text=True)
    assert result.returncode == 1
    assert "benchmark child killed by SIGSEGV" in result.stderr
