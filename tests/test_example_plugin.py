"""The example plug-in of ``examples/plugin``: what its entry point names follows the protocol.

Its source folder is put on ``sys.path`` (CI also installs it and scores it with ``scorecard``).
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from natural_control.images import load_source
from natural_control.representations import check_representation, design_matrix, get_representation, is_linear

PLUGIN = Path(__file__).resolve().parents[1] / "examples" / "plugin"


@pytest.fixture
def target(monkeypatch):
    """The ``module:attribute`` the plug-in's entry point ``pca`` names, importable."""
    monkeypatch.syspath_prepend(str(PLUGIN / "src"))
    project = tomllib.loads((PLUGIN / "pyproject.toml").read_text())
    return project["project"]["entry-points"]["natural_control.representations"]["pca"]


def test_the_entry_point_names_a_code_that_passes_the_probe(target):
    check_representation(target)
    code = get_representation(target)
    assert code.scale == 1 and is_linear(code) and code.get_params() == {"code_size": 12}


def test_the_code_is_each_code_patch_in_the_components_of_the_images_own_patches(target):
    (image,) = load_source("builtin:camera").images
    gray = image.pixels[: image.usable_side, : image.usable_side]
    codes = get_representation(target).transform_image(gray)
    assert codes.shape == gray.shape
    np.testing.assert_array_equal(codes, get_representation(target).transform_image(gray))  # deterministic
    g = gray.shape[0] // 12
    tiles = gray.reshape(g, 12, g, 12).transpose(0, 2, 1, 3).reshape(-1, 144)
    coefficients = codes.reshape(g, 12, g, 12).transpose(0, 2, 1, 3).reshape(-1, 144)
    centred = tiles - tiles.mean(axis=0)
    basis, *_ = np.linalg.lstsq(coefficients, centred, rcond=None)
    np.testing.assert_allclose(coefficients @ basis, centred, atol=1e-9)  # complete: the patches come back
    np.testing.assert_allclose(basis @ basis.T, np.eye(144), atol=1e-8)  # on orthonormal components
    variances = coefficients.var(axis=0)
    assert np.all(np.diff(variances) <= 1e-12)  # in order of decreasing variance


def test_its_aligned_form_codes_each_state_patch(target):
    aligned = design_matrix("builtin:camera", target, 75, extraction="aligned", cache=None)
    assert aligned.shape == (75, 361) and np.linalg.matrix_rank(aligned) == 75
