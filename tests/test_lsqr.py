"""LSQR's MATLAB stopping rules against an independent Krylov-subspace reference, and the
direct solver against numpy's pseudo-inverse."""

from __future__ import annotations

import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.sparse.linalg import lsqr as scipy_lsqr

from natural_control.infra.cache import Cache
from natural_control.infra.errors import InputError
from natural_control.learning import least_squares, tiled
from natural_control.learning.least_squares import DirectSolver, make_solver
from natural_control.learning.lsqr import PRODUCT, LsqrFlag, drive, lsqr, lsqr_many, lsqr_steps


def krylov_reference(A: np.ndarray, b: np.ndarray, kmax: int) -> list[dict]:
    """For k = 0..kmax, the k-th LSQR iterate computed without LSQR's recurrences.

    In exact arithmetic x_k minimises |b - A x| over the Krylov space K_k(A^T A, A^T b),
    whose orthonormal basis V_k is built here by Gram-Schmidt with reorthogonalisation.
    The running Frobenius estimate MATLAB uses when it tests x_k is |B_{k+1}|_F, the
    bidiagonal after k + 1 steps; since A V_{k+1} = U_{k+2} B_{k+1}, that is |A V_{k+1}|_F.
    SciPy tests x_k with |B_k|_F = |A V_k|_F.
    """
    n = A.shape[1]
    V = np.zeros((n, 0))
    w = A.T @ b
    for _ in range(kmax + 1):
        for _ in range(2):
            w = w - V @ (V.T @ w)
        V = np.column_stack([V, w / np.linalg.norm(w)])
        w = A.T @ (A @ V[:, -1])
    steps = []
    for k in range(kmax + 1):
        AV = A @ V[:, :k]
        x = V[:, :k] @ np.linalg.lstsq(AV, b, rcond=None)[0] if k else np.zeros(n)
        r = b - A @ x
        steps.append(
            dict(
                x=x,
                normr=np.linalg.norm(r),
                normar=np.linalg.norm(A.T @ r),
                norma_matlab=np.linalg.norm(A @ V[:, : k + 1]),
                norma_scipy=np.linalg.norm(AV),
            )
        )
    return steps


def matlab_ratios(steps: list[dict]) -> np.ndarray:
    """MATLAB's normal-equations test quantity normar / (normA normr) for each x_k."""
    return np.array([s["normar"] / (s["norma_matlab"] * s["normr"]) for s in steps])


def inconsistent_system(seed: int, m: int = 40, n: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """Random tall matrix with decaying column scales (so LSQR converges gradually)."""
    rng = np.random.default_rng(seed)
    return rng.standard_normal((m, n)) * np.geomspace(1, 0.05, n), rng.standard_normal(m)


@pytest.mark.parametrize("seed", range(3))
def test_normal_equations_rule_stops_where_the_reference_does(seed):
    A, b = inconsistent_system(seed)
    steps = krylov_reference(A, b, 10)
    ratio = matlab_ratios(steps)
    relres = np.array([s["normr"] for s in steps]) / np.linalg.norm(b)
    checked = 0
    for k in range(1, len(steps)):
        above = ratio[:k].min()
        if ratio[k] * 1.02 < above:  # k is the first iterate below any tol in between
            tol = np.sqrt(ratio[k] * above)
            assert relres[: k + 1].min() > tol  # the residual rule cannot fire first
            res = lsqr(A, b, tol=tol)
            assert (res.iterations, res.flag) == (k, LsqrFlag.NORMAL_EQUATIONS)
            np.testing.assert_allclose(res.x, steps[k]["x"], rtol=1e-6, atol=1e-8)
            checked += 1
    assert checked >= 3


@pytest.mark.parametrize("seed", range(3))
def test_matlab_and_scipy_rules_stop_at_different_iterations(seed):
    """MATLAB's normA includes one more bidiagonalisation step than SciPy's, so at a tol
    between the two ratios for x_1 MATLAB stops at 1 and SciPy (atol = tol) goes on."""
    A, b = inconsistent_system(seed)
    steps = krylov_reference(A, b, 1)
    s0, s1 = steps
    matlab_1 = s1["normar"] / (s1["norma_matlab"] * s1["normr"])
    scipy_1 = s1["normar"] / (s1["norma_scipy"] * s1["normr"])
    matlab_0 = s0["normar"] / (s0["norma_matlab"] * s0["normr"])
    upper = min(scipy_1, matlab_0)
    assert upper > 1.1 * matlab_1
    tol = np.sqrt(upper * matlab_1)
    res = lsqr(A, b, tol=tol)
    assert (res.iterations, res.flag) == (1, LsqrFlag.NORMAL_EQUATIONS)
    scipy_iterations = scipy_lsqr(A, b, atol=tol, btol=0, conlim=0)[2]
    assert scipy_iterations > 1
    # MATLAB's final test after maxit iterations lacks the extra step, as SciPy's does.
    assert lsqr(A, b, tol=tol, maxit=1).flag == LsqrFlag.MAXIT


def test_residual_rule_stops_where_the_reference_does():
    rng = np.random.default_rng(3)
    n = 30
    A = np.eye(n) + 0.5 * rng.standard_normal((n, n)) / np.sqrt(n)
    b = A @ rng.standard_normal(n)
    steps = krylov_reference(A, b, 8)
    relres = np.array([s["normr"] for s in steps]) / np.linalg.norm(b)
    ratio = matlab_ratios(steps)
    k = 6
    tol = np.sqrt(relres[k] * relres[k - 1])
    assert relres[k] * 1.02 < tol < relres[:k].min() / 1.02
    assert ratio[: k + 1].min() > tol  # the normal-equations rule cannot fire first
    res = lsqr(A, b, tol=tol)
    assert (res.iterations, res.flag) == (k, LsqrFlag.RESIDUAL)
    assert res.relres == pytest.approx(relres[k], rel=1e-8)
    # The final test after maxit iterations still applies the residual rule.
    assert (lsqr(A, b, tol=tol, maxit=k).flag, lsqr(A, b, tol=tol, maxit=k - 1).flag) == (
        LsqrFlag.RESIDUAL,
        LsqrFlag.MAXIT,
    )


def test_first_check_can_stop_at_iteration_zero():
    """b almost orthogonal to range(A): x = 0 already meets the normal-equations rule."""
    rng = np.random.default_rng(4)
    A = rng.standard_normal((30, 10))
    q, _ = np.linalg.qr(A, mode="complete")
    b = q[:, 10:] @ rng.standard_normal(20) + 1e-9 * (A @ rng.standard_normal(10))
    (s0,) = krylov_reference(A, b, 0)
    assert s0["normar"] < 0.1 * 1e-6 * s0["norma_matlab"] * s0["normr"]
    res = lsqr(A, b, tol=1e-6)
    assert (res.iterations, res.flag, res.relres) == (0, LsqrFlag.NORMAL_EQUATIONS, 1.0)
    assert not res.x.any()
    assert scipy_lsqr(A, b, atol=1e-6, btol=1e-6)[2] >= 1  # SciPy never stops at 0


def test_maxit_returns_the_krylov_iterate():
    A, b = inconsistent_system(5)
    steps = krylov_reference(A, b, 7)
    res = lsqr(A, b, tol=0, maxit=7)
    assert (res.iterations, res.flag) == (7, LsqrFlag.MAXIT)
    np.testing.assert_allclose(res.x, steps[7]["x"], rtol=1e-8, atol=1e-10)
    assert res.normar == pytest.approx(steps[7]["normar"], rel=1e-6)


@pytest.mark.parametrize("shape", [(50, 20), (20, 50), (30, 30)])
def test_consistent_systems_match_scipy_and_minimum_norm(shape):
    rng = np.random.default_rng(6)
    A = rng.standard_normal(shape)
    b = A @ rng.standard_normal(shape[1])
    res = lsqr(A, b, tol=1e-12)
    assert res.flag == LsqrFlag.RESIDUAL
    scale = np.linalg.norm(np.linalg.pinv(A) @ b)
    np.testing.assert_allclose(res.x, np.linalg.pinv(A) @ b, atol=1e-9 * scale)
    np.testing.assert_allclose(res.x, scipy_lsqr(A, b, atol=1e-14, btol=1e-14)[0], atol=1e-9 * scale)


def test_well_conditioned_square_system_takes_at_most_n_iterations():
    rng = np.random.default_rng(7)
    n = 60
    A = np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.standard_normal(n)
    res = lsqr(A, b, tol=1e-10)
    assert res.flag == LsqrFlag.RESIDUAL
    assert res.iterations <= n
    assert np.linalg.norm(b - A @ res.x) <= 1e-9 * np.linalg.norm(b)


def test_relres_matches_the_true_residual():
    A, b = inconsistent_system(8, m=200, n=80)
    res = lsqr(A, b, tol=1e-8)
    true = np.linalg.norm(b - A @ res.x) / np.linalg.norm(b)
    assert res.relres == pytest.approx(true, rel=1e-10)
    assert res.normar == pytest.approx(np.linalg.norm(A.T @ (b - A @ res.x)), rel=1e-4)


def test_zero_rhs_gives_zero_after_no_iterations():
    res = lsqr(np.ones((4, 3)), np.zeros(4))
    assert (res.iterations, res.relres, res.flag) == (0, 0.0, LsqrFlag.RESIDUAL)
    assert res.x.shape == (3,) and not res.x.any()


def test_tol_zero_stagnates_instead_of_running_to_maxit():
    rng = np.random.default_rng(9)
    A = rng.standard_normal((30, 10))
    x_true = rng.standard_normal(10)
    res = lsqr(A, A @ x_true, tol=0, maxit=10_000)
    assert res.flag == LsqrFlag.STAGNATION
    assert res.iterations < 200
    np.testing.assert_allclose(res.x, x_true, rtol=1e-10)


def test_float32_matrix_is_used_without_upcasting():
    A, b = inconsistent_system(10, m=120, n=40)
    res32 = lsqr(A.astype(np.float32), b, tol=1e-6)
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    assert res32.flag in (LsqrFlag.RESIDUAL, LsqrFlag.NORMAL_EQUATIONS)
    assert res32.x.dtype == np.float64
    np.testing.assert_allclose(res32.x, x, rtol=0, atol=1e-3 * np.linalg.norm(x))


def test_bad_lsqr_input_is_an_input_error():
    with pytest.raises(InputError):
        lsqr(np.ones((4, 3)), np.ones(3))
    with pytest.raises(InputError):
        lsqr(np.ones((4, 3)), np.ones(4), tol=-1)
    with pytest.raises(InputError):
        lsqr(np.ones((4, 3)), np.ones(4), maxit=2.5)


def low_rank(rng: np.random.Generator, n: int, m: int, rank: int) -> np.ndarray:
    return rng.standard_normal((n, rank)) @ rng.standard_normal((rank, m))


@pytest.mark.parametrize("shape", [(30, 50), (50, 30)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_rank_deficient_direct_solve_is_the_minimum_norm_solution(shape, dtype):
    rng = np.random.default_rng(11)
    Phi = low_rank(rng, *shape, rank=8).astype(dtype)
    beta = rng.standard_normal(shape[0])
    P = Phi.astype(np.float64)
    expected = np.linalg.pinv(P, rtol=1e-5) @ beta  # float32 rounding is not rank
    solver = DirectSolver(Phi)
    res = solver.solve(beta)
    atol = (1e-10 if dtype == np.float64 else 1e-5) * np.linalg.norm(expected)
    assert solver.rank == res.rank == 8
    np.testing.assert_allclose(res.x, expected, atol=atol)
    np.testing.assert_allclose(solver.train_predictions(beta), P @ expected, atol=atol * np.linalg.norm(P))
    assert res.relres == pytest.approx(np.linalg.norm(beta - P @ expected) / np.linalg.norm(beta), rel=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(1, 12),
    m=st.integers(1, 12),
    rank=st.integers(0, 12),
    seed=st.integers(0, 2**32 - 1),
)
def test_direct_solve_matches_pinv(n, m, rank, seed):
    rng = np.random.default_rng(seed)
    Phi = low_rank(rng, n, m, min(rank, n, m))
    beta = rng.standard_normal(n)
    sigma = np.linalg.svd(Phi, compute_uv=False)
    relative = sigma / sigma[0] if sigma[0] else sigma
    assume(not ((relative > 1e-10) & (relative < 1e-5)).any())  # rank is unambiguous
    kept = relative[relative >= 1e-5]
    solver = DirectSolver(Phi)
    res = solver.solve(beta)
    expected = np.linalg.pinv(Phi, rtol=1e-10) @ beta
    assert res.rank == kept.size
    # Forming the Gram matrix costs accuracy as eps * cond(Phi)^2.
    loss = 1e-13 * (kept[0] / kept[-1] if kept.size else 1.0) ** 2
    np.testing.assert_allclose(res.x, expected, atol=loss * (1 + np.linalg.norm(expected)))
    np.testing.assert_allclose(solver.train_predictions(beta), Phi @ expected, atol=loss * (1 + np.linalg.norm(beta)))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_tiled_gram_and_cholesky_match_numpy_with_tiny_tiles_and_blocks(monkeypatch, dtype):
    """Tiles of order 3 and column blocks of 4 columns on a 20 x 45 matrix: every tile, panel,
    trailing update and block accumulation runs, against NumPy's whole-matrix results."""
    rng = np.random.default_rng(12)
    A = rng.standard_normal((20, 45)).astype(dtype)
    monkeypatch.setattr(tiled, "TILE", 3)
    monkeypatch.setattr(tiled, "GRAM_BLOCK_BYTES", 8 * 20 * 4)
    A64 = A.astype(np.float64)
    want = A64 @ A64.T
    G = tiled.gram(A)
    np.testing.assert_allclose(np.triu(G), np.triu(want), rtol=0, atol=1e-12 * np.abs(want).max())
    orders, dpotrf = [], scipy.linalg.lapack.dpotrf
    monkeypatch.setattr(scipy.linalg.lapack, "dpotrf", lambda a, **kw: (orders.append(len(a)), dpotrf(a, **kw))[1])
    U, info = tiled.cholesky(G + 45 * np.eye(20))
    assert info == 0
    assert orders == [3] * 6 + [2]  # one factorisation a diagonal tile, none of the whole matrix
    np.testing.assert_allclose(np.triu(U), np.linalg.cholesky(want + 45 * np.eye(20)).T, rtol=0, atol=1e-12 * 45)
    not_definite = -np.eye(20)
    not_definite[:5, :5] = np.eye(5)
    assert tiled.cholesky(not_definite)[1] == 6  # LAPACK's info: the leading minor of order 6


def test_a_factor_written_into_out_leaves_the_lower_triangle_below_the_diagonal_tiles_untouched(monkeypatch):
    """``out`` below the diagonal tiles (half a paper-scale factor's pages) is neither read nor written:
    a sentinel there stays, and the factor is the bytes of the whole-copy one."""
    monkeypatch.setattr(tiled, "TILE", 3)
    A = np.random.default_rng(13).standard_normal((20, 45))
    S = tiled.gram(A)
    whole, _ = tiled.cholesky(S)
    below = np.tril(np.ones((20, 20), dtype=bool), k=-1)
    for k in range(0, 20, 3):
        below[k : k + 3, k : k + 3] = False  # the diagonal tiles, which gram writes whole
    out = np.asfortranarray(np.where(below, -7.0, 0.0))
    U, info = tiled.cholesky(S, out=out)
    assert info == 0 and U is out
    assert (U[below] == -7.0).all()
    np.testing.assert_array_equal(U[~below], whole[~below])


def test_float32_products_accumulate_in_float64_bands(monkeypatch):
    rng = np.random.default_rng(14)
    M = rng.standard_normal((50, 30)).astype(np.float32)
    w = rng.standard_normal(30)
    monkeypatch.setattr(tiled, "BLOCK_BYTES", 8 * 30 * 7)  # 7-row bands
    np.testing.assert_allclose(tiled.matvec(M, w), M.astype(np.float64) @ w, rtol=1e-14, atol=1e-13)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_direct_and_lsqr_agree_on_full_row_rank_systems(dtype):
    rng = np.random.default_rng(13)
    Phi = rng.standard_normal((40, 100)).astype(dtype)
    beta = rng.standard_normal(40)
    results = {kind: make_solver(kind, Phi).solve(beta) for kind in ("lsqr", "direct")}
    P = Phi.astype(np.float64)
    predictions = {kind: P @ r.x for kind, r in results.items()}
    assert np.linalg.norm(predictions["lsqr"] - predictions["direct"]) <= 2e-6 * np.linalg.norm(beta)
    assert results["lsqr"].iterations > 0 and results["direct"].iterations is None
    assert results["lsqr"].relres <= 1e-6
    tight = make_solver("lsqr", Phi, tol=1e-12).solve(beta).x
    np.testing.assert_allclose(tight, results["direct"].x, atol=1e-6 * np.linalg.norm(tight))


def test_make_solver_rejects_unknown_kind():
    with pytest.raises(InputError, match="unknown least-squares solver"):
        make_solver("cholesky", np.ones((3, 3)))


def test_direct_zero_rhs_and_zero_matrix():
    solver = DirectSolver(np.zeros((3, 5)))
    res = solver.solve(np.ones(3))
    assert solver.rank == 0 and not res.x.any() and res.relres == 1.0
    res = DirectSolver(np.ones((3, 5))).solve(np.zeros(3))
    assert not res.x.any() and res.relres == 0.0


def test_rhs_orthogonal_to_the_range_gives_zero_after_no_iterations():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    res = lsqr(A, np.array([0.0, 0.0, 2.0]))
    assert (res.iterations, res.relres, res.flag) == (0, 1.0, LsqrFlag.NORMAL_EQUATIONS)
    assert not res.x.any()


@pytest.mark.parametrize(
    "shape,rank,fast", [((30, 80), 30, True), ((80, 30), 30, True), ((30, 80), 12, False), ((80, 30), 12, False)]
)
def test_direct_solver_takes_cholesky_only_when_well_conditioned(shape, rank, fast):
    rng = np.random.default_rng(7)
    Phi = rng.standard_normal((shape[0], rank)) @ rng.standard_normal((rank, shape[1]))
    beta = rng.standard_normal(shape[0])
    solver = DirectSolver(Phi)
    assert (solver._cholesky is not None) == fast and solver.rank == rank
    fit = solver.solve(beta)
    np.testing.assert_allclose(fit.x, np.linalg.pinv(Phi) @ beta, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(fit.predictions, Phi @ fit.x, rtol=1e-8, atol=1e-8)


def stops(relres: np.ndarray, tol: float) -> int | None:
    """The first iterate whose relative residual is within ``tol`` (None if none is)."""
    within = np.flatnonzero(relres <= tol)
    return int(within[0]) if within.size else None


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("dominant", [False, True])
def test_rows_rule_stops_where_the_reference_does_and_leaves_matlabs_result_as_it_was(seed, dominant):
    """A square system whose first target dominates the others: the rule on the other rows stops after
    the full rule, the rule on the dominant row before it. Each stops at the first Krylov iterate whose
    residual on its rows is within tol, and the full rule's result is that of LSQR without rows."""
    rng = np.random.default_rng(20 + seed)
    n = 30
    A = np.eye(n) + 0.5 * rng.standard_normal((n, n)) / np.sqrt(n)
    b = rng.uniform(0, 1, n)
    b[0] = 100
    rows = (np.arange(n) == 0) if dominant else (np.arange(n) > 0)
    steps = krylov_reference(A, b, 14)
    relres = np.array([s["normr"] for s in steps]) / np.linalg.norm(b)
    on_rows = np.array([np.linalg.norm((b - A @ s["x"])[rows]) for s in steps]) / np.linalg.norm(b[rows])
    ratio = matlab_ratios(steps)
    checked = 0
    for tol in np.geomspace(0.3, 1e-3, 30):
        full, restricted = stops(relres, tol), stops(on_rows, tol)
        if full is None or restricted is None or full == restricted or ratio[: max(full, restricted) + 1].min() <= tol:
            continue  # a rule that does not stop in the reference, a tie, or the normal-equations rule first
        res = lsqr(A, b, tol=tol, rows=rows)
        plain = lsqr(A, b, tol=tol)
        assert (res.iterations, res.flag) == (plain.iterations, plain.flag) == (full, LsqrFlag.RESIDUAL)
        assert res.relres == plain.relres and plain.restricted is None
        np.testing.assert_array_equal(res.x, plain.x)
        assert (res.restricted.iterations, res.restricted.flag) == (restricted, LsqrFlag.RESIDUAL)
        assert res.restricted.relres == pytest.approx(on_rows[restricted], rel=1e-8)
        np.testing.assert_allclose(res.restricted.x, steps[restricted]["x"], rtol=1e-8, atol=1e-10)
        assert (restricted < full) == dominant
        checked += 1
    assert checked >= 3


def test_rows_rule_on_targets_below_a_dominant_penalty():
    """One target of 1e6 among small ones, as in the storage sweeps: LSQR's own rule stops while the
    small targets' relative residual is still far above tol; the rule on their rows goes on until it is
    within tol, measured on the returned iterate."""
    rng = np.random.default_rng(21)
    m, n = 120, 200
    A = rng.standard_normal((m, n))
    b = rng.uniform(0, 50, m)
    b[7] = 1e6
    feasible = b < 1e6
    res = lsqr(A, b, tol=1e-6, rows=feasible)

    def on_rows(x):
        return np.linalg.norm((b - A @ x)[feasible]) / np.linalg.norm(b[feasible])

    assert res.flag == LsqrFlag.RESIDUAL and res.relres <= 1e-6
    assert on_rows(res.x) > 100 * 1e-6
    assert res.restricted.flag == LsqrFlag.RESIDUAL and res.restricted.iterations > res.iterations
    assert on_rows(res.restricted.x) <= 1e-6
    assert res.restricted.relres == pytest.approx(on_rows(res.restricted.x), rel=1e-6)


def test_rows_rule_shares_the_normal_equations_stagnation_and_maxit_rules():
    A, b = inconsistent_system(22)
    rows = np.arange(40) < 20
    plain = lsqr(A, b, tol=1e-6)
    res = lsqr(A, b, tol=1e-6, rows=rows)
    assert plain.flag == res.restricted.flag == LsqrFlag.NORMAL_EQUATIONS  # a least-squares solution is reached
    assert res.restricted.iterations == res.iterations == plain.iterations
    capped = lsqr(A, b, tol=1e-6, maxit=3, rows=rows)
    assert (capped.flag, capped.restricted.flag, capped.restricted.iterations) == (LsqrFlag.MAXIT, LsqrFlag.MAXIT, 3)
    rng = np.random.default_rng(9)
    A = rng.standard_normal((30, 10))
    res = lsqr(A, A @ rng.standard_normal(10), tol=0, maxit=10_000, rows=np.arange(30) < 5)
    assert res.flag == res.restricted.flag == LsqrFlag.STAGNATION


def test_rows_rule_before_any_iteration():
    zero = lsqr(np.ones((4, 3)), np.zeros(4), rows=np.array([True, False, True, False]))
    assert (zero.restricted.iterations, zero.restricted.relres, zero.restricted.flag) == (0, 0.0, LsqrFlag.RESIDUAL)
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    orthogonal = lsqr(A, np.array([0.0, 0.0, 2.0]), rows=np.array([False, True, True]))
    assert (orthogonal.restricted.relres, orthogonal.restricted.flag) == (1.0, LsqrFlag.NORMAL_EQUATIONS)


@pytest.mark.parametrize("rows", [np.ones(3, dtype=bool), np.array([0, 4]), np.array([[0, 1]]), np.array([0.5])])
def test_bad_rows_are_an_input_error(rows):
    with pytest.raises(InputError, match="rows|mask"):
        lsqr(np.ones((4, 3)), np.ones(4), rows=rows)


@pytest.mark.parametrize("kind", ["lsqr", "direct"])
@pytest.mark.parametrize("shape", [(40, 100), (100, 40)])
def test_solvers_report_the_fit_of_the_rows(kind, shape):
    """Full row rank (the rows' values stored, LSQR going on past its own rule) and tall (a
    least-squares residual on the rows, the same for both solvers)."""
    rng = np.random.default_rng(23)
    Phi = rng.standard_normal(shape)
    beta = rng.uniform(0, 10, shape[0])
    beta[3] = 1e6
    rows = beta < 1e6
    solver = make_solver(kind, Phi)
    fit, plain = solver.solve(beta, rows), solver.solve(beta)
    np.testing.assert_array_equal(fit.x, plain.x)
    assert (plain.rows_relres, plain.rows_iterations) == (None, None)
    if shape[0] < shape[1]:
        assert fit.rows_relres <= 1e-6
    else:
        x = np.linalg.lstsq(Phi, beta, rcond=None)[0]
        least = np.linalg.norm((beta - Phi @ x)[rows]) / np.linalg.norm(beta[rows])
        assert least > 0.1 and fit.rows_relres == pytest.approx(least, rel=1e-6)
    if kind == "lsqr":
        assert fit.rows_iterations > fit.iterations or shape[0] > shape[1]
    else:
        assert fit.rows_iterations is None
    with pytest.raises(InputError, match="mask"):
        solver.solve(beta, rows[:-1])


@pytest.mark.parametrize("steps", [1, 5, 15])
def test_acond_is_scipys_running_condition_estimate(steps):
    """After the same steps on a well-conditioned matrix, acond is SciPy's, and it stays below the
    Frobenius-norm condition number |A|_F |A^+|_F that it estimates."""
    rng = np.random.default_rng(15)
    A = rng.standard_normal((60, 40)) @ np.diag(np.linspace(1, 5, 40))
    b = rng.standard_normal(60)
    ours = lsqr(A, b, tol=0, maxit=steps)
    theirs = scipy_lsqr(A, b, atol=0, btol=0, conlim=0, iter_lim=steps)
    assert ours.iterations == theirs[2] == steps
    assert ours.acond == pytest.approx(theirs[6], rel=1e-12)
    assert ours.acond <= np.linalg.norm(A) * np.linalg.norm(np.linalg.pinv(A))
    with_rows = lsqr(A, b, tol=0, maxit=steps, rows=np.arange(10))
    assert with_rows.acond == ours.acond and with_rows.restricted.acond == ours.acond


def _resident(path: Path) -> int:
    """Bytes of the file ``path`` resident in this process's mappings of it (``/proc/self/smaps``)."""
    total, mine = 0, False
    for line in Path("/proc/self/smaps").read_text().splitlines():
        fields = line.split()
        if not fields[0].endswith(":"):  # a mapping's first line: address range, ..., path
            mine = fields[-1] == str(path)
        elif mine and fields[0] == "Rss:":
            total += int(fields[1]) * 1024
    return total


def test_the_direct_solvers_estimate_counts_the_copies_of_a_block_it_reads():
    """At 243 x 1444 the Gram product reads all columns as one block: a float32 matrix converts it to
    float64 (8 bytes an entry) and one read by rows also makes it in float32 first (4 more); with
    those copies the Gram phase is the peak, above the factorisation's, so the two estimates differ
    by exactly the float32 block, and both exceed a float64 matrix read in place."""
    p, q = 243, 1444
    in_place, converted, read = (
        least_squares.solver_bytes(p, q, "direct", itemsize, by_rows)
        for itemsize, by_rows in ((8, False), (4, False), (4, True))
    )
    assert read - converted == 4 * p * q and converted > in_place
    assert least_squares.solver_bytes(q, p, "direct", 4, True) == read  # the Gram matrix of the smaller side


SHM = Path("/dev/shm")
"""A tmpfs: its files' pages are mapped one at a time (a disk file system may map a large folio's together)."""


@pytest.mark.skipif(not (Path("/proc/self/smaps").exists() and SHM.is_dir()), reason="needs Linux's smaps and /dev/shm")
def test_a_gram_matrix_and_its_factor_in_fresh_files_are_resident_only_where_triangle_bytes_counts(monkeypatch):
    """A Gram matrix and its factor written into fresh file mappings, as the cache's entries are, are
    resident in at most ``triangle_bytes`` each, about half the matrix, and the 1-norm that the
    condition estimate takes reads no other page: read by bands of rows, it made the whole Gram
    matrix resident. Tiles of order 256 on order 4096, so that a column spans 8 pages."""
    monkeypatch.setattr(tiled, "TILE", 256)
    p = 4096
    A = np.random.default_rng(16).standard_normal((p, 300))
    with tempfile.TemporaryDirectory(dir=SHM) as folder:
        paths = [Path(folder) / name for name in ("S.npy", "U.npy")]
        S, U = (
            np.lib.format.open_memmap(path, mode="w+", dtype=np.float64, shape=(p, p), fortran_order=True)
            for path in paths
        )
        tiled.gram(A, out=S)
        S[np.diag_indices(p)] += 300.0  # positive definite
        written = _resident(paths[0])
        assert tiled.cholesky(S, out=U)[1] == 0
        norm = tiled.symmetric_norm1(S)
        assert _resident(paths[0]) == written
        assert 4 * p * p < written <= tiled.triangle_bytes(p) < 0.8 * 8 * p * p
        assert _resident(paths[1]) <= tiled.triangle_bytes(p)
    whole = np.triu(S) + np.triu(S, 1).T  # reads every page
    assert norm == pytest.approx(np.abs(whole).sum(axis=0).max(), rel=1e-12)


@pytest.mark.skipif(not Path("/proc/self/smaps").exists(), reason="needs Linux's smaps")
def test_the_cached_gram_matrix_and_factor_are_resident_only_where_triangle_bytes_counts_on_disk_too(
    tmp_path, monkeypatch
):
    """The direct solver's cache entries, in files in the test's folder (on a disk file system
    here, not tmpfs), are resident in at most ``triangle_bytes`` each while they are built and
    after a solve has read them. Without ``pages_where_touched`` the kernel's read-ahead and larger
    page-cache folios made most of the other triangle resident too. Order 4096, tiles of 256, so
    that a column spans 8 pages."""
    monkeypatch.setattr(tiled, "TILE", 256)
    monkeypatch.setattr(least_squares, "CACHED_GRAM_MACS", 1.0)
    p = 4096
    rng = np.random.default_rng(16)
    Phi = rng.standard_normal((p, p + 64))  # a well-conditioned Gram matrix: its factor is kept
    resident = {}

    def recorded(name, original):
        def wrapped(*args, out, **kwargs):
            result = original(*args, out=out, **kwargs)
            resident[name] = _resident(Path(out.filename))
            return result

        return wrapped

    monkeypatch.setattr(least_squares, "gram", recorded("gram", tiled.gram))
    monkeypatch.setattr(least_squares, "cholesky", recorded("cholesky", tiled.cholesky))
    solver = DirectSolver(Phi, cache=Cache(tmp_path))
    solver.solve(rng.standard_normal(p))
    entries = sorted(tmp_path.glob("*.npy"))
    assert len(entries) == 2 and set(resident) == {"gram", "cholesky"}
    resident.update({entry.name: _resident(entry) for entry in entries})
    assert all(0 < size <= tiled.triangle_bytes(p) for size in resident.values()), resident


@pytest.mark.parametrize("shape,dtype", [((30, 80), np.float32), ((80, 30), np.float64), ((30, 80), np.float64)])
def test_a_large_gram_matrix_and_its_factor_are_cached_under_their_design_matrix(tmp_path, monkeypatch, shape, dtype):
    """Above CACHED_GRAM_MACS the direct solver stores its Gram matrix and Cholesky factor: a
    second solver of an equal matrix (another array) reads both and solves to the same bytes; a
    matrix one entry apart does not. Tiles of order 7, so the stored triangles are not whole."""
    monkeypatch.setattr(tiled, "TILE", 7)
    rng = np.random.default_rng(5)
    Phi = rng.standard_normal(shape).astype(dtype)
    beta = rng.standard_normal(shape[0])
    cache = Cache(tmp_path)
    plain = DirectSolver(Phi).solve(beta)
    assert not any(tmp_path.iterdir())  # nothing stored below the threshold
    monkeypatch.setattr(least_squares, "CACHED_GRAM_MACS", 1000.0)
    first = DirectSolver(Phi, cache=cache).solve(beta)
    entries = list(tmp_path.glob("*.npy"))
    assert len(entries) == 2
    assert sum(e.stat().st_size for e in entries) <= least_squares.cached_gram_bytes(*shape)
    assert all(e.stat().st_size >= 8 * min(shape) ** 2 for e in entries)
    computed = []
    monkeypatch.setattr(least_squares, "gram", lambda A, out=None: computed.append("gram") or tiled.gram(A, out))
    monkeypatch.setattr(
        least_squares, "cholesky", lambda S, out=None: computed.append("cholesky") or tiled.cholesky(S, out)
    )
    again = DirectSolver(Phi.copy(), cache=cache).solve(beta)
    assert computed == []
    for fit in (first, again):
        assert fit.x.tobytes() == plain.x.tobytes() and fit.predictions.tobytes() == plain.predictions.tobytes()
    other = Phi.copy()
    other[3, 4] += 1
    DirectSolver(other, cache=cache)
    assert computed == ["gram", "cholesky"] and len(list(tmp_path.glob("*.npy"))) == 4


def test_a_factor_refused_for_its_condition_is_not_cached(tmp_path, monkeypatch):
    """A rank-deficient Gram matrix is stored, its failed factor not: the next solver factorises
    again (and falls back to the eigendecomposition) with the same solution."""
    monkeypatch.setattr(least_squares, "CACHED_GRAM_MACS", 1000.0)
    rng = np.random.default_rng(6)
    Phi = rng.standard_normal((30, 8)) @ rng.standard_normal((8, 80))
    beta = rng.standard_normal(30)
    first = DirectSolver(Phi, cache=Cache(tmp_path))
    assert first._cholesky is None and first.rank == 8
    assert len(list(tmp_path.glob("*.npy"))) == 1 and not list(tmp_path.glob("*.tmp"))
    again = DirectSolver(Phi, cache=Cache(tmp_path))
    assert again.solve(beta).x.tobytes() == first.solve(beta).x.tobytes()


def lockstep_problems(seed: int = 0):
    """Three problems on two matrices, one on a subset of the rows of the first."""
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((60, 40)), rng.standard_normal((50, 40))
    index = np.sort(rng.choice(60, 45, replace=False))
    b = [rng.standard_normal(60), rng.standard_normal(45), rng.standard_normal(50)]
    rows = [b[0] < 1.0, None, b[2] > -1.0]
    return [(A, None, b[0], rows[0]), (A, index, b[1], rows[1]), (B, None, b[2], rows[2])]


def alone(A, index, b, rows, **options):
    return lsqr(A if index is None else A[index], b, rows=rows, **options)


def test_lsqr_steps_driven_one_product_at_a_time_are_lsqr_exactly():
    problems = lockstep_problems()
    steps = [lsqr_steps((len(b), A.shape[1]), A.dtype, b, tol=1e-10, rows=rows) for A, index, b, rows in [
        (A if index is None else A[index], None, b, rows) for A, index, b, rows in problems]]  # fmt: skip
    matrices = [A if index is None else A[index] for A, index, _, _ in problems]

    def products(kind, running, vectors):
        return [matrices[j] @ v if kind == PRODUCT else matrices[j].T @ v for j, v in zip(running, vectors)]

    for got, (A, index, b, rows) in zip(drive(steps, products), problems):
        want = alone(A, index, b, rows, tol=1e-10)
        assert got.iterations == want.iterations > 5 and got.relres == want.relres and got.acond == want.acond
        assert np.array_equal(got.x, want.x)
        if rows is not None:
            assert got.restricted.iterations == want.restricted.iterations
            assert np.array_equal(got.restricted.x, want.restricted.x)


def test_lsqr_many_agrees_with_each_problem_alone_and_is_exact_for_one():
    problems = lockstep_problems(1)
    for got, problem in zip(lsqr_many(problems, tol=1e-10), problems):
        want = alone(*problem, tol=1e-10)
        assert abs(got.iterations - want.iterations) <= 1 and got.iterations > 5
        np.testing.assert_allclose(got.x, want.x, rtol=1e-8, atol=1e-10)
        if problem[3] is not None:
            assert got.restricted.relres == pytest.approx(want.restricted.relres, rel=1e-6, abs=1e-12)
    (one,) = lsqr_many(problems[2:], tol=1e-10)  # alone, a problem takes its matrix's own products
    want = alone(*problems[2], tol=1e-10)
    assert one.iterations == want.iterations and np.array_equal(one.x, want.x)


def test_lsqr_many_checks_every_problem_before_any_product():
    A, index, b, rows = lockstep_problems()[0]
    with pytest.raises(InputError, match="shape \\(60,\\)"):
        lsqr_many([(A, index, b, rows), (A, None, b[:10], None)])


def test_lsqr_many_takes_an_operator_with_only_matvec_and_rmatvec_as_lsqr_does():
    (A, index, b, rows), *_ = lockstep_problems(2)
    bare = SimpleNamespace(shape=A.shape, dtype=A.dtype, matvec=A.dot, rmatvec=A.T.dot)  # no matmat
    together = lsqr_many([(bare, None, b, rows), (bare, None, 2 * b, None)], tol=1e-10)
    for got, want in zip(together, (lsqr(A, b, tol=1e-10, rows=rows), lsqr(A, 2 * b, tol=1e-10))):
        assert abs(got.iterations - want.iterations) <= 1 and got.iterations > 5
        np.testing.assert_allclose(got.x, want.x, rtol=1e-8, atol=1e-10)
    (one,) = lsqr_many([(bare, None, b, rows)], tol=1e-10)
    assert one.iterations == lsqr(bare, b, tol=1e-10, rows=rows).iterations
    assert np.array_equal(one.x, lsqr(A, b, tol=1e-10, rows=rows).x)
