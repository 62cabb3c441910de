"""Time, peak memory and disk of every experiment at quick scale, each run as a child process,
written to ``src/natural_control/engine/measured.json`` (what ``natural-control experiments``
shows), with the package's own memory and disk estimates for the quick and paper settings.

    python benchmarks/bench_experiments.py [--only NAME ...] [--out FILE]

Each run is ``natural-control run NAME --scale quick --no-progress`` into a fresh folder with a
fresh cache folder (``NATURAL_CONTROL_CACHE``), so it starts cold: the time is its wall time,
the memory its peak resident set (GNU time), the disk what it left in both folders. Results
of experiments not named with ``--only`` are kept from the file. An experiment whose extra is
not installed is recorded as needing it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from child import run_child

from natural_control import __version__
from natural_control.engine.catalog import MEASURED, estimate
from natural_control.engine.registry import EXPERIMENTS, SCALES
from natural_control.engine.runner import missing_requirements
from natural_control.infra.files import atomic_write
from natural_control.infra.limits import memory_budget

TIME = ["/usr/bin/time", "-f", "%M", "-o"]
"""GNU time writes its child's peak RSS in KB. It forks from a small process: Linux counts the
RSS a child had before its exec, so a fork of this (larger) process would report this one's peak."""


def folder_bytes(folder: Path) -> int:
    return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file())


def measure(name: str) -> dict:
    """One cold quick run of ``name`` in a child process."""
    folder = Path(tempfile.mkdtemp(prefix=f"bench-{name}-"))
    try:
        peak = folder / "peak-rss-kb"
        command = [*TIME, str(peak), sys.executable, "-m", "natural_control.cli", "run", name, "--scale", "quick"]
        env = {**os.environ, "NATURAL_CONTROL_CACHE": str(folder / "cache")}
        started = time.perf_counter()
        run_child([*command, "--no-progress", "--out", str(folder / "out")], env=env, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - started
        rss = int(peak.read_text().split()[-1]) * 1024
        peak.unlink()
        return {"seconds": round(seconds, 2), "peak_rss_bytes": rss, "disk_bytes": folder_bytes(folder)}
    finally:
        shutil.rmtree(folder)


def machine() -> dict:
    with open("/proc/meminfo") as file:
        total = next(int(line.split()[1]) * 1024 for line in file if line.startswith("MemTotal:"))
    return {
        "cores": os.cpu_count(),
        "memory_bytes": total,
        "available_memory_bytes": memory_budget().amount,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "date": datetime.date.today().isoformat(),
        "version": __version__,
        "python": sys.version.split()[0],
    }


def write_json(path: Path, value: dict) -> None:
    """``value`` as strict, indented JSON in ``path``, replaced whole (a killed benchmark leaves the
    old file, never half of the new one): the catalog and the benchmarks' records."""
    atomic_write(path, lambda file: file.write(json.dumps(value, indent=2, allow_nan=False) + "\n"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(EXPERIMENTS), help="experiments to measure (default all)")
    parser.add_argument("--out", type=Path, default=MEASURED, help=f"JSON file (default {MEASURED})")
    args = parser.parse_args()
    try:
        results = json.loads(args.out.read_text())
    except FileNotFoundError:
        results = {"experiments": {}}
    for name in args.only or EXPERIMENTS:
        experiment = EXPERIMENTS[name]
        entry = {"needs": "deep"} if missing_requirements(experiment) else {"machine": machine(), **measure(name)}
        entry["estimates"] = {}
        for scale in SCALES:
            needs = estimate(experiment, scale)
            entry["estimates"][scale] = {"memory_bytes": needs.memory, "disk_bytes": sum(needs.disk.values())}
        if "paper" in results["experiments"].get(name, {}):  # bench_reproduce_paper.py's figures stay
            entry["paper"] = results["experiments"][name]["paper"]
        results["experiments"][name] = entry
        print(f"{name}: {entry}", flush=True)
        write_json(args.out, results)  # after each, so an interrupted run keeps its results


if __name__ == "__main__":
    main()
