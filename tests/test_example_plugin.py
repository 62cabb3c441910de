"""The example plug-in of ``examples/plugin``: what its entry point names follows the protocol.

Its source folder is put on ``sys.path`` (CI also installs it and scores it with ``scorecard``).
"""

import tomllib
from pathlib import Path

import numpy as np
import pytest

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
    assert code.scale == 1 and is_linear(code)
    assert code.get_params() == get_representation("pca-complete").get_params()  # the package's PCA code


def test_its_aligned_form_codes_each_state_patch(target):
    aligned = design_matrix("builtin:camera", target, 75, extraction="aligned", cache=None)
    assert aligned.shape == (75, 361) and np.linalg.matrix_rank(aligned) == 75
