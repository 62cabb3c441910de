"""The deep-baseline experiment: exact rows against the solvers; DQN only with the deep extra."""

import csv
import importlib.util
import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments import deep_baseline
from natural_control.infra.errors import InputError
from natural_control.model.solvers import dynamic_programming, evaluate_policy, greedy_controls
from natural_control.model.task import OUTSIDE_PENALTY, TrackingTask
from natural_control.reporting.claims import check

from . import oracle
from .runs import options

needs_deep = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None or importlib.util.find_spec("torch") is None,
    reason="the deep extra is not installed (pip install natural-control[deep])",
)


def small(**overrides) -> dict:
    return resolve_settings(deep_baseline.EXPERIMENT, "quick", {"images": "builtin:brick", "horizon": 10, **overrides})


def test_settings_resolve_and_dqn_units_come_first(paper_image):  # paper settings read its pixels
    for scale in ("quick", "paper"):
        resolve_settings(deep_baseline.EXPERIMENT, scale)
    settings = small(states=[27, 75])
    units = deep_baseline.units(settings)
    assert [u["agent"] for u in units[:6]] == ["dqn"] * 6  # 2 representations x 3 seeds
    assert {(u["states"], u["agent"]) for u in units} == {(n, a) for n in (27, 75) for a in deep_baseline.AGENTS}
    with pytest.raises(InputError):
        small(states=[28])
    with pytest.raises(InputError):
        small(representations=["pixels", "edges"])


def test_dqn_trains_once_per_seed_and_the_exact_rows_once(paper_image):
    assert resolve_settings(deep_baseline.EXPERIMENT, "quick")["seeds"] == [0, 1, 2]
    assert resolve_settings(deep_baseline.EXPERIMENT, "paper")["seeds"] == [0, 1, 2, 3, 4]
    units = deep_baseline.units(small(states=[27, 75], seeds=[4, 7]))
    dqn = sorted((u["states"], u["representation"], u["seed"]) for u in units if u["agent"] == "dqn")
    assert dqn == [(n, r, s) for n in (27, 75) for r in ("pixels", "sparse-x4") for s in (4, 7)]
    others = sorted((u["states"], u["agent"], u["seed"]) for u in units if u["agent"] != "dqn")
    assert others == [(n, a, None) for n in (27, 75) for a in ("fitted-vi", "greedy", "optimal")]
    for bad in ([1, 1], [-1], [0.5]):  # a repeated seed would count one run twice in the mean
        with pytest.raises(InputError, match="seed"):
            small(seeds=bad)


def row(agent, representation, seed, cost, seconds=1.0, steps=0, states=27, share=1.0):
    return {
        "agent": agent,
        "representation": representation,
        "states": states,
        "seed": seed,
        "expected_cost": cost,
        "optimal_share": share,
        "optimal": 4.0,
        "greedy": 16.0,
        "train_seconds": seconds,
        "env_steps": steps,
    }


SEEDED = [
    row("dqn", "pixels", 0, 4.0, 1.0, 2000, share=0.5),
    row("dqn", "pixels", 1, 5.0, 2.0, 2000, share=0.25),
    row("dqn", "pixels", 2, 9.0, 6.0, 2000, share=0.75),
    row("dqn", "sparse-x4", 0, 4.0, 3.0, 2000),
    row("dqn", "sparse-x4", 1, math.inf, 3.0, 2000, share=0.5),
    row("dqn", "sparse-x4", 2, 6.0, 3.0, 2000),
    row("fitted-vi", "sparse-x4", None, 4.5, 0.01),
    row("optimal", "", None, 4.0, 0.001),
    row("greedy", "", None, 16.0, 0.0),
]
"""Three seeds of DQN per representation (one of them leaves D), fitted VI and the exact rows once."""


def test_spread_is_the_mean_and_min_max_over_seeds():
    got = {(r["agent"], r["representation"]): r for r in deep_baseline.spread(SEEDED)}
    assert list(got) == [("dqn", "pixels"), ("dqn", "sparse-x4"), ("fitted-vi", "sparse-x4")]
    pixels = got["dqn", "pixels"]
    assert (pixels["runs"], pixels["leaving"]) == (3, 0)
    assert pixels["expected_cost_mean"] == pytest.approx(6.0)  # (4 + 5 + 9) / 3
    assert (pixels["expected_cost_min"], pixels["expected_cost_max"]) == (4.0, 9.0)
    assert pixels["train_seconds_mean"] == pytest.approx(3.0)  # (1 + 2 + 6) / 3
    assert (pixels["optimal_share_mean"], pixels["optimal_share_min"], pixels["optimal_share_max"]) == (0.5, 0.25, 0.75)
    sparse = got["dqn", "sparse-x4"]
    assert (sparse["runs"], sparse["leaving"], sparse["expected_cost_min"]) == (3, 1, 4.0)
    assert sparse["expected_cost_mean"] == sparse["expected_cost_max"] == math.inf
    fitted = got["fitted-vi", "sparse-x4"]
    assert (fitted["runs"], fitted["expected_cost_mean"], fitted["expected_cost_max"]) == (1, 4.5, 4.5)
    assert all(set(r) == set(deep_baseline.SPREAD_COLUMNS) for r in got.values())


def test_plot_shows_the_mean_the_min_max_and_every_seed():
    fig = deep_baseline.plot(SEEDED, small())
    cost_ax = fig.axes[0]
    heights = [bar.get_height() for bar in cost_ax.patches]
    np.testing.assert_allclose(heights, [6.0, np.nan, 4.5])  # no bar for a mean that is inf
    (whiskers,) = [c for c in cost_ax.containers if type(c).__name__ == "ErrorbarContainer"]
    (segment,) = whiskers.lines[2][0].get_segments()  # only pixels: sparse-x4's max is inf
    assert sorted(segment[:, 1]) == [4.0, 9.0]
    dots = [y for line in cost_ax.lines if line.get_label() == "one seed" for y in line.get_ydata()]
    assert sorted(dots) == [4.0, 4.0, 5.0, 6.0, 9.0]  # every finite seed
    assert "1 of 3 seeds leave D" in [t.get_text() for t in cost_ax.texts]
    assert cost_ax.get_legend() is None and len(fig.legends) == 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "exact greedy, from ((0,0),(0,0))" in labels and "exact optimal, from ((0,1),(0,0))" in labels
    assert "DQN (pixels), mean of 3 seeds, from ((0,1),(0,0))" in labels
    assert labels.count("one seed") == labels.count("min-max over seeds") == 1
    fig.canvas.draw()
    box = fig.legends[0].get_window_extent()
    assert all(not box.overlaps(ax.get_window_extent()) for ax in fig.axes)  # the legend covers no data


def test_caption_names_the_starts_the_seeds_and_the_spread():
    text = deep_baseline.caption({}, small(seeds=[3, 5]))
    for part in ("((0,1),(0,0))", "((0,0),(0,0))", "2 seeds: 3, 5", "min-max", "not a standard deviation"):
        assert part in text


def test_run_writes_one_row_per_seed_and_the_spread(tmp_path, monkeypatch):
    """The whole run without torch: DQN's training replaced by a known policy per seed."""
    policies = {0: [T2.get(s, 2) for s in oracle.states(1)], 1: [2] * 27}
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda st, task, rep, seed: (np.array(policies[seed]), 0.5, 9))
    overrides = {"images": "builtin:brick", "horizon": 10, "states": [27], "seeds": [0, 1]}
    run_experiment(replace(deep_baseline.EXPERIMENT, requires=()), tmp_path, "quick", overrides, progress=False)
    with open(tmp_path / "deep-baseline.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0]) == deep_baseline.COLUMNS and "seed" in rows[0]
    keys = sorted((r["agent"], r["representation"], r["seed"]) for r in rows)
    assert keys == [
        ("dqn", "pixels", "0"),
        ("dqn", "pixels", "1"),
        ("dqn", "sparse-x4", "0"),
        ("dqn", "sparse-x4", "1"),
        ("fitted-vi", "sparse-x4", ""),
        ("greedy", "", ""),
        ("optimal", "", ""),
    ]
    want = [exact_cost(policies[seed]) for seed in (0, 1)]
    for r in rows:
        if r["agent"] == "dqn":
            assert float(r["expected_cost"]) == pytest.approx(want[int(r["seed"])], rel=1e-12)
    with open(tmp_path / f"{deep_baseline.SPREAD}.csv", newline="") as file:
        spread = {(r["agent"], r["representation"]): r for r in csv.DictReader(file)}
    assert set(spread) == {("dqn", "pixels"), ("dqn", "sparse-x4"), ("fitted-vi", "sparse-x4")}
    assert float(spread["dqn", "pixels"]["expected_cost_mean"]) == pytest.approx(sum(want) / 2, rel=1e-12)
    assert float(spread["dqn", "pixels"]["expected_cost_max"]) == pytest.approx(max(want), rel=1e-12)
    assert spread["dqn", "pixels"]["runs"] == "2" and spread["fitted-vi", "sparse-x4"]["runs"] == "1"


def test_model_rows_match_the_exact_solvers():
    settings = small(p=0.75)
    task = TrackingTask(1, 0.75)
    optimal = dynamic_programming(task, 10).values[0, task.index((0, 1), (0, 0))]
    greedy = evaluate_policy(task, greedy_controls(task), 10)[0, task.index((0, 0), (0, 0))]
    rows = {
        a: deep_baseline.run_unit(settings, 27, a, rep, None)[0]
        for a, rep in [("optimal", ""), ("greedy", ""), ("fitted-vi", "sparse-x4")]
    }
    assert rows["optimal"]["expected_cost"] == pytest.approx(optimal, rel=1e-12)
    assert rows["greedy"]["expected_cost"] == pytest.approx(greedy, rel=1e-12)
    assert greedy > optimal
    # sparse-x4 stores far more than 27 cost-to-go values, so fitted VI is optimal here.
    assert rows["fitted-vi"]["expected_cost"] == pytest.approx(optimal, rel=1e-9)
    assert all(r["optimal"] == rows["optimal"]["expected_cost"] and r["env_steps"] == 0 for r in rows.values())


def test_feasible_cost_is_inf_for_a_policy_that_can_leave_D():
    task = TrackingTask(1, 0.5)
    dp = dynamic_programming(task, 6)
    cost = deep_baseline.feasible_cost(task, dp.controls, 6)
    feasible = dp.values[0] < OUTSIDE_PENALTY  # the optimum leaves D only where it cannot help it
    assert 0 < feasible.sum() < task.n_states
    np.testing.assert_allclose(cost[feasible], dp.values[0, feasible])
    assert np.isinf(cost[~feasible]).all()
    always_up = deep_baseline.feasible_cost(task, np.full(task.n_states, 1), 6)
    assert math.isinf(always_up[task.index((0, 0), (0, 1))])
    assert deep_baseline.leave_cost(task, 6) >= 6 * task.cost.max()


def test_dqn_without_the_extra_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if not installed
    with pytest.raises(InputError, match=r"natural-control\[deep\]"):
        deep_baseline.run_unit(small(), 27, "dqn", "pixels", 0)


def test_plot_marks_policies_that_leave_D():
    rows = [row("dqn", "pixels", 0, math.inf, 3.0, 2000), *SEEDED[3:4], *SEEDED[6:]]
    rows.append(row("fitted-vi", "sparse-x4", None, math.inf, 0.01, states=75))
    texts = [t.get_text() for t in deep_baseline.plot(rows, small()).axes[0].texts]
    assert texts.count("leaves D") == 2  # DQN's one seed at 27 states, fitted VI at 75


def exact_cost(controls, radius=1, p=0.75, horizon=10, start=((0, 1), (0, 0))):
    """The stationary policy's constrained expected cost from ``start``, by the oracle."""
    table = [list(map(int, controls))] * horizon
    return oracle.evaluate(radius, p, horizon, table, "constrained")[oracle.index(radius, start[0], 1)]


T2 = {((0, 1), 1): 0, ((0, 0), 2): 1, ((0, 0), 0): 1}
"""Table t2's cycle as (position, move index) -> control index: (1,0), (0,1), (0,1)."""


@pytest.mark.parametrize(
    "name,policy,finite",
    [
        ("table t2, stay elsewhere", [T2.get(s, 2) for s in oracle.states(1)], True),
        ("always (0,1): leaves D from (-1,1) after an s move", [1] * 27, False),
    ],
)
def test_dqn_row_reports_the_exact_constrained_cost_of_the_learned_policy(monkeypatch, name, policy, finite):
    """DQN's training is replaced by a known policy, so the row's cost can be checked against
    the oracle's state-by-state evaluation (reference evaluation would count leaving as free)."""
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda settings, task, rep, seed: (np.array(policy), 0.5, 7))
    row = deep_baseline.run_unit(small(p=0.75), 27, "dqn", "pixels", 3)[0]
    assert row["seed"] == 3
    want = exact_cost(policy)
    assert math.isfinite(want) == finite
    if finite:
        assert row["expected_cost"] == pytest.approx(want, rel=1e-12)
    else:
        assert row["expected_cost"] == math.inf
    assert (row["train_seconds"], row["env_steps"]) == (0.5, 7)
    if finite:  # the paper: Table t2's stationary policy is optimal for every p (here from its own cycle)
        optimal = oracle.dynamic_programming(1, 0.75, 10)[0][oracle.index(1, (0, 1), 1)]
        assert row["optimal"] == pytest.approx(optimal, rel=1e-12)
        assert row["expected_cost"] == pytest.approx(optimal, rel=1e-12)


@needs_deep
def test_dqn_trains_for_the_budget_and_reports_its_policys_exact_cost(monkeypatch, tmp_path):
    """...and leaves no folder behind: Stable-Baselines3's default logger makes an empty
    ``SB3-<date>`` folder in the temporary directory on every ``learn``."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    settings = small(dqn_steps=1500, learning_starts=200)
    learned = []
    train = deep_baseline.train_dqn
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda *args: learned.append(train(*args)) or learned[-1])
    row = deep_baseline.run_unit(settings, 27, "dqn", "sparse-x4", 1)[0]
    controls, seconds, steps = learned[0]
    assert [path.name for path in tmp_path.iterdir() if path.name.startswith("SB3-")] == []
    assert row["env_steps"] == steps == 1500 and row["train_seconds"] > 0
    assert controls.shape == (27,) and set(controls.tolist()) <= {0, 1, 2}
    want = exact_cost(controls)
    if math.isfinite(want):
        assert row["expected_cost"] == pytest.approx(want, rel=1e-12)
    else:
        assert row["expected_cost"] == math.inf


@pytest.mark.parametrize("p", [0.0, 0.75])
def test_optimal_share_counts_the_feasible_starts_where_the_policy_is_optimal(monkeypatch, p):
    """The share against the oracle's state-by-state evaluation over every start: Table t2's
    stationary policy (stay off its cycle) is optimal from some starts only; greedy from every
    feasible start at p = 0.75 but not at p = 0."""
    policy = [T2.get(s, 2) for s in oracle.states(1)]
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda settings, task, rep, seed: (np.array(policy), 0.5, 7))
    settings = small(p=p)
    got = {a: deep_baseline.run_unit(settings, 27, a, "pixels", 0)[0]["optimal_share"] for a in ("dqn", "greedy")}
    optimal = np.array(oracle.dynamic_programming(1, p, 10)[0])
    feasible = optimal < OUTSIDE_PENALTY
    for agent, controls in (("dqn", policy), ("greedy", greedy_controls(TrackingTask(1, p)).tolist())):
        boundary = "constrained" if agent == "dqn" else "reference"
        cost = np.array(oracle.evaluate(1, p, 10, [controls] * 10, boundary))
        want = np.isclose(cost[feasible], optimal[feasible], rtol=1e-6, atol=0).mean()
        assert got[agent] == pytest.approx(want, abs=1e-12), agent
    assert 0 < got["dqn"] < 1
    assert (got["greedy"] == 1.0) == (p == 0.75)
    assert deep_baseline.run_unit(settings, 27, "optimal", "", None)[0]["optimal_share"] == 1.0


def claim_rows(rows, **settings):
    tables = {"rows": rows, **{name: table for name, (table, _) in deep_baseline.tables(rows, {}).items()}}
    given = {**deep_baseline.EXPERIMENT.settings["quick"], **settings}
    found = check(deep_baseline.CLAIMS, deep_baseline.NAME, tables, given, deep_baseline.EXPERIMENT.settings["paper"])
    return [(r["measured"], r["verdict"]) for r in found]


def test_claims_compare_dqns_share_and_time_with_fitted_vis_at_the_largest_count():
    # at 27 states pixels' mean share is 0.5 and sparse-x4's 5/6 of fitted VI's 1; DQN takes 300 times longer
    assert claim_rows(SEEDED) == [("0.5", "match"), ("0.833333", "match"), ("300", "match")]
    larger = [{**r, "states": 75} for r in SEEDED]
    perfect = [{**r, "optimal_share": 1.0} if r["agent"] == "dqn" else r for r in larger]  # the largest count decides
    assert claim_rows(SEEDED + perfect)[:2] == [("1", "differs"), ("1", "differs")]
    slow = [{**r, "train_seconds": 10.0} if r["agent"] == "fitted-vi" else r for r in SEEDED]
    assert claim_rows(slow)[2] == ("0.3", "differs")
    assert claim_rows(SEEDED, representations=["sparse-x4"])[0][1] == "not-run"


def test_a_units_work_is_dqns_steps_whatever_its_representation():
    settings = small(states=[27, 75], dqn_steps=3000)
    work = {
        (u["agent"], u["states"]): deep_baseline.EXPERIMENT.cost(settings, u) for u in deep_baseline.units(settings)
    }
    assert work[("dqn", 75)] == 3000 and work[("optimal", 27)] == work[("greedy", 75)] == 1  # no code named ''


STANDINS = Path(__file__).parent / "standins"
"""Stand-ins for Stable-Baselines3 and torch (see its README): the experiment's every path but DQN's training."""


@pytest.mark.parametrize("processes", ["1", "2"])
def test_the_command_runs_to_the_end_serially_and_in_a_pool_with_the_extra_stood_in(tmp_path, processes):
    """The command a user runs, without the deep extra: a pool once stopped it at its first
    second (a cost guessed from a code named '' for the exact rows)."""
    overrides = {"images": "builtin:brick", "horizon": "10", "states": "27", "seeds": "0,1", "dqn-steps": "50"}
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(STANDINS), os.environ.get("PYTHONPATH")]))}
    command = [str(Path(sys.executable).parent / "natural-control"), "run", "deep-baseline", "--out", str(tmp_path)]
    done = subprocess.run(
        [*command, "--processes", processes, "--no-progress", *options(overrides)],
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    with open(tmp_path / "deep-baseline.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert sorted((r["agent"], r["seed"]) for r in rows if r["agent"] == "dqn") == [("dqn", s) for s in "0011"]
    assert {r["env_steps"] for r in rows if r["agent"] == "dqn"} == {"50"}
    manifest = json.loads((tmp_path / "deep-baseline.json").read_text())
    assert len(manifest["claims"]) == len(deep_baseline.CLAIMS) and (tmp_path / "deep-baseline.png").exists()
    assert {c["verdict"] for c in manifest["claims"]} <= {"match", "differs"}
