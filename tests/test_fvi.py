import numpy as np
import pytest

from natural_control.infra.errors import InputError
from natural_control.learning import fvi
from natural_control.learning.fvi import fitted_value_iteration, partial_training_set
from natural_control.model.solvers import dynamic_programming
from natural_control.model.task import TrackingTask

from . import oracle


def random_features(task, features, seed=0):
    return np.random.default_rng(seed).standard_normal((task.n_states, features))


def test_partial_training_set_matches_spec_counts():
    task = TrackingTask(10, 0.4)
    training = partial_training_set(task)
    assert len(training) == 1031
    ahead = (task.a >= 0).any(axis=1)
    assert ahead.sum() == 1023
    assert ahead[training].sum() == 1023
    others = np.flatnonzero(~ahead)
    assert set(training[~ahead[training]]) == set(others[:8])


def test_with_enough_features_fvi_is_the_absolute_value_dynamic_program():
    """With full row rank, the network interpolates beta exactly: J_k = g + min_u |E J_{k+1}|."""
    task = TrackingTask(2, 0.4)
    fit = fitted_value_iteration(task, random_features(task, 200), 8, solver="direct")
    for k in range(7, -1, -1):
        beta = task.cost + np.abs(task.expected_next(fit.values[k + 1])).min(axis=1)
        np.testing.assert_allclose(fit.values[k], beta, rtol=1e-8, atol=1e-12 * np.abs(beta).max())
    dp = dynamic_programming(task, 8)
    feasible = dp.values[0] < 1e6
    np.testing.assert_allclose(fit.policy_cost(task)[feasible], dp.values[0][feasible], rtol=1e-9)


@pytest.mark.parametrize("features", [40, 300])
def test_direct_and_lsqr_choose_the_same_policy(features):
    task = TrackingTask(3, 0.6)
    phi = random_features(task, features, seed=1)
    lsqr = fitted_value_iteration(task, phi, 5, solver="lsqr", tol=1e-10)
    direct = fitted_value_iteration(task, phi, 5, solver="direct")
    # Where two controls tie (up to rounding) either choice is the same policy in value.
    compared = 0
    for k in range(5):
        q = np.sort(task.expected_next(direct.values[k + 1]), axis=1)
        clear = q[:, 1] - q[:, 0] > 1e-6 * np.abs(q[:, 1])
        np.testing.assert_array_equal(lsqr.controls[k][clear], direct.controls[k][clear])
        compared += clear.sum()
    assert compared > task.n_states
    np.testing.assert_allclose(lsqr.policy_cost(task), direct.policy_cost(task), rtol=1e-9)
    assert (lsqr.iterations > 0).all() and direct.iterations is None
    np.testing.assert_allclose(lsqr.relres, direct.relres, rtol=1e-3, atol=1e-9)


@pytest.mark.parametrize("solver", ["lsqr", "direct"])
def test_feasible_targets_get_their_own_fit_and_the_cost_to_go_stays_the_papers(solver):
    """At N = 1 the targets are |a|^2 and one leaving-D penalty: the fit to the feasible targets alone
    reaches 1e-6 on them (LSQR: in more iterations); the cost-to-go is that of the plain run."""
    task = TrackingTask(3, 0.0)
    phi = random_features(task, 200, seed=2)
    plain = fitted_value_iteration(task, phi, 3, solver=solver)
    fit = fitted_value_iteration(task, phi, 3, solver=solver, feasible=True)
    np.testing.assert_array_equal(fit.values, plain.values)
    np.testing.assert_array_equal(fit.controls, plain.controls)
    assert plain.relres_feasible is None and plain.iterations_feasible is None
    beta = task.cost + np.abs(task.expected_next(np.zeros(task.n_states))).min(axis=1)
    feasible = beta < 1e6
    assert (~feasible).sum() == 1
    on_feasible = np.linalg.norm((beta - plain.values[2])[feasible]) / np.linalg.norm(beta[feasible])
    assert (fit.relres_feasible <= 1e-6).all()
    if solver == "lsqr":
        assert on_feasible > 1e-5  # the paper's fit: within 1e-6 over all targets only
        assert (fit.iterations_feasible > fit.iterations).all()
        assert fit.total_iterations_feasible == fit.iterations_feasible.sum()
    else:
        assert fit.iterations_feasible is None and fit.total_iterations_feasible is None
        assert fit.relres_feasible[2] == pytest.approx(on_feasible, rel=1e-6, abs=1e-14)


def test_too_few_features_leave_a_residual():
    task = TrackingTask(3, 0.0)
    fit = fitted_value_iteration(task, random_features(task, 30), 1, solver="lsqr")
    assert fit.relres[0] > 1e-3 and fit.iterations[0] > 0


def test_targets_and_policy_by_hand_where_fitted_values_go_negative():
    """Three features for 27 states: the fitted values go negative, so ``min_u |E J|`` (targets)
    and ``argmin_u E J`` (policy) differ from ``min_u E J`` and ``argmin_u |E J|``. The whole
    recursion is redone here state by state (oracle's leaving-D sums, NumPy's lstsq)."""
    radius, p, horizon = 1, 0.5, 4
    task = TrackingTask(radius, p)
    phi = random_features(task, 3)
    fit = fitted_value_iteration(task, phi, horizon, solver="direct")
    states = oracle.states(radius)
    values = [0.0] * len(states)
    targets_differ = policies_differ = negative = 0
    for k in range(horizon - 1, -1, -1):
        q = [[oracle.q_value(radius, p, "reference", a, m, u, values) for u in range(3)] for a, m in states]
        beta = [a[0] ** 2 + a[1] ** 2 + min(abs(x) for x in qs) for (a, _), qs in zip(states, q)]
        policy = [qs.index(min(qs)) for qs in q]  # first minimiser, no absolute value
        assert fit.controls[k].tolist() == policy, f"period {k}"
        targets_differ += sum(min(abs(x) for x in qs) != min(qs) for qs in q)
        policies_differ += sum([abs(x) for x in qs].index(min(abs(x) for x in qs)) != u for qs, u in zip(q, policy))
        values = phi @ np.linalg.lstsq(phi, np.array(beta), rcond=None)[0]
        np.testing.assert_allclose(
            fit.values[k], values, rtol=1e-9, atol=1e-9 * np.abs(values).max(), err_msg=f"period {k}"
        )
        negative += (values < 0).sum()
        values = values.tolist()
    # the case really exercises both rules (else dropping or adding |.| could not show)
    assert negative > 0 and targets_differ > 0 and policies_differ > 0


def test_one_image_per_period_uses_each_design_matrix():
    task = TrackingTask(2, 0.3)
    a, b = random_features(task, 200, 2), random_features(task, 200, 3)
    same = fitted_value_iteration(task, [a, a, a], 3, solver="direct")
    np.testing.assert_allclose(same.values, fitted_value_iteration(task, a, 3, solver="direct").values)
    mixed = fitted_value_iteration(task, [a, b, a], 3, solver="direct")
    np.testing.assert_allclose(mixed.values, same.values, rtol=1e-8, atol=1e-6)  # both interpolate exactly
    narrow = fitted_value_iteration(task, [a[:, :20], b, a], 3, solver="direct")
    assert not np.allclose(narrow.values[0], same.values[0])
    with pytest.raises(InputError, match="one design matrix per period"):
        fitted_value_iteration(task, [a, b], 3)


def test_constrained_mode_skips_dead_states():
    task = TrackingTask(2, 0.5, "constrained")
    fit = fitted_value_iteration(task, random_features(task, 200), 4, solver="direct")
    dead = ~task.allowed.any(axis=1)
    assert dead.any() and not np.isin(np.flatnonzero(dead), fit.training).any()
    assert np.isfinite(fit.values).all()
    cost = fit.policy_cost(task)
    assert np.isinf(cost[dead]).all()


def test_design_matrix_shape_is_checked():
    task = TrackingTask(1, 0.5)
    with pytest.raises(InputError, match="one row per state"):
        fitted_value_iteration(task, np.zeros((5, 3)), 2)
    with pytest.raises(InputError, match="unknown least-squares solver"):
        fitted_value_iteration(task, np.ones((27, 3)), 2, solver="qr")


def test_float32_design_matrix_keeps_the_fit_accurate():
    """An ill-conditioned float32 design matrix: products accumulated in float32 would give
    predictions off by far more than the gaps between controls; the fit must stay optimal."""
    task = TrackingTask(4, 0.4)
    rng = np.random.default_rng(3)
    u, _ = np.linalg.qr(rng.standard_normal((task.n_states, task.n_states)))
    v, _ = np.linalg.qr(rng.standard_normal((task.n_states + 100, task.n_states)))
    phi = ((u * np.logspace(0, -4, task.n_states)) @ v.T).astype(np.float32)
    fit = fitted_value_iteration(task, phi, 20, solver="direct")
    dp = dynamic_programming(task, 20)
    feasible = dp.values[0] < 1e6
    np.testing.assert_allclose(fit.policy_cost(task)[feasible], dp.values[0][feasible], rtol=1e-9)
    assert fit.relres.max() < 1e-8


@pytest.mark.parametrize(
    "keywords,fragment",
    [
        ({"maxit": 0}, "maxit must be an integer >= 1, got 0"),
        ({"tol": -1e-6}, "tol must be a number in [0, 1]"),
        ({"training": [0, 27]}, "training must list state indices in [0, 27)"),
        ({"training": [-1, 3]}, "training must list state indices in [0, 27)"),
    ],
)
def test_bad_fit_options_name_the_argument(keywords, fragment):
    task = TrackingTask(1, 0.5)
    with pytest.raises(InputError) as error:
        fitted_value_iteration(task, random_features(task, 40), 2, **keywords)
    assert fragment in str(error.value)


@pytest.mark.parametrize("fraction", [2, -0.5, 0, None])
def test_training_fraction_must_lie_in_0_1(fraction):
    with pytest.raises(InputError, match=r"training fraction must be a number in \(0, 1\]"):
        partial_training_set(TrackingTask(2, 0.5), fraction)


def test_a_design_matrix_shared_by_every_period_is_checked_once(monkeypatch):
    """The finiteness check reads the whole matrix: 200 periods of one matrix read it once, not 200 times."""
    task = TrackingTask(1, 0.5)
    phi = np.random.default_rng(3).random((task.n_states, 40))
    checked = []
    monkeypatch.setattr(fvi, "all_finite", lambda M: checked.append(M) or True)
    fitted_value_iteration(task, phi, 6, solver="direct")
    other = phi.copy()
    fitted_value_iteration(task, [phi, other, phi, other], 4, solver="direct")
    assert [id(M) for M in checked] == [id(phi), id(phi), id(other)]


def test_a_design_matrix_with_nan_is_named_as_such():
    task = TrackingTask(1, 0.5)
    phi = np.random.default_rng(3).random((task.n_states, 40))
    phi[5, 7] = np.nan
    for solver in ("lsqr", "direct"):
        with pytest.raises(InputError, match=r"the design matrix has entries that are not finite \(NaN or inf\)"):
            fitted_value_iteration(task, phi, 3, solver=solver)
