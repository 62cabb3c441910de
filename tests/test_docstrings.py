"""Every function and class of the API reference documents what it takes, what it gives back and
what it raises, so that the rendered reference is complete.

Ruff's pydocstyle rules (``D``, numpy convention; pyproject.toml) check that docstrings are there
and how they are laid out. This test checks what ruff cannot (without its preview rules): that
every parameter is documented, a Returns section where the function returns, a Raises section
where it raises, and no Sphinx roles, which MkDocs prints as text.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
import textwrap
from pathlib import Path

import pytest

API_PAGE = Path(__file__).resolve().parents[1] / "docs" / "reference" / "api.md"


def reference_modules() -> list[str]:
    """The modules the API reference renders (its ``::: module`` lines)."""
    return re.findall(r"^::: ([\w.]+)$", API_PAGE.read_text(), flags=re.M)


def public_objects(module_name: str):
    """(qualified name, object) of every public function, class and method the page renders."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None) or [
        name
        for name, value in vars(module).items()
        if not name.startswith("_") and getattr(value, "__module__", None) == module_name
    ]
    for name in names:
        value = getattr(module, name)
        if inspect.isfunction(value):
            yield f"{module_name}.{name}", value
        elif inspect.isclass(value) and value.__module__.startswith("natural_control"):
            yield f"{module_name}.{name}", value
            for attr, member in vars(value).items():
                if not attr.startswith("_") and inspect.isfunction(member):
                    yield f"{module_name}.{name}.{attr}", member


def sections(doc: str) -> dict[str, list[str]]:
    """A numpydoc docstring's sections: header -> the names it documents (``name : type`` lines)."""
    lines = inspect.cleandoc(doc).splitlines()
    found: dict[str, list[str]] = {}
    current = None
    for line, underline in zip(lines, [*lines[1:], ""]):
        if re.fullmatch(r"-{3,}", underline.strip()) and line.strip():
            current = line.strip()
            found[current] = []
        elif current and line and not line[0].isspace() and not re.fullmatch(r"-{3,}", line.strip()):
            found[current] += [name.strip().lstrip("*") for name in line.split(" : ")[0].split(",")]
    return found


def raises(function) -> bool:
    """Whether the function's own body (not a nested function's) has a ``raise`` with an exception."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    except (OSError, TypeError):
        return False
    body = tree.body[0]
    stack = list(body.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.Raise) and node.exc is not None:
            return True
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            stack += list(ast.iter_child_nodes(node))
    return False


def problems(qualified: str, value) -> list[str]:
    """What the object's docstring lacks, one phrase each."""
    doc = inspect.getdoc(value) if inspect.isclass(value) else value.__doc__
    if not doc:
        return []  # ruff's D1xx rules require one
    found = sections(doc)
    out = [f"Sphinx role {role} (MkDocs prints it as text)" for role in re.findall(r":[a-z]+:`", doc)]
    if inspect.isclass(value):
        if "__init__" not in vars(value) and not dataclasses.is_dataclass(value):
            return []
        signature = inspect.signature(value)
        documented = found.get("Parameters", []) + found.get("Attributes", [])
    else:
        signature = inspect.signature(value)
        documented = found.get("Parameters", [])
        returns = signature.return_annotation
        is_property = isinstance(inspect.getattr_static(value, "__wrapped__", None), property)
        if returns not in (None, "None", inspect.Signature.empty) and not is_property:
            if "Returns" not in found and "Yields" not in found:
                out.append("no Returns section")
        if raises(value) and "Raises" not in found:
            out.append("raises but has no Raises section")
    wanted = [
        name
        for name, parameter in signature.parameters.items()
        if name not in ("self", "cls") and parameter.kind not in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD)
    ]
    missing = [name for name in wanted if name not in documented]
    if missing:
        out.append(f"parameters not documented: {', '.join(missing)}")
    return out


OBJECTS = [pair for module in reference_modules() for pair in public_objects(module)]


def test_the_api_reference_renders_modules():
    assert len(reference_modules()) >= 10
    assert len(OBJECTS) >= 100


@pytest.mark.parametrize("qualified,value", OBJECTS, ids=[name for name, _ in OBJECTS])
def test_public_docstring_is_numpydoc(qualified, value):
    assert problems(qualified, value) == []


def test_the_checker_sees_a_missing_parameter_return_and_raise():
    def undocumented(width: int, *, height: int = 1) -> int:
        """Area."""
        if width < 0:
            raise ValueError("negative")
        return width * height

    def documented(width: int, *, height: int = 1) -> int:
        """Area, the ``width`` times the ``height``.

        Parameters
        ----------
        width, height : int
            Sides.

        Returns
        -------
        int

        Raises
        ------
        ValueError
            If a side is negative.
        """
        if width < 0:
            raise ValueError("negative")
        return width * height

    assert problems("undocumented", undocumented) == [
        "no Returns section",
        "raises but has no Raises section",
        "parameters not documented: width, height",
    ]
    assert problems("documented", documented) == []
    documented.__doc__ = documented.__doc__.replace("``width``", ":data:`width`")
    assert problems("documented", documented) == ["Sphinx role :data:` (MkDocs prints it as text)"]
