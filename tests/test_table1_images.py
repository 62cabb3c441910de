"""Table 1 over many images: trials only where a source holds the count, mean, min and max over
the trials, the claims about the paper's means, and LSQR's condition estimate beside the iterations."""

import csv
import json

import pytest

from natural_control.cli import main
from natural_control.engine.catalog import estimate
from natural_control.engine.executors.memory import unit_memory
from natural_control.engine.runner import resolve_settings
from natural_control.experiments import table1_images
from natural_control.experiments.shared import fitted, storage
from natural_control.infra.errors import InputError
from natural_control.infra.limits import Limit
from natural_control.reporting.claims import check

from .runs import options


def trial(image, states, iterations, stored=True, acond=None, name="whitened", low_contrast=0.1):
    return {
        "representation": name,
        "image": image,
        "states": states,
        "iterations": iterations,
        "stored": stored,
        "iterations_feasible": 2 * iterations,
        "stored_feasible": stored,
        "acond": 10.0 * iterations if acond is None else acond,
        "low_contrast": low_contrast,
    }


def claims(rows, settings):
    tables = {"rows": rows, **{name: table for name, (table, _) in table1_images.tables(rows, settings).items()}}
    found = check(table1_images.CLAIMS, table1_images.NAME, tables, settings, settings)
    return lambda start: next(r for r in found if r["claim"].startswith(start))


def test_a_source_too_small_for_a_count_is_left_out_of_that_count_only():
    settings = resolve_settings(
        table1_images.EXPERIMENT,
        "quick",
        {"representations": "whitened", "states": "243,1323", "images": "builtin:camera,builtin"},
    )
    trials = table1_images.trials(settings)
    assert [(u["image"], u["states"]) for u in trials] == [("builtin:camera", 243), ("builtin", 243), ("builtin", 1323)]


def test_a_unit_holds_lockstep_consecutive_trials_of_one_code_the_remainder_first():
    settings = resolve_settings(
        table1_images.EXPERIMENT,
        "quick",
        {"representations": "whitened,sparse-x4", "states": "243;1323", "lockstep": "2",
         "images": "builtin:camera,builtin,dead-leaves:800:1"},
    )  # fmt: skip
    assert table1_images.units(settings) == [  # builtin:camera holds no 1323 states
        {"representation": "whitened", "trials": [["builtin:camera", 243]]},
        {"representation": "whitened", "trials": [["builtin", 243], ["dead-leaves:800:1", 243]]},
        {"representation": "sparse-x4", "trials": [["builtin", 1323], ["dead-leaves:800:1", 1323]]},
    ]
    each = table1_images.units({**settings, "lockstep": 1})
    assert each == table1_images.trials(settings) and each[0] == {
        "representation": "whitened",
        "image": "builtin:camera",
        "states": 243,
    }


def test_a_count_no_source_holds_is_refused_in_one_line(tmp_path, capsys):
    code = main(
        ["run", "table1-images", "--out", str(tmp_path / "out"), "--representations", "whitened", "--states", "243,1323",
         "--images", "builtin:camera"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "no image source of builtin:camera holds 1323 states" in err
    assert not (tmp_path / "out").exists()


def test_the_summary_has_mean_least_and_most_over_the_trials_by_each_criterion():
    rows = [trial("a", 243, 100), trial("b", 243, 300, acond=5.0), trial("c", 243, 200, stored=False)]
    summary = table1_images.summary_rows(rows)
    assert [r["criterion"] for r in summary] == ["paper", "feasible"]
    assert {
        k: summary[0][k]
        for k in ("images", "stored_by", "iterations_mean", "iterations_min", "iterations_max", "iterations_se")
    } == {
        "images": 3,
        "stored_by": 2,
        "iterations_mean": 200.0,
        "iterations_min": 100,
        "iterations_max": 300,
        "iterations_se": pytest.approx(100 / 3**0.5),  # standard deviation 100 over the three trials
    }
    assert summary[1]["iterations_mean"] == 400.0 and summary[0]["acond_mean"] == pytest.approx((1000 + 5 + 2000) / 3)


def test_the_papers_mean_inside_or_outside_the_range_over_images():
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", {"representations": "whitened", "states": "243,363"})
    inside = [trial("a", 243, 100), trial("b", 243, 300), trial("a", 363, 900, False), trial("b", 363, 800, False)]
    outside = [{**r, "iterations": r["iterations"] + 150} if r["states"] == 243 else r for r in inside]
    text = "Ours: Table 1 over images: the paper's mean of 177 iterations for whitened at 243 lies within"
    assert claims(inside, settings)(text)["verdict"] == "match"
    assert claims(outside, settings)(text)["verdict"] == "differs"
    stored = "Table 1 over images: every image stores whitened's 243 values"
    beyond = "Table 1 over images: whitened stores no count of the grid above 243: the next, 363, is more than its 361"
    assert claims(inside, settings)(stored)["verdict"] == claims(inside, settings)(beyond)["verdict"] == "match"
    one_stores_more = [r if r["states"] == 243 else {**r, "stored": True} for r in inside]
    assert claims(one_stores_more, settings)(beyond)["verdict"] == "differs"
    one_fails = [r if r["states"] == 363 or r["image"] == "a" else {**r, "stored": False} for r in inside]
    assert claims(one_fails, settings)(stored)["verdict"] == "differs"


def test_both_tables_x16_largest_count_rows_note_that_the_papers_figure_7_uses_5547():
    """The paper's Table 1 says sparse-x16 stores at most 5043; its Figure 7 text trains it on 5547."""
    from natural_control.experiments import capacity

    for module in (capacity, table1_images):
        [row] = [claim for claim in module.CLAIMS if "the largest count sparse-x16 stores" in claim.text]
        assert "Figure 7 text also uses 5547 states" in row.note, module.NAME
    [row] = [claim for claim in table1_images.CLAIMS if "the largest count sparse-x16 stores" in claim.text]
    assert row.note.startswith("among the counts run: this one and the next")


def test_a_run_writes_the_trials_the_summary_and_the_claims(reproduced):
    with open(reproduced / "table1-images-summary.csv", newline="") as file:
        summary = list(csv.DictReader(file))
    assert {(r["representation"], r["states"], r["criterion"]) for r in summary} == {
        ("whitened", n, c) for n in ("243", "363") for c in ("paper", "feasible")
    }
    assert all(r["images"] == "2" for r in summary)
    manifest = json.loads((reproduced / "table1-images.json").read_text())
    verdicts = {c["claim"]: c["verdict"] for c in manifest["claims"]}
    assert verdicts["Table 1 over images: every image stores whitened's 243 values"] == "match"
    assert "Spearman's rank correlation" in manifest["caption"]
    with open(reproduced / "table1-images.csv", newline="") as file:
        trials = list(csv.DictReader(file))
    assert all(float(r["acond"]) > 1 and 0 < float(r["low_contrast"]) < 1 for r in trials)


@pytest.mark.parametrize(
    "name,operator,trials",
    [
        ("whitened", "dense", [("builtin", 243), ("dead-leaves:800:1", 243), ("builtin", 363)]),
        (
            "sparse-x16",
            "structured",
            [("dead-leaves:1200", 243), ("dead-leaves:1200", 507), ("dead-leaves:800:1", 507)],
        ),
    ],
)
def test_trials_in_lockstep_agree_with_each_alone_and_one_alone_is_its_row(name, operator, trials):
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", {"operator": operator})
    together = storage.run_lockstep(settings, name, trials)
    alone = [storage.run_trial(settings, name, image, n)[0] for image, n in trials]
    assert [(r["image"], r["states"]) for r in together] == trials
    for got, want in zip(together, alone):
        assert {k: got[k] for k in ("features", "stored", "stored_feasible")} == {
            k: want[k] for k in ("features", "stored", "stored_feasible")
        }
        for key in ("iterations", "iterations_feasible"):  # rounding apart: a few in a thousand
            assert abs(got[key] - want[key]) <= max(2, 0.01 * want[key]), (key, got[key], want[key])
    assert storage.run_lockstep(settings, name, trials[:1]) == alone[:1]  # exactly, bit for bit
    horizon = {**settings, "horizon": 2}  # two periods: each trial by fitted value iteration
    assert storage.run_lockstep(horizon, name, trials[:2]) == [
        storage.run_trial(horizon, name, image, n)[0] for image, n in trials[:2]
    ]


def test_a_units_work_is_its_trials_work():
    settings = resolve_settings(
        table1_images.EXPERIMENT, "quick", {"representations": "sparse-x4", "states": "1323,1587", "lockstep": "2"}
    )
    unit = table1_images.units(settings)[0]
    features = (2 * 19) ** 2  # sparse-x4: scale 2, 19-pixel patches
    assert table1_images.EXPERIMENT.cost(settings, unit) == sum(n for _, n in unit["trials"]) * features


@pytest.mark.parametrize("lockstep", ["4", "1"])
def test_a_workers_memory_check_counts_the_units_own_trials(lockstep):
    # no one list narrows table1-images to a unit: each code goes with its counts, a lockstep unit takes several images
    settings = resolve_settings(
        table1_images.EXPERIMENT,
        "quick",
        {"images": "builtin,dead-leaves:800:1,dead-leaves:800:2", "lockstep": lockstep},
    )
    for unit in table1_images.units(settings):
        memory = unit_memory(table1_images.EXPERIMENT, settings, unit)
        if "trials" in unit:  # the most a lockstep unit holds: each image's largest operator, all at once
            _, together = storage.lockstep_request(settings, unit["representation"], unit["trials"], {})
            assert memory == together.memory
        else:  # a trial alone: the estimate of a run of that trial alone
            alone = {"representations": unit["representation"], "states": str(unit["states"]), "images": unit["image"]}
            only = resolve_settings(table1_images.EXPERIMENT, "quick", {**alone, "lockstep": "1"})
            assert memory == estimate(table1_images.EXPERIMENT, only).memory


def test_a_unit_whose_operators_do_not_fit_together_is_refused_before_any_work(monkeypatch):
    options = {"representations": "sparse-x4", "states": "1323", "images": "dead-leaves:800:1,dead-leaves:800:2"}
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", options)  # lockstep 4: both trials in one unit
    one = fitted.unit_needs(settings, "dead-leaves:800:1", "sparse-x4", 1323, operator="auto").memory
    budget = Limit(int(1.5 * one), "this machine's free memory")
    monkeypatch.setattr("natural_control.infra.resources.memory_budget", lambda: budget)
    table1_images.validate({**settings, "lockstep": 1})  # one source at a time fits
    with pytest.raises(InputError, match=r"lockstep LSQR of 2 trials \(sparse-x4, 2 image sources\) needs about"):
        table1_images.validate(settings)


def test_capacity_in_lockstep_units_has_the_same_rows_to_rounding(tmp_path):
    def rows(lockstep):
        out = tmp_path / lockstep
        overrides = {"representations": "whitened,sparse-x4", "radius": "3,4,5,7", "lockstep": lockstep}
        assert main(["run", "capacity", "--out", str(out), "--no-progress", *options(overrides)]) == 0
        return list(csv.DictReader((out / "capacity.csv").open())), json.loads((out / "capacity.json").read_text())

    (alone, _), (together, manifest) = rows("1"), rows("3")
    assert [len(u["trials"]) for u in manifest["unit_seconds"]] == [1, 3, 1, 3]  # the remainder first
    assert [(r["representation"], r["states"]) for r in together] == [(r["representation"], r["states"]) for r in alone]
    for got, want in zip(together, alone):
        assert got["stored"] == want["stored"]
        assert abs(int(got["iterations"]) - int(want["iterations"])) <= max(2, 0.01 * int(want["iterations"]))


def test_the_captions_rank_correlation_counts_the_stored_trials_only():
    rising = [trial(image, 243, 100 * (k + 1), acond=10.0 * (k + 1)) for k, image in enumerate("abcd")]
    unstored = [trial("e", 363, 1, stored=False, acond=1e9)]  # would break the ranks if it counted
    assert table1_images.rank_correlation(rising + unstored) == pytest.approx(1.0)
    assert table1_images.rank_correlation([{**r, "acond": 100.0 - r["acond"]} for r in rising]) == pytest.approx(-1.0)


def test_the_spread_over_images_is_claimed_wider_than_the_25_percent_band_only_where_it_is():
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", {"representations": "whitened", "states": "243,363"})
    text = "Ours: LSQR's iterations at one code and count spread over images by more than the 25% band"
    narrow = [trial("a", 243, 100), trial("b", 243, 150), trial("a", 363, 900, False), trial("b", 363, 5, False)]
    wide = [trial("a", 243, 100), trial("b", 243, 300), *narrow[2:]]
    assert (claims(narrow, settings)(text)["verdict"], claims(narrow, settings)(text)["measured"]) == ("differs", "1.5")
    assert claims(wide, settings)(text)["verdict"] == "match"  # the unstored 363 trials (900 and 5) do not count


def test_the_papers_mean_within_two_standard_errors_of_ours_or_not():
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", {"representations": "whitened", "states": "243,363"})
    text = "Ours: Table 1 over images: the paper's mean of 177 iterations for whitened at 243 lies within two"
    near = [trial("a", 243, 150), trial("b", 243, 250), trial("a", 363, 900, False), trial("b", 363, 800, False)]
    far = [{**r, "iterations": r["iterations"] - 140} if r["states"] == 243 else r for r in near]
    assert (claims(near, settings)(text)["verdict"], claims(near, settings)(text)["measured"]) == ("match", "0.46")
    assert (claims(far, settings)(text)["verdict"], claims(far, settings)(text)["measured"]) == ("differs", "2.34")


def test_flatter_patches_predict_more_iterations_only_where_the_trials_say_so():
    settings = resolve_settings(table1_images.EXPERIMENT, "quick", {"representations": "whitened", "states": "243,363"})
    text = "Ours: what predicts an image's count"
    flatter_slower = [trial(image, 243, 100 * (k + 1), low_contrast=0.5 - 0.1 * k) for k, image in enumerate("abc")]
    flatter_faster = [{**r, "low_contrast": 1 - r["low_contrast"]} for r in flatter_slower]
    assert claims(flatter_slower, settings)(text)["verdict"] == "match"
    assert claims(flatter_faster, settings)(text)["verdict"] == "differs"
    assert claims(flatter_slower[:2], settings)(text)["verdict"] == "not-run"  # two trials give no correlation
