"""`natural-control reproduce --scale paper` to the end, on a fresh venv with a cold cache.

Targets on the 2-core machine (issue 36): exit 0, every experiment written, ``claims.csv`` and
``index.html`` present, the whole command (every experiment, ``table1-images`` included, and the
final ``reproduce``) within 60 minutes, aiming at 45, peak memory <= 8 GB, and each experiment's
time within 25% of the catalog's paper-scale figure (``measured.json`` as it was before the run).
``--verdicts CSV`` compares the run's claim verdicts with an earlier ``claims.csv`` (by default the
paper-scale run the documentation shows, ``docs/results/paper/claims.csv``): every claim both hold
must have the same verdict.

    python benchmarks/bench_reproduce_paper.py [--python PY] [--out DIR] [--only NAME ...] [--verdicts CSV] [--write-measured] [--write-results]
    python benchmarks/bench_reproduce_paper.py --measured-from DIR

A fresh venv is made in a temporary folder and the checkout installed into it with pip (unless
``--python`` names an interpreter that has natural-control installed). Each experiment then runs
as ``natural-control run NAME --scale paper`` in a child process of its own, in the paper's
order, into one output folder and one fresh cache folder (``NATURAL_CONTROL_CACHE``), as
``reproduce`` runs them; last, ``reproduce --scale paper`` into the same folder finds every
experiment up to date and writes ``claims.csv`` and ``index.html``. Each child's wall time, CPU
time and peak resident set come from GNU time, so every experiment gets its own figures. It
prints them, the totals and the mean number of busy cores (CPU time over wall time), each
against its target, with each experiment's three slowest units (its manifest's
``unit_seconds``); ``--write-measured`` stores the per-experiment figures as the paper-scale
measurements of ``natural-control experiments`` (``measured.json``), and ``--write-results`` a whole
run's files that the documentation's paper-scale page shows (``docs/results/paper/``). ``--only`` runs the experiments
named, in the paper's order, and leaves out the final ``reproduce`` unless every experiment is named;
its targets are then not judged. An experiment already finished in ``--out`` (same settings and
version: ``run`` finds it up to date) is not timed again: the totals take the wall time its
manifest recorded, say so, and ``--write-measured`` leaves its figures as they are; so a benchmark
split over two sittings into one ``--out`` still ends with the final ``reproduce``. Each experiment's
figures, with the machine it ran on, are kept in ``--out`` (``RECORD``) as soon as it ends, so that
``--measured-from DIR`` can store a finished run's figures in the catalog later, without a rerun.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_experiments import machine, write_json
from child import Terminated, run_child, stop_on_sigterm, wait_stopping

from natural_control.engine.catalog import MEASURED, duration
from natural_control.engine.registry import EXPERIMENTS

REPO = Path(__file__).resolve().parent.parent
TARGET_SECONDS = 60 * 60
AIM_SECONDS = 45 * 60
TARGET_PEAK = 8e9
CATALOG_BAND = 0.25
"""How far an experiment's time may be from the catalog's paper-scale figure."""
RESULTS = REPO / "docs" / "results" / "paper"
"""The paper-scale run the documentation shows, and whose verdicts a run is compared with by default."""
SHOWN = [
    "claims.csv",
    "claims.json",
    "unchecked.csv",
    "table1.csv",
    "table1.json",
    "table1-images-summary.csv",
    "table1-images-summary.json",
    "capacity.png",
    "capacity.json",
    "table1-images.png",
    "table1-images.json",
]
"""The files of a run that ``docs/results-paper.md`` shows, each with its manifest."""
RECORD = "bench-reproduce-paper.json"
"""In ``--out``: per experiment, the figures this benchmark measured and the machine it started on."""
TIME = ["/usr/bin/time", "-f", "%M %U %S", "-o"]
"""GNU time: the child's peak RSS in KB and its user and system CPU seconds."""


def fresh_python(scratch: Path) -> str:
    """A new venv in ``scratch`` with the checkout installed, as a new user installs it."""
    venv = scratch / "venv"
    run_child([sys.executable, "-m", "venv", str(venv)])
    run_child([str(venv / "bin" / "pip"), "install", "--quiet", str(REPO)], stdout=subprocess.DEVNULL)
    return str(venv / "bin" / "python")


def timed(command: list[str], env: dict, log: Path) -> dict:
    """Run ``command`` under GNU time: its exit status, wall and CPU seconds and peak RSS (the
    end of its output printed if it failed)."""
    figures = log.with_suffix(".time")
    started = time.perf_counter()
    with open(log, "w") as out:
        status = wait_stopping(
            subprocess.Popen([*TIME, str(figures), *command], env=env, stdout=out, stderr=subprocess.STDOUT)
        )
    wall = time.perf_counter() - started
    if status:
        print(f"exit status {status}: {' '.join(command)}\n{log.read_text()[-3000:]}", flush=True)
    kb, user, system = figures.read_text().split()[-3:]
    return {
        "status": status,
        "seconds": round(wall, 1),
        "cpu_seconds": round(float(user) + float(system), 1),
        "peak_rss_bytes": int(kb) * 1024,
    }


def experiment_names(python: str) -> tuple[list[str], list[str]]:
    """The experiments the installed package runs, and those it skips for a missing extra."""
    code = (
        "import json; from natural_control.engine.registry import EXPERIMENTS as E; "
        "from natural_control.engine.runner import missing_requirements as m; "
        "print(json.dumps([[n for n in E if not m(E[n])], [n for n in E if m(E[n])]]))"
    )
    runs, skips = json.loads(run_child([python, "-c", code], capture_output=True, text=True).stdout)
    return runs, skips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", help="an interpreter with natural-control installed (default: a fresh venv)")
    parser.add_argument("--out", type=Path, help="keep the results here (default: a temporary folder)")
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run these experiments alone (default every one)")
    parser.add_argument(
        "--verdicts",
        type=Path,
        help=f"an earlier claims.csv whose verdicts the run must repeat (default: {RESULTS / 'claims.csv'}, if there)",
    )
    parser.add_argument("--write-measured", action="store_true", help=f"store the paper-scale figures in {MEASURED}")
    parser.add_argument("--write-results", action="store_true", help=f"store the files the docs show in {RESULTS}")
    parser.add_argument(
        "--measured-from",
        type=Path,
        metavar="DIR",
        help=f"run nothing: store in {MEASURED} the figures of the run whose --out was DIR (its {RECORD})",
    )
    args = parser.parse_args()
    if args.measured_from:
        if not (args.measured_from / RECORD).is_file():
            parser.error(f"--measured-from: {args.measured_from} holds no {RECORD}; name the --out of a finished run")
        for name, f in json.loads((args.measured_from / RECORD).read_text()).items():
            if f["status"] == 0:
                write_measured(name, f, args.measured_from / f"{name}.json", f["machine"])
        return
    if set(args.only or []) - set(EXPERIMENTS):  # before the venv is made
        parser.error(f"--only: choose from {', '.join(EXPERIMENTS)}")
    if args.verdicts and not args.verdicts.is_file():
        parser.error(f"--verdicts: {args.verdicts} is not a file; name an earlier run's claims.csv")
    if args.verdicts is None and (RESULTS / "claims.csv").is_file():
        args.verdicts = RESULTS / "claims.csv"
    stop_on_sigterm()
    try:
        bench(parser, args)
    except Terminated:
        sys.exit("stopped by SIGTERM; the experiment running was stopped too (rerun with the same --out to resume it)")


def bench(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Everything ``main`` does after checking its arguments."""
    with tempfile.TemporaryDirectory(prefix="bench-reproduce-paper-") as scratch:
        scratch = Path(scratch)
        python = args.python or fresh_python(scratch)
        out = args.out or scratch / "out"
        out.mkdir(parents=True, exist_ok=True)
        logs = scratch / "logs"
        logs.mkdir()
        env = {**os.environ, "NATURAL_CONTROL_CACHE": str(scratch / "cache")}
        cli = [python, "-m", "natural_control.cli"]
        names, skipped = experiment_names(python)
        unknown = sorted(set(args.only or []) - set(names))
        if unknown:
            parser.error(f"--only: no runnable experiment {', '.join(unknown)}; choose from {', '.join(names)}")
        whole = not args.only or set(args.only) == set(names)
        names = [name for name in names if not args.only or name in args.only]
        print(f"python: {python}; skipped for a missing extra: {', '.join(skipped) or 'none'}", flush=True)
        catalog = json.loads(MEASURED.read_text())["experiments"]  # before --write-measured changes it
        figures = {}
        kept = json.loads((out / RECORD).read_text()) if (out / RECORD).is_file() else {}
        for name in names:
            where = machine()  # before the run: the load it started on
            figures[name] = timed(
                [*cli, "run", name, "--scale", "paper", "--no-progress", "--out", str(out)], env, logs / name
            )
            f = figures[name]
            if "up to date in" in (logs / name).read_text():  # finished in --out by an earlier run
                f["earlier"] = json.loads((out / f"{name}.json").read_text())["seconds"]
                print(f"{name}: finished in {out} by an earlier run, which took {duration(f['earlier'])}", flush=True)
                continue
            kept[name] = {**f, "machine": where}
            write_json(out / RECORD, kept)
            print(
                f"{name}: {duration(f['seconds'])}, {f['cpu_seconds'] / f['seconds']:.2f} cores busy, peak {f['peak_rss_bytes'] / 1e9:.2f} GB",
                flush=True,
            )
            slowest(out / f"{name}.json")
            if args.write_measured and f["status"] == 0:
                write_measured(name, f, out / f"{name}.json", where)
        if not whole:
            failed = [name for name, f in figures.items() if f["status"]]
            print(
                f"\nran {', '.join(names)} alone (no reproduce, targets not judged); failed: {', '.join(failed) or 'none'}"
            )
            sys.exit(1 if failed else 0)
        final = timed(
            [*cli, "reproduce", "--scale", "paper", "--no-progress", "--out", str(out)], env, logs / "reproduce"
        )
        print((logs / "reproduce").read_text().strip())
        earlier = [name for name, f in figures.items() if "earlier" in f]
        if earlier:
            print(
                f"finished by an earlier run (their wall time from their manifests, no CPU or peak): {', '.join(earlier)}"
            )
        wall = sum(f.get("earlier", f["seconds"]) for f in figures.values()) + final["seconds"]
        cpu = sum(f["cpu_seconds"] for f in figures.values()) + final["cpu_seconds"]
        peak = max(f["peak_rss_bytes"] for f in [*figures.values(), final])
        written = [name for name in names if (out / f"{name}.json").exists() and (out / f"{name}.csv").exists()]
        print(
            f"\nwall {duration(wall)} ({wall / TARGET_SECONDS:.2f} of the 60-minute target, {wall / AIM_SECONDS:.2f} "
            f"of the 45 aimed at); CPU {duration(cpu)}; {cpu / wall:.2f} cores busy on average; peak "
            f"{peak / 1e9:.2f} GB ({peak / TARGET_PEAK:.2f} of 8 GB)"
        )
        in_band = catalog_agrees(figures, catalog)
        same = verdicts_agree(args.verdicts, out / "claims.csv") if args.verdicts else True
        print(
            f"experiments written: {len(written)} of {len(names)}; claims.csv {(out / 'claims.csv').exists()}; "
            f"index.html {(out / 'index.html').exists()}"
        )
        ok = (
            final["status"] == 0
            and len(written) == len(names)
            and (out / "claims.csv").exists()
            and (out / "index.html").exists()
        )
        if args.write_results and ok:
            RESULTS.mkdir(parents=True, exist_ok=True)
            for name in SHOWN:
                (RESULTS / name).write_bytes((out / name).read_bytes())
            print(f"wrote {', '.join(SHOWN)} to {RESULTS}")
        sys.exit(0 if ok and peak <= TARGET_PEAK and wall <= TARGET_SECONDS and in_band and same else 1)


def catalog_agrees(figures: dict, catalog: dict) -> bool:
    """Print each experiment's time against the catalog's paper-scale figure from before the run;
    whether every one is within ``CATALOG_BAND`` of it."""
    agrees = True
    for name, f in figures.items():
        listed = catalog.get(name, {}).get("paper", {}).get("seconds")
        seconds = f.get("earlier", f["seconds"])
        if listed is None:
            print(f"{name}: {duration(seconds)}; the catalog has no paper-scale time")
            agrees = False
            continue
        within = abs(seconds / listed - 1) <= CATALOG_BAND
        agrees &= within
        print(
            f"{name}: {duration(seconds)}, the catalog {duration(listed)} ({seconds / listed:.2f}{'' if within else ', outside 25%'})"
        )
    return agrees


def verdicts_agree(before: Path, after: Path) -> bool:
    """Print the claims whose verdict differs between two ``claims.csv`` (those both hold); whether none does."""
    read = lambda path: {(r["experiment"], r["claim"]): r["verdict"] for r in csv.DictReader(path.open())}  # noqa: E731
    old, new = read(before), read(after)
    changed = {key: (old[key], new[key]) for key in old.keys() & new.keys() if old[key] != new[key]}
    for (experiment, claim), (was, now) in sorted(changed.items()):
        print(f"verdict changed: {experiment}: {claim}: {was} -> {now}")
    print(
        f"verdicts against {before}: {len(old.keys() & new.keys())} claims in both, {len(changed)} changed; only before "
        f"{len(old.keys() - new.keys())}, only now {len(new.keys() - old.keys())}"
    )
    return not changed


def slowest(manifest: Path, count: int = 3) -> None:
    """The ``count`` units of an experiment that took longest (its manifest's ``unit_seconds``)."""
    if manifest.exists():
        units = sorted(json.loads(manifest.read_text()).get("unit_seconds", []), key=lambda u: -u["seconds"])
        for unit in units[:count]:
            where = ", ".join(f"{k}={v}" for k, v in unit.items() if k != "seconds")
            print(f"    {duration(unit['seconds'])}: {where}", flush=True)


def write_measured(name: str, figures: dict, manifest: Path, where: dict) -> None:
    """Store one experiment's paper-scale figures in ``MEASURED`` (after each experiment, so that
    an interrupted benchmark keeps what it measured), with the machine ``where`` they were measured
    and each unit's seconds from its manifest (a pool starts the longest first:
    ``catalog.longest_first``)."""
    measured = json.loads(MEASURED.read_text())
    paper = {k: v for k, v in figures.items() if k != "status"} | {"machine": where}
    paper["unit_seconds"] = json.loads(manifest.read_text()).get("unit_seconds", [])
    measured["experiments"].setdefault(name, {})["paper"] = paper
    write_json(MEASURED, measured)
    print(f"wrote {name}'s paper-scale figures to {MEASURED}", flush=True)


if __name__ == "__main__":
    main()
