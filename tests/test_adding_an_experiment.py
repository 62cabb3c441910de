"""The example of docs/guide/adding-an-experiment.md, installed as a user installs it (an entry
point of natural_control.experiments): it passes the contract and appears in `experiments`,
`run` and `reproduce` without any other edit."""

import csv
import re
from pathlib import Path

import pytest

from natural_control.cli import main
from natural_control.engine.registry import EXPERIMENTS

from . import test_contract as contract

PAGE = Path(__file__).parent.parent / "docs" / "guide" / "adding-an-experiment.md"


@pytest.fixture
def example(tmp_path, monkeypatch):
    """The page's Python block as the module ``greedy_share`` of an installed distribution."""
    (code,) = re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)
    assert len(code.splitlines()) <= 80  # a page a contributor reads whole
    (tmp_path / "greedy_share.py").write_text(code)
    info = tmp_path / "greedy_share-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: greedy-share\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[natural_control.experiments]\ngreedy-share = greedy_share:EXPERIMENT\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return EXPERIMENTS["greedy-share"]


def test_the_example_is_registered_and_passes_the_contract(example, monkeypatch):
    assert "greedy-share" in EXPERIMENTS and list(EXPERIMENTS)[-1] == "greedy-share"  # after the package's own
    contract.test_it_is_its_modules_experiment_under_its_name(example)
    contract.test_its_settings_round_trip_through_their_command_line_text(example)
    contract.test_its_units_are_distinct_plain_keyword_sets_its_run_unit_takes(example)
    contract.test_every_units_cost_is_a_positive_number(example)
    contract.test_every_units_needs_are_bytes_of_memory_and_of_disk_per_path(example)
    contract.test_its_validate_refuses_by_its_needs(example, monkeypatch)
    contract.test_its_claims_require_settings_it_has(example)
    contract.test_its_columns_are_distinct(example)


def test_the_example_is_listed_run_and_reproduced(example, tmp_path, capsys, monkeypatch):
    from natural_control import experiments

    assert main(["experiments"]) == 0
    assert re.search(r"^greedy-share\s+not in the paper \(an example\)", capsys.readouterr().out, re.M)
    assert main(["run", "greedy-share", "--out", str(tmp_path / "run"), "--no-progress"]) == 0
    with open(tmp_path / "run" / "greedy-share.csv", newline="") as file:
        shares = {float(r["p"]): float(r["greedy_optimal_share"]) for r in csv.DictReader(file)}
    assert shares[0.75] == 1.0 and shares[0.0] < 1.0  # greedy is suboptimal somewhere at p = 0 (the paper's A1)
    monkeypatch.setattr(experiments, "MODULES", {"horizon": experiments.MODULES["horizon"]})  # one of ours beside it
    assert main(["reproduce", "--out", str(tmp_path / "all"), "--no-progress", "--processes", "1"]) == 0
    with open(tmp_path / "all" / "claims.csv", newline="") as file:
        mine = [r for r in csv.DictReader(file) if r["experiment"] == "greedy-share"]
    assert [(r["claim"], r["verdict"]) for r in mine] == [
        ("Ours: at p = 0.75 greedy is optimal from every feasible start", "match")
    ]
    assert "<section id='greedy-share'>" in (tmp_path / "all" / "index.html").read_text()


def test_an_entry_point_that_is_not_an_experiment_is_refused_in_one_sentence(tmp_path, monkeypatch):
    from natural_control.infra.errors import InputError

    (tmp_path / "not_one.py").write_text("def units(settings):\n    return []\n")
    info = tmp_path / "not_one-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: not-one\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[natural_control.experiments]\nnot-one = not_one:units\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "not-one" in EXPERIMENTS
    with pytest.raises(InputError, match=r"^the entry point 'not-one' .* is not an Experiment named 'not-one'"):
        EXPERIMENTS["not-one"]
