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
