import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from natural_control.infra.errors import InputError
from natural_control.model.solvers import (
    DEAD,
    crosses,
    discounted_ratio,
    dynamic_programming,
    evaluate_discounted,
    evaluate_policy,
    greedy_controls,
)
from natural_control.model.task import CONTROLS, TrackingTask

from . import oracle


def value_at(values, task, a, b):
    return values[task.index(a, b)]


@pytest.mark.parametrize("p,optimal,greedy", [(0.0, 10, 20), (1.0, 1, 29)])
def test_paper_costs_at_horizon_30(p, optimal, greedy):
    task = TrackingTask(4, p)
    assert value_at(dynamic_programming(task, 30).values[0], task, (0, 1), (0, 0)) == pytest.approx(optimal)
    greedy_values = evaluate_policy(task, greedy_controls(task), 30)[0]
    assert value_at(greedy_values, task, (0, 0), (0, 0)) == pytest.approx(greedy)


def test_stationary_optimal_policy_table():
    """Table t2. At ((0,0),(0,1)) the controls (1,0) and (0,1) tie exactly (both lead into a
    cost-1-per-cycle loop); the paper's table lists (0,1), the first-minimiser rule picks (1,0).
    So the check is that the table's control attains the minimum at every period."""
    task = TrackingTask(4, 0.0)
    dp = dynamic_programming(task, 30)
    for a, b, u in [((0, 1), (0, 0), (1, 0)), ((0, 0), (1, 1), (0, 1)), ((0, 0), (0, 1), (0, 1))]:
        i = task.index(a, b)
        control = CONTROLS.tolist().index(list(u))
        for k in range(25):  # away from the horizon, where the policy is stationary
            q = task.expected_next(dp.values[k + 1])[i]
            assert q[control] == q.min()
    assert CONTROLS[dp.controls[0][task.index((0, 1), (0, 0))]].tolist() == [1, 0]
    assert CONTROLS[dp.controls[0][task.index((0, 0), (1, 1))]].tolist() == [0, 1]


def test_stationary_greedy_policy_table():
    task = TrackingTask(4, 0.0)
    greedy = greedy_controls(task)
    for a, b, u in [((0, 0), (0, 0), (1, 0)), ((0, -1), (1, 1), (0, 1)), ((0, -1), (0, 1), (0, 1))]:
        assert CONTROLS[greedy[task.index(a, b)]].tolist() == list(u)


def test_table_policies_cycle_with_paper_costs():
    """Following Table t2 from ((0,1),(0,0)) costs 1 every 3 periods; Table t3 costs 2 (p = 0)."""
    task = TrackingTask(4, 0.0)
    optimal_table = {task.index((0, 1), (0, 0)): 0, task.index((0, 0), (1, 1)): 1, task.index((0, 0), (0, 1)): 1}
    policy = dynamic_programming(task, 1).controls[0].copy()
    for i, u in optimal_table.items():
        policy[i] = u
    assert evaluate_policy(task, policy, 30)[0][task.index((0, 1), (0, 0))] == pytest.approx(10)


def test_paper_numbers_at_radius_42():
    task = TrackingTask(42, 0.4)
    optimal = dynamic_programming(task, 200).values[0]
    greedy = evaluate_policy(task, greedy_controls(task), 200)[0]
    feasible = optimal < 1e6
    worse = feasible & ~np.isclose(greedy, optimal, rtol=1e-9, atol=0)
    assert worse.sum() == 10880
    lowest = np.argmin(np.where(worse, optimal, np.inf))
    assert task.state(lowest) == ((0, 0), (1, 1))
    assert round(optimal[lowest]) == 54 and round(greedy[lowest]) == 144
    highest = np.argmax(np.where(worse, optimal, -np.inf))
    assert task.state(highest) == ((42, -42), (1, 1))
    assert round(optimal[highest], -1) == 185870 and round(greedy[highest], -1) == 185890
    same = feasible & ~worse
    lowest, highest = np.argmin(np.where(same, optimal, np.inf)), np.argmax(np.where(same, optimal, -np.inf))
    assert task.state(lowest) == ((0, 0), (0, 0)) and round(optimal[lowest]) == 145
    assert task.state(highest) == ((-42, -42), (1, 1)) and round(optimal[highest], -2) == 701100


@pytest.mark.parametrize("p", [0.0, 0.25, 0.6, 0.9])
@pytest.mark.parametrize("alpha", [0.3, 0.8, 0.99])
def test_discounted_evaluation_matches_appendix_a3(p, alpha):
    task = TrackingTask(4, p)
    optimal = evaluate_discounted(task, dynamic_programming(task, 200).controls[0], alpha)
    greedy = evaluate_discounted(task, greedy_controls(task), alpha)
    det = 1 - alpha * p - alpha**3 * (1 - p)
    expected_optimal = np.array([1 - alpha * p, alpha**2 * (1 - p), alpha * (1 - p)]) / det
    expected_greedy = np.array([alpha + alpha**2 * (1 - p), 1 + alpha * (1 - p), 1 + alpha**2 * (1 - p)]) / det
    cycle_optimal = [((0, 1), (0, 0)), ((0, 0), (1, 1)), ((0, 0), (0, 1))]
    cycle_greedy = [((0, 0), (0, 0)), ((0, -1), (1, 1)), ((0, -1), (0, 1))]
    np.testing.assert_allclose([optimal[task.index(*s)] for s in cycle_optimal], expected_optimal, rtol=1e-10)
    np.testing.assert_allclose([greedy[task.index(*s)] for s in cycle_greedy], expected_greedy, rtol=1e-10)
    ratio = greedy[task.index(*cycle_greedy[0])] / optimal[task.index(*cycle_optimal[0])]
    assert ratio == pytest.approx(alpha + alpha**2 / (1 - alpha * p), rel=1e-10)
    assert discounted_ratio(p, alpha) == pytest.approx(ratio, rel=1e-10)


def test_discounted_ratio_limit():
    for p in (0.0, 0.5, 0.75):
        assert discounted_ratio(p, 1 - 1e-9) == pytest.approx(1 + 1 / (1 - p), rel=1e-6)


configs = st.tuples(st.integers(1, 3), st.sampled_from([0.0, 0.2, 0.5, 0.9, 1.0]), st.integers(1, 7))


@settings(max_examples=25, deadline=None)
@given(configs, st.sampled_from(["reference", "constrained"]))
def test_vectorised_solvers_agree_with_state_by_state_oracle(config, boundary):
    radius, p, horizon = config
    task = TrackingTask(radius, p, boundary)
    dp = dynamic_programming(task, horizon)
    values, controls = oracle.dynamic_programming(radius, p, horizon, boundary)
    np.testing.assert_allclose(dp.values[0], values, rtol=1e-12)
    assert dp.controls.tolist() == controls
    greedy = greedy_controls(task)
    np.testing.assert_allclose(
        evaluate_policy(task, greedy, horizon)[0],
        oracle.evaluate(radius, p, horizon, [greedy.tolist()] * horizon, boundary),
        rtol=1e-12,
    )


@settings(max_examples=30, deadline=None)
@given(configs, st.integers(0, 2**32 - 1))
def test_constrained_optimum_is_never_above_any_policy(config, seed):
    radius, p, horizon = config
    task = TrackingTask(radius, p, "constrained")
    rng = np.random.default_rng(seed)
    # a random time-varying policy among the allowed controls
    scores = rng.random((horizon, task.n_states, 3)) + np.where(task.allowed, 0, 10)
    policy = np.where(task.allowed.any(axis=1), scores.argmin(axis=2), DEAD)
    optimal = dynamic_programming(task, horizon).values[0]
    other = evaluate_policy(task, policy, horizon)[0]
    finite = np.isfinite(other)
    assert np.all(optimal[finite] <= other[finite] + 1e-9)
    assert np.all(np.isinf(other[np.isinf(optimal)]))


@settings(max_examples=25, deadline=None)
@given(configs, st.sampled_from(["reference", "constrained"]))
def test_values_never_decrease_with_horizon(config, boundary):
    radius, p, horizon = config
    task = TrackingTask(radius, p, boundary)
    values = dynamic_programming(task, horizon + 1).values  # values[k] is the (N+1-k)-period value
    for longer, shorter in zip(values[:-1], values[1:]):
        assert np.all(longer >= shorter)


@settings(max_examples=20, deadline=None)
@given(st.integers(1, 4), st.sampled_from([0.0, 0.4, 1.0]))
def test_dead_states_are_reported_dead(radius, p):
    task = TrackingTask(radius, p, "constrained")
    dp = dynamic_programming(task, 3)
    dead = np.array(
        [
            all(any(j is None for _, j in oracle.successors(radius, p, a, m, u)) for u in range(3))
            for a, m in oracle.states(radius)
        ]
    )
    assert dead.any()  # the corner far ahead of the target always is
    assert np.all(np.isinf(dp.values[0][dead])) and np.all(dp.controls[-1][dead] == DEAD)
    assert np.all(greedy_controls(task)[dead] == DEAD)
    assert np.all(np.isinf(evaluate_policy(task, greedy_controls(task), 3)[0][dead]))
    assert np.all(np.isinf(evaluate_discounted(task, greedy_controls(task), 0.9)[dead]))


def test_policy_shapes_are_checked():
    task = TrackingTask(1, 0.5)
    with pytest.raises(InputError, match="one control per state"):
        evaluate_policy(task, np.zeros(5, dtype=int), 3)
    with pytest.raises(InputError, match="alpha"):
        evaluate_discounted(task, np.zeros(task.n_states, dtype=int), 1.0)
    with pytest.raises(InputError, match="horizon"):
        dynamic_programming(task, 0)


def test_time_varying_and_callable_policies_agree():
    task = TrackingTask(3, 0.4)
    dp = dynamic_programming(task, 6)
    table = evaluate_policy(task, dp.controls, 6)
    callable_values = evaluate_policy(task, lambda k: dp.controls[k], 6)
    np.testing.assert_array_equal(table, callable_values)
    feasible = dp.values[0] < 1e6
    np.testing.assert_allclose(table[0][feasible], dp.values[0][feasible])


@pytest.mark.parametrize("p", [0.4, 0.7, 1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discounted_inf_spreads_to_every_state_that_can_reach_a_dead_one(p, seed):
    """Constrained mode: a stay-if-allowed policy with three states forced to leave D. Which
    states must be inf (they can leave D, are DEAD, or reach such a state with positive
    probability, through any number of steps) is found by plain reachability over the oracle's
    successors; the rest must equal a dense solve of (I - alpha P) J = g on those states."""
    radius, alpha = 3, 0.9
    task = TrackingTask(radius, p, "constrained")
    rng = np.random.default_rng(seed)
    policy = np.where(task.allowed.any(axis=1), np.where(task.allowed, [1, 2, 0], 9).argmin(axis=1), DEAD)
    can_leave = np.flatnonzero(task.allowed.any(axis=1) & ~task.allowed.all(axis=1))
    for i in rng.choice(can_leave, 3, replace=False):
        policy[i] = np.flatnonzero(~task.allowed[i])[0]
    states = oracle.states(radius)
    succ = [[] if u < 0 else oracle.successors(radius, p, a, m, int(u)) for (a, m), u in zip(states, policy)]
    bad = {i for i, u in enumerate(policy) if u < 0 or any(j is None for _, j in succ[i])}
    direct, steps = set(bad), 0
    while True:
        new = {i for i in range(len(states)) if i not in bad and any(j in bad for _, j in succ[i])}
        if not new:
            break
        bad |= new
        steps += 1
    assert steps >= 2 and len(bad) > len(direct) + 1  # the spread is more than one step deep
    values = evaluate_discounted(task, policy, alpha)
    assert set(np.flatnonzero(np.isinf(values))) == bad
    good = [i for i in range(len(states)) if i not in bad]
    assert good
    where = {i: k for k, i in enumerate(good)}
    system = np.eye(len(good))
    for k, i in enumerate(good):
        for prob, j in succ[i]:
            system[k, where[j]] -= alpha * prob
    cost = [states[i][0][0] ** 2 + states[i][0][1] ** 2 for i in good]
    np.testing.assert_allclose(values[good], np.linalg.solve(system, cost), rtol=1e-10)


@pytest.mark.parametrize("p", [0.0, 0.4, 1.0])
def test_crosses_agrees_with_the_state_by_state_oracle(p):
    """Random controls per period (some DEAD), a region of states: which starts a control moves
    across its border, found transition by transition."""
    radius, horizon = 2, 4
    rng = np.random.default_rng(int(10 * p))
    task = TrackingTask(radius, p, "reference")
    controls = rng.integers(-1, 3, (horizon, task.n_states))
    region = rng.random(task.n_states) < 0.5
    expected = np.zeros(task.n_states, dtype=bool)
    for i, (a, m) in enumerate(oracle.states(radius)):
        for k in range(horizon):
            u = int(controls[k, i])
            if u >= 0:
                expected[i] |= any(
                    j is not None and region[j] != region[i] for _, j in oracle.successors(radius, p, a, m, u)
                )
    np.testing.assert_array_equal(crosses(task, controls, region), expected)
    assert expected.any() and not expected.all()
