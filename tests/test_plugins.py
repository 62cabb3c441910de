"""Representations by name from outside the package: ``module:attribute`` and installed entry points.

Plug-in modules are written into ``tmp_path`` and imported from there; an installed distribution
is a minimal ``*.dist-info`` folder beside them, which ``importlib.metadata`` finds on ``sys.path``.
Every module gets a name of its own, since Python keeps imported modules for the whole run.
"""

import csv
import importlib
import json
import os
import re
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest

import natural_control.env  # noqa: F401  (registers the environment)
from natural_control.cli import main
from natural_control.images import load_source
from natural_control.infra.cache import Cache
from natural_control.infra.errors import InputError
from natural_control.representations import (
    GROUP,
    PluginWarning,
    check_representation,
    describe_representations,
    design_matrix,
    get_representation,
    representation_origin,
    representation_with,
)

CAMERA = "builtin:camera"
ENV = "natural_control/Tracking-v0"

CODE = """
import numpy as np

CALLS = []


class Code:
    \"\"\"Twice the image minus its mean, upsampled by ``scale`` (a linear code).\"\"\"

    linear = True

    def __init__(self, gain=2.0, scale=1):
        self.gain, self.scale = gain, scale

    def transform_image(self, gray):
        CALLS.append(gray.shape)
        return np.kron(self.gain * (gray - gray.mean()), np.ones((self.scale, self.scale)))

    def get_params(self):
        return {"gain": self.gain, "scale": self.scale}


class Uncached:
    \"\"\"``Code`` without get_params.\"\"\"

    scale = 1

    def transform_image(self, gray):
        return 2.0 * (gray - gray.mean())


class Learner(Code):
    \"\"\"Takes the mean it subtracts from the first image it codes, and keeps it.\"\"\"

    def transform_image(self, gray):
        self.mean = getattr(self, "mean", gray.mean())
        return self.gain * (gray - self.mean)


def make_code(gain=3.0, random_state=0, nonzeros=1):
    code = Code(gain=gain + random_state + 10 * nonzeros)
    code.seen = {"random_state": random_state, "nonzeros": nonzeros}
    return code
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """``write(source) -> module name``: a module of its own in ``tmp_path``, importable from ``sys.path``."""
    monkeypatch.syspath_prepend(str(tmp_path))
    written = []

    def write(source: str = CODE, name: str | None = None) -> str:
        name = name or f"plug_{tmp_path.name}_{len(written)}"
        (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
        written.append(name)
        return name

    return write


def install(folder, distribution: str, version: str, entries: dict[str, str], top_level: str | None = None):
    """A minimal installed distribution in ``folder``: metadata, its package and its entry points."""
    info = folder / f"{distribution}-{version}.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {distribution}\nVersion: {version}\n")
    (info / "top_level.txt").write_text(f"{top_level or distribution}\n")
    lines = "".join(f"{name} = {target}\n" for name, target in entries.items())
    (info / "entry_points.txt").write_text(f"[{GROUP}]\n{lines}")
    return info


def expected(gain: float, scale: int = 1, states: int = 30) -> np.ndarray:
    """The design matrix of ``Code(gain, scale)``: raw's, less the mean of the square every code sees."""
    raw = design_matrix(CAMERA, "raw", states, cache=None)
    (image,) = load_source(CAMERA).images
    mean = image.pixels[: image.usable_side, : image.usable_side].mean()
    if scale == 1:
        return gain * (raw - mean)
    blocks = raw.reshape(states, 19, 19)
    return np.kron(gain * (blocks - mean), np.ones((scale, scale))).reshape(states, -1)


def test_a_class_by_import_path_gives_the_design_matrix_its_objects_give(plugin):
    module = plugin()
    np.testing.assert_allclose(design_matrix(CAMERA, f"{module}:Code", 30, cache=None), expected(2.0))
    np.testing.assert_allclose(
        design_matrix(CAMERA, f"{module}:Code", 30, cache=None),
        design_matrix(CAMERA, get_representation(f"{module}:Code"), 30, cache=None),
    )
    assert representation_origin(f"{module}:Code").describe() == "import path"
    assert get_representation(f"{module}:Code", gain=5.0, scale=2).get_params() == {"gain": 5.0, "scale": 2}
    np.testing.assert_allclose(
        design_matrix(CAMERA, get_representation(f"{module}:Code", scale=2), 30, cache=None), expected(2.0, 2)
    )


def test_the_probe_codes_its_image_with_an_object_of_its_own(plugin):
    module = plugin()
    np.testing.assert_allclose(design_matrix(CAMERA, f"{module}:Learner", 30, cache=None), expected(2.0))


def test_an_entry_point_that_names_a_module_alone_is_refused(plugin, tmp_path):
    module = plugin()
    install(tmp_path, f"{module}_dist", "1.0", {f"{module}-module": module}, top_level=module)
    message = f"representation '{module}-module' (entry point of {module}_dist 1.0 ({module})): '{module}' is not an import path"
    with pytest.raises(InputError, match=re.escape(message)):
        check_representation(f"{module}-module")


def test_a_factory_gets_the_seed_and_those_settings_it_takes(plugin):
    module = plugin()
    code = representation_with(f"{module}:make_code", 3, nonzeros=2, alpha=0.5)  # alpha: not its parameter, left out
    assert code.seen == {"random_state": 3, "nonzeros": 2} and code.gain == 3.0 + 3 + 20
    plain = representation_with(f"{module}:Code", 7, nonzeros=2)  # takes neither: both left out
    assert plain.get_params() == {"gain": 2.0, "scale": 1}
    np.testing.assert_allclose(design_matrix(CAMERA, f"{module}:make_code", 30, seed=1, cache=None), expected(14.0))
    with pytest.raises(InputError, match=rf"'{module}:Code' takes no parameter alpha; it takes gain, scale\."):
        get_representation(f"{module}:Code", alpha=1)
    with pytest.raises(InputError, match=r"seed \(random_state\) must be an integer >= 0"):
        get_representation(f"{module}:Code", random_state=-1)


def test_run_capacity_with_a_plugin_beside_a_builtin(plugin, tmp_path, capsys):
    module = plugin()
    out = tmp_path / "out"
    args = ["run", "capacity", "--representations", f"{module}:Code,whitened", "--radius", "1,2"]
    assert main([*args, "--images", CAMERA, "--out", str(out), "--no-progress"]) == 0
    with open(out / "capacity.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [row["representation"] for row in rows] == [f"{module}:Code"] * 2 + ["whitened"] * 2
    assert all(row["stored_feasible"] == "True" for row in rows)  # 27 and 75 states stored by both
    assert f"{module}:Code" in (out / "table1.csv").read_text()
    assert "error" not in capsys.readouterr().err


def test_a_run_with_a_plugin_edited_since_is_not_taken_as_up_to_date(plugin, tmp_path, capsys):
    module = plugin()
    out = tmp_path / "out"
    args = ["run", "capacity", "--representations", f"{module}:Code", "--radius", "1", "--images", CAMERA]
    assert main([*args, "--out", str(out), "--no-progress"]) == 0
    first = json.loads((out / "capacity.json").read_text())["codes"][f"{module}:Code"]
    assert first["params"] == {"gain": 2.0, "scale": 1} and first["source"]
    with open(tmp_path / f"{module}.py", "a") as file:
        file.write("\n# edited\n")
    capsys.readouterr()
    assert main([*args, "--out", str(out), "--no-progress"]) == 0
    assert "up to date" not in capsys.readouterr().out
    second = json.loads((out / "capacity.json").read_text())["codes"][f"{module}:Code"]
    assert second["source"] != first["source"] and second["params"] == first["params"]


def test_the_environment_takes_a_plugin_by_name(plugin):
    module = plugin()
    env = gym.make(ENV, radius=1, horizon=3, images=CAMERA, representation=f"{module}:Code")
    obs, info = env.reset(seed=0)
    task = env.unwrapped.task
    np.testing.assert_allclose(obs, expected(2.0, states=task.n_states)[task.index(*info["state"])], rtol=1e-6)
    with pytest.raises(InputError, match=r"pixels, an installed plug-in(?:'s name| \([^)]*\)) or module:attribute"):
        gym.make(ENV, radius=1, representation="no-such-code")  # whatever plug-ins are installed


BROKEN = {
    "flat output": (
        "class Code:\n    scale = 1\n    def transform_image(self, gray):\n        return gray.ravel()\n",
        "Code",
        "returned an array of shape (2304,), not an s L x s L = 48 x 48 array",
    ),
    "not s L x s L": (
        "class Code:\n    scale = 2\n    def transform_image(self, gray):\n        return gray\n",
        "Code",
        "returned 48 x 48, not an s L x s L = 96 x 96 array (scale 2 times the side 48)",
    ),
    "NaN": (
        "class Code:\n    scale = 1\n    def transform_image(self, gray):\n        return gray / 0.0\n",
        "Code",
        "returned 2304 NaN or infinite values of 2304; a representation image must be finite",
    ),
    "raises": (
        "class Code:\n    scale = 1\n    def transform_image(self, gray):\n        raise RuntimeError('no GPU')\n",
        "Code",
        "raised RuntimeError: no GPU",
    ),
    "no scale": (
        "class Code:\n    def transform_image(self, gray):\n        return gray\n",
        "Code",
        "has no scale; give it an integer scale s >= 1",
    ),
    "fractional scale": (
        "class Code:\n    scale = 1.5\n    def transform_image(self, gray):\n        return gray\n",
        "Code",
        "its scale is 1.5, not an integer >= 1",
    ),
    "no transform": ("class Code:\n    scale = 1\n", "Code", "has no transform_image(gray) method"),
    "bad get_params": (
        "class Code:\n    scale = 1\n    def transform_image(self, gray):\n        return gray\n    def get_params(self):\n        return [1]\n",
        "Code",
        "get_params() returned a list, not a dict",
    ),
    "import error": (
        "import no_such_dependency\n",
        "Code",
        "module 'no_such_dependency' (which {module} imports) is not found",
    ),
    "error at import": (
        "raise ValueError('configure me first')\n",
        "Code",
        "importing {module} raised ValueError: configure me first; fix the module",
    ),
    "missing attribute": (
        "class Other:\n    pass\n",
        "Code",
        "{module} has no attribute 'Code'; name a class or factory function it defines",
    ),
    "not callable": ("Code = 3\n", "Code", "{module}:Code is of type int, not a class or function"),
    "needs an argument": (
        "class Code:\n    scale = 1\n    def __init__(self, size):\n        pass\n",
        "Code",
        "cannot be made: {module}:Code() raised TypeError",
    ),
    "bad path": ("", "Code.", "is not an import path; write module:attribute"),
}


@pytest.mark.parametrize("kind", BROKEN)
def test_a_broken_plugin_is_refused_in_one_line_naming_it_before_any_work(plugin, tmp_path, capsys, kind):
    source, attribute, fragment = BROKEN[kind]
    module = plugin(source)
    name = f"{module}:{attribute}"
    out = tmp_path / "out"
    assert main(["run", "capacity", "--representations", f"whitened,{name}", "--radius", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"natural-control: error: representation '{name}'") and err.count("\n") == 1
    assert fragment.format(module=module) in err and "Traceback" not in err
    assert not out.exists()  # refused while the settings were checked: no folder, no checkpoint
    with pytest.raises(InputError, match="representation"):
        design_matrix(CAMERA, name, 27, cache=None)


def test_a_missing_module_is_refused_by_every_command_and_the_environment(tmp_path, capsys):
    fragment = "representation 'not_on_the_path:Code': module 'not_on_the_path' is not found; put the folder"
    for args in (
        ["represent", "--representation", "not_on_the_path:Code", "--states", "27", "--out", str(tmp_path / "x.npy")],
        ["run", "tracking-cost", "--representations", "not_on_the_path:Code", "--states", "27", "--out", str(tmp_path)],
        ["run", "partial-training", "--representation", "not_on_the_path:Code", "--out", str(tmp_path)],
        ["representations", "not_on_the_path:Code"],
    ):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1, args
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match=fragment):
        gym.make(ENV, radius=1, representation="not_on_the_path:Code")


def test_an_entry_point_registers_a_code_by_name_with_its_distribution(plugin, tmp_path, capsys):
    module = plugin()
    install(tmp_path, f"{module}_dist", "1.4", {f"{module}-double": f"{module}:Code"}, top_level=module)
    name = f"{module}-double"
    np.testing.assert_allclose(design_matrix(CAMERA, name, 30, cache=None), expected(2.0))
    origin = representation_origin(name)
    assert (origin.kind, origin.distribution, origin.version) == ("entry point", f"{module}_dist", "1.4")
    assert origin.describe() == f"entry point of {module}_dist 1.4 ({module}:Code)"
    assert main(["representations"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith(name))
    assert line.split() == [
        name,
        "entry",
        "point",
        "of",
        f"{module}_dist",
        "1.4",
        f"({module}:Code)",
        "1",
        "yes",
        "no",
        "gain=2.0,",
        "scale=1",
    ]


def test_a_broken_entry_point_is_listed_as_not_usable_and_refused_when_used(plugin, tmp_path, capsys):
    module = plugin(BROKEN["NaN"][0])
    install(tmp_path, f"{module}_dist", "0.1", {f"{module}-nan": f"{module}:Code"}, top_level=module)
    assert main(["representations"]) == 0
    out = capsys.readouterr().out
    assert (
        f"Installed but not usable:\n  {module}-nan: representation '{module}-nan' (entry point of {module}_dist 0.1 ({module}:Code)) does not follow"
        in out
    )
    assert (
        main(["represent", "--representation", f"{module}-nan", "--states", "27", "--out", str(tmp_path / "x.npy")])
        == 2
    )
    assert "NaN or infinite values" in capsys.readouterr().err and not (tmp_path / "x.npy").exists()


def test_a_builtin_name_wins_over_an_entry_point_and_the_clash_is_one_warning_line(
    plugin, tmp_path, capsys, monkeypatch
):
    module = plugin()
    install(tmp_path, f"{module}_dist", "2.0", {"whitened": f"{module}:Code"}, top_level=module)
    args = ["represent", "--images", CAMERA, "--representation", "whitened", "--states", "27", "--no-cache"]
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # the once is the package's own, not the warnings registry's
        assert main([*args, "--out", str(tmp_path / "a.npy")]) == 0
        err = capsys.readouterr().err
        assert err == (
            f"natural-control: warning: distribution {module}_dist 2.0 registers the representation 'whitened' "
            f"({module}:Code), a built-in name; the built-in is used (the distribution should rename its entry "
            f"point, or use {module}:Code).\n"
        )
        monkeypatch.syspath_prepend(str(tmp_path / "elsewhere"))  # the entry points are looked for again
        assert main([*args, "--out", str(tmp_path / "b.npy")]) == 0
        assert capsys.readouterr().err == ""  # but the clash is said once per process
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), design_matrix(CAMERA, "whitened", 27, cache=None))


def test_two_distributions_registering_one_name_are_reported_and_the_first_is_used(plugin, tmp_path):
    module = plugin()
    for dist in ("first", "second"):
        install(tmp_path, f"{module}_{dist}", "1.0", {f"{module}-code": f"{module}:Code"}, top_level=module)
    with pytest.warns(PluginWarning, match=f"both register the representation '{module}-code'"):
        check_representation(f"{module}-code")


def test_the_cache_keys_a_plugin_by_its_import_path_params_and_version(plugin, tmp_path):
    module = plugin(name=f"versioned_{tmp_path.name}")
    info = install(tmp_path, f"{module}_dist", "1.0", {}, top_level=module)
    cache = Cache(tmp_path / "cache")
    calls = importlib.import_module(module).CALLS

    def files() -> int:
        return len(list((tmp_path / "cache").glob("*.npy")))

    first = design_matrix(CAMERA, f"{module}:Code", 30, cache=cache)
    assert files() == 1 and len(calls) == 2  # the probe's image, then the camera's
    np.testing.assert_array_equal(design_matrix(CAMERA, f"{module}:Code", 30, cache=cache), first)
    assert files() == 1 and len(calls) == 2  # a hit: not coded again
    design_matrix(CAMERA, get_representation(f"{module}:Code", gain=3.0), 30, cache=cache)
    assert files() == 2  # other params
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}_dist\nVersion: 1.1\n")
    design_matrix(CAMERA, f"{module}:Code", 30, cache=cache)
    assert files() == 3  # another version of its distribution


def test_a_module_of_no_distribution_is_keyed_by_its_source(plugin, tmp_path):
    module = plugin()
    cache = Cache(tmp_path / "cache")
    design_matrix(CAMERA, f"{module}:Code", 30, cache=cache)
    design_matrix(CAMERA, f"{module}:Code", 30, cache=cache)
    assert len(list((tmp_path / "cache").glob("*.npy"))) == 1
    with open(tmp_path / f"{module}.py", "a") as file:
        file.write("\n# edited\n")
    design_matrix(CAMERA, f"{module}:Code", 30, cache=cache)
    assert len(list((tmp_path / "cache").glob("*.npy"))) == 2


def test_a_code_without_get_params_is_not_cached_and_says_so_once(plugin, tmp_path, capsys):
    module = plugin()
    cache = tmp_path / "cache"
    args = ["represent", "--images", CAMERA, "--representation", f"{module}:Uncached", "--states", "27"]
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        for out in ("a.npy", "b.npy"):
            assert main([*args, "--cache-dir", str(cache), "--out", str(tmp_path / out)]) == 0
        err = capsys.readouterr().err
    assert err == (
        f"natural-control: warning: {module}:Uncached has no get_params(), so its representation images are not "
        "cached on disk and are computed again in every run; give it a get_params() that returns its constructor "
        "arguments to cache them.\n"
    )
    assert not list(cache.glob("*.npy"))
    np.testing.assert_allclose(np.load(tmp_path / "a.npy"), expected(2.0, states=27))


VARYING = """
import itertools

import numpy as np

COUNTER = itertools.count()


class Stamped:
    \"\"\"A code whose get_params() holds a fresh number on every call.\"\"\"

    scale = 1

    def transform_image(self, gray):
        return gray - gray.mean()

    def get_params(self):
        return {"gain": 1.0, "made": next(COUNTER)}


class Steady(Stamped):
    def get_params(self):
        return {"gain": 1.0}
"""


@pytest.mark.parametrize("name,warned", [("Stamped", True), ("Steady", False)])
def test_a_code_whose_get_params_changes_on_every_call_is_said_once(plugin, tmp_path, capsys, name, warned):
    module = plugin(VARYING)
    args = ["represent", "--images", CAMERA, "--representation", f"{module}:{name}", "--states", "27"]
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        for out in ("a.npy", "b.npy"):
            assert main([*args, "--cache-dir", str(tmp_path / "cache"), "--out", str(tmp_path / out)]) == 0
        err = capsys.readouterr().err
    said = f'natural-control: warning: representation \'{module}:{name}\': get_params() gives \'{{"gain": 1.0, "made": '
    assert (said in err and err.count("\n") == 1 and "so every run makes a new cache entry" in err) == warned, err
    assert warned or err == ""


def test_representations_lists_the_builtin_codes_and_your_own(plugin, capsys):
    module = plugin()
    assert main(["representations", f"{module}:Code", f"{module}:Uncached"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "from", "scale", "linear", "structured", "parameters"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert rows["whitened"] == ["whitened", "built-in", "1", "yes", "mosaic,", "aligned", "code_size=12"]
    assert rows["raw-x4"][:5] == ["raw-x4", "built-in", "2", "yes", "aligned"]
    assert rows["omp-x4"][:5] == ["omp-x4", "built-in", "2", "no", "no"]
    assert rows[f"{module}:Code"] == [f"{module}:Code", "import", "path", "1", "yes", "no", "gain=2.0,", "scale=1"]
    assert " ".join(rows[f"{module}:Uncached"][6:]) == "no get_params (not cached)"
    assert main(["representations", "--json", f"{module}:Code"]) == 0
    listed = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert listed["sparse-x16"]["scale"] == 4 and listed["sparse-x16"]["structured"] == ["mosaic", "aligned"]
    assert listed["raw"]["from"] == "built-in" and listed[f"{module}:Code"]["from"] == "import path"
    assert listed[f"{module}:Code"]["origin"] == {
        "kind": "import path",
        "target": f"{module}:Code",
        "distribution": None,
        "version": None,
    }
    assert [row["name"] for row in describe_representations()][:3] == ["raw", "raw-x4", "whitened"]


def test_a_plugin_on_pythonpath_works_from_the_command_line(plugin, tmp_path):
    module = plugin()
    plugin(BROKEN["not s L x s L"][0], name=f"{module}_broken")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    command = [sys.executable, "-m", "natural_control.cli", "representations"]
    listed = subprocess.run([*command, f"{module}:Code"], capture_output=True, text=True, env=env)
    assert listed.returncode == 0 and f"{module}:Code" in listed.stdout and listed.stderr == ""
    broken = subprocess.run([*command, f"{module}_broken:Code"], capture_output=True, text=True, env=env)
    assert broken.returncode == 2 and broken.stdout == ""
    assert broken.stderr == (
        f"natural-control: error: representation '{module}_broken:Code' does not follow the representation protocol: "
        "transform_image of a 48 x 48 test image returned 48 x 48, not an s L x s L = 96 x 96 array "
        "(scale 2 times the side 48).\n"
    )


CLI = [sys.executable, "-m", "natural_control.cli"]
MISBEHAVING = '''
import os
import sys

import numpy as np


class Base:
    """Well-behaved on the 48 x 48 probe image; each subclass misbehaves on a real (larger) one."""

    scale = 1

    def get_params(self):
        return {}

    def transform_image(self, gray):
        out = gray - gray.mean()
        return self.real(gray, out) if gray.shape[0] > 48 else out


class Raises(Base):
    def real(self, gray, out):
        raise RuntimeError("boom on a real image")


class Shape(Base):
    def real(self, gray, out):
        return out[:-1]


class Writes(Base):
    def real(self, gray, out):
        gray -= gray.mean()
        return gray


class Exit0(Base):
    def real(self, gray, out):
        sys.exit(0)


class OsExit(Base):
    def real(self, gray, out):
        os._exit(3)


class Nan(Base):
    def real(self, gray, out):
        out[0, 0] = np.nan
        return out


class Inf(Base):
    def real(self, gray, out):
        out[-1, -1] = -np.inf
        return out


class Complex(Base):
    def real(self, gray, out):
        return out + 1j


class Object(Base):
    def real(self, gray, out):
        return out.astype(object)


class Boolean(Base):
    def real(self, gray, out):
        return out > 0


class Memory(Base):
    def real(self, gray, out):
        raise MemoryError()


class Prints(Base):
    def transform_image(self, gray):
        print("hello from the plug-in")
        return gray - gray.mean()
'''
WHAT_WENT_WRONG = {
    "Raises": "raised RuntimeError: boom on a real image.",
    "Shape": "returned 503 x 504, not an array of shape 504 x 504.",
    "Writes": "raised ValueError: output array is read-only; it wrote into the image it was given, which is "
    "read-only: copy it first.",
    "Exit0": "called sys.exit(0), which would end natural-control; a code returns its array or raises.",
    "OsExit": "called os._exit(3), which would end natural-control; a code returns its array or raises.",
    "Nan": "returned 1 NaN or infinite values of 254016; a representation image must be finite.",
    "Inf": "returned 1 NaN or infinite values of 254016; a representation image must be finite.",
    "Complex": "returned an array of complex numbers, not an array of shape 504 x 504 of real numbers.",
    "Object": "returned an array of Python objects, not an array of shape 504 x 504 of real numbers.",
    "Boolean": "returned an array of booleans, not an array of shape 504 x 504 of real numbers.",
    "Memory": "ran out of memory (MemoryError: no message); give it more memory or a smaller image.",
}


def leftovers(folder) -> list[str]:
    """Temporary files under ``folder`` (the package's writers name theirs ``.NAME.PID.tmp``-like)."""
    return sorted(str(p) for p in folder.rglob("*") if p.is_file() and ".tmp" in p.name)


@pytest.mark.parametrize("name", WHAT_WENT_WRONG)
def test_a_code_that_misbehaves_on_a_real_image_is_one_line_in_represent(plugin, tmp_path, capsys, name):
    module = plugin(MISBEHAVING)
    cache, out = tmp_path / "cache", tmp_path / "out.npy"
    good = ["represent", "--images", CAMERA, "--states", "27", "--cache-dir", str(cache)]
    assert main([*good, "--representation", "whitened", "--out", str(tmp_path / "before.npy")]) == 0
    entries = sorted(p.name for p in cache.rglob("*.npy"))
    capsys.readouterr()
    assert main([*good, "--representation", f"{module}:{name}", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    said = (
        f"natural-control: error: representation '{module}:{name}': transform_image of image camera (504 x 504 pixels) "
    )
    assert captured.err == said + WHAT_WENT_WRONG[name] + "\n" and captured.out == ""
    assert not out.exists() and leftovers(tmp_path) == []
    assert sorted(p.name for p in cache.rglob("*.npy")) == entries  # no entry of the code, none of another changed
    assert main([*good, "--representation", "whitened", "--out", str(tmp_path / "after.npy")]) == 0
    assert (tmp_path / "after.npy").read_bytes() == (tmp_path / "before.npy").read_bytes()


def cache_state(folder) -> list[tuple[str, int]]:
    """Every cache entry under ``folder`` with its modification time: an entry written or rewritten shows."""
    return sorted((str(p.relative_to(folder)), p.stat().st_mtime_ns) for p in folder.rglob("*.npy"))


def results(folder) -> dict[str, object]:
    """What a command wrote under ``folder`` that a rerun must give again: its CSV and PNG files,
    less the times (manifests, the code-cost part, the card's transform columns)."""
    written = {}
    for path in sorted(folder.rglob("*")):
        name = str(path.relative_to(folder))
        if path.suffix not in (".csv", ".png") or name.startswith("code-cost"):
            continue
        written[name] = path.read_bytes()
        if name == "scorecard.csv":
            with open(path, newline="") as file:
                written[name] = [
                    {k: v for k, v in row.items() if not k.startswith("transform_")} for row in csv.DictReader(file)
                ]
    return written


SMALL_CARD = ["--references", "raw", "--capacity-radius", "1", "--mechanism-radius", "1", "--partial-radius", "1"]
SMALL_CARD += ["--generalisation-radius", "1", "--partial-horizon", "4", "--generalisation-horizon", "4"]
COMMANDS = {
    # the arguments, the code beside a good one (or the good one alone, given None); what is said before its line
    "run": (
        lambda code: (
            ["run", "capacity", "--representations", f"sparse-x4,{code}" if code else "sparse-x4"]
            + ["--radius", "1,2", "--images", CAMERA]
        ),
        "error: ",
    ),
    "scorecard": (
        lambda code: ["scorecard", "--representation", code or "whitened", "--images", CAMERA, *SMALL_CARD],
        "scorecard: capacity of {code} failed: ",
    ),
}


@pytest.mark.parametrize("processes", ["1", "2"])
@pytest.mark.parametrize("command", COMMANDS)
def test_every_misbehaviour_on_a_real_image_is_one_line_and_status_2_serially_and_in_a_pool(
    plugin, tmp_path, capfd, monkeypatch, command, processes
):
    """Each code of ``MISBEHAVING`` in turn: one line naming it, the image and what it did, status 2,
    no temporary file, no cache entry written or rewritten; a good run before and after gives the
    same bytes. The pool's workers write to the same stderr, which ``capfd`` reads."""
    module = plugin(MISBEHAVING)
    cache = tmp_path / "cache"
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(cache))
    arguments, first = COMMANDS[command]
    options = ["--processes", processes, "--no-progress", "--out"]
    assert main([*arguments(None), *options, str(tmp_path / "before")]) == 0
    entries = cache_state(cache)
    for name, went_wrong in WHAT_WENT_WRONG.items():
        code = f"{module}:{name}"
        capfd.readouterr()
        status = main([*arguments(code), *options, str(tmp_path / "misbehaving")])  # the card's reference parts reused
        said = f"representation {code!r}: transform_image of image camera (504 x 504 pixels) {went_wrong}"
        assert (status, capfd.readouterr().err) == (2, f"natural-control: {first.format(code=code)}{said}\n"), name
        assert leftovers(tmp_path) == [] and cache_state(cache) == entries, name
        if command == "run":
            assert results(tmp_path / "misbehaving") == {}, name
    capfd.readouterr()
    assert main([*arguments(f"{module}:Prints"), *options, str(tmp_path / "prints")]) == 0
    assert "hello" not in capfd.readouterr().out
    assert main([*arguments(None), *options, str(tmp_path / "after")]) == 0
    assert results(tmp_path / "after") == results(tmp_path / "before") != {}


def test_what_a_code_prints_stays_off_the_package_s_stdout(plugin, tmp_path, capsys):
    module = plugin(MISBEHAVING)
    assert main(["representations", "--json", f"{module}:Prints"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)[-1]["name"] == f"{module}:Prints" and "hello" in captured.err
    args = ["represent", "--images", CAMERA, "--states", "27", "--representation", f"{module}:Prints"]
    assert main([*args, "--out", str(tmp_path / "p.npy"), "--cache-dir", str(tmp_path / "cache")]) == 0
    captured = capsys.readouterr()
    assert "hello" not in captured.out and "hello from the plug-in" in captured.err
