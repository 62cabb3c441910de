"""The rooms of the package import one way: each only from the rooms before it (no cycles)."""

import ast
from pathlib import Path

import natural_control

ROOMS = ["infra", "model", "learning", "images", "representations", "reporting", "env", "experiments", "cli"]
PACKAGE = Path(natural_control.__file__).parent


def imports(path: Path) -> set[str]:
    """The rooms of natural_control that a module imports from (relative or absolute imports)."""
    module = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = module[:-1]  # the package a module (or an __init__) lives in
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            anchor = package[: len(package) - (node.level - 1)]
            target = [*anchor, *(node.module.split(".") if node.module else [])]
            names = [target] if node.module else [[*target, alias.name] for alias in node.names]
        elif node.module and node.module.startswith("natural_control"):
            names = [node.module.split(".")]
        else:
            continue
        found |= {name[1] for name in names if len(name) > 1}
    return found


def room_of(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def test_every_module_belongs_to_a_room_and_imports_only_earlier_rooms():
    for path in PACKAGE.rglob("*.py"):
        if path.parent == PACKAGE and path.name == "__init__.py":
            continue
        room = room_of(path)
        assert room in ROOMS, path
        later = {other for other in imports(path) if other in ROOMS and ROOMS.index(other) > ROOMS.index(room)}
        assert not later, f"{path.relative_to(PACKAGE)} ({room}) imports from the later rooms {sorted(later)}"
