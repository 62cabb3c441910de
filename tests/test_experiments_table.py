"""``natural-control experiments``: every experiment with its figure, its numbers from the benchmark's JSON."""

import json

import pytest

from natural_control.cli import main
from natural_control.engine.registry import EXPERIMENTS


def table(capsys, *args) -> dict[str, str]:
    """The command's output: experiment name -> its row."""
    assert main(["experiments", *args]) == 0
    out = capsys.readouterr().out
    return {line.split()[0]: line for line in out.splitlines() if line.split() and line.split()[0] in EXPERIMENTS}


def test_every_registered_experiment_is_listed_with_its_paper_figure(capsys):
    rows = table(capsys)
    assert set(rows) == set(EXPERIMENTS)
    for name, module in EXPERIMENTS.items():
        assert module.paper in rows[name] and module.title in rows[name]


MACHINE = {"cores": 3, "memory_bytes": 8 * 10**9, "date": "2000-01-02", "version": "9.9"}


def measurements(seconds: float, rss: int) -> dict:
    entry = {
        "seconds": seconds,
        "peak_rss_bytes": rss,
        "disk_bytes": 5_000_000,
        "estimates": {scale: {"memory_bytes": 1000, "disk_bytes": 0} for scale in ("quick", "paper")},
        "machine": MACHINE,
    }
    return {"experiments": {"horizon": entry, "deep-baseline": {"needs": "deep"}}}


def test_the_numbers_are_those_of_the_measurements_file(tmp_path, monkeypatch, capsys):
    path = tmp_path / "measured.json"
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(path))
    path.write_text(json.dumps(measurements(1234.0, 7 * 10**9)))
    rows = table(capsys)
    assert "21 min" in rows["horizon"] and "7 GB" in rows["horizon"] and "5 MB" in rows["horizon"]
    assert "~21 min" in rows["horizon"]  # quick is paper scale: same work, same time
    assert "needs [deep]" in rows["deep-baseline"] and "not measured" in rows["capacity"]
    path.write_text(json.dumps(measurements(30.0, 2 * 10**8)))
    rows = table(capsys)
    assert "30 s" in rows["horizon"] and "200 MB" in rows["horizon"] and "21 min" not in rows["horizon"]


def test_paper_time_scales_the_quick_time_by_the_dominant_cost(tmp_path, monkeypatch, capsys):
    from natural_control.engine.catalog import duration, work

    data = measurements(10.0, 10**8)
    data["experiments"]["capacity"] = data["experiments"].pop("horizon")
    path = tmp_path / "measured.json"
    path.write_text(json.dumps(data))
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(path))
    capacity = EXPERIMENTS["capacity"]
    ratio = work(capacity, "paper") / work(capacity, "quick")
    assert ratio > 100  # R up to 42 and sparse-x64 at paper scale
    assert f"~{duration(10.0 * ratio)}" in table(capsys)["capacity"]


def test_markdown_and_what_quick_leaves_out(capsys):
    assert main(["experiments", "--markdown"]) == 0
    out = capsys.readouterr().out
    assert "| experiment | paper | measures |" in out
    assert "- discounted: nothing (quick is paper scale)" in out
    assert "- horizon: images builtin (paper dead-leaves:2844)" in out
    assert "- capacity: " in out and "radius 1, 2, 3, 4, 5, 7, 10, 11 (paper 1..42)" in out


@pytest.mark.parametrize("args", [["--bogus"], ["extra"]])
def test_bad_input_exits_2_with_one_line(capsys, args):
    assert main(["experiments", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("natural-control: error:") and err.count("\n") == 1


def test_a_cache_file_the_units_share_is_counted_once_in_the_disk_estimate(tmp_path, monkeypatch):
    from natural_control.engine.catalog import estimate

    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path))
    module = EXPERIMENTS["capacity"]
    settings = {**module.settings["paper"], "images": ["dead-leaves:600"], "radius": [1, 2, 3]}
    monkeypatch.setitem(module.settings, "paper", settings)
    # cached float64 representation images, (s * square)^2 pixels: whitened's of the whole usable
    # square (image statistics); the sparse codes' of the top-left squares their states need,
    # 12 * 2^k pixels: 27 and 75 states (6 and 9 cells of 19 a side) share one of 192, 147 (13) one of 384
    side = 600 - 600 % 12
    images = side**2 * 8 + sum((s * square) ** 2 * 8 for s in (2, 4, 8) for square in (192, 384))
    assert sum(estimate(module, "paper").disk.values()) == images
    # two images of one size: two files per code, not one
    monkeypatch.setitem(module.settings, "paper", {**settings, "images": ["dead-leaves:600", "dead-leaves:600:1"]})
    assert sum(estimate(module, "paper").disk.values()) == 2 * images


def test_a_measured_paper_run_replaces_the_estimate(tmp_path, monkeypatch, capsys):
    data = measurements(10.0, 10**8)
    data["experiments"]["capacity"] = {
        **data["experiments"]["horizon"],
        "paper": {"seconds": 2929.0, "peak_rss_bytes": 4.4e9, "machine": {**MACHINE, "date": "2000-01-03"}},
    }
    path = tmp_path / "measured.json"
    path.write_text(json.dumps(data))
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(path))
    rows = table(capsys)
    assert "49 min" in rows["capacity"] and "~49 min" not in rows["capacity"] and "4.4 GB" in rows["capacity"]
    assert "~" in rows["horizon"].split("Tables 2 and 3")[1]  # not measured at paper scale: estimated
    assert main(["experiments"]) == 0
    assert (
        "paper scale measured on 3 cores, 8 GB of memory, 2000-01-03 (natural-control 9.9)" in capsys.readouterr().out
    )


def test_a_measured_scorecard_is_listed_below_the_table_with_its_estimate(tmp_path, monkeypatch, capsys):
    data = measurements(10.0, 10**8)
    card = {"command": "natural-control scorecard --representation pca-complete", "seconds": 38.1}
    card |= {"peak_rss_bytes": 5.5e8, "estimated_seconds": 324.0, "estimated_memory_bytes": 7.4e8, "machine": MACHINE}
    path = tmp_path / "measured.json"
    path.write_text(json.dumps(data))
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(path))
    assert main(["experiments"]) == 0
    assert "Scorecards measured" not in capsys.readouterr().out
    path.write_text(json.dumps({**data, "scorecards": [card]}))
    assert main(["experiments", "--markdown"]) == 0
    assert (
        "\n- `natural-control scorecard --representation pca-complete`: 38 s, peak 550 MB (estimated 5.4 min and at "
        "most 740 MB), 3 cores, 2000-01-02\n"
    ) in capsys.readouterr().out


def test_figures_measured_on_several_days_say_so(tmp_path, monkeypatch, capsys):
    """Each experiment's figures carry their own machine: a benchmark of one experiment today does
    not date the figures of the others, measured before."""
    data = measurements(10.0, 10**8)
    data["experiments"]["capacity"] = {**data["experiments"]["horizon"], "machine": {**MACHINE, "date": "2000-01-05"}}
    data["experiments"]["iterations"] = {**data["experiments"]["horizon"], "machine": {**MACHINE, "cores": 16}}
    path = tmp_path / "measured.json"
    path.write_text(json.dumps(data))
    monkeypatch.setenv("NATURAL_CONTROL_MEASURED", str(path))
    assert main(["experiments"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith(
        "quick scale measured on 3 cores, 8 GB of memory, 2000-01-02 to 2000-01-05 (natural-control 9.9) and "
        "16 cores, 8 GB of memory, 2000-01-02 (natural-control 9.9); paper scale: not measured yet"
    )


def test_each_design_matrix_cached_gram_matrix_and_factor_count_in_the_disk_estimate(tmp_path, monkeypatch):
    """tracking-cost's two direct-solver units fit two design matrices, each stored with its factor."""
    from natural_control.engine.catalog import estimate
    from natural_control.learning import least_squares

    monkeypatch.setenv("NATURAL_CONTROL_CACHE", str(tmp_path))
    monkeypatch.setattr(least_squares, "CACHED_GRAM_MACS", 1.0)  # every matrix's entries kept
    module = EXPERIMENTS["tracking-cost"]
    settings = {**module.settings["quick"], "representations": ["whitened"], "states": [[27, 75]]}
    monkeypatch.setitem(module.settings, "quick", settings)
    disk = estimate(module, "quick").disk
    grams = {path: size for path, size in disk.items() if path.parent == tmp_path and path.name.startswith("gram-")}
    assert sorted(grams.values()) == [2 * (8 * n * n + 4096) for n in (27, 75)]  # float64 Gram matrix and factor
