"""The deep-baseline experiment: exact rows against the solvers; DQN only with the deep extra."""

import importlib.util
import math
import sys

import numpy as np
import pytest

from natural_control.errors import InputError
from natural_control.experiments import deep_baseline
from natural_control.experiments.runner import resolve_settings
from natural_control.solvers import dynamic_programming, evaluate_policy, greedy_controls
from natural_control.task import OUTSIDE_PENALTY, TrackingTask

from . import oracle

needs_deep = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None or importlib.util.find_spec("torch") is None,
    reason="the deep extra is not installed (pip install natural-control[deep])",
)


def small(**overrides) -> dict:
    return resolve_settings(deep_baseline, "quick", {"images": "builtin:brick", "horizon": 10, **overrides})


def test_settings_resolve_and_dqn_units_come_first():
    for scale in ("quick", "paper"):
        resolve_settings(deep_baseline, scale)
    settings = small(states=[27, 75])
    units = deep_baseline.units(settings)
    assert [u["agent"] for u in units[:2]] == ["dqn", "dqn"]
    assert {(u["states"], u["agent"]) for u in units} == {(n, a) for n in (27, 75) for a in deep_baseline.AGENTS}
    with pytest.raises(InputError):
        small(states=[28])
    with pytest.raises(InputError):
        small(representations=["pixels", "edges"])


def test_model_rows_match_the_exact_solvers():
    settings = small(p=0.75)
    task = TrackingTask(1, 0.75)
    optimal = dynamic_programming(task, 10).values[0, task.index((0, 1), (0, 0))]
    greedy = evaluate_policy(task, greedy_controls(task), 10)[0, task.index((0, 0), (0, 0))]
    rows = {
        a: deep_baseline.run_unit(settings, 27, a, rep)[0]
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
        deep_baseline.run_unit(small(), 27, "dqn", "pixels")


def test_plot_marks_policies_that_leave_D():
    rows = [
        {
            "agent": a,
            "representation": r,
            "states": 27,
            "expected_cost": c,
            "optimal": 4.0,
            "greedy": 16.0,
            "train_seconds": s,
            "env_steps": e,
        }
        for a, r, c, s, e in [
            ("dqn", "pixels", math.inf, 3.0, 2000),
            ("dqn", "sparse-x4", 4.0, 3.0, 2000),
            ("fitted-vi", "sparse-x4", 4.0, 0.01, 0),
            ("optimal", "", 4.0, 0.001, 0),
            ("greedy", "", 16.0, 0.0, 0),
        ]
    ]
    fig = deep_baseline.plot(rows, small())
    assert any(t.get_text() == "leaves D" for t in fig.axes[0].texts)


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
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda settings, task, rep: (np.array(policy), 0.5, 7))
    row = deep_baseline.run_unit(small(p=0.75), 27, "dqn", "pixels")[0]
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
def test_dqn_trains_for_the_budget_and_reports_its_policys_exact_cost(monkeypatch):
    settings = small(dqn_steps=1500, learning_starts=200)
    learned = []
    train = deep_baseline.train_dqn
    monkeypatch.setattr(deep_baseline, "train_dqn", lambda *args: learned.append(train(*args)) or learned[-1])
    row = deep_baseline.run_unit(settings, 27, "dqn", "sparse-x4")[0]
    controls, seconds, steps = learned[0]
    assert row["env_steps"] == steps == 1500 and row["train_seconds"] > 0
    assert controls.shape == (27,) and set(controls.tolist()) <= {0, 1, 2}
    want = exact_cost(controls)
    if math.isfinite(want):
        assert row["expected_cost"] == pytest.approx(want, rel=1e-12)
    else:
        assert row["expected_cost"] == math.inf
