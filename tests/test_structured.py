"""The structured design operator: products, LSQR on it, and the choice of operator."""

import tracemalloc

import numpy as np
import pytest
from scipy.sparse.linalg import aslinearoperator
from threadpoolctl import threadpool_limits

from natural_control.engine.runner import resolve_settings
from natural_control.experiments import capacity, iterations
from natural_control.images import load_source
from natural_control.infra.cache import Cache
from natural_control.infra.errors import InputError
from natural_control.learning.fvi import fitted_value_iteration
from natural_control.learning.lsqr import lsqr
from natural_control.model.task import TrackingTask
from natural_control.representations import (
    StructuredDesign,
    design,
    design_matrix,
    design_needs,
    design_operator,
    get_representation,
    operator_needs,
    supports_structured,
)
from natural_control.representations.structured import products, stacked_matmul, structured_design, structured_shape

# builtin pools 11 images (the first holds 676 states of 19 x 19): 1076 states span two, with
# enough in each to whiten the state patches themselves (aligned whitened).
SOURCES = {"builtin": 1076, "dead-leaves:500": 420}
LINEAR = [
    ("raw", "mosaic"),
    ("raw", "aligned"),
    ("raw-x4", "aligned"),
    ("whitened", "mosaic"),
    ("whitened", "aligned"),
] + [(f"sparse-x{k}", e) for k in (4, 16, 64) for e in ("mosaic", "aligned")]


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize("name,extraction", LINEAR)
def test_products_equal_the_dense_ones(source, name, extraction):
    n = SOURCES[source]
    op = design_operator(source, name, n, extraction=extraction, operator="structured")
    dense = design_matrix(source, name, n, extraction=extraction)
    assert isinstance(op, StructuredDesign) and op.shape == dense.shape
    rng = np.random.default_rng(0)
    for _ in range(2):
        r, y = rng.standard_normal(dense.shape[1]), rng.standard_normal(n)
        assert relative(op.matvec(r), dense @ r) < 1e-12
        assert relative(op.rmatvec(y), dense.T @ y) < 1e-12


@pytest.mark.parametrize("name", ["whitened", "sparse-x4"])
def test_products_with_20_pixel_patches(name):  # 20 and 12 share a factor: 3 offsets per axis
    op = design_operator("builtin", name, 900, patch=20, operator="structured")
    dense = design_matrix("builtin", name, 900, patch=20)
    r, y = np.random.default_rng(1).standard_normal(dense.shape[1]), np.random.default_rng(2).standard_normal(900)
    assert relative(op @ r, dense @ r) < 1e-12
    assert relative(op.T @ y, dense.T @ y) < 1e-12


def test_representations_without_a_tiled_linear_code_fall_back_to_dense():
    assert not supports_structured(get_representation("raw-x4"), "mosaic")
    assert supports_structured(get_representation("raw-x4"), "aligned")
    with pytest.raises(InputError, match="no structured operator"):
        design_operator("builtin", "raw-x4", 50, operator="structured")
    assert isinstance(design_operator("builtin", "raw-x4", 50), np.ndarray)
    with pytest.raises(InputError, match="unknown operator"):
        design_operator("builtin", "raw", 50, operator="sparse")


def test_auto_picks_dense_for_few_states_and_structured_for_many(paper_image):
    assert isinstance(design_operator("builtin", "sparse-x64", 300), np.ndarray)
    assert isinstance(design_operator("builtin", "whitened", 3000), np.ndarray)  # 361 features: dense is small
    assert isinstance(design_operator(paper_image, "sparse-x64", 12000), StructuredDesign)


@pytest.mark.parametrize(
    "source, name, states, extraction",
    [
        ("builtin", "sparse-x4", 1076, "mosaic"),  # two images, one code matrix
        ("builtin", "raw", 1076, "aligned"),
        ("builtin", "whitened", 1076, "mosaic"),  # two images, a whitening each
        ("builtin", "whitened", 1076, "aligned"),
        ("dead-leaves:500", "sparse-x64", 300, "mosaic"),
        ("dead-leaves:500", "sparse-x16", 420, "aligned"),
    ],
)
def test_the_shape_found_from_the_cells_is_the_built_operators(source, name, states, extraction):
    src, rep = load_source(source), get_representation(name)
    shape = structured_shape(src, rep, src.cells(states, 19), 19, extraction)
    built = structured_design(src, rep, src.state_cells(states, 19), 19, extraction)
    assert shape.cost() == built.cost() and shape.dense_cost() == built.dense_cost()
    assert shape.input_bytes == sum(inputs.nbytes for _, inputs, _, _, _ in built.codes)
    assert shape.input_bytes == sum(inputs_t.nbytes for _, _, inputs_t, _, _ in built.codes)
    assert shape.state_bytes == sum(states.nbytes for _, _, _, states, _ in built.codes)
    assert shape.spectrum_bytes == sum(spectrum.nbytes for spectrum, _, _, _, _ in built.codes)


def test_auto_builds_only_the_form_it_gives(monkeypatch):
    """Few x64 states: the dense matrix, and no structured operator built to find that out."""

    def refused(*args, **kwargs):
        raise AssertionError("built the structured operator")

    monkeypatch.setattr(design, "structured_design", refused)
    assert isinstance(design_operator("dead-leaves:500", "sparse-x64", 75), np.ndarray)
    with pytest.raises(AssertionError, match="built the structured"):
        design_operator("dead-leaves:500", "sparse-x64", 75, operator="structured")


def test_estimates_follow_the_operator_that_will_run(paper_image):
    """x64 at R = 42: the structured operator, with no 4 GB representation image on disk and a
    fraction of the dense matrix's memory; R = 2: the dense one, as ``design_needs`` says."""
    rep = get_representation("sparse-x64")
    dense = design_needs(paper_image, rep, 21675, cache=Cache())
    auto = operator_needs(paper_image, rep, 21675, cache=Cache())
    assert sum(dense.disk.values()) > 4e9 and not auto.disk
    assert auto.memory < dense.memory / 4
    assert operator_needs(paper_image, rep, 75, cache=Cache()) == design_needs(paper_image, rep, 75, cache=Cache())
    assert operator_needs(paper_image, rep, 75, operator="structured", cache=Cache()).disk == {}


@pytest.mark.parametrize("name, states", [("sparse-x64", 1587), ("sparse-x16", 5043), ("whitened", 1323)])
def test_the_structured_memory_estimate_bounds_the_build_and_a_product(name, states):
    src, rep = load_source("dead-leaves:1400"), get_representation(name)
    assert src.images[0].pixels.size  # drawn before: the estimate counts the drawing apart
    shape = structured_shape(src, rep, src.cells(states, 19), 19, "mosaic")
    tracemalloc.start()
    try:
        op = structured_design(src, rep, src.state_cells(states, 19), 19, "mosaic")
        op.rmatvec(op.matvec(np.ones(op.shape[1])))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= shape.memory_bytes() <= 2 * peak


def test_lsqr_on_an_operator_repeats_the_matrix_iterations():
    dense = design_matrix("builtin", "sparse-x4", 300)
    b = np.random.default_rng(3).standard_normal(300)
    on_matrix, on_operator = lsqr(dense, b), lsqr(aslinearoperator(dense), b)
    assert on_operator.iterations == on_matrix.iterations > 10
    np.testing.assert_allclose(on_operator.x, on_matrix.x, rtol=1e-12, atol=1e-12)
    rows = np.arange(300) % 3 == 0  # the rule on a subset of the rows, from the operator's products alone
    on_matrix, on_operator = (
        lsqr(dense, b, rows=rows).restricted,
        lsqr(aslinearoperator(dense), b, rows=rows).restricted,
    )
    assert on_operator.iterations == on_matrix.iterations > 10
    assert on_operator.relres == pytest.approx(on_matrix.relres, rel=1e-9)
    with pytest.raises(InputError, match="2-D float32 or float64 operator"):
        lsqr(aslinearoperator(dense.astype(np.complex128)), b)


@pytest.mark.parametrize(
    "experiment,name,states,image",
    [  # dead-leaves needs fewer iterations than the photographs; raw's few there drift apart by more than 2%
        (capacity.EXPERIMENT, "whitened", 243, "dead-leaves:1200"),
        (capacity.EXPERIMENT, "whitened", 363, "dead-leaves:1200"),
        (capacity.EXPERIMENT, "sparse-x4", 675, "dead-leaves:1200"),
        (capacity.EXPERIMENT, "sparse-x16", 507, "dead-leaves:1200"),
        (iterations.EXPERIMENT, "raw", 147, "builtin"),
        (iterations.EXPERIMENT, "sparse-x4", 243, "dead-leaves:1200"),
    ],
)
def test_storage_verdicts_and_iterations_match_dense(experiment, name, states, image):
    rows = [
        experiment.run_unit(
            resolve_settings(experiment, "quick", {"operator": kind, "images": [image], "representations": [name]}),
            representation=name,
            image=image,
            states=states,
        )[0]
        for kind in ("dense", "structured")
    ]
    dense, structured = rows
    assert structured["stored"] == dense["stored"] and structured["features"] == dense["features"]
    assert structured["stored_feasible"] == dense["stored_feasible"]
    for column in ("iterations", "iterations_feasible"):
        assert abs(structured[column] - dense[column]) <= max(1, 0.02 * dense[column])


def test_operator_setting_is_checked():
    with pytest.raises(InputError, match="--operator must be one of dense, structured, auto, got .fast."):
        resolve_settings(capacity.EXPERIMENT, "quick", {"operator": "fast"})
    with pytest.raises(InputError, match="needs the lsqr solver"):
        resolve_settings(iterations.EXPERIMENT, "quick", {"operator": "structured", "solver": "direct"})
    assert resolve_settings(capacity.EXPERIMENT, "quick", {"operator": "dense"})["operator"] == "dense"
    with pytest.raises(InputError, match=r"Raw\(upscale=2\) has no structured operator for extraction 'mosaic'"):
        resolve_settings(
            iterations.EXPERIMENT, "quick", {"operator": "structured"}
        )  # raw-x4 is swept: refused before any unit


def test_fvi_refuses_to_restrict_an_operator_to_training_states():
    task = TrackingTask(1, 0.0, "reference")
    op = design_operator("builtin", "whitened", task.n_states, operator="structured")
    with pytest.raises(InputError, match="cannot be restricted"):
        fitted_value_iteration(task, op, 1, training=np.arange(5))


@pytest.mark.parametrize("name", ["sparse-x4", "sparse-x64"])
def test_products_split_over_threads_are_the_same_bytes(name):
    """An operator takes one worker per BLAS thread it was built with, and its products split
    over 1, 2 or 3 threads are the same bytes (building under other BLAS threads may change the
    operator itself in its last bits, as any BLAS work does, so one operator serves all three)."""
    with threadpool_limits(2):
        operator = design_operator("builtin", name, 1076, patch=19, operator="structured")
    assert operator.workers == 2
    rng = np.random.default_rng(7)
    r, y = rng.standard_normal(operator.shape[1]), rng.standard_normal(operator.shape[0])
    products = {}
    with threadpool_limits(2):  # BLAS threaded around the products, as outside a test worker
        for workers in (1, 2, 3):
            operator.workers = workers
            products[workers] = (operator.matvec(r).tobytes(), operator.rmatvec(y).tobytes())
    assert products[1] == products[2] == products[3]


def test_a_stack_split_in_parts_is_the_whole_product():
    rng = np.random.default_rng(8)
    a, b = rng.standard_normal((7, 3, 4)), rng.standard_normal((7, 4, 2))
    with threadpool_limits(1):
        assert stacked_matmul(a, b, 3).tobytes() == (a @ b).tobytes()


def test_blocks_of_columns_of_operators_of_one_code_agree_with_their_single_products():
    ops = [design_operator(source, "sparse-x16", n, operator="structured") for source, n in SOURCES.items()]
    assert all(a is b for (a, *_), (b, *_) in zip(ops[0].codes, ops[1].codes))  # one spectrum for one code
    rng = np.random.default_rng(5)
    blocks = [rng.standard_normal((op.shape[1], k)) for op, k in zip(ops, (3, 1))]
    duals = [rng.standard_normal((op.shape[0], k)) for op, k in zip(ops, (2, 2))]
    for op, block, dual, got, got_t in zip(
        ops, blocks, duals, products(ops, blocks), products(ops, duals, transposed=True)
    ):
        assert got.shape == (op.shape[0], block.shape[1]) and got_t.shape == (op.shape[1], dual.shape[1])
        for j in range(block.shape[1]):
            assert relative(got[:, j], op.matvec(block[:, j])) < 1e-13
        for j in range(dual.shape[1]):
            assert relative(got_t[:, j], op.rmatvec(dual[:, j])) < 1e-13
