"""``reproduce`` checks every unit before the first runs, and an experiment that fails midway
leaves the report of the others."""

import csv

import pytest

from natural_control.cli import main
from natural_control.engine.registry import EXPERIMENTS
from natural_control.infra.errors import InputError

from .conftest import SMALL
from .runs import swap


def test_a_unit_that_would_fail_late_is_refused_before_the_first_experiment_runs(tmp_path, capsys, monkeypatch):
    """The whitened aligned code of chelsea (225 cells of 19 x 19) cannot be fitted: mechanism,
        near the end of the run, is refused before horizon, the first experiment, does any unit; the
    refusal is the only line."""
    for name, trimmed in SMALL.items():
        monkeypatch.setitem(EXPERIMENTS[name].settings, "quick", {**EXPERIMENTS[name].settings["quick"], **trimmed})
    mechanism = EXPERIMENTS["mechanism"]
    late = {"images": ["builtin:chelsea"], "radius": [1], "representations": ["whitened"], "extractions": ["aligned"]}
    monkeypatch.setitem(mechanism.settings, "quick", {**mechanism.settings["quick"], **late})

    def no_unit(*args, **kwargs):
        raise AssertionError("a unit ran before every unit was checked")

    swap(monkeypatch, EXPERIMENTS["horizon"], run_unit=no_unit)
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--no-progress"]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert captured.out == ""  # nor a skipped experiment's line (deep-baseline without its extra) before it
    assert len(err) == 1 and "image 'chelsea': the 225 cells of 361 pixels have a singular covariance" in err[0]
    assert not out.exists()


@pytest.fixture
def three_experiments(monkeypatch):
    """reproduce over horizon, initial-states and discounted only, initial-states failing in its unit."""
    from natural_control import experiments

    monkeypatch.setattr(
        experiments, "MODULES", {k: experiments.MODULES[k] for k in ("horizon", "initial-states", "discounted")}
    )

    def broken(*args, **kwargs):
        raise InputError("a unit broke\nover two lines")

    swap(monkeypatch, EXPERIMENTS["initial-states"], run_unit=broken)


def test_an_experiment_that_fails_midway_leaves_the_report_of_the_others(tmp_path, capsys, three_experiments):
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--no-progress", "--processes", "1"]) == 1  # the broken unit here
    err = capsys.readouterr().err
    assert "natural-control: initial-states failed: a unit broke over two lines" in err
    assert "1 experiment(s) failed: initial-states" in err
    with open(out / "claims.csv", newline="") as file:
        claims = list(csv.DictReader(file))
    verdicts = {(c["experiment"], c["verdict"]) for c in claims}
    assert verdicts >= {("horizon", "match"), ("discounted", "match"), ("initial-states", "failed")}
    failed = [c for c in claims if c["experiment"] == "initial-states"]
    assert len(failed) == len(EXPERIMENTS["initial-states"].claims) > 0
    assert all(c["verdict"] == "failed" and c["note"] == "a unit broke over two lines" for c in failed)
    page = (out / "index.html").read_text()
    assert "This experiment failed</b>: a unit broke over two lines" in page
    assert (out / "horizon.png").exists() and (out / "discounted.csv").exists()
    assert not (out / "initial-states.csv").exists()


@pytest.mark.parametrize("options", [[], ["--processes", "2"]])
def test_reproduce_checks_each_experiment_once_before_the_first_runs(tmp_path, monkeypatch, options):
    """Every experiment is validated as reproduce resolves its settings, not again as it runs, nor
    for the pool's memory check, which takes its estimate from the same checks."""
    from natural_control import experiments

    names = ("horizon", "initial-states", "discounted")
    monkeypatch.setattr(experiments, "MODULES", {k: experiments.MODULES[k] for k in names})
    calls = []
    for name in names:
        experiment = EXPERIMENTS[name]
        swap(monkeypatch, experiment, validate=lambda s, v=experiment.validate, n=name: (calls.append(n), v(s))[1])
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--no-progress", *options]) == 0
    assert sorted(calls) == sorted(names)
