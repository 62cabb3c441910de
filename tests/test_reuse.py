"""The result cache (``engine.reuse``): a storage unit one experiment ran is read, not run, by
another with the same recipe, and any change of what determines its rows runs it again."""

import csv
import json
import warnings

import numpy as np
import pytest
from PIL import Image

from natural_control.engine.registry import EXPERIMENTS
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments.shared import storage
from natural_control.infra.cache import Cache, CorruptCacheWarning

SMALL = {"representations": ["whitened"], "images": ["builtin"], "radius": [1, 2], "lockstep": 1}
"""Settings at which capacity and iterations sweep the same trials (iterations' own patch is 20)."""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A result cache of the test's own, read (the suite's ``conftest`` turns reading off)."""
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("NATURAL_CONTROL_REUSE", "1")
    return Cache(tmp_path / "cache")


def run(name, folder, **overrides):
    return run_experiment(EXPERIMENTS[name], folder, overrides={**SMALL, "patch": 19, **overrides}, progress=False)


def rows(folder, name):
    with open(folder / f"{name}.csv", newline="") as file:
        return list(csv.DictReader(file))


def test_a_trial_capacity_ran_is_read_by_iterations_and_its_rows_are_the_same(cache, tmp_path):
    ran = run("capacity", tmp_path / "capacity")
    read = run("iterations", tmp_path / "iterations")
    assert ran["units_read"] == [] and ran["unit_seconds"]
    assert read["units_read"] == EXPERIMENTS["iterations"].units(read["settings"])
    assert read["unit_seconds"] == []  # nothing ran
    assert rows(tmp_path / "iterations", "iterations") == rows(tmp_path / "capacity", "capacity")


def test_a_second_run_into_another_folder_reads_every_unit_and_writes_the_same_bytes(cache, tmp_path):
    run("capacity", tmp_path / "a")
    again = run("capacity", tmp_path / "b")
    assert len(again["units_read"]) == len(EXPERIMENTS["capacity"].units(again["settings"]))
    for name in ("capacity.csv", "capacity.png", "table1.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


CHANGES = {
    "boundary": "free",
    "extraction": "aligned",
    "horizon": 2,
    "maxit": 100,
    "operator": "dense",
    "p": 0.5,
    "patch": 20,
    "seed": 1,
    "solver": "direct",
    "tol": 1e-5,
}
"""One other value of every setting a storage unit's rows depend on."""


def test_every_setting_but_the_sweeps_is_in_the_recipe_and_changes_it():
    settings = resolve_settings(EXPERIMENTS["capacity"], "quick", SMALL)
    assert set(CHANGES) == set(settings) - set(storage.SWEEP)
    unit = EXPERIMENTS["capacity"].units(settings)[0]
    base = storage.recipe(settings, unit)
    for key, value in CHANGES.items():
        assert storage.recipe({**settings, key: value}, unit) != base, key
    for other in (
        {**unit, "states": 75},
        {**unit, "representation": "sparse-x4"},
        {**unit, "image": "dead-leaves:800:1"},
    ):
        assert storage.recipe(settings, other) != base
    # the rows of one trial alone are those of a lockstep unit of it alone; table1-images' rows are others
    assert storage.recipe(settings, {"representation": "whitened", "trials": [["builtin", unit["states"]]]}) == base
    assert EXPERIMENTS["table1-images"].recipe(settings, unit) != base


def test_a_change_of_setting_runs_the_units_again_and_no_reuse_runs_them_all(cache, tmp_path, monkeypatch):
    run("capacity", tmp_path / "a")
    changed = run("capacity", tmp_path / "b", tol=1e-5)
    assert changed["units_read"] == [] and len(changed["unit_seconds"]) == 2
    monkeypatch.setenv("NATURAL_CONTROL_REUSE", "0")
    again = run("capacity", tmp_path / "c")
    assert again["units_read"] == [] and len(again["unit_seconds"]) == 2


def test_other_pixels_under_the_same_file_name_run_the_units_again(cache, tmp_path):
    path = tmp_path / "scene.png"
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 256, (256, 256), dtype=np.uint8)).save(path)
    first = run("capacity", tmp_path / "a", images=[str(path)])
    Image.fromarray(rng.integers(0, 256, (256, 256), dtype=np.uint8)).save(path)
    second = run("capacity", tmp_path / "b", images=[str(path)])
    assert first["units_read"] == [] and second["units_read"] == []
    assert rows(tmp_path / "a", "capacity") != rows(tmp_path / "b", "capacity")


def test_a_corrupt_record_is_said_and_run_again_to_the_same_rows(cache, tmp_path):
    run("capacity", tmp_path / "a")
    records = [path for path in cache.root.glob("*.npy") if b'"iterations": ' in path.read_bytes()]
    assert len(records) == 2  # one per unit
    for path in records:
        path.write_bytes(path.read_bytes().replace(b'"iterations": ', b'"iterationz": '))
    with pytest.warns(CorruptCacheWarning):
        again = run("capacity", tmp_path / "b")
    assert again["units_read"] == []
    assert rows(tmp_path / "a", "capacity") == rows(tmp_path / "b", "capacity")


def test_rows_that_strict_json_cannot_hold_are_not_kept_and_the_run_says_so(cache):
    from natural_control.engine.reuse import Reuse

    unit = {"representation": "whitened", "image": "builtin", "states": 27}
    experiment = EXPERIMENTS["capacity"]
    results = Reuse(experiment, resolve_settings(experiment, "quick", SMALL), {}, cache)
    with pytest.warns(UserWarning, match="not kept in the result cache"):
        results.keep(unit, [{"relres": float("nan")}])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert results.read([unit]) == {}
    results.keep(unit, [{"relres": 1.0}])
    assert results.read([unit]) == {json.dumps(unit, sort_keys=True): [{"relres": 1.0}]}


def test_a_checkpoint_keeps_which_units_were_read_for_the_resumed_run(tmp_path):
    from natural_control.engine.checkpoints import read_checkpoint, stamp

    settings = {"tol": 1e-6}
    path = tmp_path / ".capacity.checkpoint.jsonl"
    records = [stamp(settings), {"unit": "a", "rows": [], "read": True}, {"unit": "b", "rows": [], "seconds": 1.0}]
    path.write_text("".join(json.dumps(record) + "\n" for record in records))
    read: set[str] = set()
    assert set(read_checkpoint(path, settings, read=read)) == {"a", "b"}
    assert read == {"a"}
