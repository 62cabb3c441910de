"""The experiment contract, checked for every experiment, as scikit-learn's estimator checks are:
a new experiment that gets a piece wrong fails here, by name."""

import inspect
import json
from dataclasses import replace
from importlib import import_module

import pytest

from natural_control.engine import catalog
from natural_control.engine.contract import Experiment
from natural_control.engine.registry import EXPERIMENTS
from natural_control.engine.units import unit_key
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
