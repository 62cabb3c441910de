"""``natural-control scorecard``: the scorecard of a code of one's own beside the reference codes.

The code under test is a throwaway module in a temporary folder on ``sys.path`` (as in
``test_plugins``); the scorecard runs at tiny settings on one photograph, once for the tests that
read its files (``scorecard_run``, on one worker under pytest-xdist).
"""

import csv
import dataclasses
import importlib
import json
import re
import shutil
import textwrap

import numpy as np
import pytest

from natural_control.cli import main
from natural_control.engine.catalog import MEASURED
from natural_control.engine.schema import check_schema, scales
from natural_control.experiments import capacity, tracking_cost
from natural_control.images import load_source
from natural_control.infra.cache import Cache
from natural_control.infra.entry_points import PluginWarning
from natural_control.infra.errors import InputError
from natural_control.reporting.results import read_csv, write_csv
from natural_control.scorecard.columns import TABLE1_STATES, TRACKING_NEXT, capacity_columns, tracking_columns
from natural_control.scorecard.figure import plot
from natural_control.scorecard.parts import PARTS, slug
from natural_control.scorecard.plan import own_transforms, pending_squares, prepare, tracking_states
from natural_control.scorecard.settings import SCHEMA, SETTINGS, resolve

from .plots import assert_one_legend_outside_the_axes
from .test_plugins import BROKEN

REPRESENTATION = """
import numpy as np


class Code:
    \"\"\"The gray image times a gain, less its mean: linear, without an aligned form.\"\"\"

    linear = True
    scale = 1

    def __init__(self, gain=2.0):
        self.gain = gain

    def transform_image(self, gray):
        return self.gain * (gray - gray.mean())

    def get_params(self):
        return {"gain": self.gain}


class Fails(Code):
    \"\"\"Passes the 48 x 48 probe, fails on a real image.\"\"\"

    def transform_image(self, gray):
        if gray.shape[0] > 48:
            raise RuntimeError("out of GPU memory")
        return super().transform_image(gray)
"""
SLOW = """
import time

CALLS = []


class Slow:
    \"\"\"The gray image less its mean, 0.3 s a real image (the 48 x 48 probe is quick).\"\"\"

    scale = 1

    def transform_image(self, gray):
        if gray.shape[0] > 48:
            CALLS.append(gray.shape)
            time.sleep(0.3)
        return gray - gray.mean()

    def get_params(self):
        return {}
"""
TINY = [
    "--images",
    "builtin:camera",
    "--references",
    "raw",
    "--capacity-radius",
    "1,2",
    "--mechanism-radius",
    "1,2",
    "--partial-radius",
    "2",
    "--partial-horizon",
    "8",
    "--generalisation-radius",
    "2",
    "--generalisation-horizon",
    "8",
]
FIXED = [  # the columns every scorecard has, in order (the per-count ones sit between them)
    "representation",
    "under_test",
    "origin",
    "linear",
    "features",
    "stored_states",
    "stored_iterations",
    "stored_states_feasible",
    "stored_iterations_feasible",
    "tracking_states",
    "tracking_optimal",
    "tracking_next_states",
    "tracking_next_cost",
    "tracking_next_over_optimal_same_start",
    "tracking_next_optimal_all",
    "tracking_next_median_over_optimal_all",
    "tracking_next_worst_over_optimal_all",
    "partial_optimal_greedy_suboptimal",
    "partial_optimal_all",
    "untrained_optimal_share",
    "transform_seconds",
    "transform_peak_mib",
]


def write_module(folder, source: str = REPRESENTATION, name: str = "score_code") -> str:
    (folder / f"{name}.py").write_text(textwrap.dedent(source))
    return name


@pytest.fixture(scope="module")
def scorecard_run(tmp_path_factory):
    """The output folder, exit status and code folder of one tiny scorecard of ``score_code:Code`` beside raw."""
    folder = tmp_path_factory.mktemp("scorecard-code")
    write_module(folder)
    out = tmp_path_factory.mktemp("scorecard") / "card"
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(folder))
        status = main(["scorecard", "--representation", "score_code:Code", *TINY, "--out", str(out), "--no-progress"])
    return out, status, folder


def rows(out):
    with open(out / "scorecard.csv", newline="") as file:
        return list(csv.DictReader(file))


def test_the_scorecard_has_one_row_per_code_the_code_under_test_first_and_flagged(scorecard_run):
    out, status, _ = scorecard_run
    assert status == 0
    table = rows(out)
    assert [r["representation"] for r in table] == ["score_code:Code", "raw"]
    assert [r["under_test"] for r in table] == ["True", "False"]
    header = list(table[0])
    assert [c for c in header if c in FIXED] == FIXED
    per_count = [c for c in header if c not in FIXED]
    assert per_count == [f"{q}_{e}_{n}" for e in ("mosaic", "aligned") for n in (27, 75) for q in ("rank", "condition")]
    assert table[0]["origin"] == "import path" and table[1]["origin"] == "built-in"


def test_the_capacity_and_tracking_columns_are_those_of_the_parts_files(scorecard_run):
    out, _, _ = scorecard_run
    for row in rows(out):
        folder = out / "capacity" / slug(row["representation"])
        curve = read_csv(folder / "capacity.csv", text=("representation", "image"))
        stored = [r for r in curve if r["stored"]]
        assert int(row["stored_states"]) == max(r["states"] for r in stored)
        assert float(row["stored_iterations"]) == next(r["iterations"] for r in curve if r["states"] == 75)
        tracked = read_csv(out / "tracking-cost" / folder.name / "tracking-cost.csv", text=("representation",))
        assert [r["states"] for r in tracked] == [int(row["tracking_states"])] == [75]
        assert row["tracking_optimal"] == str(bool(np.isclose(tracked[0]["fitted"], tracked[0]["optimal"], rtol=1e-6)))
        assert row["tracking_next_states"] == ""  # 75 is the sweep's last count
        assert 1 <= int(row["rank_mosaic_27"]) <= 27 and float(row["transform_seconds"]) > 0
        assert 0 <= float(row["partial_optimal_all"]) <= 1 and 0 <= float(row["untrained_optimal_share"]) <= 1
    mine, raw = rows(out)
    assert mine["rank_aligned_27"] == "" and raw["rank_aligned_27"] != ""  # no transform_patches: no aligned form


def test_every_csv_and_png_has_a_manifest_and_the_scorecards_says_what_it_ran(scorecard_run):
    out, _, _ = scorecard_run
    for path in [*out.rglob("*.csv"), *out.rglob("*.png")]:
        assert path.with_suffix(".json").exists(), path
    manifest = json.loads((out / "scorecard.json").read_text())
    assert manifest["representations"] == ["score_code:Code"] and manifest["scale"] == "quick"
    assert manifest["settings"]["capacity_radius"] == [1, 2] and manifest["settings"]["images"] == "builtin:camera"
    assert manifest["images"]["images"][0]["name"] == "camera" and len(manifest["images"]["images"][0]["sha256"]) == 64
    assert {"natural-control", "numpy", "scipy", "scikit-learn", "python"} <= set(manifest["versions"])
    code = manifest["codes"]["score_code:Code"]
    assert code["under_test"] and code["identity"]["params"] == {"gain": 2.0} and code["identity"]["source"]
    assert manifest["codes"]["raw"]["identity"] is None
    assert list(manifest["columns"]) == list(rows(out)[0]) and manifest["failed"] == []
    assert set(manifest["files"]) == {"scorecard.csv", "scorecard.png", "scorecard.html"}
    parts = manifest["parts"]["raw"]
    assert set(parts) == set(PARTS) and all((out / p["folder"]).is_dir() for p in parts.values())


def test_the_card_highlights_the_code_under_test(scorecard_run):
    out, _, _ = scorecard_run
    page = (out / "scorecard.html").read_text()
    assert "<th class='under-test'>score_code:Code (under test)</th>" in page and "<th>raw</th>" in page
    assert '<img src="scorecard.png"' in page
    for line in re.findall(r"<tr><td>\w+</td>.*?</tr>", page):
        classes = re.findall(r"<td(?: class='([^']*)')?>", line)[2:]  # after the measure and its words
        assert len(classes) == 2 and "under-test" in classes[0] and "under-test" not in classes[1], line
    assert page.count("<tr><td>") == len(rows(out)[0]) - 2  # every column but the name and the flag


def test_a_rerun_reuses_every_part_and_another_code_reuses_the_references(scorecard_run, tmp_path, capsys):
    out, _, folder = scorecard_run
    copy = tmp_path / "card"
    shutil.copytree(out, copy)
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(folder))
        assert main(["scorecard", "--representation", "score_code:Code", *TINY, "--out", str(copy)]) == 0
        printed = capsys.readouterr()
        assert "every part is up to date" in printed.out
        assert "scorecard: raw, mechanism" in printed.err  # the progress bar names the code and the part
        measured = json.loads(MEASURED.read_text())
        for entry in measured["experiments"].values():
            entry.get("machine", {})["cores"] = 7  # the time is that of the machine each figure names
        (tmp_path / "measured.json").write_text(json.dumps(measured))
        patch.setenv("NATURAL_CONTROL_MEASURED", str(tmp_path / "measured.json"))
        assert main(["scorecard", "--representation", "raw-x4", *TINY, "--out", str(copy), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "6 parts to run (6 up to date)" in printed and "on a machine like the one measured (7 cores)" in printed
    manifest = json.loads((copy / "scorecard.json").read_text())
    assert all(part["up_to_date"] for part in manifest["parts"]["raw"].values())
    assert not any(part["up_to_date"] for part in manifest["parts"]["raw-x4"].values())
    assert [r["representation"] for r in rows(copy)] == ["score_code:Code", "raw-x4", "raw"]  # the card keeps both
    assert [r["under_test"] for r in rows(copy)] == ["True", "True", "False"]
    assert manifest["representations"] == ["score_code:Code", "raw-x4"] and list(manifest["parts"]) == [
        "score_code:Code",
        "raw-x4",
        "raw",
    ]


def test_one_folder_is_a_leaderboard_in_either_order_and_several_codes_score_in_one_run(scorecard_run, tmp_path):
    out, _, folder = scorecard_run
    card = tmp_path / "card"
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(folder))
        assert main(["scorecard", "--representation", "raw-x4", *TINY, "--out", str(card), "--no-progress"]) == 0
        assert (
            main(["scorecard", "--representation", "score_code:Code", *TINY, "--out", str(card), "--no-progress"]) == 0
        )
        assert [r["representation"] for r in rows(card)] == ["raw-x4", "score_code:Code", "raw"]
        first = {r["representation"]: r for r in rows(card)}
        again = ["--representation", "score_code:Code", "--representation", "raw-x4"]  # both up to date: rescored
        assert main(["scorecard", *again, *TINY, "--out", str(card), "--no-progress"]) == 0
    assert [r["representation"] for r in rows(card)] == ["raw-x4", "score_code:Code", "raw"]  # each row once
    assert {r["representation"]: r["stored_states"] for r in rows(card)} == {
        code: row["stored_states"] for code, row in first.items()
    }
    page = (card / "scorecard.html").read_text()
    assert page.count("(under test)</th>") == 2 and "<h1>Scorecard: raw-x4, score_code:Code</h1>" in page
    assert json.loads((card / "scorecard.json").read_text())["representations"] == ["raw-x4", "score_code:Code"]


def test_a_folder_whose_card_has_other_settings_is_refused_in_one_line_before_any_work(scorecard_run, tmp_path, capsys):
    out, _, _ = scorecard_run
    copy = tmp_path / "card"
    shutil.copytree(out, copy)
    before = sorted((p, p.stat().st_mtime_ns) for p in copy.rglob("*"))
    assert main(["scorecard", "--representation", "raw-x4", *TINY, "--seed", "1", "--out", str(copy)]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"natural-control: error: the card in {copy} was made with other settings (seed 0 there, 1 here): a folder "
        "holds one card, of codes scored alike; score into another folder or with its settings.\n"
    )
    assert sorted((p, p.stat().st_mtime_ns) for p in copy.rglob("*")) == before


def test_a_code_that_fails_on_a_real_image_is_one_line_and_status_2_and_the_references_are_kept(
    tmp_path, capsys, monkeypatch
):
    """Its first part's failure says what the code did; its other parts would fail alike, so they are
    skipped, not said again; the reference codes' parts run and fill their cells."""
    monkeypatch.syspath_prepend(str(tmp_path))
    write_module(tmp_path, name="score_fails")
    out = tmp_path / "card"
    args = ["--references", "raw", "--capacity-radius", "1", "--mechanism-radius", "1", "--partial-radius", "1"]
    args += ["--generalisation-radius", "1", "--partial-horizon", "4", "--generalisation-horizon", "4"]
    command = ["scorecard", "--representation", "score_fails:Fails", "--images", "builtin:camera", *args]
    assert main([*command, "--out", str(out), "--no-progress"]) == 2
    assert capsys.readouterr().err == (
        "natural-control: scorecard: capacity of score_fails:Fails failed: representation 'score_fails:Fails': "
        "transform_image of image camera (504 x 504 pixels) raised RuntimeError: out of GPU memory.\n"
    )
    mine, raw = rows(out)
    assert mine["stored_states"] == "" and mine["tracking_states"] == "" and raw["stored_states"] == "27"
    manifest = json.loads((out / "scorecard.json").read_text())
    assert manifest["failed"] == ["score_fails:Fails capacity"] and manifest["broken"] == {
        "score_fails:Fails": "capacity"
    }
    skipped = {"skipped": "the code failed on a real image in capacity"}
    assert all(
        record == skipped for name, record in manifest["parts"]["score_fails:Fails"].items() if name != "capacity"
    )
    assert all("folder" in record for record in manifest["parts"]["raw"].values())


def test_the_estimate_counts_a_code_of_ones_own_transform_timed_on_a_real_image_kept_for_the_run(tmp_path, monkeypatch):
    """Timed on camera, the one representation image the parts build: kept in the cache, so the run
    reads it back; the code-cost part's two transforms of camera are left, 0.3 s each at least."""
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path / "cache"))  # camera's representation image not built yet
    write_module(tmp_path, SLOW, name="score_slow")
    overrides = {"images": "builtin:camera", "references": ["raw"], "capacity_radius": [1], "mechanism_radius": [1]}
    plan = prepare("score_slow:Slow", tmp_path / "card", "quick", overrides)
    plan.transforms = own_transforms(plan)
    estimate = plan.estimate()
    share = re.search(
        r"of which about ([\d.]+) s is the own transform of score_slow:Slow, timed on image camera, ", estimate
    )
    assert share and float(share[1]) >= 2 * 0.3, estimate
    assert importlib.import_module("score_slow").CALLS == [(504, 504)]
    rep = importlib.import_module("score_slow").Slow()
    assert pending_squares(plan.parts["score_slow:Slow"], rep, load_source("builtin:camera"), Cache()) == []
    assert own_transforms(prepare("raw", tmp_path / "raw", "quick", overrides)) == {}  # in the measured times


def test_the_estimate_counts_the_transform_of_a_learned_reference_code_which_the_measured_times_leave_out(
    tmp_path, monkeypatch
):
    """pca-complete fits itself to the image it codes, as no paper code does: timed like a code of one's own."""
    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path / "cache"))
    overrides = {
        "images": "builtin:camera",
        "references": ["pca-complete"],
        "capacity_radius": [1],
        "mechanism_radius": [1],
    }
    plan = prepare("raw", tmp_path / "card", "quick", overrides)
    plan.transforms = own_transforms(plan)
    assert list(plan.transforms) == ["pca-complete"] and plan.transforms["pca-complete"].image == "camera"
    assert "s is the own transform of pca-complete, timed on image camera, " in plan.estimate()


def test_the_estimate_says_the_transform_of_a_code_without_get_params_is_not_counted(tmp_path, monkeypatch):
    """Its representation images are not cached, so every unit computes them again: the one timed is said."""
    monkeypatch.syspath_prepend(str(tmp_path))
    write_module(tmp_path, SLOW.replace("def get_params", "def no_params"), name="score_unkept")
    overrides = {"images": "builtin:camera", "references": ["raw"], "capacity_radius": [1], "mechanism_radius": [1]}
    with pytest.warns(PluginWarning, match="no get_params"):  # said once, by the checks of its parts
        plan = prepare("score_unkept:Slow", tmp_path / "card", "quick", overrides)
    plan.transforms = own_transforms(plan)
    found = re.search(
        r"; score_unkept:Slow's own transform, ([\d.]+) s on image camera, is not counted: ", plan.estimate()
    )
    assert found and float(found[1]) >= 0.3 and "of which" not in plan.estimate()


def test_a_part_that_fails_midway_for_another_reason_leaves_its_cells_empty_and_the_others_filled(
    tmp_path, capsys, monkeypatch
):
    """A failure that is not the code's (here mechanism's own run raising) costs only that part."""
    from natural_control.experiments import mechanism

    def broken(settings, **unit):
        raise RuntimeError("the disk went away")

    monkeypatch.setattr(mechanism, "EXPERIMENT", dataclasses.replace(mechanism.EXPERIMENT, run_unit=broken))
    monkeypatch.setitem(PARTS, "mechanism", (mechanism.EXPERIMENT, PARTS["mechanism"][1]))
    out = tmp_path / "card"
    args = ["--references", "raw", "--capacity-radius", "1", "--mechanism-radius", "1", "--partial-radius", "1"]
    args += ["--generalisation-radius", "1", "--partial-horizon", "4", "--generalisation-horizon", "4"]
    command = ["scorecard", "--representation", "whitened", "--images", "builtin:camera", *args, "--processes", "1"]
    assert main([*command, "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "natural-control: scorecard: mechanism of whitened failed: RuntimeError: the disk went away"
    mine, raw = rows(out)
    assert mine["stored_states"] == "27" and raw["stored_states"] == "27" and mine["rank_mosaic_27"] == ""


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["--representation", "nosuch"], "unknown representation 'nosuch'"),
        (["--representation", "score_bad:Code"], "does not follow the representation protocol"),
        (["--representation", "whitened", "--images", "/no/such/folder"], "image source '/no/such/folder' is neither"),
        (
            ["--representation", "whitened", "--images", "builtin:nosuch"],
            "unknown builtin image 'nosuch'; choose one of brick, camera,",
        ),
        (["--representation", "whitened", "--references", "whitened,nosuch"], "unknown representation 'nosuch'"),
        (["--representation", "whitened", "--scale", "huge"], "unknown scale 'huge'"),
        (["--representation", "whitened", "--capacity-radius", "0"], "--capacity-radius must be a comma-separated"),
        (["--representation", "whitened", "--generalisation-fraction", "2"], "--generalisation-fraction must be"),
        (
            ["--representation", "raw", "--references", "raw", "--partial-radius", "10", "--images", "builtin:camera"],
            "at most",
        ),
        (["--representation", "whitened", "--radius", "3"], "scorecard has no setting '--radius'; its settings are"),
    ],
)
def test_bad_input_is_one_line_and_status_2_before_any_work(tmp_path, capsys, monkeypatch, args, fragment):
    monkeypatch.syspath_prepend(str(tmp_path))
    write_module(tmp_path, BROKEN["not s L x s L"][0], name="score_bad")
    out = tmp_path / "out"
    assert main(["scorecard", *args, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("natural-control: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert fragment in err, err
    assert not out.exists()


@pytest.mark.parametrize("args", [[], ["--representation", "pca", "--out", "card"], ["--help"]])
def test_the_command_benchmark_is_now_scorecard_in_one_line_and_status_2(tmp_path, capsys, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    assert main(["benchmark", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == (
        "natural-control: error: the command 'benchmark' is now 'scorecard' "
        "(natural-control scorecard --representation NAME ...).\n"
    )
    assert not any(tmp_path.iterdir())


def test_the_scales_sweeps_are_cut_to_what_the_source_holds_and_said_so(tmp_path):
    settings, notes = resolve(["whitened"], "quick", {"images": "builtin:camera"})
    assert settings["capacity_radius"] == [1, 2, 3, 4, 5, 7]  # camera holds 676 states: R = 10 needs 1323
    assert settings["partial_radius"] == 7 and settings["mechanism_radius"] == [5, 7]
    assert any("R = 7 (675 states) instead of R = 10" in note for note in notes) and len(notes) == 2
    untouched, none = resolve(["whitened"], "quick", {})  # builtin holds 6082 states
    assert untouched["capacity_radius"] == capacity.EXPERIMENT.settings["quick"]["radius"] and none == []
    given, kept = resolve(["whitened"], "quick", {"images": "builtin:camera", "partial_radius": 10})
    assert given["partial_radius"] == 10 and len(kept) == 1  # a value given is not cut: the experiment refuses it
    with pytest.raises(InputError, match="holds at most 676 states"):
        prepare(
            "raw", tmp_path / "out", "quick", {"images": "builtin:camera", "partial_radius": 10, "references": "raw"}
        )
    assert not (tmp_path / "out").exists()


def test_the_settings_are_a_schema_and_the_table1_counts_are_the_capacity_claims():
    check_schema(SCHEMA)
    assert SETTINGS == scales(SCHEMA)
    claimed = {int(n) for claim in capacity.CLAIMS for n in re.findall(r"^Table 1: \S+ stores (\d+) ", claim.text)}
    assert set(TABLE1_STATES) == claimed


def capacity_rows(name, points, feasible=None):
    """Capacity rows of one code and two images: ``(states, iterations, stored)`` per count."""
    out = []
    for image, shift in (("a", 0), ("b", 10)):
        for n, iterations, stored in points:
            row = {"representation": name, "image": image, "states": n, "iterations": iterations + shift}
            row["stored"] = stored if image == "a" or n != 363 else False
            if feasible:
                row.update(iterations_feasible=2 * iterations, stored_feasible=n < feasible)
            out.append(row)
    return out


def test_table_1_semantics_largest_count_stored_by_every_image_and_its_mean_iterations():
    points = [(27, 10, True), (243, 100, True), (363, 400, True), (675, 900, False)]
    paper = ("stored_states", "stored_iterations", "iterations_243")
    columns = capacity_columns(capacity_rows("x", points, feasible=1000))
    assert {k: columns[k] for k in paper} == {"stored_states": 243, "stored_iterations": 105.0, "iterations_243": 105.0}
    assert {k: v for k, v in capacity_columns([]).items() if k in paper} == {
        "stored_states": 0,
        "stored_iterations": None,
    }
    none = capacity_columns(capacity_rows("x", [(243, 50, False)], feasible=1000))
    assert {k: none[k] for k in paper} == {"stored_states": 0, "stored_iterations": None, "iterations_243": None}


def test_each_stored_criterion_the_capacity_rows_carry_gets_its_columns(monkeypatch):
    columns = capacity_columns(capacity_rows("x", [(27, 10, True), (243, 100, True)], feasible=100))
    assert columns["stored_states"] == 243 and columns["iterations_243"] == 105.0
    assert columns["stored_states_feasible"] == 27 and columns["stored_iterations_feasible"] == 20.0
    assert columns["iterations_feasible_243"] is None


def tracking_row(states, fitted, optimal, greedy, share=1.0, median=1.0, worst=1.0):
    """A tracking-cost row: costs from the paper's starts, then the measures over every feasible start."""
    return {
        "states": states,
        "fitted": fitted,
        "optimal": optimal,
        "greedy": greedy,
        "starts": 100,
        "fitted_optimal_share": share,
        "median_ratio": median,
        "worst_ratio": worst,
        "greedy_optimal_share": 1.0,
    }


def test_tracking_verdicts_optimal_at_the_stored_count_and_cost_at_the_next():
    rows = [tracking_row(363, 30.0, 10.0, 20.0, 0.5, 2.0, 4.0), tracking_row(243, 10.0 + 1e-9, 10.0, 20.0)]
    assert tracking_columns(rows) == {
        "tracking_states": 243,
        "tracking_optimal": True,
        "tracking_next_states": 363,
        "tracking_next_cost": 30.0,
        "tracking_next_over_optimal_same_start": 3.0,
        "tracking_next_optimal_all": 0.5,
        "tracking_next_median_over_optimal_all": 2.0,
        "tracking_next_worst_over_optimal_all": 4.0,
    }
    assert tracking_columns(rows[:1])["tracking_optimal"] is False
    assert set(tracking_columns([]).values()) == {None}
    empty = tracking_columns([rows[1], tracking_row(363, 30.0, 10.0, 20.0, *[float("nan")] * 3)])
    assert [empty[k] for k in TRACKING_NEXT] == [None] * 3  # no feasible start: empty, not NaN


def test_a_code_optimal_from_the_papers_start_only_is_not_called_better_than_greedy_at_the_next_count():
    # optimal from ((0,1),(0,0)) and cheaper than greedy from ((0,0),(0,0)), but optimal from 5% of the starts
    rows = [tracking_row(243, 10.0, 10.0, 40.0), tracking_row(363, 10.0, 10.0, 40.0, 0.05, 3.0, 50.0)]
    columns = tracking_columns(rows)
    assert columns["tracking_next_over_optimal_same_start"] == 1.0 and columns["tracking_next_optimal_all"] == 0.05
    assert columns["tracking_next_median_over_optimal_all"] == 3.0
    assert columns["tracking_next_worst_over_optimal_all"] == 50.0
    assert 10.0 / 40.0 not in columns.values()  # no cell divides costs from different starts
    settings = tracking_cost.EXPERIMENT.settings["quick"]
    assert settings["optimal_start"] != settings["greedy_start"]


def test_each_tracking_ratio_says_its_start_or_its_set_of_starts(scorecard_run, tmp_path):
    out, _, folder = scorecard_run
    words = json.loads((out / "scorecard.json").read_text())["columns"]
    ratios = [key for key in words if key.startswith("tracking_next_") and "_over_" in key]
    assert ratios == ["tracking_next_over_optimal_same_start", *list(TRACKING_NEXT)[1:]]
    assert "from ((0,1),(0,0))" in words["tracking_next_over_optimal_same_start"]
    assert "((0,0),(0,0))" not in " ".join(words.values())  # the greedy start of Figure 7 is no cell's
    assert all("same start" in words[key] or "largest such ratio" in words[key] for key in ratios[1:])


def test_the_cards_figure_shows_every_code_with_its_legend_outside(scorecard_run, tmp_path):
    out, _, folder = scorecard_run
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(folder))
        overrides = {key[2:].replace("-", "_"): value for key, value in zip(TINY[::2], TINY[1::2])}
        plan = prepare("score_code:Code", tmp_path / "plan", "quick", overrides)
    curves = {
        code: read_csv(out / "capacity" / slug(code) / "capacity.csv", text=("representation", "image"))
        for code in plan.codes
    }
    labels = assert_one_legend_outside_the_axes(plot(curves, plan))
    assert labels == ["score_code:Code (under test), 361 features", "raw, 361 features", "stored", "not stored"]


def test_read_csv_gives_back_what_write_csv_wrote(tmp_path):
    rows = [{"name": "1", "n": 3, "x": 0.1, "ok": True, "none": None, "inf": float("inf")}]
    write_csv(tmp_path / "t.csv", rows, list(rows[0]))
    assert read_csv(tmp_path / "t.csv", text=("name",)) == rows


def test_tracking_runs_at_the_largest_count_stored_and_the_next_count_of_the_sweep():
    settings = {"capacity_radius": [1, 2, 4, 3]}  # 27, 75, 243, 147
    assert tracking_states(settings, 75, 19, "whitened") == [75, 147]
    assert tracking_states(settings, 243, 19, "whitened") == [243]  # the sweep's last count
    assert tracking_states(settings, 0, 19, "whitened") == []  # stores none: not run
    assert tracking_states(settings, None, 19, "whitened") == [243]  # before capacity: up to 361 features
    assert tracking_states({"capacity_radius": [5, 7]}, None, 19, "whitened") == [363, 675]
