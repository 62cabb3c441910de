"""Every room of the package is placed among the import-linter layers (a room left out would be
checked by no layer), and the docs' page of rooms is made from those layers."""

import pkgutil
import tomllib
from pathlib import Path

import natural_control

ROOT = Path(__file__).resolve().parents[1]


def layers() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (found,) = [c["layers"] for c in project["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    return found


def test_every_room_is_a_layer():
    rooms = {f"natural_control.{m.name}" for m in pkgutil.iter_modules(natural_control.__path__)}
    assert rooms == set(layers())


def test_the_rooms_page_is_made_from_the_layers():
    import sys

    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import hooks
    finally:
        sys.path.remove(str(ROOT / "docs"))
    table = hooks.rooms()
    named = [line.split("|")[1].strip().strip("`") for line in table.splitlines()[2:]]
    assert named == [name.removeprefix("natural_control.") for name in layers()]
    assert "<!-- generated: rooms -->" in (ROOT / "docs" / "guide" / "architecture.md").read_text()
