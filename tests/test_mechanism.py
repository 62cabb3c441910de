"""Sparse codes, random features, and what stores the values (experiment `mechanism`)."""

import json

import numpy as np
import pytest
import scipy.stats

from natural_control.cli import main
from natural_control.engine.runner import resolve_settings, run_experiment
from natural_control.experiments import mechanism
from natural_control.images import load_source
from natural_control.infra.errors import InputError
from natural_control.learning.lsqr import lsqr
from natural_control.reporting.claims import check
from natural_control.representations import LassoCode, OMPCode, RandomFeatures, design_matrix, get_representation
from natural_control.representations.base import code_patches
from natural_control.representations.sparsity import MEASURES, sparsity

from .plots import assert_one_legend_outside_the_axes, assert_texts_apart

CAMERA = load_source("builtin:camera")
DEAD_LEAVES = load_source("dead-leaves:456:3")  # 24 x 24 cells of 19: 576 states
D = 19 * 19


def _rank(x):
    return mechanism.rank_profile(x, np.ones(len(x)))["rank"]


@pytest.mark.parametrize("source", [CAMERA, DEAD_LEAVES], ids=["camera", "dead-leaves"])
@pytest.mark.parametrize("name", ["sparse-x4", "random-linear-x4"])
def test_aligned_linear_codes_have_rank_at_most_the_pixels(source, name):
    """A theorem: Phi = patches @ M, so rank <= d = 361 however many features; mosaic escapes it."""
    aligned = design_matrix(source, name, 507, extraction="aligned", cache=None)
    assert aligned.shape == (507, 1444)
    assert _rank(aligned) == D
    assert _rank(design_matrix(source, name, 507, cache=None)) == 507


def test_omp_codes_have_at_most_k_nonzeros_and_fit_the_patch_on_their_atoms():
    rep = OMPCode(4, nonzeros=36)
    patches = code_patches(CAMERA.images[0].pixels[:504, :504], 12)[::7]
    codes = rep.encode(patches)
    dictionary = rep.dictionary(12)
    assert codes.shape == (len(patches), 576)
    nonzeros = (codes != 0).sum(axis=1)
    assert nonzeros.max() <= 36 and np.median(nonzeros) == 36
    recon = codes @ dictionary
    error = np.linalg.norm(patches - recon, axis=1) / np.linalg.norm(patches, axis=1)
    assert np.median(error) < 0.03 and error.max() < 0.12  # the docstring's 2.3 % median, 11 % worst
    for code, patch, fit in list(zip(codes, patches, recon))[:20]:  # least squares on the chosen atoms
        atoms = dictionary[code != 0]
        np.testing.assert_allclose(atoms @ (patch - fit), 0, atol=1e-9 * np.linalg.norm(patch))
    exact = OMPCode(4, nonzeros=144).encode(patches[:30])  # as many atoms as pixels: exact
    np.testing.assert_allclose(exact @ dictionary, patches[:30], atol=1e-8)
    aligned = design_matrix(CAMERA, OMPCode(4), 40, extraction="aligned", cache=None)
    assert (aligned != 0).sum(axis=1).max() <= OMPCode(4).nonzeros_for(19) == 90
    tiles = design_matrix(CAMERA, OMPCode(4), 40, cache=None)  # mosaic: each 24 x 24 tile is one code
    image = OMPCode(4).transform_image(CAMERA.images[0].pixels[:504, :504])
    tile_nonzeros = (image.reshape(42, 24, 42, 24) != 0).sum(axis=(1, 3))
    assert tile_nonzeros.max() <= 36 and tiles.shape == (40, 1444)


def test_lasso_codes_are_sparse_and_shrink_with_alpha():
    patches = code_patches(CAMERA.images[0].pixels[:120, :504], 12)[:60]
    few = (LassoCode(4, alpha=0.05).encode(patches) != 0).sum(axis=1)
    many = (LassoCode(4, alpha=0.01).encode(patches) != 0).sum(axis=1)
    assert np.median(few) < np.median(many) < 576


@pytest.mark.parametrize("name", ["omp-x4", "random-relu-x4", "lasso-x4"])
def test_same_seed_same_bytes(name):
    gray = CAMERA.images[0].pixels[:96, :96]
    a = get_representation(name, random_state=3).transform_image(gray)
    b = get_representation(name, random_state=3).transform_image(gray)
    c = get_representation(name, random_state=4).transform_image(gray)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


def test_random_relu_is_zero_exactly_where_the_projection_is_negative():
    gray = CAMERA.images[0].pixels[:120, :120]
    linear = RandomFeatures(16, "linear", random_state=2).transform_image(gray)
    relu = RandomFeatures(16, "relu", random_state=2).transform_image(gray)
    assert np.array_equal(relu == 0, linear <= 0) and (linear < 0).mean() > 0.3
    np.testing.assert_array_equal(relu[linear > 0], linear[linear > 0])
    patches = CAMERA.patches(CAMERA.cells(10, 19), 19)
    lin, rel = (RandomFeatures(4, a, random_state=2).transform_patches(patches) for a in ("linear", "relu"))
    np.testing.assert_array_equal(rel, np.maximum(lin, 0))


def test_sparsity_zero_fraction_near_zeros_hoyer_and_kurtosis():
    s = sparsity(np.array([[1.0, 0, 0, 0], [1.0, 1, 1, 1]]))
    assert s["zero_fraction"] == 3 / 8
    assert s["hoyer"] == pytest.approx(0.5)  # 1 for one nonzero, 0 for equal magnitudes
    assert sparsity(np.array([[1.0, 0.009, -0.01, 0.5]]))["small_fraction"] == 1 / 4  # below 1% of the row's 1
    draws = np.random.default_rng(0).standard_normal((400, 500))
    gaussian, heavy = sparsity(draws)["kurtosis"], sparsity(draws**3)["kurtosis"]
    assert gaussian == pytest.approx(scipy.stats.kurtosis(draws, axis=None), abs=1e-9) and abs(gaussian) < 0.05
    assert heavy == pytest.approx(scipy.stats.kurtosis(draws**3, axis=None), rel=1e-9) and heavy > 10


def test_represent_reports_sparsity_and_refuses_bad_parameters(tmp_path, capfd):
    out = tmp_path / "x.npy"
    assert (
        main(
            [
                "represent",
                "--images",
                "builtin:camera",
                "--representation",
                "random-relu-x4",
                "--states",
                "20",
                "--no-cache",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    manifest = json.loads((tmp_path / "x.json").read_text())
    assert manifest["sparsity"]["zero_fraction"] == pytest.approx((np.load(out) == 0).mean())
    assert 0 < manifest["sparsity"]["hoyer"] < 1
    capfd.readouterr()
    bad = [
        ["--representation", "omp-x4", "--nonzeros", "0"],
        ["--representation", "omp-x4", "--nonzeros", "577"],
        ["--representation", "lasso-x4", "--lasso-penalty", "0"],
        ["--representation", "lasso-x4", "--lasso-penalty", "-1"],
        ["--representation", "fancy-x4"],
        ["--representation", "raw", "--lasso-penalty", "1"],
    ]
    for args in bad:
        assert (
            main(
                [
                    "represent",
                    "--images",
                    "builtin:camera",
                    "--states",
                    "20",
                    "--no-cache",
                    "--out",
                    str(tmp_path / "y.npy"),
                    *args,
                ]
            )
            == 2
        ), args
        err = capfd.readouterr().err
        assert err.count("\n") == 1 and "error" in err and "unrecognized" not in err, args
    assert not (tmp_path / "y.npy").exists()
    with pytest.raises(InputError, match="nonzeros"):
        resolve_settings(mechanism.EXPERIMENT, "quick", {"nonzeros": "600"})
    with pytest.raises(InputError, match="--lasso-penalty must be a number > 0, got 0"):
        resolve_settings(mechanism.EXPERIMENT, "quick", {"lasso_penalty": "0"})


def test_mechanism_rows_claims_and_files(tmp_path):
    overrides = {"representations": "sparse-x4,random-linear-x4,random-relu-x4", "radius": "5"}
    manifest = run_experiment(mechanism.EXPERIMENT, tmp_path, "quick", overrides, progress=False)
    header = (tmp_path / "mechanism.csv").read_text().splitlines()[0]
    assert (
        header == "representation,extraction,image,states,features,rank,condition,residual_floor,iterations,stored,"
        "zero_fraction,small_fraction,hoyer,kurtosis"
    )
    claims = {c["claim"].split(" (")[0]: c for c in manifest["summary"]["claims"]}
    assert claims["aligned linear codes never exceed d = 361"]["holds"] is True
    assert claims["mosaic linear codes exceed d = 361"]["holds"] is True
    assert claims["nonlinear aligned codes"]["measured"]["random-relu-x4"]["max_rank"] == 363
    assert "sparse-x4 mosaic builtin:camera n=363" in manifest["summary"]["full_row_rank"]
    assert "sparse-x4 aligned builtin:camera n=363" not in manifest["summary"]["full_row_rank"]
    assert manifest["summary"]["rank_rule"].startswith("singular values > max(n, m)")
    assert (tmp_path / "mechanism.png").stat().st_size > 0
    findings = {c["claim"]: c for c in manifest["claims"]}  # every finding, read from these rows
    rank, sparse, mosaic, random, zeros, _, denser, near_zeros, tails, nonlinear, iterations = (
        findings[f"Ours: {c.text}"] for c in mechanism.CLAIMS
    )
    assert len(findings) == len(mechanism.CLAIMS)
    assert (rank["measured"], sparse["measured"], mosaic["measured"]) == ("361", "0", "363")
    # no count near 1444 features; no sparse-x16 or whitened
    assert random["verdict"] == zeros["verdict"] == near_zeros["verdict"] == tails["verdict"] == "not-run"
    assert nonlinear["measured"] == "363" and float(iterations["measured"]) > 1 and float(denser["measured"]) > 1
    assert all(c["verdict"] == "match" for c in (rank, sparse, mosaic, denser, nonlinear, iterations))
    assert [c["kind"] for c in (rank, sparse, mosaic)] == ["by-construction", "by-rank", "measured"]
    assert "overcomplete and sparse to increase the storage capacity" in sparse["note"]


def test_rank_uses_one_svd_per_design_matrix(monkeypatch):
    calls = []
    original = mechanism.scipy.linalg.svd
    monkeypatch.setattr(mechanism.scipy.linalg, "svd", lambda a, **k: (calls.append(a.shape), original(a, **k))[1])
    for name in ("svdvals", "qr", "lstsq"):
        monkeypatch.setattr(mechanism.scipy.linalg, name, lambda *a, **k: pytest.fail("a second factorisation"))
    monkeypatch.setattr(np.linalg, "svd", lambda *a, **k: pytest.fail("a second SVD"))
    monkeypatch.setattr(np.linalg, "matrix_rank", lambda *a, **k: pytest.fail("a second SVD"))
    profile = mechanism.rank_profile(np.vstack([np.eye(3), np.ones(3)]).T.copy(), np.arange(3.0))
    assert calls == [(3, 4)] and profile["rank"] == 3 and set(profile["ranks_at"]) == {"1e-12", "1e-10", "1e-08"}


@pytest.mark.parametrize("rows,columns,rank", [(40, 90, 12), (40, 90, 40), (60, 25, 25), (60, 25, 7)])
def test_residual_floor_is_the_least_squares_residual_within_the_rank(rows, columns, rank):
    rng = np.random.default_rng(rank)
    phi = rng.standard_normal((rows, rank)) @ rng.standard_normal((rank, columns))  # rank-deficient unless full
    g = rng.uniform(0, 50, rows)
    profile = mechanism.rank_profile(phi, g)
    x = np.linalg.lstsq(phi, g, rcond=None)[0]  # the same rank rule, by another route
    assert profile["rank"] == rank
    assert profile["residual_floor"] == pytest.approx(np.linalg.norm(g - phi @ x) / np.linalg.norm(g), abs=1e-12)
    if rank < rows:  # and LSQR, run to the end, cannot do better
        assert profile["residual_floor"] > 0.1
        assert lsqr(phi, g, tol=1e-6, maxit=5000).relres >= profile["residual_floor"] * (1 - 1e-9)


def test_unstorable_targets_skip_lsqr_and_storable_ones_run_it(monkeypatch):
    """Aligned raw codes (rank <= 361) cannot store 363 values: no LSQR, iterations empty."""
    settings = resolve_settings(mechanism.EXPERIMENT, "quick", {})
    runs = []
    original = mechanism.fitted_value_iteration
    monkeypatch.setattr(mechanism, "fitted_value_iteration", lambda *a, **k: (runs.append(1), original(*a, **k))[1])
    (row,) = mechanism.run_unit(settings, "raw", "aligned", "builtin:camera", 363)
    assert runs == [] and row["iterations"] is None and row["relres"] is None and row["stored"] is False
    assert row["rank"] == D and row["residual_floor"] > 1e-6
    (row,) = mechanism.run_unit({**settings, "maxit": 3}, "sparse-x4", "mosaic", "builtin:camera", 27)
    assert runs == [1] and row["iterations"] == 3 and row["rank"] == 27 and row["residual_floor"] < 1e-12


def row(name, extraction, states, rank, stored, linear=True, iterations=100):
    """A row of ``run_unit`` as the claims, tables and plot read it (1444 features, 361 pixels)."""
    return {
        "representation": name,
        "extraction": extraction,
        "image": "builtin:camera",
        "states": states,
        "features": 361 if name in ("raw", "whitened") else 1444,
        "rank": rank,
        "iterations": iterations if stored else None,
        "stored": stored,
        "linear": linear,
        "pixels": D,
        **dict(zip(MEASURES, SPARSITY.get(name, (0.0, 0.05, 0.3, 3.0)))),
    }


SPARSITY = {
    "whitened": (0.0, 0.04, 0.25, 8.0),
    "sparse-x4": (0.0, 0.37, 0.6, 80.0),
    "sparse-x16": (0.0, 0.52, 0.62, 170.0),
    "random-linear-x4": (0.0, 0.04, 0.23, 2.0),
    "omp-x4": (0.94, 0.96, 0.93, 420.0),
    "lasso-x4": (0.9, 0.97, 0.94, 470.0),
}
"""(zero fraction, near-zero fraction, Hoyer sparseness, kurtosis) of each code's rows, about as the quick
run measures them (mosaic, 675 states)."""


def quick_rows() -> list[dict]:
    """Rows shaped as the quick run's (builtin:camera, 363 and 675 states): aligned linear codes reach
    rank d and store neither count, mosaic overcomplete codes and aligned omp-x4 store both."""
    rows = []
    for n in (363, 675):
        rows += [row("raw", e, n, D, False) for e in ("mosaic", "aligned")]
        for name in ("sparse-x4", "random-linear-x4"):
            iterations = n * (3 if name.startswith("random") else 1)
            rows += [row(name, "mosaic", n, n, True, iterations=iterations), row(name, "aligned", n, D, False)]
        rows += [row("omp-x4", e, n, n, True, linear=False) for e in ("mosaic", "aligned")]
    return rows


def every_finding_rows() -> list[dict]:
    """``quick_rows`` with what the findings the quick run leaves out read: lasso-x4 beside omp-x4,
    sparse-x16 and whitened, and the mosaic sweep of sparse-x4 and random-linear-x4 through their 1444 features (1323 stored
    by both, 2883 by neither)."""
    rows = quick_rows() + [
        row("lasso-x4", e, n, n, True, linear=False) for e in ("mosaic", "aligned") for n in (363, 675)
    ]
    for n in (363, 675):
        rows += [row("sparse-x16", "mosaic", n, n, True), row("sparse-x16", "aligned", n, D, False)]
        rows += [row("whitened", e, n, D, False) for e in ("mosaic", "aligned")]
    for name in ("sparse-x4", "random-linear-x4"):
        rows += [row(name, "mosaic", 1323, 1323, True, iterations=1323 * (3 if name.startswith("random") else 1))]
        rows += [row(name, "mosaic", 2883, 1444, False)]
    return rows


def findings(rows, settings=None) -> dict[str, dict]:
    settings = settings or mechanism.EXPERIMENT.settings["quick"]
    checked = check(mechanism.CLAIMS, "mechanism", {"rows": rows}, settings, mechanism.EXPERIMENT.settings["paper"])
    return {c.text: r for c, r in zip(mechanism.CLAIMS, checked)}


def test_findings_match_on_rows_shaped_as_the_quick_run():
    verdicts = {text: r["verdict"] for text, r in findings(quick_rows()).items()}
    assert verdicts == {text: "not-run" if text in LEFT_OUT else "match" for text in verdicts}
    assert {text: r["verdict"] for text, r in findings(every_finding_rows()).items()} == dict.fromkeys(
        verdicts, "match"
    )


LEFT_OUT = {mechanism.CLAIMS[i].text for i in (3, 5, 7, 8)}
"""What ``quick_rows`` cannot read: the Gabor ratio (no count near 1444 features), lasso-x4's sparseness
and the sparse against the dense codes (no whitened or sparse-x16 rows)."""


def _set(rows, name, extraction, **values):
    return [{**r, **values} if (r["representation"], r["extraction"]) == (name, extraction) else r for r in rows]


def _stored_below(rows, name, states):
    """``rows`` with ``name`` storing no count from ``states`` up."""
    return [{**r, "stored": r["states"] < states} if r["representation"] == name else r for r in rows]


BREAKS = [  # (claim index, what breaks it): each finding reads differs when its rule fails in the rows
    (0, lambda rows: _set(rows, "sparse-x4", "aligned", rank=D + 2)),  # an aligned linear code above d
    (1, lambda rows: _set(rows, "sparse-x4", "aligned", stored=True, iterations=5)),  # sparsity stores aligned
    (2, lambda rows: _set(rows, "random-linear-x4", "mosaic", stored=False)),  # a mosaic linear code stores none
    (3, lambda rows: _stored_below(rows, "random-linear-x4", 1323)),  # the random code stores less
    (4, lambda rows: _set(rows, "sparse-x4", "mosaic", zero_fraction=0.2)),  # a 'sparse' code with zeros
    (5, lambda rows: _set(rows, "sparse-x4", "mosaic", hoyer=0.99)),  # sparser than omp and lasso
    (6, lambda rows: _set(rows, "random-linear-x4", "mosaic", hoyer=0.7)),  # the random code sparser
    (7, lambda rows: _set(rows, "sparse-x16", "mosaic", small_fraction=0.01)),  # fewer near zeros than dense
    (8, lambda rows: _set(rows, "random-linear-x4", "mosaic", kurtosis=100.0)),  # dense but heavier tails
    (9, lambda rows: _set(_set(rows, "omp-x4", "aligned", stored=False), "lasso-x4", "aligned", stored=False)),
    (10, lambda rows: _set(rows, "random-linear-x4", "mosaic", iterations=50)),  # random fits in fewer iterations
]


@pytest.mark.parametrize("index,breaks", BREAKS, ids=[str(i) for i, _ in BREAKS])
def test_each_finding_reads_differs_when_its_rule_breaks(index, breaks):
    claim = mechanism.CLAIMS[index]
    assert findings(every_finding_rows())[claim.text]["verdict"] == "match"
    assert findings(breaks(every_finding_rows()))[claim.text]["verdict"] == "differs"


def test_every_finding_has_a_rule_that_breaks_it():
    assert sorted(index for index, _ in BREAKS) == list(range(len(mechanism.CLAIMS)))


def test_findings_without_their_rows_are_not_run():
    mosaic_omp = [r for r in quick_rows() if (r["representation"], r["extraction"]) == ("omp-x4", "mosaic")]
    shown = findings(mosaic_omp, {**mechanism.EXPERIMENT.settings["quick"], "representations": ["omp-x4"]})
    assert {r["verdict"] for r in shown.values()} == {"not-run"}
    assert "needs --scale paper" in shown[mechanism.CLAIMS[3].text]["note"]
    assert "not in this run's sweep" in shown[mechanism.CLAIMS[0].text]["note"]


def test_plot_shows_rank_and_largest_stored_per_code_and_extraction():
    """Grouped bars, one per code and extraction, so that codes of equal rank do not hide each other."""
    rows = quick_rows()
    fig = mechanism.plot(rows, {"patch": 19, "extractions": ["mosaic", "aligned"]})
    labels = assert_one_legend_outside_the_axes(fig)
    assert "d = 361 pixels (aligned linear bound)" in labels and "mosaic extraction" in labels
    assert_texts_apart(fig)
    rank_ax, stored_ax = fig.axes
    assert [t.get_text() for t in rank_ax.get_yticklabels()] == [
        "raw",
        "sparse-x4",
        "random-linear-x4",
        "omp-x4 (nonlinear)",
    ]
    widths = lambda ax: [round(bar.get_width()) for bar in ax.patches]  # noqa: E731  (mosaic bars, then aligned)
    assert widths(rank_ax) == [361, 675, 675, 675, 361, 361, 361, 675]
    assert widths(stored_ax) == [0, 675, 675, 675, 0, 0, 0, 675]
    assert [t.get_text() for t in stored_ax.texts] == ["none"] * 4


def test_the_gabor_ratio_is_read_only_on_a_sweep_that_brackets_the_features():
    """Counts all below 1444 features are stored by any code of full row rank, and counts above
    them by none: the ratio says something only where the sweep holds 1323, the last count below."""
    from natural_control.experiments import mechanism
    from natural_control.reporting.claims import check

    [claim] = [c for c in mechanism.CLAIMS if "Gabor functions add no capacity" in c.text]
    settings = mechanism.EXPERIMENT.settings["paper"]

    def verdict(counts, random_stores=1323):
        rows = [
            {"representation": name, "extraction": "mosaic", "image": "x", "states": n, "features": 1444}
            | {"stored": n <= (random_stores if name == "random-linear-x4" else 1323), "iterations": 5}
            for name in ("sparse-x4", "random-linear-x4")
            for n in counts
        ]
        return check([claim], "mechanism", {"rows": rows}, settings, settings)[0]["verdict"]

    assert verdict([363, 675]) == "not-run"  # quick scale's counts: both store both by full row rank
    assert verdict([363, 675, 1323, 2883]) == "match"
    assert verdict([363, 675, 1323, 2883], random_stores=675) == "differs"


def test_the_sparsity_claims_read_each_codes_mosaic_rows_at_the_largest_count():
    from natural_control.experiments import mechanism
    from natural_control.reporting.claims import check

    claims = [c for c in mechanism.CLAIMS if "Hoyer" in c.text or "exactly zero" in c.text]
    settings = mechanism.EXPERIMENT.settings["paper"]
    measures = {"sparse-x4": (0.0, 0.6), "sparse-x16": (0.0, 0.62), "omp-x4": (0.94, 0.93), "lasso-x4": (0.9, 0.94)}
    measures["random-linear-x4"] = (0.0, 0.23)

    def verdicts(changed=None):
        rows = [
            {"representation": name, "extraction": extraction, "image": "x", "states": n}
            | dict(zip(("zero_fraction", "hoyer"), (changed or {}).get(name, values) if n == 675 else (0.5, 0.5)))
            for name, values in measures.items()
            for extraction in ("mosaic", "aligned")
            for n in (363, 675)
        ]
        return [r["verdict"] for r in check(claims, "mechanism", {"rows": rows}, settings, settings)]

    assert verdicts() == ["match"] * 3
    assert verdicts({"sparse-x16": (0.01, 0.62)}) == ["differs", "match", "match"]
    assert verdicts({"sparse-x4": (0.0, 0.95)}) == ["match", "differs", "match"]
    assert verdicts({"random-linear-x4": (0.0, 0.7)}) == ["match", "match", "differs"]


def test_the_ratio_images_run_only_the_ratios_codes_with_mosaic_extraction():
    settings = {**mechanism.EXPERIMENT.settings["quick"], "ratio_images": ["dead-leaves:800:1"], "radius": [5]}
    extra = [u for u in mechanism.units(settings) if u["image"] == "dead-leaves:800:1"]
    assert extra == [
        {"representation": name, "extraction": "mosaic", "image": "dead-leaves:800:1", "states": 363}
        for name in ("sparse-x4", "random-linear-x4")
    ]
    assert len(mechanism.units(settings)) == len(extra) + len(mechanism.units({**settings, "ratio_images": []}))
    assert mechanism.EXPERIMENT.settings["paper"]["ratio_images"] == ["dead-leaves:2844:1", "dead-leaves:2844:2"]


def on_another_image(rows, image="dead-leaves:800:1", **values):
    """The ratio's codes' mosaic rows again on ``image``, with ``values`` changed."""
    return [
        {**r, "image": image, **values}
        for r in rows
        if r["representation"] in mechanism.RATIO_CODES and r["extraction"] == "mosaic"
    ]


def test_the_gabor_ratio_reads_every_image_and_the_sparsity_claims_only_those_every_code_ran_on():
    rows = every_finding_rows()
    ratio, hoyer = mechanism.CLAIMS[3].text, mechanism.CLAIMS[6].text
    assert findings(rows + on_another_image(rows))[ratio]["verdict"] == "match"
    # the random code storing no more than 675 on the second image: the ratio over both images differs
    weaker = on_another_image(rows)
    weaker = [{**r, "stored": r["states"] <= 675} if r["representation"] == "random-linear-x4" else r for r in weaker]
    assert findings(rows + weaker)[ratio]["verdict"] == "differs"
    # a denser sparse-x4 on the ratio's image alone does not move the sparsity claims: other codes did not run there
    denser = on_another_image(rows, hoyer=0.01, kurtosis=0.0, small_fraction=0.0)
    assert {text: r["verdict"] for text, r in findings(rows + denser).items() if text != ratio} == {
        text: r["verdict"] for text, r in findings(rows).items() if text != ratio
    }
    assert findings(rows + denser)[hoyer]["measured"] == findings(rows)[hoyer]["measured"]
