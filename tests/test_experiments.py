"""What the paper's results must show, checked on the builtin images."""

import csv
import json
import re
import warnings
from dataclasses import replace

import numpy as np
import pytest

from natural_control.engine.checkpoints import read_checkpoint, stamp
from natural_control.engine.registry import get_experiment
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments import (
    all_initial_states,
    capacity,
    horizon,
    iterations,
    partial_training,
    tracking_cost,
)
from natural_control.experiments.shared import storage
from natural_control.experiments.shared.fitted import greedy_suboptimal
from natural_control.infra.errors import InputError
from natural_control.infra.limits import Limit
from natural_control.learning.fvi import targets
from natural_control.model.task import OUTSIDE_PENALTY, TrackingTask
from natural_control.reporting.claims import check


def stored(module, representation, states, image="builtin", **overrides):
    settings = resolve_settings(module, "quick", {"images": [image], **overrides})
    return module.run_unit(settings, representation=representation, image=image, states=states)[0]


def test_whitened_stores_243_cost_to_go_values_but_not_363():
    assert stored(capacity.EXPERIMENT, "whitened", 243)["stored"]
    row = stored(capacity.EXPERIMENT, "whitened", 363)
    assert not row["stored"] and row["features"] == 361


def test_sparse_x4_stores_1323_but_not_1587():
    """On a dead-leaves image LSQR needs a tenth of the builtin photographs' iterations."""
    assert stored(capacity.EXPERIMENT, "sparse-x4", 1323, image="dead-leaves:1200")["stored"]
    row = stored(
        capacity.EXPERIMENT, "sparse-x4", 1587, image="dead-leaves:1200", solver="direct"
    )  # LSQR cannot beat this optimum
    assert not row["stored"] and row["features"] == 1444


@pytest.mark.parametrize("radius,allowed", [(4, 4e-3), (10, 3e-4), (21, 4e-5), (42, 5e-6)])
def test_the_papers_criterion_allows_far_more_than_1e6_on_the_feasible_targets(radius, allowed):
    """At N = 1 the targets are |a|^2, and 1e6 more at the one state whose every control can leave D:
    relres 1e-6 of the whole target vector is, relative to the feasible targets' norm, the bound."""
    task = TrackingTask(radius, 0.0)
    beta = targets(task, np.zeros(task.n_states))[0]
    feasible = beta < OUTSIDE_PENALTY
    assert (~feasible).sum() == 1
    np.testing.assert_array_equal(beta[feasible], task.cost[feasible])
    bound = 1e-6 * np.linalg.norm(beta) / np.linalg.norm(beta[feasible])
    assert float(f"{bound:.0e}") == allowed  # to one significant figure
    assert storage.feasible_tolerance(radius) == pytest.approx(bound, rel=1e-12)
    assert storage.feasible_tolerance(radius, boundary="constrained") == 1e-6  # no penalty target there


def test_capacity_rows_hold_both_criteria():
    """Whitened stores 243 values by both criteria (LSQR goes on for the feasible targets) and 363 by
    neither; with maxit between the two stops, by the paper's only; the direct solver has no
    iterations but measures the feasible targets all the same."""
    row = stored(capacity.EXPERIMENT, "whitened", 243)
    assert row["stored"] and row["stored_feasible"] and row["relres_feasible"] <= 1e-6
    assert row["iterations_feasible"] > row["iterations"]
    between = (row["iterations"] + row["iterations_feasible"]) // 2
    capped = stored(capacity.EXPERIMENT, "whitened", 243, maxit=between)
    assert capped["stored"] and capped["iterations"] == row["iterations"]
    assert not capped["stored_feasible"] and capped["relres_feasible"] > 1e-6
    assert capped["iterations_feasible"] == between
    row = stored(capacity.EXPERIMENT, "whitened", 363)
    assert not row["stored"] and not row["stored_feasible"] and row["relres_feasible"] > 1
    row = stored(capacity.EXPERIMENT, "whitened", 243, solver="direct")
    assert row["stored_feasible"] and row["iterations"] is None and row["iterations_feasible"] is None


def storage_row(name, states, stored_paper, stored_feasible, iterations=100):
    return {
        "representation": name,
        "image": "builtin",
        "patch": 19,
        "states": states,
        "features": 361,
        "iterations": iterations,
        "relres": 1e-7 if stored_paper else 0.1,
        "stored": stored_paper,
        "iterations_feasible": 2 * iterations,
        "relres_feasible": 1e-7 if stored_feasible else 1e-3,
        "stored_feasible": stored_feasible,
        "acond": 10.0 * iterations,
    }


def verdicts(experiment, rows, settings):
    """The claims.csv rows of ``experiment`` for ``rows``, by the start of the claim's text."""
    extra = experiment.tables(rows, settings) if experiment.tables is not None else {}
    tables = {"rows": rows, **{name: table for name, (table, _) in extra.items()}}
    found = check(experiment.claims, experiment.name, tables, settings, settings)
    return lambda start: next(r for r in found if r["claim"].startswith(start))


def test_table1_and_the_ours_claims_follow_the_uniform_criterion():
    """Rows where whitened's 243 values are stored by the paper's criterion only: table1.csv's
    feasible row drops to 147, and the claims about the uniform criterion read differs."""
    settings = resolve_settings(capacity.EXPERIMENT, "quick", {"representations": "whitened", "radius": "3,4,5"})
    agree = [storage_row("whitened", 147, True, True), storage_row("whitened", 243, True, True)]
    agree.append(storage_row("whitened", 363, False, False))
    disagree = [*agree[:1], storage_row("whitened", 243, True, False), agree[2]]
    table = capacity.tables(disagree, settings)["table1"][0]
    assert [(r["criterion"], r["states"], r["iterations_mean"]) for r in table] == [
        ("paper", 243, 100),
        ("feasible", 147, 200),
    ]
    uniform = "Ours: Table 1: whitened stores 243 cost-to-go values under the uniform criterion too"
    ratio = "Ours: Table 1: storing whitened's 243 values to the uniform criterion takes more LSQR iterations"
    changes = "Ours: the uniform criterion changes no code's largest stored count"
    for rows, verdict, measured in ((agree, "match", "none"), (disagree, "differs", "whitened 243 -> 147")):
        pick = verdicts(capacity.EXPERIMENT, rows, settings)
        assert pick(uniform)["verdict"] == verdict
        assert (pick(changes)["verdict"], pick(changes)["measured"]) == (verdict, measured)
        assert pick(ratio)["measured"] == "2" and pick(ratio)["verdict"] == "match"
    fewer = [{**r, "iterations_feasible": r["iterations"]} for r in agree]
    assert verdicts(capacity.EXPERIMENT, fewer, settings)(ratio)["verdict"] == "differs"


def test_figure3_claims_follow_the_uniform_criterion():
    """raw-x4's 675 values stored over the feasible targets but not over all (as can happen where the
    penalty target is not fitted), sparse-x4's 1323 over all targets only: the paper's claims hold, ours
    read differs."""
    settings = resolve_settings(
        iterations.EXPERIMENT, "quick", {"representations": "raw-x4,sparse-x4", "radius": "5,7,10"}
    )
    rows = [storage_row("raw-x4", 363, True, True), storage_row("raw-x4", 675, False, True)]
    rows += [storage_row("sparse-x4", 1323, True, stored_feasible=False)]
    pick = verdicts(iterations.EXPERIMENT, rows, settings)
    assert pick("raw-x4 stores fewer than 400")["verdict"] == pick("sparse-x4 stores 1323")["verdict"] == "match"
    fewer = pick("Ours: raw-x4 stores fewer than 400 cost-to-go values under the uniform")
    uniform, changes = pick("Ours: sparse-x4 stores 1323"), pick("Ours: the uniform criterion changes")
    assert fewer["verdict"] == uniform["verdict"] == changes["verdict"] == "differs"
    assert changes["measured"] == "raw-x4 363 -> 675; sparse-x4 1323 -> 0"


def test_raw_needs_several_times_more_iterations_than_whitened():
    for states in (147, 243):
        raw, white = stored(iterations.EXPERIMENT, "raw", states), stored(iterations.EXPERIMENT, "whitened", states)
        assert raw["stored"] and white["stored"]
        assert raw["iterations"] >= 4 * white["iterations"]


def test_tracking_cost_is_optimal_where_stored_and_above_greedy_beyond():
    settings = resolve_settings(tracking_cost.EXPERIMENT, "quick")
    rows = [row for unit in tracking_cost.units(settings) for row in tracking_cost.run_unit(settings, **unit)]
    by = {(r["representation"], r["states"]): r for r in rows}
    for name, (stored_count, next_count) in zip(settings["representations"], settings["states"]):
        assert by[name, stored_count]["fitted"] == pytest.approx(by[name, stored_count]["optimal"], rel=1e-9)
        assert by[name, next_count]["fitted"] > by[name, next_count]["greedy"]
        assert by[name, stored_count]["fitted_optimal_share"] == 1 > by[name, next_count]["fitted_optimal_share"]
        assert by[name, next_count]["worst_ratio"] >= by[name, next_count]["median_ratio"] > 1
    assert by["whitened", 243]["optimal"] < by["whitened", 243]["greedy"]
    assert {r["greedy_optimal_share"] for r in rows} == {1.0}  # p = 0.75: greedy optimal from every start
    assert by["whitened", 243]["starts"] == 242  # the one start whose every control leaves D is infeasible

    def verdicts(rows):
        found = check(tracking_cost.CLAIMS, tracking_cost.NAME, {"rows": rows}, settings, settings)
        return {r["claim"]: r["verdict"] for r in found if "share" in r["claim"]}

    assert set(verdicts(rows).values()) <= {"match", "not-run"} and "match" in verdicts(rows).values()
    for key, value, claim in (
        (("whitened", 243), {"fitted_optimal_share": 0.5}, "optimal from every feasible start at 243 states"),
        (("sparse-x4", 1587), {"fitted_optimal_share": 1.0}, "not optimal from every feasible start at 1587"),
        (("sparse-x4", 1323), {"greedy_optimal_share": 0.9}, "greedy policy is optimal from every feasible start"),
    ):
        broken = [{**r, **value} if (r["representation"], r["states"]) == key else r for r in rows]
        assert [c for c, v in verdicts(broken).items() if v == "differs"] == [
            c for c in verdicts(rows) if claim in c
        ], claim


def test_all_initial_states_fitted_is_optimal_from_every_feasible_start():
    settings = resolve_settings(all_initial_states.EXPERIMENT, "quick")
    assert (settings["radius"], settings["horizon"], settings["p"], settings["representation"]) == (
        10,
        200,
        0.4,
        "sparse-x4",
    )
    rows = all_initial_states.run_unit(settings, radius=10, fitted=True)
    feasible = [r for r in rows if r["optimal"] < OUTSIDE_PENALTY]
    assert len(rows) == 1323 and len(feasible) == 1322
    np.testing.assert_allclose([r["fitted"] for r in feasible], [r["optimal"] for r in feasible], rtol=1e-6)
    assert len(greedy_suboptimal(rows)) == 672


def test_partial_training_is_optimal_on_the_672_greedy_suboptimal_starts(reproduced):
    """The quick settings are the paper's Figure 9; the rows are those of the shared quick reproduction."""
    settings = resolve_settings(partial_training.EXPERIMENT, "quick")
    assert (
        settings["radius"],
        settings["horizon"],
        settings["p"],
        settings["representation"],
        settings["fraction"],
    ) == (10, 400, 0.4, "sparse-x4", 0.78)
    with open(reproduced / "partial-training.csv", newline="") as file:
        rows = [
            {**r, **{key: float(r[key]) for key in ("optimal", "greedy", "fitted")}, "trained": r["trained"] == "True"}
            for r in csv.DictReader(file)
            if r["image"] == settings["images"][0]
        ]
    assert sum(r["trained"] for r in rows) == 1031
    starts = greedy_suboptimal(rows)
    assert len(starts) == 672
    np.testing.assert_allclose([r["fitted"] for r in starts], [r["optimal"] for r in starts], rtol=1e-6)


def test_capacity_writes_table1(tmp_path):
    manifest = run_experiment(
        capacity.EXPERIMENT,
        tmp_path,
        "quick",
        {"representations": "whitened,sparse-x4", "radius": "2,4,5"},
        progress=False,
    )
    assert "table1.csv" in manifest["files"]
    lines = (tmp_path / "table1.csv").read_text().splitlines()
    assert lines[0] == (
        "representation,states,criterion,images,iterations_mean,iterations_min,iterations_max,iterations_se"
    )
    table = {(line.split(",")[0], line.split(",")[2]): line.split(",") for line in lines[1:]}
    assert len(lines) == 5 and [line.split(",")[2] for line in lines[1:3]] == ["paper", "feasible"]
    for criterion in ("paper", "feasible"):
        assert table["whitened", criterion][1] == "243" and table["sparse-x4", criterion][1] == "363"
        assert table["whitened", criterion][3] == "1"  # one image: mean, min and max are its count, no error
        assert len(set(table["whitened", criterion][4:7])) == 1 and table["whitened", criterion][7] == ""
    assert int(table["whitened", "feasible"][4]) > int(table["whitened", "paper"][4])
    assert json.loads((tmp_path / "table1.json").read_text())["derived_from"] == "capacity"
    header = (tmp_path / "capacity.csv").read_text().splitlines()[0]
    assert header == (
        "representation,image,patch,states,features,iterations,relres,stored,"
        "iterations_feasible,relres_feasible,stored_feasible,acond"
    )


def test_capacity_over_two_images_gives_the_mean_least_and_most_iterations():
    """table1.csv over builtin and a dead-leaves image: the mean, min and max of the two trials' rows."""
    rows = [
        storage_row("whitened", 243, True, True, iterations=100),
        {**storage_row("whitened", 243, True, True, iterations=300), "image": "dead-leaves:800"},
        storage_row("whitened", 363, False, False),
        {**storage_row("whitened", 363, False, False), "image": "dead-leaves:800"},
    ]
    settings = resolve_settings(
        capacity.EXPERIMENT, "quick", {"representations": "whitened", "images": "builtin,dead-leaves:800"}
    )
    paper = capacity.tables(rows, settings)["table1"][0][0]
    assert paper == {
        "representation": "whitened",
        "states": 243,
        "criterion": "paper",
        "images": 2,
        "iterations_mean": 200.0,
        "iterations_min": 100,
        "iterations_max": 300,
        "iterations_se": 100.0,  # standard deviation 141.4 over two images
    }


def interrupted_at_the_second_unit(experiment, out, first=lambda: None) -> list[dict]:
    """Run ``experiment`` into ``out`` with Ctrl-C in its second unit (``first()`` runs inside the
    first). The units called, in order."""
    calls = []

    def interrupted(settings, **unit):
        calls.append(unit)
        if len(calls) == 1:
            first()
        if len(calls) == 2:
            raise KeyboardInterrupt
        return experiment.run_unit(settings, **unit)

    with pytest.raises(KeyboardInterrupt):
        run_experiment(replace(experiment, run_unit=interrupted), out, progress=False)
    return calls


def test_interrupted_run_continues_without_recomputing(tmp_path):
    module = get_experiment("horizon")
    calls = interrupted_at_the_second_unit(module, tmp_path)
    assert not (tmp_path / "horizon.csv").exists()
    checkpoint = tmp_path / ".horizon.checkpoint.jsonl"
    settings = resolve_settings(module, "quick")
    assert len(read_checkpoint(checkpoint, settings)) == 1
    with open(checkpoint, "a") as file:
        file.write('{"unit": "cut sho')  # a line cut short by the interruption
    module = replace(
        module, run_unit=lambda settings, **unit: (calls.append(unit), horizon.run_unit(settings, **unit))[1]
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_experiment(module, tmp_path, progress=False)
    # Ctrl-C closed the checkpoint with its record: the rerun names the unit, and no kill for memory
    assert [str(w.message) for w in caught] == [
        "the previous run of horizon was interrupted during unit p=0.25; resuming."
    ]
    units = [{"p": p} for p in settings["p"]]
    assert calls == [units[0], units[1], *units[1:]]  # p = 0 was not redone
    resumed = (tmp_path / "horizon.csv").read_text()
    fresh = tmp_path / "fresh"
    run_experiment(horizon.EXPERIMENT, fresh, progress=False)
    assert resumed == (fresh / "horizon.csv").read_text()
    assert not checkpoint.exists()
    before = len(calls)
    run_experiment(module, tmp_path, progress=False)
    assert len(calls) == before  # finished with the same settings: nothing is redone
    manifest = json.loads((tmp_path / "horizon.json").read_text())
    for claim in manifest["claims"]:
        del claim["kind"]  # a run whose claims lack a column of claims.csv is done again
    (tmp_path / "horizon.json").write_text(json.dumps(manifest))
    assert "kind" in run_experiment(module, tmp_path, progress=False)["claims"][0]
    assert len(calls) == before + len(units)
    rows = (tmp_path / "horizon.csv").read_text().splitlines()
    (tmp_path / "horizon.csv").write_text("\n".join([rows[0].rsplit(",", 1)[0], *rows[1:]]) + "\n")  # a column fewer
    run_experiment(module, tmp_path, progress=False)
    assert len(calls) == before + 2 * len(units) and (tmp_path / "horizon.csv").read_text().splitlines() == rows


def test_torn_checkpoint_line_is_cut_before_new_records(tmp_path):
    module = get_experiment("horizon")
    interrupted_at_the_second_unit(module, tmp_path)
    checkpoint = tmp_path / ".horizon.checkpoint.jsonl"
    with open(checkpoint, "a") as file:
        file.write('{"unit": "{\\"p\\": 1.0}", "rows": [{"p"')  # killed while writing the next record
    unplotted = replace(module, plot=lambda rows, settings: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):  # every unit done, killed before the files are written
        run_experiment(unplotted, tmp_path, progress=False)
    settings = resolve_settings(module, "quick")
    assert len(read_checkpoint(checkpoint, settings)) == len(settings["p"])


def test_checkpoint_of_other_settings_is_not_reused(tmp_path):
    settings = resolve_settings(horizon.EXPERIMENT, "quick")
    checkpoint = tmp_path / "c.jsonl"
    checkpoint.write_text(
        json.dumps(stamp({**settings, "horizon": 5})) + "\n" + json.dumps({"unit": "x", "rows": []}) + "\n"
    )
    assert read_checkpoint(checkpoint, settings) == {}


def test_unknown_override_names_the_settings():
    with pytest.raises(InputError, match="no setting 'alpha'"):
        resolve_settings(capacity.EXPERIMENT, "quick", {"alpha": "0.5"})
    with pytest.raises(InputError, match="unknown representation"):
        resolve_settings(capacity.EXPERIMENT, "quick", {"representations": "raw,fancy"})
    with pytest.raises(InputError, match="--solver must be one of lsqr, direct, got 'qr'"):
        resolve_settings(all_initial_states.EXPERIMENT, "quick", {"solver": "qr"})


def test_command_line_values_take_the_shape_of_each_setting():
    settings = resolve_settings(
        tracking_cost.EXPERIMENT,
        "quick",
        {"representations": "whitened", "states": "243,363", "optimal_start": "1,1,0,0"},
    )
    assert settings["states"] == [[243, 363]] and settings["optimal_start"] == [[1, 1], [0, 0]]
    settings = resolve_settings(get_experiment("initial-states"), "quick", {"starts": "(1,1),(0,0);2,2,1,1"})
    assert settings["starts"] == [[[1, 1], [0, 0]], [[2, 2], [1, 1]]]
    assert resolve_settings(horizon.EXPERIMENT, "quick", {"p": "0.5", "horizon": "7"})["p"] == [0.5]
    with pytest.raises(InputError, match="nearest valid counts are 75 and 147"):
        resolve_settings(tracking_cost.EXPERIMENT, "quick", {"representations": "whitened", "states": "100"})
    with pytest.raises(InputError, match="one group of state counts per representation"):
        resolve_settings(tracking_cost.EXPERIMENT, "quick", {"states": "243"})
    with pytest.raises(InputError, match="must be a state"):
        resolve_settings(horizon.EXPERIMENT, "quick", {"optimal_start": "1,2"})


TRIANGLES_GB = 2 * 8 * 21675**2 / 2 / 1e9
"""The upper triangles of the Gram matrix of 21675 states and of its factor, which the direct solver
holds: a floor under any honest estimate of paper-scale all-initial-states (3.8 GB)."""


def test_paper_all_initial_states_fits_an_8_gb_machine_but_not_a_4_gb_one(monkeypatch, paper_image):
    """The direct solver's Gram matrix and factor count only the pages they touch, half of each, so
    the paper's largest fit runs on a laptop's 8 GB (it was refused there at 8.3 GB)."""
    monkeypatch.setattr("natural_control.infra.limits.host_memory", lambda root=None: Limit(8 * 10**9, "free"))
    resolve_settings(all_initial_states.EXPERIMENT, "paper")
    monkeypatch.setattr("natural_control.infra.limits.host_memory", lambda root=None: Limit(4 * 10**9, "free"))
    with pytest.raises(InputError, match=r"21675 states \(sparse-x64, dead-leaves:2844\) needs about") as error:
        resolve_settings(all_initial_states.EXPERIMENT, "paper")
    assert TRIANGLES_GB < float(re.search(r"needs about ([\d.]+) GB", str(error.value)).group(1)) < 8


def test_api_overrides_of_the_wrong_type_are_refused():
    with pytest.raises(InputError, match="--radius must be an integer >= 1, got True"):
        resolve_settings(horizon.EXPERIMENT, "quick", {"radius": True})
    with pytest.raises(
        InputError,
        match=r"--p must be a comma-separated list of one or more values, each a number in \[0, 1\], got \[\]",
    ):
        resolve_settings(horizon.EXPERIMENT, "quick", {"p": []})


def test_a_run_killed_during_a_unit_is_named_by_the_next_run(tmp_path, capsys):
    """SIGKILL (the OOM killer) lets a run print nothing; the next run of the same command says
    which unit the killed one was in, once, then resumes and finishes."""
    import subprocess
    import sys

    code = (
        "import os, signal\n"
        "from dataclasses import replace\n"
        "from natural_control.experiments import horizon\n"
        "original = horizon.run_unit\n"
        "def killed(settings, **unit):\n"
        "    if unit['p'] == 1.0:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "    return original(settings, **unit)\n"
        "horizon.EXPERIMENT = replace(horizon.EXPERIMENT, run_unit=killed)\n"
        f"from natural_control.cli import main\nmain(['run', 'horizon', '--out', {str(tmp_path)!r}, '--no-progress', '--processes', '1'])\n"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == -9
    from natural_control.cli import main

    assert main(["run", "horizon", "--out", str(tmp_path), "--no-progress"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "natural-control: warning: the previous run of horizon stopped during unit p=1.0; if it was killed for "
        "memory (exit status 137, no message), ask for less or run where more memory is free. Resuming."
    ]
    assert (tmp_path / "horizon.csv").exists() and not (tmp_path / ".horizon.checkpoint.jsonl").exists()


def test_a_sweep_loads_each_image_source_once_for_its_checks(monkeypatch):
    """Each load draws a generated image anew (five seconds at 2844 x 2844): the checks of every
    unit on an image share one load."""
    from natural_control.experiments.shared import fitted

    loaded = []
    load_source = fitted.load_source
    monkeypatch.setattr(fitted, "load_source", lambda spec: (loaded.append(spec), load_source(spec))[1])
    images = ["dead-leaves:400:0", "dead-leaves:400:1"]
    resolve_settings(
        capacity.EXPERIMENT,
        "quick",
        {"images": images, "radius": [1, 3, 2], "representations": ["whitened", "sparse-x4"]},
    )
    assert sorted(loaded) == images


def test_the_manifest_gives_each_units_wall_time_and_a_resumed_run_keeps_the_earlier_ones(tmp_path, monkeypatch):
    import time

    module = get_experiment("horizon")
    # the first unit takes at least 0.2 s, so its recorded time can only be longer
    interrupted_at_the_second_unit(module, tmp_path, first=lambda: time.sleep(0.2))
    with pytest.warns(UserWarning, match="interrupted during unit"):
        manifest = run_experiment(module, tmp_path, progress=False)
    units = [{"p": p} for p in resolve_settings(module, "quick")["p"]]
    assert [{"p": u["p"]} for u in manifest["unit_seconds"]] == units
    first, *rest = (u["seconds"] for u in manifest["unit_seconds"])
    assert first >= 0.2 and all(s > 0 for s in rest)
    assert json.loads((tmp_path / "horizon.json").read_text())["unit_seconds"] == manifest["unit_seconds"]
