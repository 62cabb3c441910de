"""What tests of where units run compare: a run's options and its outputs."""

import json
from pathlib import Path


def options(overrides: dict) -> list[str]:
    """Command-line options for setting overrides."""
    return [part for key, value in overrides.items() for part in (f"--{key}", value)]


def outputs(folder: Path) -> dict:
    """Every output file: bytes, or for a manifest its JSON without the timing."""
    found = {}
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        if path.suffix == ".json":
            found[path.name] = {
                k: v for k, v in json.loads(path.read_text()).items() if k not in ("seconds", "unit_seconds")
            }
        else:
            found[path.name] = path.read_bytes()
    return found


def swap(monkeypatch, experiment, **fields):
    """Give the registered ``experiment`` other ``fields`` for this test: its module's
    ``EXPERIMENT``, which ``EXPERIMENTS`` and the workers read, replaced; returns the new one."""
    import sys
    from dataclasses import replace

    swapped = replace(experiment, **fields)
    monkeypatch.setattr(sys.modules[experiment.module], "EXPERIMENT", swapped)
    return swapped


HELD = """
import os, time
from dataclasses import replace
from pathlib import Path
from natural_control.experiments import capacity
run_unit, gate = capacity.run_unit, Path(os.environ["GATE"])
first = Path(os.environ["GATE_LARGEST"]) if os.environ.get("GATE_LARGEST") else None
def held(settings, **unit):  # the largest unit runs (once its own gate opens); the others wait for the gate
    door = first if unit["states"] == 1587 else gate
    while door is not None and not door.exists():
        time.sleep(0.01)
    return run_unit(settings, **unit)
capacity.EXPERIMENT = replace(capacity.EXPERIMENT, run_unit=held)
"""


def held_env(env: dict, site: Path, gate: Path, largest: Path | None = None) -> dict:
    """``env`` for processes whose capacity units of fewer than 1587 states wait until ``gate``
    exists (a sitecustomize in ``site``, imported by each process started with it), and the unit
    of 1587 states, where ``largest`` is given, until that exists: a run of the slow sweep is still
    going, however loaded the machine, until the test opens the gates."""
    import os

    site.mkdir(parents=True, exist_ok=True)
    (site / "sitecustomize.py").write_text(HELD)
    path = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return {**env, "PYTHONPATH": path, "GATE": str(gate), "GATE_LARGEST": str(largest) if largest else ""}
