"""The design matrix read a block at a time (``DesignRows``): the same bytes as ``design_matrix``, the
same fit by the direct solver, used exactly where the direct solver fits every state, and its memory
not counted; a file-backed array's pages given back."""

import mmap

import numpy as np
import pytest

from natural_control.experiments.shared import fitted
from natural_control.infra.files import give_back_pages
from natural_control.learning import tiled
from natural_control.learning.fvi import fitted_value_iteration
from natural_control.learning.least_squares import DirectSolver
from natural_control.model.task import TrackingTask
from natural_control.representations import design_matrix, design_rows


@pytest.mark.parametrize("name,states", [("sparse-x4", 243), ("raw", 363), ("sparse-x4", 1587)])  # 1587: 4 images
def test_every_read_is_the_design_matrixs_bytes(name, states):
    dense = design_matrix("builtin", name, states, dtype=np.float32)
    rows = design_rows("builtin", name, states, dtype=np.float32)
    assert rows.shape == dense.shape and rows.dtype == np.float32
    picked = np.array([states - 1, 0, 5, 5, states // 2])
    for key in (slice(None), slice(10, 20), (slice(None), slice(7, 300)), picked, (slice(3, 9), slice(100, 150))):
        np.testing.assert_array_equal(rows[key], dense[key])
    with pytest.raises(IndexError, match="contiguous slice of columns"):
        rows[:, ::2]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_direct_solver_fits_the_same_bytes_from_rows_as_from_the_matrix(dtype):
    task = TrackingTask(4, 0.4)
    fits = [
        fitted_value_iteration(task, make("builtin", "sparse-x4", task.n_states, dtype=dtype), 12, solver="direct")
        for make in (design_matrix, design_rows)
    ]
    np.testing.assert_array_equal(fits[0].controls, fits[1].controls)
    np.testing.assert_array_equal(fits[0].values, fits[1].values)
    dense, rows = (DirectSolver(make("builtin", "sparse-x4", 243)) for make in (design_matrix, design_rows))
    beta = np.arange(243.0)
    np.testing.assert_array_equal(dense.solve(beta).x, rows.solve(beta).x)  # x = Phi^T c, band by band


SETTINGS = {**{k: v.quick for k, v in fitted.FIT_SCHEMA.items()}, "horizon": 3, "p": 0.4, "images": "builtin"}


@pytest.mark.parametrize(
    "settings,training,reads",
    [
        (SETTINGS, None, True),
        (SETTINGS, np.arange(200), False),  # a part of the states: the solver needs the trained rows
        ({**SETTINGS, "solver": "lsqr"}, None, False),
        ({**SETTINGS, "extraction": "aligned"}, None, False),
    ],
)
def test_a_fit_reads_rows_exactly_where_the_direct_solver_fits_every_state(monkeypatch, settings, training, reads):
    def refused(*args, **kwargs):
        raise AssertionError("the other form of the design matrix")

    monkeypatch.setattr(fitted, "design_matrix" if reads else "design_rows", refused)
    task = TrackingTask(4, 0.4)
    fit = fitted.fit_policy({**settings, "dtype": "float64"}, task, "sparse-x4", training)
    assert fit.controls.shape == (3, task.n_states)


def test_a_fit_that_reads_rows_is_not_charged_the_matrixs_memory(monkeypatch):
    """With Gram products over blocks of 100 of the 1444 columns, the block a fit reads is smaller than
    the factorisation's working arrays, so only the matrix held sets the two fits apart."""
    monkeypatch.setattr(tiled, "GRAM_BLOCK_BYTES", 8 * 243 * 100)
    settings = {**SETTINGS, "dtype": "float32"}
    read = fitted.unit_needs(settings, "builtin", "sparse-x4", 243).memory
    monkeypatch.setattr(fitted, "reads_rows", lambda *args: False)
    held = fitted.unit_needs(settings, "builtin", "sparse-x4", 243).memory
    assert held - read == 243 * 1444 * 4


def rss_file_kb() -> int:
    status = open("/proc/self/status").read()
    return int(status.split("RssFile:")[1].split()[0])


def test_a_file_backed_arrays_pages_are_given_back_and_its_contents_kept(tmp_path):
    path = tmp_path / "a.npy"
    np.save(path, np.arange(1 << 23, dtype=np.float64))  # 64 MiB
    mapped = np.load(path, mmap_mode="r")
    assert isinstance(mapped._mmap, mmap.mmap)
    before = rss_file_kb()
    total = float(mapped.sum())  # every page read
    touched = rss_file_kb()
    give_back_pages(mapped[10:])  # a view gives back its file's pages
    assert touched - before > 60_000 and touched - rss_file_kb() > 60_000
    assert float(mapped.sum()) == total
    give_back_pages(np.ones(3))  # an array in memory is left as it is
