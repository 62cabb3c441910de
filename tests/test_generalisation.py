"""Fitted value iteration on untrained states (experiment `generalisation`)."""

import numpy as np
import pytest

from natural_control.cli import main
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments import all_initial_states, generalisation
from natural_control.infra.errors import InputError
from natural_control.model.task import OUTSIDE_PENALTY, TrackingTask
from natural_control.reporting.claims import check

from .plots import assert_one_legend_outside_the_axes, assert_texts_apart

SMALL = {"radius": "3", "horizon": "20", "representations": "sparse-x4,random-relu-x4"}


def test_training_sets():
    task = TrackingTask(10, 0.4)
    ordered = generalisation.choose_training_set(task, "ordered", 0.78)
    assert len(ordered) == 1031  # SPEC: 1023 + 8 of 1323
    random = generalisation.choose_training_set(task, "random", 0.78, seed=5)
    assert len(random) == 1031 and len(np.unique(random)) == 1031
    np.testing.assert_array_equal(random, generalisation.choose_training_set(task, "random", 0.78, seed=5))
    assert not np.array_equal(random, generalisation.choose_training_set(task, "random", 0.78, seed=6))
    np.testing.assert_array_equal(generalisation.choose_training_set(task, "random", 1.0), np.arange(1323))


def test_trained_and_untrained_starts_add_up_to_all_feasible_starts():
    settings = resolve_settings(generalisation.EXPERIMENT, "quick", SMALL)
    task = TrackingTask(3, settings["p"])
    for kind, fraction in (("ordered", 0.6), ("random", 0.5)):
        rows = {r["subset"]: r for r in generalisation.run_unit(settings, "sparse-x4", kind, fraction)}
        assert rows["trained"]["starts"] + rows["untrained"]["starts"] == rows["all"]["starts"]
        assert rows["all"]["training_states"] == int(np.floor(fraction * task.n_states))
        assert 0 < rows["untrained"]["starts"] < rows["all"]["starts"] <= task.n_states
        for key in ("fitted_optimal_share", "greedy_optimal_share"):  # shares weighted by starts add up too
            parts = (
                rows["trained"][key] * rows["trained"]["starts"] + rows["untrained"][key] * rows["untrained"]["starts"]
            )
            assert parts == pytest.approx(rows["all"][key] * rows["all"]["starts"])


def test_fraction_one_equals_all_initial_states():
    settings = resolve_settings(generalisation.EXPERIMENT, "quick", SMALL)
    reference = all_initial_states.run_unit(
        resolve_settings(
            all_initial_states.EXPERIMENT, "quick", {"radius": "3", "horizon": "20", "representation": "sparse-x4"}
        ),
        radius=3,
        fitted=True,
    )
    optimal = np.array([r["optimal"] for r in reference])
    fitted = np.array([r["fitted"] for r in reference])
    greedy = np.array([r["greedy"] for r in reference])
    feasible = optimal < OUTSIDE_PENALTY
    ratio = fitted[feasible] / optimal[feasible]
    expected = {
        "starts": int(feasible.sum()),
        "fitted_optimal_share": np.isclose(fitted, optimal, rtol=1e-6, atol=0)[feasible].mean(),
        "median_ratio": np.median(ratio),
        "worst_ratio": ratio.max(),
        "greedy_optimal_share": np.isclose(greedy, optimal, rtol=1e-6, atol=0)[feasible].mean(),
    }
    for kind in ("ordered", "random"):
        rows = {r["subset"]: r for r in generalisation.run_unit(settings, "sparse-x4", kind, 1.0)}
        assert rows["untrained"]["starts"] == 0
        for subset in ("all", "trained"):
            for key, value in expected.items():
                assert rows[subset][key] == pytest.approx(value, rel=1e-12), (kind, subset, key)


def test_sparse_x4_at_r10_with_the_78_percent_set():
    """Optimal on all 672 greedy-suboptimal starts, worse than optimal on 567 others."""
    settings = resolve_settings(generalisation.EXPERIMENT, "quick", {"radius": "10", "horizon": "400"})
    row = {r["subset"]: r for r in generalisation.run_unit(settings, "sparse-x4", "ordered", 0.78)}["all"]
    assert row["greedy_suboptimal_starts"] == 672
    assert row["fitted_optimal_on_greedy_suboptimal"] == 672
    assert row["fitted_worse_on_other_starts"] == 567


def test_generalisation_files_and_bad_fractions(tmp_path, capfd):
    manifest = run_experiment(
        generalisation.EXPERIMENT,
        tmp_path,
        "quick",
        {**SMALL, "representations": "sparse-x4", "fractions": "0.7,1.0"},
        progress=False,
    )
    lines = (tmp_path / "generalisation.csv").read_text().splitlines()
    assert lines[0] == (
        "representation,training_set,fraction,subset,starts,fitted_optimal_share,median_ratio,"
        "worst_ratio,greedy_optimal_share"
    )
    assert len(lines) == 1 + 2 * 2 * 3
    assert {u["fraction"] for u in manifest["summary"]["units"]} == {0.7, 1.0}
    *_, untrained, all_trained = manifest["claims"]  # read from these rows
    assert untrained["kind"] == "measured" and all_trained["kind"] == "by-rank"
    assert all_trained["measured"] == "1" and all_trained["verdict"] == "match"
    assert 0 <= float(untrained["measured"]) <= 1 and "remain optimal under the proposed training" in untrained["note"]
    for bad in ("0", "1.5", "-0.2", "0.5,2"):
        with pytest.raises(InputError, match=r"\(0, 1\]"):
            resolve_settings(generalisation.EXPERIMENT, "quick", {"fractions": bad})
        assert main(["run", "generalisation", "--out", str(tmp_path / "bad"), "--fractions", bad]) == 2
        assert capfd.readouterr().err.count("\n") == 1
    with pytest.raises(
        InputError,
        match="--training-sets must be a comma-separated list of one or more values, each one of ordered, random",
    ):
        resolve_settings(generalisation.EXPERIMENT, "quick", {"training_sets": "ordered,shuffled"})
    with pytest.raises(InputError, match="unknown representation"):
        resolve_settings(generalisation.EXPERIMENT, "quick", {"representations": "fancy-x4"})


def test_plot_legend_sits_outside_every_axes():
    """The untrained shares hug 0 at small fractions: a legend inside the axes covered them."""
    rows = [
        {
            "representation": name,
            "training_set": kind,
            "fraction": fraction,
            "subset": subset,
            "starts": 10,
            "fitted_optimal_share": 0.02 * i,
            "greedy_optimal_share": 0.5,
        }
        for i, name in enumerate(("raw", "sparse-x4"))
        for kind in ("ordered", "random")
        for fraction in (0.5, 0.7, 0.9)
        for subset in ("trained", "untrained")
    ]
    settings = {"radius": 7, "horizon": 100, "p": 0.4, "images": "builtin"}
    fig = generalisation.plot(rows, settings)
    labels = assert_one_legend_outside_the_axes(fig)
    assert len(labels) == 5  # 2 codes x 2 training sets, and greedy
    assert_texts_apart(fig)  # the y label, beside the left panel only, reaches into neither panel nor the title


def unit_rows(name, kind, fraction, untrained_share, all_share, features=1444, states=675, rescued=345):
    """The rows ``run_unit`` gives for one unit, with the shares and counts the claims read: fitted VI
    optimal from ``rescued`` of the 345 greedy-suboptimal starts of R = 7."""
    trained = int(fraction * states)
    return [
        {
            "greedy_suboptimal_starts": 345,
            "fitted_optimal_on_greedy_suboptimal": rescued,
            "representation": name,
            "training_set": kind,
            "fraction": fraction,
            "subset": subset,
            "starts": starts,
            "fitted_optimal_share": share,
            "training_states": trained,
            "states": states,
            "features": features,
        }
        for subset, starts, share in (
            ("trained", trained, all_share),
            ("untrained", states - trained, untrained_share),
            ("all", states, all_share),
        )
    ]


def quick_shaped() -> list[dict]:
    """Shaped as the quick run: few untrained starts optimal, every start optimal with all trained,
    except for a code with fewer features than states."""
    return [
        *unit_rows(
            "sparse-x4", "ordered", 0.78, 0.0, 0.01, rescued=0
        ),  # 526 states: 2 of the 528 with a c - t >= 0 out
        *unit_rows("sparse-x4", "ordered", 0.9, 0.13, 0.67),
        *unit_rows("sparse-x4", "random", 0.9, 0.04, 0.19),
        *unit_rows("sparse-x4", "ordered", 1.0, float("nan"), 1.0),
        *unit_rows("whitened", "ordered", 1.0, float("nan"), 0.01, features=361),
    ]


def verdicts(rows):
    settings = generalisation.EXPERIMENT.settings["quick"]
    checked = check(
        generalisation.CLAIMS, "generalisation", {"rows": rows}, settings, generalisation.EXPERIMENT.settings["paper"]
    )
    return [r["verdict"] for r in checked]


def test_findings_read_the_rows_and_can_fail():
    assert verdicts(quick_shaped())[1:] == ["match", "match"]
    generalises = [{**r, "fitted_optimal_share": 0.6} if r["subset"] == "untrained" else r for r in quick_shaped()]
    assert verdicts(generalises)[1:] == ["differs", "match"]
    worse = [{**r, "fitted_optimal_share": 0.99} if r["fraction"] == 1.0 else r for r in quick_shaped()]
    assert verdicts(worse)[1:] == ["match", "differs"]  # whitened (361 features) is left out, sparse-x4 is not
    assert verdicts([r for r in quick_shaped() if r["representation"] == "whitened"]) == ["not-run"] * 3


def test_figure_9_claim_reads_the_ordered_sets_that_leave_out_part_of_the_relevant_partition_and_can_fail():
    """R = 7: 528 of the 675 states have a non-negative coordinate; the ordered set of 0.78 holds 526 of them."""
    assert verdicts(quick_shaped())[0] == "match"
    part_holds = [
        {**r, "fitted_optimal_on_greedy_suboptimal": 345} if r["fraction"] == 0.78 else r for r in quick_shaped()
    ]
    assert verdicts(part_holds)[0] == "differs"
    whole_fails = [
        {**r, "fitted_optimal_on_greedy_suboptimal": 0} if r["fraction"] == 0.9 else r for r in quick_shaped()
    ]
    assert verdicts(whole_fails)[0] == "match"  # 0.9 holds the whole partition: not read
    assert verdicts([r for r in quick_shaped() if r["training_set"] == "random"])[0] == "not-run"
