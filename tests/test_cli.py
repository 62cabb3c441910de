import csv
import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from natural_control.cli import main
from natural_control.infra.limits import Limit


def read_csv(path):
    with open(path) as file:
        return list(csv.DictReader(file))


def test_values_writes_one_row_per_state_in_state_order(tmp_path):
    out = tmp_path / "v.csv"
    assert main(["values", "--radius", "4", "--horizon", "30", "--p", "0", "--out", str(out)]) == 0
    rows = read_csv(out)
    assert list(rows[0]) == ["ax", "ay", "bx", "by", "optimal", "greedy"]
    assert len(rows) == 243
    assert [rows[0][k] for k in ("ax", "ay", "bx", "by")] == ["-4", "-4", "0", "1"]
    start = next(r for r in rows if (r["ax"], r["ay"], r["bx"], r["by"]) == ("0", "1", "0", "0"))
    assert float(start["optimal"]) == 10
    greedy_start = next(r for r in rows if (r["ax"], r["ay"], r["bx"], r["by"]) == ("0", "0", "0", "0"))
    assert float(greedy_start["greedy"]) == 20
    manifest = json.loads((tmp_path / "v.json").read_text())
    assert manifest["settings"]["horizon"] == 30 and manifest["version"]


def test_values_accepts_states_and_reports_dead_states(tmp_path):
    out = tmp_path / "c.csv"
    assert (
        main(
            ["values", "--states", "75", "--horizon", "5", "--p", "0.5", "--boundary", "constrained", "--out", str(out)]
        )
        == 0
    )
    rows = read_csv(out)
    assert len(rows) == 75
    assert any(r["optimal"] == "inf" for r in rows)


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["values", "--radius", "0", "--horizon", "3", "--p", "0.5"], "radius"),
        (["values", "--radius", "2", "--horizon", "0", "--p", "0.5"], "horizon"),
        (["values", "--radius", "2", "--horizon", "3", "--p", "1.5"], "p must be a number in [0, 1]"),
        (["values", "--states", "100", "--horizon", "3", "--p", "0.5"], "75 and 147"),
        (["values", "--radius", "2", "--horizon", "3", "--p", "0.5", "--boundary", "open"], "boundary"),
        (["values", "--radius", "2", "--horizon", "3", "--p", "half"], "invalid float"),
        (["run", "nonsense"], "unknown experiment"),
        (["run", "horizon", "--radius", "x"], "--radius must be an integer"),
        (["run", "discounted", "--seed", "3"], "no setting 'seed'"),
        (["run", "capacity", "--rad", "3"], "has no setting 'rad'"),  # no abbreviation of --radius
        (["run", "capacity", "--radius", "1,,2"], "--radius must be a comma-separated list"),
        (["run", "capacity", "--radius", "1,2,"], "--radius must be a comma-separated list"),
        (["run", "horizon", "--out", ""], "the output path is empty"),
        (["values", "--radius", "2", "--horizon", "3", "--p", "0.5", "--out", " "], "the output path is empty"),
    ],
)
def test_bad_input_gives_one_line_and_status_2(tmp_path, capsys, args, fragment):
    if "--out" not in args:
        args = args + ["--out", str(tmp_path / ("x.csv" if args[0] == "values" else "dir"))]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_unwritable_output_is_refused_before_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["values", "--radius", "1", "--horizon", "2", "--p", "0", "--out", str(blocker / "v.csv")]) == 2
    assert "cannot create the output folder" in capsys.readouterr().err
    assert main(["run", "horizon", "--out", str(blocker / "d")]) == 2


@pytest.mark.parametrize("name", ["horizon", "initial-states", "discounted"])
def test_run_writes_csv_png_and_manifest(tmp_path, name):
    assert main(["run", name, "--out", str(tmp_path), "--no-progress"]) == 0
    for suffix in (".csv", ".png", ".json"):
        assert (tmp_path / f"{name}{suffix}").stat().st_size > 0
    manifest = json.loads((tmp_path / f"{name}.json").read_text())
    assert manifest["experiment"] == name and manifest["seconds"] >= 0
    assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))  # no checkpoint or temporary file left behind


def test_horizon_experiment_reproduces_paper_curves(tmp_path):
    main(["run", "horizon", "--out", str(tmp_path), "--no-progress"])
    rows = {(float(r["p"]), int(r["horizon"])): r for r in read_csv(tmp_path / "horizon.csv")}
    assert float(rows[0.0, 30]["optimal"]) == 10 and float(rows[0.0, 30]["greedy"]) == 20
    assert float(rows[1.0, 30]["optimal"]) == 1 and float(rows[1.0, 30]["greedy"]) == 29
    assert len(rows) == 5 * 30  # p = 0, 0.25, 0.5, 0.75, 1 over N = 1..30


def test_overrides_change_settings(tmp_path):
    main(
        [
            "run",
            "initial-states",
            "--out",
            str(tmp_path),
            "--no-progress",
            "--horizon",
            "5",
            "--starts",
            "1,1,0,0;2,2,1,1",
        ]
    )
    rows = read_csv(tmp_path / "initial-states.csv")
    assert {r["start"] for r in rows} == {"((1,1),(0,0))", "((2,2),(1,1))"} and len(rows) == 10


def test_console_script_runs_as_module():
    result = subprocess.run(
        [sys.executable, "-m", "natural_control.cli", "values", "--radius", "1"], capture_output=True, text=True
    )
    assert result.returncode == 2 and "required" in result.stderr and "Traceback" not in result.stderr


def test_represent_and_images_commands(tmp_path, capsys):
    import numpy as np

    out = tmp_path / "phi.npy"
    assert (
        main(
            [
                "represent",
                "--images",
                "builtin:camera",
                "--representation",
                "whitened",
                "--states",
                "75",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert np.load(out).shape == (75, 361)
    assert main(["images", "builtin:camera"]) == 0
    assert "676" in capsys.readouterr().out  # 26 x 26 cells of 19 pixels in the 504-pixel usable square
    assert main(["represent", "--representation", "fancy", "--states", "75", "--out", str(out)]) == 2
    assert "unknown representation 'fancy'; choose one of raw" in capsys.readouterr().err


def test_bad_image_source_is_refused_before_any_work(tmp_path, capsys):
    assert main(["run", "capacity", "--images", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "check the path" in capsys.readouterr().err
    assert not (tmp_path / "o" / ".capacity.checkpoint.jsonl").exists()


HUGE = "1" * 120_000


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["run", "capacity", "--seed", "-1"], "--seed must be an integer >= 0, got -1"),
        (
            ["represent", "--representation", "sparse-x4", "--states", "27", "--seed", "-1"],
            "seed (random_state) must be",
        ),
        (["run", "tracking-cost", "--dtype", "foo"], "--dtype must be one of float64, float32, got 'foo'"),
        (
            ["run", "horizon", "--p="],
            "--p must be a comma-separated list of one or more values, each a number in [0, 1], got ''",
        ),
        (
            ["represent", "--representation", "raw", "--states", "27", "--images", "dead-leaves:99999999999"],
            "represent with 27 states needs about 4.0e+08 PB of memory; this machine has",
        ),
        (["run", "partial-training", "--fraction", "2"], "--fraction must be a number in (0, 1], got 2"),
        (["run", "partial-training", "--fraction", "-0.5"], "--fraction must be a number in (0, 1], got -0.5"),
        (["run", "partial-training", "--fraction", "0"], "--fraction must be a number in (0, 1], got 0"),
        (["run", "generalisation", "--fractions", "0.5,1.01"], "each a number in (0, 1], got '0.5,1.01'"),
        (["run", "mechanism", "--lasso-penalty", "0"], "--lasso-penalty must be a number > 0, got 0"),
        (
            ["run", "generalisation", "--lasso-penalty", "-1"],
            "--lasso-penalty must be a number > 0, got -1",
        ),  # no lasso code run
        (
            ["run", "mechanism", "--alpha", "0.5"],
            "experiment 'mechanism' has no setting 'alpha'",
        ),  # the discount factor's name
        (["run", "generalisation", "--nonzeros", "0"], "--nonzeros must be an integer >= 1, got 0"),
        (["run", "capacity", "--maxit", "0"], "--maxit must be an integer >= 1, got 0"),
        (
            ["run", "initial-states", "--starts", ""],
            "--starts must be a list separated by ';' of one or more values, each a state",
        ),
        (["run", "tracking-cost", "--extraction", "foo"], "--extraction must be one of mosaic, aligned, got 'foo'"),
        (["run", "tracking-cost", "--horizon", "0"], "--horizon must be an integer >= 1, got 0"),
        (["run", "capacity", "--radius", "1,2,1"], "--radius lists 1 more than once; give each value once"),
        (
            ["run", "initial-states", "--starts", "0,1,0,0;3,0,0,0;0,1,0,0"],
            "--starts lists [[0, 1], [0, 0]] more than once",
        ),
        (["run", "tracking-cost", "--states", "243,363,243;1323"], "--states lists 243 more than once"),
        (["run", "tracking-cost", "--representations", "foo"], "unknown representation 'foo'"),
        (["run", "tracking-cost", "--states", "243;21675"], "holds at most 6082 states"),
        (["run", "horizon", "--radius", HUGE], "(120002 characters)"),
        (["values", "--radius", HUGE, "--horizon", "3", "--p", "0"], "(120002 characters)"),
    ],
)
def test_bad_settings_are_refused_in_one_short_line_before_any_output(tmp_path, capsys, args, fragment):
    out = tmp_path / ("out.csv" if args[0] == "values" else "out.npy" if args[0] == "represent" else "dir")
    assert main([*args, "--out", str(out), "--no-progress"][: None if args[0] == "run" else -1]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err and len(err) < 400
    assert not out.exists() or not any(out.iterdir())  # no checkpoint, CSV or partial file


def test_requests_beyond_free_memory_are_refused_with_the_estimate_unless_forced(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("natural_control.infra.limits.host_memory", lambda root=None: Limit(2 * 10**9, "free"))
    assert main(["values", "--radius", "1200", "--horizon", "30", "--p", "0", "--out", str(tmp_path / "v.csv")]) == 2
    assert (
        "values on 17294403 states over 30 periods needs about 24 GB of memory; this machine has 2 GB free"
        in capsys.readouterr().err
    )
    assert (
        main(
            [
                "represent",
                "--images",
                "dead-leaves:20000",
                "--representation",
                "sparse-x64",
                "--states",
                "20000",
                "--out",
                str(tmp_path / "r.npy"),
            ]
        )
        == 2
    )
    assert (
        "represent with 20000 states needs about 16 GB of memory; this machine has 2 GB free" in capsys.readouterr().err
    )
    monkeypatch.setattr("natural_control.infra.limits.host_memory", lambda root=None: Limit(10**4, "free"))
    small = ["values", "--radius", "3", "--horizon", "3", "--p", "0", "--out", str(tmp_path / "s.csv")]
    assert main(small) == 2 and "needs about" in capsys.readouterr().err
    assert main([*small, "--force"]) == 0 and (tmp_path / "s.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv", "s.json"]  # nothing from the refusals


def test_represent_refuses_a_matrix_larger_than_the_free_disk(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("shutil.disk_usage", lambda path: type("Usage", (), {"free": 10**4})())
    assert (
        main(["represent", "--representation", "raw", "--states", "27", "--no-cache", "--out", str(tmp_path / "r.npy")])
        == 2
    )
    assert "represent with 27 states needs about 78 KB of disk under" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_reproduce_checks_every_experiment_before_running_any(tmp_path, capsys):
    from PIL import Image

    Image.fromarray(np.full((400, 400), 7, dtype=np.uint8)).save(tmp_path / "flat.png")
    out = tmp_path / "out"
    assert main(["reproduce", "--images", str(tmp_path / "flat.png"), "--out", str(out), "--no-progress"]) == 2
    assert "flat (constant)" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


def test_a_reader_that_goes_away_ends_the_command_quietly():
    """``natural-control experiments | head -1``: no traceback when the pipe closes."""
    child = subprocess.Popen(
        [sys.executable, "-m", "natural_control.cli", "experiments"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    child.stdout.close()  # the reader goes away before the first line is written
    err = child.stderr.read().decode()
    assert child.wait(timeout=60) == 128 + signal.SIGPIPE and "Traceback" not in err, err


@pytest.mark.parametrize(
    "args,meant",
    [
        (["rnu"], "invalid choice: 'rnu' (did you mean 'run'?); choose one of values, run,"),
        (["run", "horizn", "--out", "OUT"], "unknown experiment 'horizn' (did you mean 'horizon'?); choose one of"),
        (["run", "horizon", "--scale", "papr", "--out", "OUT"], "unknown scale 'papr' (did you mean 'paper'?)"),
        (["run", "horizon", "--boundary", "refrence", "--out", "OUT"], "got 'refrence' (did you mean 'reference'?)."),
        (
            ["run", "capacity", "--representations", "sparse-x4,sprse-x16", "--out", "OUT"],
            "unknown representation 'sprse-x16' (did you mean 'sparse-x16'?); choose one of raw,",
        ),
        (
            ["represent", "--representation", "whitend", "--states", "27", "--out", "OUT.npy"],
            "(did you mean 'whitened'?)",
        ),
    ],
)
def test_a_misspelt_name_is_answered_with_the_closest_one(tmp_path, capsys, args, meant):
    assert main([arg.replace("OUT", str(tmp_path / "out")) for arg in args]) == 2
    err = capsys.readouterr().err
    assert meant in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args", [["zzz"], ["run", "qqqq", "--out", "OUT"], ["run", "horizon", "--scale", "qqqq", "--out", "OUT"]]
)
def test_a_name_close_to_none_gets_no_guess(tmp_path, capsys, args):
    assert main([str(tmp_path / "out") if arg == "OUT" else arg for arg in args]) == 2
    err = capsys.readouterr().err
    assert "did you mean" not in err and "choose one of" in err and err.count("\n") == 1, err
