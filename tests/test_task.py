import numpy as np
import pytest

from natural_control.infra.errors import InputError
from natural_control.model.solvers import dynamic_programming
from natural_control.model.task import CONTROLS, MOVES, TrackingTask, n_states_for_radius, radius_for_states

from . import oracle


def test_state_counts_match_spec():
    counts = {
        1: 27,
        2: 75,
        3: 147,
        4: 243,
        5: 363,
        6: 507,
        10: 1323,
        11: 1587,
        21: 5547,
        22: 6075,
        40: 19683,
        42: 21675,
        43: 22707,
    }
    for radius, n in counts.items():
        assert n_states_for_radius(radius) == n
        assert TrackingTask(radius, 0.5).n_states == n
        assert radius_for_states(n) == radius


def test_state_order_is_lexicographic_positions_then_moves():
    task = TrackingTask(2, 0.5)
    expected = [(a, MOVES[m].tolist()) for a, m in oracle.states(2)]
    got = [(tuple(task.a[i]), task.b[i].tolist()) for i in range(task.n_states)]
    assert got == expected
    assert task.index((-2, -2), (0, 1)) == 0
    assert task.index((-2, -1), (1, 1)) == 5
    assert task.state(task.index((1, -2), (0, 0))) == ((1, -2), (0, 0))


def test_spec_orders_of_moves_and_controls():
    assert MOVES.tolist() == [[0, 1], [0, 0], [1, 1]]
    assert CONTROLS.tolist() == [[1, 0], [0, 1], [0, 0]]


def test_invalid_state_count_names_nearest_valid_counts():
    with pytest.raises(InputError, match="75 and 147"):
        radius_for_states(100)
    with pytest.raises(InputError, match="27"):
        radius_for_states(5)


@pytest.mark.parametrize(
    "radius,p,boundary", [(0, 0.5, "reference"), (2, -0.1, "reference"), (2, 1.5, "reference"), (2, 0.5, "open")]
)
def test_bad_parameters_are_refused(radius, p, boundary):
    with pytest.raises(InputError):
        TrackingTask(radius, p, boundary)


@pytest.mark.parametrize("boundary", ["reference", "constrained"])
@pytest.mark.parametrize("p", [0.0, 0.3, 1.0])
def test_expected_next_follows_the_leaving_d_rule_state_by_state(boundary, p):
    radius = 2
    task = TrackingTask(radius, p, boundary)
    values = np.random.default_rng(0).uniform(0, 10, task.n_states)
    got = task.expected_next(values)
    for i, (a, m) in enumerate(oracle.states(radius)):
        expected = [oracle.q_value(radius, p, boundary, a, m, u, values) for u in range(3)]
        np.testing.assert_allclose(got[i], expected, rtol=1e-12)


def test_transitions_with_negligible_probability_do_not_exist():
    task = TrackingTask(3, 1e-11)
    r = 0
    assert not task.exists[task.move == r][:, 0].any()
    assert task.exists[task.move == r][:, 1].all()


@pytest.mark.parametrize("radius", [1, 3])
@pytest.mark.parametrize("p", [0.1, 0.4, 0.75, 0.9])
def test_leaving_d_replaces_the_running_sum_by_hand(radius, p):
    """Worked by hand from SPEC "Leaving D", with J = 1 + index so every term is visible.

    Only from b = r with 0 < p < 1 are there two successors (r first, then s), so only there
    can "replace" differ from "add" or from "stop adding": (A) r stays in D, s leaves: the
    r term is thrown away; (B) r leaves, s stays: the s term is still added after the
    penalty. At every b = r state some control stays in D, so dynamic programming never picks
    these controls and its values cannot show the rule; FVI's targets and fitted policy read
    these per-control sums directly."""
    task = TrackingTask(radius, p)
    values = 1.0 + np.arange(task.n_states)
    got = task.expected_next(values)
    R, r, s = radius, (0, 1), (0, 0)
    J = lambda a, b: 1.0 + task.index(a, b)  # noqa: E731
    up, right, stay = 1, 0, 2  # control indices of (0,1), (1,0), (0,0)
    # (A) a = (0, R), u = (0,1): r -> (0, R) inside, s -> (0, R+1) outside: 0 + p J(...) replaced.
    assert got[task.index((0, R), r), up] == 1e6
    # (B) a = (0, -R), u = (0,0): r -> (0, -R-1) outside, s -> (0, -R) inside, added afterwards.
    assert got[task.index((0, -R), r), stay] == pytest.approx(1e6 + (1 - p) * J((0, -R), s), rel=1e-15)
    # both successors leave: a = (R, 0), u = (1,0) -> (R+1, -1) and (R+1, 0)
    assert got[task.index((R, 0), r), right] == 1e6
    # neither leaves: a = (0, R), u = (1,0) -> (1, R-1) with r and (1, R) with s
    assert got[task.index((0, R), r), right] == pytest.approx(p * J((1, R - 1), r) + (1 - p) * J((1, R), s), rel=1e-15)
    # the corner where every control leaves D (one successor, d): all three sums are the penalty,
    # its value is g + 1e6, and the constrained mode calls it dead
    corner = task.index((-R, -R), s)
    assert got[corner].tolist() == [1e6, 1e6, 1e6]
    assert dynamic_programming(task, 3).values[0, corner] == 2 * R**2 + 1e6
    assert np.isinf(TrackingTask(radius, p, "constrained").expected_next(values)[corner]).all()


@pytest.mark.parametrize("p", [0.05, 0.5, 0.95])
def test_expected_next_matches_oracle_on_every_control_that_leaves_d(p):
    """All (state, control) pairs with a successor outside D, at a radius other than the
    sweep above, against the oracle's running-sum transcription."""
    radius = 3
    task = TrackingTask(radius, p)
    values = np.random.default_rng(1).uniform(0, 100, task.n_states)
    got = task.expected_next(values)
    checked = 0
    for i, (a, m) in enumerate(oracle.states(radius)):
        for u in range(3):
            if any(j is None for _, j in oracle.successors(radius, p, a, m, u)):
                assert got[i, u] == pytest.approx(oracle.q_value(radius, p, "reference", a, m, u, values), rel=1e-14)
                checked += 1
    assert checked > 4 * (2 * radius + 1)  # every edge of D contributes


@pytest.mark.parametrize(
    "radius,p,fragment",
    [
        ("3", 0.5, "radius must be an integer >= 1, got '3'"),
        (True, 0.5, "radius must be an integer >= 1, got True"),
        (2, None, "p must be a number in [0, 1], got None"),
    ],
)
def test_wrong_types_are_refused_naming_the_argument(radius, p, fragment):
    with pytest.raises(InputError) as error:
        TrackingTask(radius, p)
    assert fragment in str(error.value)


def test_echoed_values_are_plain_numbers_cut_to_80_characters():
    with pytest.raises(InputError) as error:
        radius_for_states(np.int64(100))
    assert str(error.value).startswith("100 is not") and "np." not in str(error.value)
    with pytest.raises(InputError) as error:
        radius_for_states(10**120_000 + 1)
    assert len(str(error.value)) < 300 and "about 120001 digits" in str(error.value)
    with pytest.raises(InputError) as error:
        TrackingTask(2, 0.5, "x" * 1000)
    assert len(str(error.value)) < 200


def test_integral_radius_and_numpy_numbers_are_stored_as_plain_numbers():
    """radius=2.0 passed the check but was kept as 2.0, so n_states came out 75.0."""
    task = TrackingTask(2.0, np.float32(0.5))
    assert (type(task.radius), type(task.p), type(task.n_states)) == (int, float, int)
    assert task == TrackingTask(np.int64(2), 0.5) and task.n_states == 75
