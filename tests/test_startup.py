"""What the command line imports: heavy libraries only when a command uses them."""

import json
import subprocess
import sys

import pytest

HEAVY = ("gymnasium", "matplotlib", "sklearn", "skimage", "scipy", "tqdm", "PIL")


def imported_after(code: str) -> set[str]:
    """Top-level and natural_control modules in ``sys.modules`` after ``code`` runs in a fresh Python."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(result.stdout.splitlines()[-1]))


def main_then(args: list[str]) -> str:
    return f"from natural_control.cli import main\ntry:\n    main({args!r})\nexcept SystemExit:\n    pass"


def experiment_modules(modules: set[str]) -> set[str]:
    from natural_control.experiments import MODULES

    return modules & {f"natural_control.experiments.{name}" for name in MODULES.values()}


@pytest.mark.parametrize("args", [["--help"], ["values", "--help"], ["run", "--help"], ["reproduce", "--help"]])
def test_help_imports_no_heavy_library_and_no_experiment(args):
    modules = imported_after(main_then(args))
    assert not modules & set(HEAVY)
    assert not experiment_modules(modules)


def test_represent_help_imports_the_representations_but_not_scikit_learn():
    modules = imported_after(main_then(["represent", "--help"]))
    assert "natural_control.representations" in modules
    assert not modules & {"gymnasium", "matplotlib", "sklearn", "skimage", "tqdm"}


def test_run_name_help_imports_only_that_experiment():
    modules = imported_after(main_then(["run", "horizon", "--help"]))
    assert experiment_modules(modules) == {"natural_control.experiments.horizon"}
    assert not modules & {"gymnasium", "matplotlib", "sklearn", "tqdm"}


def test_import_natural_control_does_not_import_gymnasium_and_the_module_form_registers_the_environment():
    code = (
        "import sys, natural_control\n"
        + "print('gymnasium' in sys.modules)\n"
        + "import gymnasium\n"
        + "env = gymnasium.make('natural_control.env:natural_control/Tracking-v0', radius=1, horizon=2, p=0.5, "
        + "images='builtin:brick', representation='raw')\n"
        + "print(env.reset(seed=0)[1]['period'], 'natural_control/Tracking-v0' in gymnasium.registry)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["False", "0", "True"]
