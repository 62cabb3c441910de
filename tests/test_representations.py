"""Representations (SPEC section 3) and the design matrix (SPEC section 2)."""

import json
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.sparse.linalg import lsqr
from scipy.stats import norm
from threadpoolctl import threadpool_limits

from natural_control.images import GrayImage, ImageSource, load_source
from natural_control.infra.cache import Cache
from natural_control.infra.errors import InputError
from natural_control.model.task import n_states_for_radius
from natural_control.representations import (
    REPRESENTATIONS,
    SparseCode,
    Whitened,
    design,
    design_matrix,
    design_needs,
    get_representation,
    needs,
    representation_with,
)
from natural_control.representations.gabor import gabor_functions, sample_gabor_parameters
from natural_control.representations.raw import imresize_bicubic

CAMERA = load_source("builtin:camera")


def _tiles(image, side):
    """Non-overlapping side x side tiles as rows, by plain loops (independent of the code)."""
    g = image.shape[0] // side
    return np.array(
        [image[i * side : (i + 1) * side, j * side : (j + 1) * side].ravel() for i in range(g) for j in range(g)]
    )


def test_registry_names_and_unknown_name():
    assert REPRESENTATIONS[:6] == ("raw", "raw-x4", "whitened", "sparse-x4", "sparse-x16", "sparse-x64")
    assert [get_representation(n).scale for n in REPRESENTATIONS[:6]] == [1, 2, 1, 2, 4, 8]
    assert {n.rsplit("-x", 1)[0] for n in REPRESENTATIONS[6:-3]} == {"omp", "lasso", "random-linear", "random-relu"}
    assert REPRESENTATIONS[-3:] == ("pca-complete", "ica-complete", "dictionary-omp-x4")
    with pytest.raises(InputError, match="unknown representation 'sparse-x8'"):
        design_matrix(CAMERA, "sparse-x8", 10, cache=None)
    with pytest.raises(InputError, match="unknown extraction"):
        design_matrix(CAMERA, "raw", 10, extraction="tiled", cache=None)
    with pytest.raises(InputError, match="perfect square"):
        _ = SparseCode(overcompleteness=8).scale


def test_whitened_code_patches_have_identity_covariance():
    image = CAMERA.images[0].pixels[:504, :504]
    codes = _tiles(Whitened().transform_image(image), 12)
    assert codes.shape == (42 * 42, 144)
    np.testing.assert_allclose(np.cov(codes, rowvar=False), np.eye(144), atol=1e-8)
    np.testing.assert_allclose(codes.mean(axis=0), 0, atol=1e-10)


def _zca_by_hand(rows, of=None):
    """SPEC's whitening written out: ``of`` (default: the rows) minus the rows' mean, times C^(-1/2)
    of the rows' covariance normalised by count - 1. C^(-1/2) comes from a Schur-based matrix
    power, not an eigh."""
    centred = rows - rows.mean(axis=0)
    cov = centred.T @ centred / (len(rows) - 1)
    return ((rows if of is None else of) - rows.mean(axis=0)) @ np.real(scipy.linalg.fractional_matrix_power(cov, -0.5))


def test_whitened_code_is_zca_not_just_any_whitening():
    """Identity covariance holds for every whitening (PCA's X U diag(w)^-1/2 too); only ZCA's
    X U diag(w)^-1/2 U^T equals the symmetric C^(-1/2) applied to the centred patches."""
    image = CAMERA.images[0].pixels[:504, :504]
    codes = _tiles(Whitened().transform_image(image), 12)
    want = _zca_by_hand(_tiles(image, 12))
    scale = np.abs(want).max()
    np.testing.assert_allclose(codes, want, rtol=0, atol=1e-9 * scale)
    # the check separates ZCA from PCA whitening on this image by far more than its tolerance
    centred = _tiles(image, 12) - _tiles(image, 12).mean(axis=0)
    w, u = np.linalg.eigh(np.cov(centred, rowvar=False))
    assert np.abs(centred @ (u / np.sqrt(w)) - want).max() > 1e3 * 1e-9 * scale


@pytest.mark.parametrize("states", [243, 675])
def test_aligned_whitened_codes_are_the_zca_of_every_cell_of_the_image(states):
    """Aligned: each state's 19 x 19 patch times the ZCA of all 26 x 26 cells of the image, so the
    code exists at 243 states, fewer than a patch has pixels, where the states' own covariance is singular."""
    cells = _tiles(CAMERA.images[0].pixels[:494, :494], 19)  # 504 usable pixels hold 26 cells of 19
    assert len(cells) == 676
    patches = CAMERA.patches(CAMERA.cells(states, 19), 19).reshape(states, -1)
    got = design_matrix(CAMERA, "whitened", states, extraction="aligned", cache=None)
    np.testing.assert_allclose(got, _zca_by_hand(cells, of=patches), rtol=0, atol=1e-9 * np.abs(got).max())


def test_aligned_whitened_code_of_an_image_with_too_few_cells_names_the_image():
    small = ImageSource("small", [GrayImage.from_array("tiny", CAMERA.images[0].pixels[:300, :300])])
    with pytest.raises(InputError, match="image 'tiny': the 225 cells of 361 pixels have a singular covariance"):
        design_matrix(small, "whitened", 27, extraction="aligned", cache=None)


def test_whitened_patches_without_a_fit_of_their_side_are_refused():
    with pytest.raises(InputError, match="call fit_cells"):
        Whitened().fit_cells(np.random.default_rng(4).random((200, 6, 6))).transform_patches(np.ones((3, 7, 7)))


def test_gabor_sampler_quantiles_match_pareto_through_gaussian_copula():
    p = sample_gabor_parameters(400_000, random_state=5)
    u = np.array([0.05, 0.25, 0.5, 0.75, 0.95])
    closed = {  # Pareto(a, b) quantile of Ncdf(load * Ninv(u))
        "sx": 0.13 * (1 - u) ** (-1 / 1.51),
        "sy": 0.068 * (1 - u) ** (-1 / 1.66),
        "lam": 0.195 * (1 - norm.cdf(1.25 * norm.ppf(u))) ** (-1 / 2.81),
    }
    for name, expected in closed.items():
        np.testing.assert_allclose(np.quantile(p[name], u), expected, rtol=0.02, err_msg=name)
    assert np.all(np.argsort(p["sx"]) == np.argsort(p["sy"]))  # one z drives both (comonotone)
    for name, (lo, hi) in {"phi": (0, 2 * np.pi), "vphi": (0, np.pi), "x0": (-0.5, 0.5), "y0": (-0.5, 0.5)}.items():
        np.testing.assert_allclose(np.quantile(p[name], u), lo + (hi - lo) * u, atol=0.01 * (hi - lo), err_msg=name)


def test_gabor_function_matches_the_formula_pixel_by_pixel():
    p = {
        "sx": np.array([0.2]),
        "sy": np.array([0.1]),
        "lam": np.array([0.3]),
        "phi": np.array([0.7]),
        "vphi": np.array([1.1]),
        "x0": np.array([0.1]),
        "y0": np.array([-0.2]),
    }
    g = gabor_functions(5, p)[:, 0].reshape(5, 5)
    grid = np.linspace(-0.5, 0.5, 5)
    for i in range(5):
        for j in range(5):
            x, y = grid[i] - 0.1, grid[j] + 0.2
            rx, ry = x * math.cos(0.7) - y * math.sin(0.7), x * math.sin(0.7) + y * math.cos(0.7)
            want = 0.2 * math.exp(-(rx**2 / 0.04 + ry**2 / 0.01) / 2) * math.cos(2 * math.pi * ry / 0.3 + 1.1)
            assert g[i, j] == pytest.approx(want, abs=1e-14)


@pytest.mark.parametrize("m, side", [(4, 12), (16, 12), (64, 12), (4, 19)])
def test_codes_reconstruct_are_minimum_norm_and_agree_with_lsqr(m, side):
    rep = SparseCode(overcompleteness=m, random_state=3)
    w = rep.dictionary(side)
    assert w.shape == (side * side, m * side * side)
    patches = _tiles(CAMERA.images[0].pixels, side)[::97][:8]
    codes = rep.encode(patches)
    np.testing.assert_allclose(codes @ w.T, patches, atol=1e-10)  # W a = p
    # minimum norm: a lies in the row space of W (a = W^T y), so no null-space part
    y, *_ = np.linalg.lstsq(w.T, codes.T, rcond=None)
    np.testing.assert_allclose(w.T @ y, codes.T, atol=1e-10)
    if side != 12:
        return  # the aligned 19 x 19 dictionary is ill-conditioned: LSQR stops short at 600 iterations
    sigma_min = np.linalg.svd(w, compute_uv=False)[-1]
    for p, a in zip(patches[:3], codes[:3]):
        x = lsqr(w, p, atol=0, btol=1e-6, iter_lim=600)[0]  # SPEC: tolerance 1e-6, 600 iterations
        # LSQR's residual is at most 1e-6 |p| and stays in the row space, so it is this close
        assert np.linalg.norm(x - a) <= 1.01e-6 * np.linalg.norm(p) / sigma_min


def test_sparse_dictionary_is_seeded():
    a = SparseCode(16, random_state=1).dictionary(12)
    np.testing.assert_array_equal(a, SparseCode(16, random_state=1).dictionary(12))
    assert not np.array_equal(a, SparseCode(16, random_state=2).dictionary(12))
    x = design_matrix(CAMERA, "sparse-x4", 50, seed=9, cache=None)
    assert x.tobytes() == design_matrix(CAMERA, "sparse-x4", 50, seed=9, cache=None).tobytes()


def test_imresize_matches_matlab_bicubic_by_hand():
    # Keys a=-0.5 at scale 2: samples at u = x/2 + 1/4; edges mirrored as MATLAB's imresize
    phase_a = np.array([-0.0234375, 0.2265625, 0.8671875, -0.0703125])  # u = n + 3/4 on n-1..n+2
    v = np.array([1.0, 2.0, 3.0, 4.0])
    ext = np.concatenate([v[1::-1], v, v[:1:-1]])  # 2 1 | 1 2 3 4 | 4 3  (symmetric padding)
    want = []
    for x in range(1, 9):
        u = x / 2 + 0.25
        n = math.floor(u)
        w = phase_a if u - n == 0.75 else phase_a[::-1]
        want.append(w @ ext[n - 1 + 1 : n + 3 + 1])
    np.testing.assert_allclose(imresize_bicubic(v[None, :], 2)[0], want, atol=1e-15)
    np.testing.assert_allclose(want, [0.90625, 1.1796875, 1.7265625, 2.25, 2.75, 3.2734375, 3.8203125, 4.09375])
    img = np.outer(np.arange(5.0), np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0]))
    np.testing.assert_allclose(
        imresize_bicubic(img, 2),
        np.outer(
            imresize_bicubic(np.arange(5.0)[None], 2)[0], imresize_bicubic(np.array([[3.0, 1, 4, 1, 5, 9]]), 2)[0]
        ),
        atol=1e-12,
    )


def test_camera_ranks():
    """SPEC facts: complete codes store at most 361; the x4 mosaic mixes neighbouring codes."""
    rank = lambda name, ext="mosaic": np.linalg.matrix_rank(
        design_matrix(CAMERA, name, 675, extraction=ext, cache=None)
    )  # noqa: E731
    assert rank("raw") == 361
    assert rank("whitened") == 361
    assert rank("sparse-x4") == 675
    assert rank("sparse-x4", "aligned") <= 361


def test_mosaic_block_is_the_spec_block():
    n, a = 40, 19  # q = 7
    x = design_matrix(CAMERA, "sparse-x16", n, cache=None)
    image = CAMERA.images[0].pixels[:504, :504]
    rep_image = SparseCode(16).transform_image(image)
    assert rep_image.shape == (4 * 504, 4 * 504)
    for k in (0, 6, 7, 39):
        row, col = divmod(k, 7)
        block = rep_image[row * 4 * a : (row + 1) * 4 * a, col * 4 * a : (col + 1) * 4 * a]
        np.testing.assert_array_equal(x[k], block.ravel())
    # each code patch's code sits in place as a 48 x 48 tile
    np.testing.assert_allclose(
        rep_image[48:96, 96:144].ravel(), SparseCode(16).encode(image[12:24, 24:36].reshape(1, -1))[0]
    )


def test_pooled_states_use_their_own_image():
    rng = np.random.default_rng(0)
    imgs = [GrayImage.from_array("a", rng.random((160, 170))), GrayImage.from_array("b", rng.random((200, 200)))]
    src = ImageSource("two", imgs)  # usable sides 156 and 192: 4 x 4 and 5 x 5 cells of 38
    x = design_matrix(src, "whitened", 16 + 7, patch=38, cache=None)
    with threadpool_limits(1):  # as design_matrix builds it: its statistics' bytes depend on the BLAS threads
        rep_b = Whitened().transform_image(imgs[1].pixels[:192, :192])
    np.testing.assert_array_equal(x[16], rep_b[:38, :38].ravel())
    np.testing.assert_array_equal(x[22], rep_b[38:76, 38:76].ravel())  # cell (1, 1) of b's 5-wide grid


def test_float32_and_user_representation():
    x64 = design_matrix(CAMERA, "whitened", 30, cache=None)
    x32 = design_matrix(CAMERA, "whitened", 30, dtype=np.float32, cache=None)
    assert x32.dtype == np.float32
    np.testing.assert_allclose(x32, x64, rtol=1e-6, atol=1e-6)

    class Negative:  # the protocol: an integer scale and transform_image(gray)
        scale = 1

        def transform_image(self, gray):
            return 1.0 - gray

    np.testing.assert_allclose(
        design_matrix(CAMERA, Negative(), 30, cache=None), 1 - design_matrix(CAMERA, "raw", 30, cache=None)
    )
    with pytest.raises(InputError, match="no aligned form"):
        design_matrix(CAMERA, Negative(), 30, extraction="aligned", cache=None)
    with pytest.raises(InputError, match="not a representation"):
        design_matrix(CAMERA, object(), 30, cache=None)


def test_design_matrix_refuses_repeated_patches():
    tile = np.random.default_rng(1).random((19, 19))
    src = ImageSource("tiled", [GrayImage.from_array("tiled", np.tile(tile, (3, 3)))])
    with pytest.raises(InputError, match="identical"):
        design_matrix(src, "raw", 4, cache=None)


def test_represent_and_images_commands(tmp_path, capsys):
    from natural_control.cli import build_parser

    parser = build_parser()
    out = tmp_path / "x.npy"
    args = parser.parse_args(
        [
            "represent",
            "--images",
            "builtin:camera",
            "--representation",
            "whitened",
            "--states",
            "30",
            "--out",
            str(out),
            "--no-cache",
            "--dtype",
            "float32",
        ]
    )
    assert args.func(args) == 0
    np.testing.assert_array_equal(np.load(out), design_matrix(CAMERA, "whitened", 30, dtype=np.float32, cache=None))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json", "x.npy"]  # no temporary file left
    assert json.loads((tmp_path / "x.json").read_text())["settings"]["representation"] == "whitened"
    args = parser.parse_args(["images", "builtin:camera", "--patch", "19", "12"])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "camera" in text and "19 x 19 patches: 676" in text and "12 x 12 patches: 1764" in text
    bad = parser.parse_args(
        ["represent", "--representation", "raw", "--states", "10", "--out", str(tmp_path / "x.txt")]
    )
    with pytest.raises(InputError, match=r"\.npy"):
        bad.func(bad)


@pytest.mark.parametrize("name", ["sparse-x4", "omp-x4", "lasso-x4", "random-linear-x4", "random-relu-x4"])
def test_a_code_with_a_bad_seed_is_stored_as_given_and_refused_when_it_draws(name):
    for seed in (-1, "1"):
        code = representation_with(name, seed)
        assert code.random_state is seed
        with pytest.raises(InputError, match=r"seed \(random_state\) must be an integer >= 0"):
            code.transform_image(np.zeros((24, 24)))


def test_negative_seed_and_unknown_dtype_are_refused_in_the_api():
    with pytest.raises(InputError, match=r"seed \(random_state\) must be an integer >= 0, got -1"):
        design_matrix("builtin:camera", "raw", 27, seed=-1, cache=None)
    with pytest.raises(InputError, match="dtype must be float32 or float64, not 'foo'"):
        design_matrix("builtin:camera", "raw", 27, dtype="foo", cache=None)


@pytest.mark.parametrize("name", ["raw", "sparse-x4", "sparse-x64", "whitened"])
def test_few_states_are_cut_from_a_square_of_the_image_with_the_same_values(name, tmp_path, monkeypatch):
    """A code that codes each code patch alone is computed on the top-left square its states
    need: the rows cut from the whole image's representation, to rounding (BLAS may sum a
    code's products in another order for another number of patches)."""
    src = load_source("dead-leaves:500")
    counts = (3, 27, 75, 147)
    cache = Cache(tmp_path)
    squares = {n: design_matrix(src, name, n, cache=cache) for n in counts}
    files = sorted(p.stat().st_size for p in tmp_path.glob("*.npy"))
    with monkeypatch.context() as patched:
        for module in (design, needs):  # both read the square: the cut and its estimate
            patched.setattr(module, "coded_square", lambda image, *args: image.usable_side)
        for n in counts:
            np.testing.assert_allclose(squares[n], design_matrix(src, name, n, cache=None), rtol=0, atol=1e-13)
    full = (get_representation(name).scale * src.images[0].usable_side) ** 2 * 8
    if name == "whitened":  # image statistics: the whole image, always
        assert len(files) == 1 and files[0] > full
    else:  # squares of 48, 192 and 384 of the 492 usable pixels
        assert len(files) == 3 and sum(files) < full


def test_a_paper_sweeps_small_x64_states_need_a_fraction_of_the_whole_representation_image(paper_image):
    rep = get_representation("sparse-x64")
    files = {}
    for radius in range(1, 9):  # the counts the dense matrix serves (auto)
        files.update(design_needs(paper_image, rep, n_states_for_radius(radius), cache=Cache()).disk)
    whole = (8 * paper_image.images[0].usable_side) ** 2 * 8
    assert sum(files.values()) < whole / 8


@pytest.mark.parametrize(
    "code, states, operator",
    [("sparse-x4", 1323, "dense"), ("sparse-x64", 243, "structured"), ("whitened", 243, "structured")],
)
def test_a_design_is_the_same_bytes_whatever_the_blas_threads_of_the_process_that_builds_it(code, states, operator):
    """A serial run builds on every thread, a pool's worker on one; the cache keeps whichever came
    first, so the bytes must not depend on it (they did: the GEMM of the codes, the QR of the x64
    dictionary and the whitening's statistics)."""
    from threadpoolctl import threadpool_limits

    from natural_control.representations import design_operator

    built = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads):
            design = design_operator("builtin", code, states, operator=operator, cache=None)
        with threadpool_limits(limits=1):
            x = np.linspace(-1.0, 1.0, design.shape[1])
            built.append((design @ x).tobytes() if operator == "structured" else design.tobytes())
    assert built[0] == built[1]
