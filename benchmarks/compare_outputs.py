"""Are every experiment's CSV and PNG outputs at quick scale byte-identical between two revisions?

    python benchmarks/compare_outputs.py BASE [--head REV] [--only NAME ...] [--keep DIR]

A refactoring must not change what the package computes. Each revision is checked out in a
temporary git worktree (``--head`` defaults to the working tree itself), and every experiment
whose extra is installed runs as ``python -m natural_control.cli run NAME --scale quick`` with
that revision's ``src`` first on ``PYTHONPATH``, into its own output folder and a fresh cache
folder. Then every ``.csv`` and ``.png`` file is compared byte for byte (manifests carry timings
and settings' names, so they are left out). Prints one line per file and exits 1 if any differs
or is missing on one side.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def names() -> list[str]:
    from natural_control.engine.registry import EXPERIMENTS
    from natural_control.engine.runner import missing_requirements

    return [name for name in EXPERIMENTS if not missing_requirements(EXPERIMENTS[name])]


def run(source: Path, name: str, out: Path, cache: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(source / "src"), "NATURAL_CONTROL_CACHE": str(cache)}
    command = [sys.executable, "-m", "natural_control.cli", "run", name, "--scale", "quick", "--no-progress"]
    result = subprocess.run([*command, "--out", str(out)], env=env, capture_output=True, text=True)
    if result.returncode:
        sys.exit(f"{name} failed at {source}:\n{result.stderr[-2000:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", help="the revision to compare with (e.g. the commit before a refactoring)")
    parser.add_argument("--head", help="the other revision (default: the working tree)")
    parser.add_argument("--only", nargs="+", help="these experiments only")
    parser.add_argument("--keep", type=Path, help="keep both runs' outputs under this folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="compare-outputs-") as scratch:
        root = args.keep or Path(scratch)
        sources = {"base": root / "base-tree", "head": root / "head-tree" if args.head else REPO}
        for side, revision in (("base", args.base), ("head", args.head)):
            if revision:
                subprocess.run(
                    ["git", "worktree", "add", "--detach", str(sources[side]), revision], cwd=REPO, check=True
                )
        try:
            chosen = args.only or names()
            for name in chosen:
                for side, source in sources.items():
                    run(source, name, root / side / "out", root / side / "cache")
                print(f"ran {name}", flush=True)
            differ = 0
            files = sorted(
                {p.name for side in sources for p in (root / side / "out").glob("*") if p.suffix in (".csv", ".png")}
            )
            for file in files:
                a, b = root / "base" / "out" / file, root / "head" / "out" / file
                same = a.exists() and b.exists() and filecmp.cmp(a, b, shallow=False)
                differ += not same
                print(
                    f"{'same' if same else 'DIFFERS'}  {file}"
                    + ("" if a.exists() and b.exists() else " (missing on one side)")
                )
            print(
                f"{len(files) - differ} of {len(files)} CSV and PNG files byte-identical between {args.base} and {args.head or 'the working tree'}"
            )
        finally:
            for side, revision in (("base", args.base), ("head", args.head)):
                if revision:
                    subprocess.run(["git", "worktree", "remove", "--force", str(sources[side])], cwd=REPO, check=False)
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
