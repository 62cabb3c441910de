"""The field's learned codes (``pca-complete``, ``ica-complete``, ``dictionary-omp-x4``) follow the
representation protocol, are seeded, listed, and run in a capacity sweep.
"""

import csv
import json

import numpy as np
import pytest

from natural_control.cli import main
from natural_control.images import load_source
from natural_control.representations import REPRESENTATIONS, get_representation, is_linear

# a 4 x 4 patch that fewer atoms code exactly stops OMP early, as it should
pytestmark = pytest.mark.filterwarnings("ignore:Orthogonal matching pursuit ended prematurely:RuntimeWarning")

LEARNED = ("pca-complete", "ica-complete", "dictionary-omp-x4")
SMALL = {"code_size": 4}  # 144 code patches of 16 pixels in a 48 x 48 image: a fit of milliseconds
SMALL_DICTIONARY = {**SMALL, "nonzeros": 4}
RANDOM = ("ica-complete", "dictionary-omp-x4")  # PCA of every patch (fewer than fit_patches) has no randomness


def small(name, **params):
    """``name`` on 4 x 4 code patches (the dictionary with 4 of its 64 atoms per patch)."""
    return get_representation(name, **(SMALL_DICTIONARY if name.startswith("dictionary") else SMALL), **params)


@pytest.fixture(scope="module")
def gray():
    """A 48 x 48 crop of builtin:camera."""
    (image,) = load_source("builtin:camera").images
    return image.pixels[200:248, 200:248].astype(np.float64)


@pytest.mark.parametrize("name", LEARNED)
def test_a_learned_code_follows_the_protocol(name, gray):
    code = small(name, random_state=1)
    image = code.transform_image(gray)
    assert image.shape == (48 * code.scale, 48 * code.scale) and np.all(np.isfinite(image))
    np.testing.assert_array_equal(image, small(name, random_state=1).transform_image(gray))  # deterministic
    assert type(code)(**code.get_params()).get_params() == code.get_params()  # get_params round-trips
    assert is_linear(code) == (name != "dictionary-omp-x4")
    cells = np.stack([gray[r : r + 6, c : c + 6] for r in range(0, 42, 6) for c in range(0, 42, 6)])
    aligned = code.fit_cells(cells).transform_patches(cells[:5])
    assert aligned.shape == (5, code.overcompleteness * 36) and np.all(np.isfinite(aligned))


@pytest.mark.parametrize("name", RANDOM)
def test_a_random_learned_code_is_another_for_another_seed(name, gray):
    assert not np.array_equal(small(name, random_state=1).transform_image(gray), small(name).transform_image(gray))


def test_pca_is_each_code_patch_in_the_components_of_the_images_own_patches():
    (image,) = load_source("builtin:camera").images
    gray = image.pixels[: image.usable_side, : image.usable_side]
    codes = get_representation("pca-complete").transform_image(gray)
    g = gray.shape[0] // 12
    tiles = gray.reshape(g, 12, g, 12).transpose(0, 2, 1, 3).reshape(-1, 144)
    coefficients = codes.reshape(g, 12, g, 12).transpose(0, 2, 1, 3).reshape(-1, 144)
    centred = tiles - tiles.mean(axis=0)
    basis, *_ = np.linalg.lstsq(coefficients, centred, rcond=None)
    np.testing.assert_allclose(coefficients @ basis, centred, atol=1e-9)  # complete: the patches come back
    np.testing.assert_allclose(basis @ basis.T, np.eye(144), atol=1e-8)  # on orthonormal components
    assert np.all(np.diff(coefficients.var(axis=0)) <= 1e-12)  # in order of decreasing variance


def test_the_dictionary_codes_are_truly_sparse(gray):
    codes = small("dictionary-omp-x4").transform_image(gray)
    per_patch = (codes.reshape(12, 8, 12, 8) != 0).sum(axis=(1, 3))
    assert per_patch.max() <= 4 and per_patch.min() >= 1  # at most nonzeros of the 64 atoms


def test_the_learned_codes_are_built_in_and_listed(capsys):
    assert set(LEARNED) <= set(REPRESENTATIONS)
    assert main(["representations", "--json"]) == 0
    rows = {row["name"]: row for row in json.loads(capsys.readouterr().out)}
    assert {name: (rows[name]["from"], rows[name]["scale"], rows[name]["linear"]) for name in LEARNED} == {
        "pca-complete": ("built-in", 1, True),
        "ica-complete": ("built-in", 1, True),
        "dictionary-omp-x4": ("built-in", 2, False),
    }


def test_a_capacity_run_with_the_learned_codes(tmp_path):
    out = tmp_path / "out"
    args = ["run", "capacity", "--representations", ",".join(LEARNED), "--radius", "1,2"]
    assert main([*args, "--images", "builtin:camera", "--out", str(out), "--no-progress"]) == 0
    with open(out / "capacity.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [row["representation"] for row in rows] == [name for name in LEARNED for _ in range(2)]
    assert all(row["stored_feasible"] == "True" for row in rows)  # 27 and 75 states, far fewer than features
