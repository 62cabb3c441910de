"""Batch OMP (``omp_gram``, behind ``omp-xK``) against scikit-learn's per-signal ``orthogonal_mp_gram``,
and the lasso codes of ``lasso-xK`` against the lasso's optimality conditions and scikit-learn's LARS."""

import math
import warnings

import numpy as np
import pytest
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import lars_path_gram, orthogonal_mp_gram
from threadpoolctl import threadpool_limits

from natural_control.images import dead_leaves, load_source
from natural_control.infra.limits import blas_threads_now
from natural_control.representations import LassoCode, OMPCode
from natural_control.representations.base import code_patches
from natural_control.representations.sparse_coding import omp_gram

CAMERA = load_source("builtin:camera")
TOLERANCE = 1e-10


def scikit_learn(gram, cov, nonzeros):
    """scikit-learn's codes, one signal at a time (rows of ``cov``)."""
    with warnings.catch_warnings():  # it warns where a signal stops before ``nonzeros`` atoms
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.array([orthogonal_mp_gram(gram, c, n_nonzero_coefs=nonzeros) for c in cov]).reshape(cov.shape)


def assert_same_codes(ours, theirs):
    """The same atoms, and coefficients within ``TOLERANCE`` of each code's largest."""
    np.testing.assert_array_equal(ours != 0, theirs != 0)
    scale = np.maximum(np.abs(theirs).max(axis=1, keepdims=True), np.finfo(float).tiny)
    assert (np.abs(ours - theirs) / scale).max() <= TOLERANCE


def camera_patches(side, count):
    pixels = CAMERA.images[0].pixels
    patches = code_patches(pixels[: pixels.shape[0] // side * side, : pixels.shape[0] // side * side], side)
    return patches[np.linspace(0, len(patches) - 1, count).astype(int)]


@pytest.mark.parametrize("nonzeros", [1, 36, 144])
def test_omp_codes_of_camera_patches_are_scikit_learns(nonzeros):
    rep = OMPCode(4, nonzeros=nonzeros)
    patches = camera_patches(12, 300 if nonzeros == 36 else 60)
    d = rep.dictionary(12)
    assert_same_codes(rep.encode(patches), scikit_learn(rep.grams_[12], patches @ d.T, nonzeros))


def test_aligned_omp_codes_are_scikit_learns():
    rep = OMPCode(4)
    patches = camera_patches(19, 20)
    d = rep.dictionary(19)
    assert_same_codes(rep.encode(patches), scikit_learn(rep.grams_[19], patches @ d.T, rep.nonzeros_for(19)))


def test_omp_edge_cases_are_scikit_learns():
    """A zero patch, an atom, a few atoms (the residual reaches zero early), a flat patch, a patch
    too faint to code (correlations squared below the float64 epsilon), and as many atoms allowed
    as the dictionary has."""
    rep = OMPCode(4)
    d = rep.dictionary(12)
    gram = rep.grams_[12]
    patches = np.stack(
        [
            np.zeros(144),
            3.0 * d[17],
            d[5] - 0.5 * d[300] + 0.25 * d[301],
            np.full(144, 0.5),
            camera_patches(12, 1)[0],
            1e-9 * camera_patches(12, 1)[0],
        ]
    )
    for nonzeros in (1, 2, 36, 576):
        ours, theirs = omp_gram(gram, patches @ d.T, nonzeros), scikit_learn(gram, patches @ d.T, nonzeros)
        assert_same_codes(ours, theirs)
        assert not ours[0].any() and not ours[5].any()
        assert (ours[1] != 0).sum() == 1 and ours[1, 17] == pytest.approx(3.0)
    assert (omp_gram(gram, patches[2:3] @ d.T, 36) != 0).sum() == 3  # stops once the residual is zero


def test_equal_correlations_choose_the_atom_scikit_learn_chooses():
    """scikit-learn swaps each chosen atom into the leading slots, so among equal correlations it
    takes the first in that swapped order, not the first by index: with atoms e0, e0 and e1 and
    the signal e0 + 2 e1, it chooses e1 (atom 2), then atom 1 (in atom 0's old slot), not atom 0."""
    atoms = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    cov = np.array([[1.0, 2.0]]) @ atoms.T
    ours, theirs = omp_gram(atoms @ atoms.T, cov, 2), scikit_learn(atoms @ atoms.T, cov, 2)
    np.testing.assert_array_equal(theirs, [[0.0, 1.0, 2.0]])
    np.testing.assert_array_equal(ours, theirs)


@pytest.mark.parametrize("seed", range(4))
def test_equal_correlations_of_repeated_atoms_are_broken_as_scikit_learn_does(seed):
    """Atoms that repeat (or negate) axis vectors tie exactly at every step; the codes still agree."""
    rng = np.random.default_rng(seed)
    axes = np.eye(6)[rng.integers(0, 6, 24)] * rng.choice([-1.0, 1.0], (24, 1))
    signals = rng.integers(-3, 4, (40, 6)).astype(float)
    gram, cov = axes @ axes.T, signals @ axes.T
    for nonzeros in (1, 3, 6, 24):
        np.testing.assert_array_equal(omp_gram(gram, cov, nonzeros), scikit_learn(gram, cov, nonzeros))


def test_omp_gram_writes_into_out_and_refuses_bad_shapes():
    rep = OMPCode(4)
    d = rep.dictionary(12)
    cov = camera_patches(12, 5) @ d.T
    out = np.full((5, 576), np.nan)
    assert omp_gram(rep.grams_[12], cov, 36, out=out) is out
    assert_same_codes(out, scikit_learn(rep.grams_[12], cov, 36))
    with pytest.raises(ValueError, match="nonzeros"):
        omp_gram(rep.grams_[12], cov, 577)
    with pytest.raises(ValueError, match="Gram"):
        omp_gram(rep.grams_[12][:10, :10], cov, 3)


def test_a_dependent_atom_stops_the_code_as_in_scikit_learn():
    """Three atoms in a plane and signals so large that rounding leaves residual correlations
    above the threshold once two atoms span the plane: the third depends on them, and the code
    stops at two atoms there, as scikit-learn's does."""
    rng = np.random.default_rng(0)
    atoms = rng.standard_normal((3, 2))
    atoms /= np.linalg.norm(atoms, axis=1, keepdims=True)
    cov = (rng.standard_normal((200, 2)) * 1e12) @ atoms.T
    ours, theirs = omp_gram(atoms @ atoms.T, cov, 3), scikit_learn(atoms @ atoms.T, cov, 3)
    assert_same_codes(ours, theirs)
    assert ((ours != 0).sum(axis=1) == 2).all()


def lasso_scikit_learn(gram, cov, alpha, n_samples=144):
    """scikit-learn's lasso codes by LARS, one signal at a time (as ``sparse_encode`` runs it)."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", ConvergenceWarning)
        return np.array(
            [
                lars_path_gram(
                    Xy=c,
                    Gram=gram,
                    n_samples=n_samples,
                    alpha_min=alpha,
                    method="lasso",
                    max_iter=2000,
                    return_path=False,
                )[2]
                for c in cov
            ]
        ).reshape(cov.shape)


def lasso_objective(patches, atoms, codes, alpha):
    return 0.5 * ((patches - codes @ atoms) ** 2).sum(axis=1) + alpha * np.abs(codes).sum(axis=1)


def optimality_gap(patches, atoms, codes, alpha):
    """Per code, the largest violation of the lasso's optimality conditions: each atom's correlation
    with the residual is ``alpha sign(a)`` where its coefficient ``a`` is nonzero and at most ``alpha``
    in magnitude where it is zero."""
    correlations = (patches - codes @ atoms) @ atoms.T
    used = codes != 0
    return np.where(used, np.abs(correlations - alpha * np.sign(codes)), np.abs(correlations) - alpha).max(axis=1)


def dead_leaves_patches(side, count):
    return code_patches(dead_leaves((math.isqrt(count) + 1) * side, 0), side)[:count]


@pytest.mark.parametrize("side, alpha", [(12, 0.02), (12, 0.005), (19, 0.02)])
def test_lasso_codes_are_the_lasso_minimisers(side, alpha):
    """Camera and dead-leaves patches, mosaic (12 x 12) and aligned (19 x 19), at the default penalty and a smaller one."""
    rep = LassoCode(4, alpha=alpha)
    patches = np.concatenate([camera_patches(side, 40), dead_leaves_patches(side, 40)])
    codes = rep.encode(patches)
    assert optimality_gap(patches, rep.dictionary(side), codes, alpha).max() <= 1e-9 * alpha
    assert np.median((codes != 0).sum(axis=1)) > 20  # a path of many steps


def test_lasso_codes_are_never_worse_than_scikit_learns_and_better_where_it_stops_early():
    rep = LassoCode(4)
    patches = dead_leaves_patches(12, 300)
    d, gram = rep.dictionary(12), rep.grams_[12]
    ours, theirs = rep.encode(patches), lasso_scikit_learn(gram, patches @ d.T, rep.alpha / 144)
    gain = lasso_objective(patches, d, theirs, rep.alpha) - lasso_objective(patches, d, ours, rep.alpha)
    assert gain.min() >= -1e-12
    stopped_early = optimality_gap(patches, d, theirs, rep.alpha) > 1e-6 * rep.alpha
    assert stopped_early.sum() >= 3 and gain[stopped_early].max() > 1e-9


def test_lasso_edge_cases():
    """A zero patch codes to zero; an atom scaled by 3 to that atom alone, shrunk by ``alpha``
    (every other unit-norm atom's correlation with the residual ``alpha d_k`` is below ``alpha``);
    a penalty above every correlation gives empty codes."""
    rep = LassoCode(4, alpha=0.1)
    d = rep.dictionary(12)
    patches = np.stack([np.zeros(144), 3.0 * d[17], camera_patches(12, 3)[1]])
    codes = rep.encode(patches)
    assert not codes[0].any()
    expected = np.zeros(len(d))
    expected[17] = 3.0 - rep.alpha
    np.testing.assert_allclose(codes[1], expected, rtol=0, atol=1e-12)
    rep.alpha = float(np.abs(patches @ d.T).max()) * 1.01
    assert not rep.encode(patches).any()


def test_lasso_codes_do_not_depend_on_the_threads():
    rep = LassoCode(4)
    patches = dead_leaves_patches(12, 200)
    with threadpool_limits(1, user_api="blas"):
        one = rep.encode(patches)
    with threadpool_limits(2, user_api="blas"):
        assert blas_threads_now() == 2
        np.testing.assert_array_equal(rep.encode(patches), one)


def test_omp_of_signals_beyond_float32_is_scikit_learns():
    """Correlations too large for float32 are chosen among in float64."""
    rep = OMPCode(4)
    d = rep.dictionary(12)
    cov = (camera_patches(12, 20) * 1e40) @ d.T
    assert_same_codes(omp_gram(rep.grams_[12], cov, 36), scikit_learn(rep.grams_[12], cov, 36))
