"""The experiment contract, checked for every experiment, as scikit-learn's estimator checks are:
a new experiment that gets a piece wrong fails here, by name."""

import inspect
import json
import os
import subprocess
import sys
import textwrap
from dataclasses import replace
from importlib import import_module
from pathlib import Path

import pytest

from natural_control.engine import catalog
from natural_control.engine.contract import Experiment
from natural_control.engine.registry import EXPERIMENTS
from natural_control.engine.runner import resolve_settings
from natural_control.engine.units import unit_key
from natural_control.experiments.shared.needs import no_estimate
from natural_control.infra.errors import InputError
from natural_control.infra.limits import BLAS_VARIABLES, Limit
from natural_control.infra.resources import Needs
from natural_control.scorecard import code_cost

ALL = {**{name: EXPERIMENTS[name] for name in EXPERIMENTS}, "code-cost": code_cost.EXPERIMENT}
"""Every experiment: those ``reproduce`` runs and the scorecard's own part."""
SCALES = ("quick", "paper")


@pytest.fixture(params=list(ALL))
def experiment(request) -> Experiment:
    return ALL[request.param]


def test_it_is_its_modules_experiment_under_its_name(experiment):
    """A worker finds an experiment by ``module`` alone; ``run NAME`` by its name."""
    assert import_module(experiment.module).EXPERIMENT is experiment
    registered = EXPERIMENTS[experiment.name] if experiment.name in EXPERIMENTS else ALL[experiment.name]
    assert registered is experiment


def test_its_settings_round_trip_through_their_command_line_text(experiment):
    for scale in SCALES:
        for key, value in experiment.settings[scale].items():
            setting = experiment.schema[key]
            assert setting.read(key, setting.kind.text(value)) == value, (experiment.name, scale, key)


def test_its_units_are_distinct_plain_keyword_sets_its_run_unit_takes(experiment):
    signature = inspect.signature(experiment.run_unit)
    for scale in SCALES:
        settings = experiment.settings[scale]
        units = experiment.units(settings)
        assert units, (experiment.name, scale)
        assert len({unit_key(unit) for unit in units}) == len(units), experiment.name  # the checkpoint's keys
        for unit in units:
            assert json.loads(json.dumps(unit)) == unit, (experiment.name, unit)  # only names and numbers travel
            signature.bind(settings, **unit)


def test_every_units_cost_is_a_positive_number(experiment):
    """A pool sizes and orders units by their cost; a cost read from a key that is not what the
    unit does (deep-baseline's exact rows have the representation '') once stopped a run at once."""
    for scale in SCALES:
        settings = experiment.settings[scale]
        costs = [experiment.cost(settings, unit) for unit in experiment.units(settings)]
        assert all(isinstance(c, float | int) and c > 0 for c in costs), (experiment.name, scale)


def test_every_units_needs_are_bytes_of_memory_and_of_disk_per_path(experiment):
    for scale in SCALES:
        settings = experiment.settings[scale]
        for unit in experiment.units(settings):
            needs = experiment.needs(settings, unit)
            assert isinstance(needs, Needs), (experiment.name, scale, unit)
            assert isinstance(needs.memory, int) and needs.memory >= 0, (experiment.name, scale, unit)
            assert all(isinstance(path, Path) for path in needs.disk), (experiment.name, scale, unit)
            assert all(isinstance(size, int) and size >= 0 for size in needs.disk.values()), (experiment.name, unit)


def test_its_validate_refuses_by_its_needs(experiment, monkeypatch):
    """The largest unit's ``needs`` is what ``validate`` refuses a run by: a byte less memory
    than it and the run is refused in one sentence, that much and it is not. (Refused first: the
    checks that pass go on to draw the images, whose drawing then no longer counts.)"""
    if experiment.needs is no_estimate:
        pytest.skip(f"{experiment.name} makes no estimate")
    largest = catalog.estimate(experiment, "quick").memory
    budget = Limit(largest - 1, "this machine's free memory")
    monkeypatch.setattr("natural_control.infra.resources.memory_budget", lambda: budget)
    with pytest.raises(InputError, match=r" needs about .* of memory; this machine has .* free \(ask for less"):
        resolve_settings(experiment, "quick")
    budget = Limit(largest, "this machine's free memory")
    resolve_settings(experiment, "quick")


MEASURE = textwrap.dedent(
    """
    import json, sys
    from natural_control.engine.registry import get_experiment
    from natural_control.engine.runner import resolve_settings
    from natural_control.infra.progress import progress_shown
    from natural_control.infra.resources import without_refusals

    def status(field):  # bytes of a field of /proc/self/status
        return next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith(field))

    experiment = get_experiment(sys.argv[1])
    settings = resolve_settings(experiment, "quick", json.loads(sys.argv[2]))
    (unit,) = experiment.units(settings)
    estimate = experiment.needs(settings, unit).memory  # as a worker reads it, before the unit starts
    with open("/proc/self/clear_refs", "w") as file:
        file.write("5")  # the peak resident set (VmHWM) starts again from what is resident now
    resident = status("VmRSS:")
    with without_refusals(), progress_shown(False):
        experiment.run_unit(settings, **unit)
    print(json.dumps({"estimate": estimate, "used": status("VmHWM:") - resident}))
    """
)
TOLERANCE = 1.25
"""How far a unit's peak may go beyond its estimate: the estimates aim at the measured peaks within
a few tens of percent (``infra.resources``), and a process's resident set also grows by what the
unit touches that is not its data (modules it imports first, the allocator's arenas)."""


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="needs Linux's /proc/self/clear_refs")
@pytest.mark.parametrize(
    "overrides",
    [
        {"representations": ["sparse-x64"], "states": [[675]]},
        {"representations": ["sparse-x64"], "states": [[1587]], "images": "dead-leaves:800:1", "dtype": "float32"},
    ],
    ids=["675-float64", "1587-float32"],
)
def test_a_units_needs_bound_what_it_uses(tmp_path, overrides):
    """tracking-cost's unit of sparse-x64, run alone in a fresh process with one BLAS thread: its
    peak resident set above what the process held before it is within ``TOLERANCE`` of its
    ``needs``. On 675 states the design matrix of 23104 features is read whole; on 1587 float32
    ones the Gram product reads it in two blocks, each converted to float64 (about 500 MB at the
    peak, which an estimate of the Gram matrix and its factor alone put at 340 MB). An experiment
    whose ``needs`` gives too little fails here."""
    env = {**os.environ, "NATURAL_CONTROL_CACHE": str(tmp_path), **dict.fromkeys(BLAS_VARIABLES, "1")}
    done = subprocess.run(
        [sys.executable, "-c", MEASURE, "tracking-cost", json.dumps(overrides)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout)
    assert 0 < found["used"] <= TOLERANCE * found["estimate"], found


def test_its_claims_require_settings_it_has(experiment):
    for claim in experiment.claims:
        assert set(claim.requires) <= set(experiment.schema), (experiment.name, claim.text)


def test_its_columns_are_distinct(experiment):
    assert experiment.columns and len(set(experiment.columns)) == len(experiment.columns)


def test_every_registered_experiment_has_a_catalog_row_and_a_measurement():
    measured = catalog.load_measured()["experiments"]
    assert [row["experiment"] for row in catalog.rows()] == list(EXPERIMENTS)
    assert set(EXPERIMENTS) <= set(measured)


@pytest.mark.parametrize("field,value", [("run_unit", None), ("cost", 3), ("columns", "radius"), ("claims", ["x"])])
def test_a_missing_or_mistyped_piece_is_refused_when_the_experiment_is_made(field, value):
    with pytest.raises(TypeError, match=field):
        replace(EXPERIMENTS["horizon"], **{field: value})
