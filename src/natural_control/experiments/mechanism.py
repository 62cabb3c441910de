"""Capacity by cause: what lets a linear network store more values than a patch has pixels.

One experiment kept whole (about 500 lines): the account of the mechanism below, the claims that
test it and its figure are read together.

For each representation, extraction (``mosaic``: the paper's block of the stitched representation
image; ``aligned``: the code of the state's own patch) and state count: the numerical rank of the
design matrix, its condition number, LSQR iterations to store the N = 1 cost-to-go values and
whether they are stored (capacity's rule, relres <= 1e-6), and the code's sparsity.

A code that is linear in the state's own ``d``-pixel patch (raw, whitened, the minimum-norm
``sparse-xK``, ``random-linear-xK``) gives, with aligned extraction, a design matrix
``Phi = P M`` with ``P`` the ``n x d`` patches: rank at most ``d`` (361 for 19 x 19), whatever the
number of features. Mosaic extraction escapes the bound because a state's block holds parts of
the codes of neighbouring code patches, which see pixels outside the state's patch; a nonlinear
code (``omp``, ``lasso``, ``random-relu``) may escape it even aligned. The experiment measures both.

Where the design matrix has full row rank (rank = states) and every state is trained, fitted
value iteration fits its targets exactly, so its values are the exact ones and its policy is the
exact policy up to rounding and ties; the manifest lists those cases (``full_row_rank``).

``CLAIMS`` states the findings as *Ours* claims read from the rows, each quoting the sentence of
the paper it bears on: aligned linear codes stay at rank <= d and store nothing above d, mosaic
extraction and nonlinearity pass d, and a random linear projection stores as many values as the
Gabor sparse code (which needs fewer LSQR iterations).

Rank and residual floor: one SVD ``Phi = U S V^T`` per design matrix (not recomputed per
tolerance). Rank = number of singular values above ``max(n, m) * eps * sigma_max`` (NumPy's
``matrix_rank`` rule); the ranks at other relative tolerances come from the same singular values.
``residual_floor`` = ``|g - U_r U_r^T g| / |g|``, ``g`` the first fitted targets (period N - 1's,
from ``J_N = 0``), ``U_r`` the first ``rank`` left singular vectors: the least relative residual
of any fit within that rank. ``stored`` is capacity's rule (LSQR's relres <= 1e-6 at every
period). Where every state is trained and the floor exceeds 1e-6, LSQR is not run: ``stored`` is
False and ``iterations`` (and ``relres``) are left empty. Why: for any weights ``r``,
``|g - Phi r| >= floor |g| - sigma_{rank+1} |r|``, so a fit with relres <= 1e-6 needs
``|r| >= (floor - 1e-6) |g| / sigma_{rank+1}``, with ``sigma_{rank+1}`` below the rank tolerance,
at the rounding level of ``Phi``'s entries (for an aligned linear code the exact matrix has rank
<= d, so there the floor is exact), and LSQR would only spend its iteration limit on them. At quick scale LSQR stops at 20000 iterations (capacity's 50000 at paper
scale), so ``stored`` there means stored within 20000 iterations; the rank does not depend on it.
"""

from __future__ import annotations

import itertools

import numpy as np
import scipy.linalg

from ..engine.contract import Experiment
from ..images import check_source
from ..learning.fvi import fitted_value_iteration, targets
from ..model.task import TrackingTask, n_states_for_radius, radius_for_states, validate_parameters
from ..reporting.claims import Claim
from ..reporting.plotting import figure, legend_outside
from ..representations import design_matrix, is_linear
from ..representations.sparsity import sparsity
from .shared.fitted import check_units, fit_request
from .shared.needs import Request, needs_from
from .shared.settings import (
    BOUNDARY,
    EXTRACTION,
    HORIZON,
    IMAGES,
    LASSO_PENALTY,
    MAXIT,
    NONZEROS,
    PATCH,
    RADIUS,
    REPRESENTATION_LIST,
    SEED,
    SOLVER,
    TOL,
    P,
    representation_for,
)
from .shared.storage import STORED_RELRES
from .shared.task import fitting_cost

NAME = "mechanism"
TITLE = "Capacity by cause: extraction, sparsity and nonlinearity"
PAPER = "Beyond the paper"
COLUMNS = [
    "representation",
    "extraction",
    "image",
    "states",
    "features",
    "rank",
    "condition",
    "residual_floor",
    "iterations",
    "stored",
    "zero_fraction",
    "small_fraction",
    "hoyer",
    "kurtosis",
]
RANK_RULE = "singular values > max(n, m) * eps(float64) * sigma_max (numpy.linalg.matrix_rank's default)"
OTHER_RTOLS = (1e-12, 1e-10, 1e-8)
"""Relative tolerances (times sigma_max) at which the rank is also reported, from the same SVD."""

SCHEMA = {
    "extractions": EXTRACTION.many("state feature extractions compared: mosaic and/or aligned").at(
        ["mosaic", "aligned"]
    ),
    "patch": PATCH.at(19),
    "horizon": HORIZON.at(1),
    "p": P.at(0.0),
    "boundary": BOUNDARY.at("reference"),
    "solver": SOLVER.at("lsqr"),
    "tol": TOL.at(1e-6),
    "maxit": MAXIT.at(20000, 50000),
    "seed": SEED.at(0),
    "nonzeros": NONZEROS.at(36),
    "lasso_penalty": LASSO_PENALTY.at(0.02),
    "representations": REPRESENTATION_LIST.at(
        ["raw", "whitened", "sparse-x4", "sparse-x16", "omp-x4", "lasso-x4", "random-linear-x4", "random-relu-x4"]
    ),
    "images": IMAGES.many("image sources, one trial each").at(["builtin:camera"], ["dead-leaves:2844"]),
    "ratio_images": IMAGES.many(
        "further image sources on which only the Gabor ratio's codes (sparse-x4, random-linear-x4) run, "
        "with mosaic extraction"
    ).at(["dead-leaves:800:1"], ["dead-leaves:2844:1", "dead-leaves:2844:2"]),
    "radius": RADIUS.many().at([5, 7], [4, 5, 7, 10, 15, 20]),  # quick: 363, 675 states
}


def svd_bytes(states: int, features: int) -> int:
    """Memory of ``rank_profile``'s thin SVD: a copy of the matrix, its factors and LAPACK's work."""
    k = min(states, features)
    return 8 * (states * features + states * k + k * features + 5 * k * k)


def validate(settings: dict) -> None:
    """Every setting, then every unit (states, Proposition 1, an aligned code's image statistics,
    memory and disk) before the first unit starts.
    """
    for radius in settings["radius"]:
        validate_parameters(radius, settings["p"], settings["boundary"])
    for image in [*settings["images"], *settings["ratio_images"]]:
        check_source(image)
    for name in settings["representations"]:
        representation_for(name, settings)
    for extraction in settings["extractions"]:
        mine = [unit for unit in units(settings) if unit["extraction"] == extraction]
        trials = [(unit["image"], unit["representation"], unit["states"]) for unit in mine]
        check_units({**settings, "extraction": extraction}, trials, requests, mine)


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's one step: its design matrix with its extraction, the rank profile's SVD and the fit."""
    extraction = unit["extraction"]
    return [
        fit_request(
            {**settings, "extraction": extraction},
            unit["image"],
            unit["representation"],
            unit["states"],
            sources,
            work=f"a rank profile and least-squares fit ({extraction} extraction)",
            extra_bytes=svd_bytes,
        )
    ]


RATIO_CODES = ("sparse-x4", "random-linear-x4")
"""The codes of the Gabor ratio, which also run on ``ratio_images``."""


def units(settings: dict) -> list[dict]:
    """Every code, extraction, image and count; then the ratio's codes on ``ratio_images`` (mosaic)."""
    unit = lambda name, extraction, image, radius: {  # noqa: E731
        "representation": name,
        "extraction": extraction,
        "image": image,
        "states": n_states_for_radius(radius),
    }
    return [
        unit(name, extraction, image, radius)
        for name in settings["representations"]
        for extraction in settings["extractions"]
        for image in settings["images"]
        for radius in settings["radius"]
    ] + [
        unit(name, "mosaic", image, radius)
        for name in RATIO_CODES
        if name in settings["representations"] and "mosaic" in settings["extractions"]
        for image in settings["ratio_images"]
        for radius in settings["radius"]
    ]


def rank_profile(phi: np.ndarray, targets: np.ndarray) -> dict:
    """Rank (NumPy's rule), condition number, ranks at ``OTHER_RTOLS`` and the residual floor
    of ``targets`` (their least relative residual within that rank), from one SVD of ``phi``.
    """
    u, s, _ = scipy.linalg.svd(phi, full_matrices=False, check_finite=False)
    tolerance = max(phi.shape) * np.finfo(np.float64).eps * s[0]
    rank = int((s > tolerance).sum())
    within = u[:, :rank]
    norm = np.linalg.norm(targets)
    return {
        "rank": rank,
        "rank_tolerance": float(tolerance),
        "condition": float(s[0] / s[-1]) if s[-1] > 0 else float("inf"),
        "ranks_at": {f"{rtol:g}": int((s > rtol * s[0]).sum()) for rtol in OTHER_RTOLS},
        "residual_floor": float(np.linalg.norm(targets - within @ (within.T @ targets)) / norm) if norm else 0.0,
    }


def run_unit(settings: dict, representation: str, extraction: str, image: str, states: int) -> list[dict]:
    rep = representation_for(representation, settings)
    phi = design_matrix(image, rep, states, patch=settings["patch"], extraction=extraction, seed=settings["seed"])
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    profile = rank_profile(phi, targets(task, np.zeros(task.n_states))[0])  # the first fitted targets (J_N = 0)
    fit = None
    if profile["residual_floor"] <= STORED_RELRES or not task.allowed.any(axis=1).all():  # else: not storable
        fit = fitted_value_iteration(
            task, phi, settings["horizon"], solver=settings["solver"], tol=settings["tol"], maxit=settings["maxit"]
        )
    relres = None if fit is None else float(fit.relres.max())
    return [
        {
            "representation": representation,
            "extraction": extraction,
            "image": image,
            "states": states,
            "features": phi.shape[1],
            **profile,
            "iterations": None if fit is None else fit.total_iterations,
            "relres": relres,
            "stored": relres is not None and relres <= STORED_RELRES,
            **sparsity(phi),
            "linear": is_linear(rep),
            "pixels": settings["patch"] ** 2,
        }
    ]


def _exceed(rows: list[dict]) -> dict:
    """Per representation: the largest rank, the pixel bound d, and whether it exceeds d."""
    out = {}
    for name in dict.fromkeys(r["representation"] for r in rows):
        mine = [r for r in rows if r["representation"] == name]
        best = max(mine, key=lambda r: r["rank"])
        out[name] = {
            "max_rank": best["rank"],
            "at_states": best["states"],
            "d": best["pixels"],
            "exceeds_d": best["rank"] > best["pixels"],
        }
    return out


def summary(rows: list[dict], settings: dict) -> dict:
    """Claims, computed from the rows (the manifest's ``summary``)."""
    d = settings["patch"] ** 2
    pick = lambda linear, extraction: [r for r in rows if r["linear"] == linear and r["extraction"] == extraction]  # noqa: E731
    aligned_linear, mosaic_linear = pick(True, "aligned"), pick(True, "mosaic")
    aligned_nonlinear, mosaic_nonlinear = pick(False, "aligned"), pick(False, "mosaic")
    claims = [
        {
            "claim": f"aligned linear codes never exceed d = {d} (a theorem: Phi = patches x a fixed matrix)",
            "holds": all(r["rank"] <= d for r in aligned_linear) if aligned_linear else None,
            "measured": _exceed(aligned_linear),
        },
        {
            "claim": f"mosaic linear codes exceed d = {d}",
            "holds": any(r["rank"] > d for r in mosaic_linear) if mosaic_linear else None,
            "measured": _exceed(mosaic_linear),
        },
        {
            "claim": f"nonlinear aligned codes (omp, lasso, random-relu) exceed d = {d}",
            "holds": any(r["rank"] > d for r in aligned_nonlinear) if aligned_nonlinear else None,
            "measured": _exceed(aligned_nonlinear),
        },
        {
            "claim": f"nonlinear mosaic codes exceed d = {d}",
            "holds": any(r["rank"] > d for r in mosaic_nonlinear) if mosaic_nonlinear else None,
            "measured": _exceed(mosaic_nonlinear),
        },
    ]
    full = [
        f"{r['representation']} {r['extraction']} {r['image']} n={r['states']}"
        for r in rows
        if r["rank"] == r["states"]
    ]
    return {
        "rank_rule": RANK_RULE,
        "pixels_d": d,
        "claims": claims,
        "full_row_rank": full,
        "full_row_rank_note": (
            "where rank = states and every state is trained, fitted value iteration interpolates "
            "its targets, so its values and policy equal the exact ones up to rounding and ties"
        ),
        "lsqr_not_run": [
            f"{r['representation']} {r['extraction']} n={r['states']}" for r in rows if r["iterations"] is None
        ],
        "stored_but_not_full_rank": [
            f"{r['representation']} {r['extraction']} n={r['states']}"
            for r in rows
            if r["stored"] and r["rank"] < r["states"]
        ],
    }


def largest_stored(rows: list[dict], representation: str, extraction: str) -> int | None:
    """The largest state count ``representation`` stores with ``extraction`` on every image of the
    run (0 if it stores none); None if the run has no such rows.
    """
    mine = [r for r in rows if (r["representation"], r["extraction"]) == (representation, extraction)]
    if not mine:
        return None
    return max(
        (n for n in {r["states"] for r in mine} if all(r["stored"] for r in mine if r["states"] == n)), default=0
    )


def _above_pixels(rows: list[dict], linear: bool, extraction: str) -> list[dict]:
    """The rows of linear (or nonlinear) codes with ``extraction`` at more states than pixels."""
    return [r for r in rows if r["linear"] == linear and r["extraction"] == extraction and r["states"] > r["pixels"]]


def _aligned_linear_rank(tables) -> int | None:
    """The largest rank of an aligned linear code's design matrix at more states than pixels."""
    found = _above_pixels(tables["rows"], True, "aligned")
    return max(r["rank"] for r in found) if found else None


def _aligned_sparse_stored(tables) -> int | None:
    """How many of the (sparse-xK code, state count above the pixels) units of aligned extraction
    store their values on every image.
    """
    found = [r for r in _above_pixels(tables["rows"], True, "aligned") if r["representation"].startswith("sparse-")]
    units = {(r["representation"], r["states"]) for r in found}
    stored = [all(r["stored"] for r in found if (r["representation"], r["states"]) == unit) for unit in units]
    return sum(stored) if found else None


def _least_mosaic_overcomplete_linear(tables) -> int | None:
    """The least, over the overcomplete linear codes, of the largest count each stores with mosaic extraction."""
    rows = tables["rows"]
    names = {r["representation"] for r in rows if r["linear"] and r["features"] > r["pixels"]}
    counts = [largest_stored(rows, name, "mosaic") for name in names]
    counts = [c for c in counts if c is not None]
    return min(counts) if counts else None


def _aligned_nonlinear_stored(tables) -> int | None:
    """The largest count a nonlinear code stores with aligned extraction."""
    rows = tables["rows"]
    names = {r["representation"] for r in rows if not r["linear"] and r["extraction"] == "aligned"}
    return max((largest_stored(rows, name, "aligned") for name in names), default=None)


def _brackets_features(rows: list[dict], names: tuple[str, ...]) -> bool:
    """Whether each code's mosaic sweep holds the grid's largest count at or below its features:
    above them rank alone decides, so only there can the codes' largest stored counts differ.
    """
    for name in names:
        mine = [r for r in rows if (r["representation"], r["extraction"]) == (name, "mosaic")]
        if not mine:
            return False
        within = list(
            itertools.takewhile(lambda n, f=mine[0]["features"]: n <= f, map(n_states_for_radius, itertools.count(1)))
        )
        last = within[-1] if within else None
        if last not in {r["states"] for r in mine}:
            return False
    return True


def _random_over_sparse(what: str):
    """Reader, random-linear-x4 over sparse-x4 with mosaic extraction: ``"stored"``, the ratio of
    their largest stored counts; ``"iterations"``, of their mean LSQR iterations at the largest
    count both store (None where either is missing or neither stores a count).
    """

    def read(tables) -> float | None:
        rows = tables["rows"]
        random, sparse = (largest_stored(rows, name, "mosaic") for name in ("random-linear-x4", "sparse-x4"))
        if random is None or sparse is None or not sparse:
            return None
        if what == "stored":
            return random / sparse if _brackets_features(rows, ("random-linear-x4", "sparse-x4")) else None
        both = min(random, sparse)
        if not both:
            return None
        mean = [
            np.mean([r["iterations"] for r in rows if (r["representation"], r["extraction"], r["states"]) == key])
            for key in (("random-linear-x4", "mosaic", both), ("sparse-x4", "mosaic", both))
        ]
        return float(mean[0] / mean[1])

    return read


def _on_every_codes_images(rows: list[dict]) -> list[dict]:
    """The rows on the images every code of the run has rows on (not ``ratio_images``), so that codes are
    compared on the same images.
    """
    codes = {r["representation"] for r in rows}
    shared = [
        i
        for i in dict.fromkeys(r["image"] for r in rows)
        if {r["representation"] for r in rows if r["image"] == i} == codes
    ]
    return [r for r in rows if r["image"] in shared]


def _sparsity(name: str, column: str) -> float | None:
    """Reader: ``column`` (one of ``sparsity.MEASURES``) of ``name``'s mosaic design rows at the
    largest count run, the mean over the images every code ran on (None where the code was not run).
    """

    def read(tables) -> float | None:
        rows = _on_every_codes_images(tables["rows"])
        mine = [r for r in rows if (r["representation"], r["extraction"]) == (name, "mosaic")]
        if not mine:
            return None
        top = max(r["states"] for r in mine)
        return float(np.mean([r[column] for r in mine if r["states"] == top]))

    return read


def _most_zeros(names: tuple[str, ...]):
    """Reader: the largest share of zero coefficients among ``names`` (mosaic, largest count)."""

    def read(tables) -> float | None:
        found = [v for v in (_sparsity(name, "zero_fraction")(tables) for name in names) if v is not None]
        return max(found) if found else None

    return read


def _sparser(column: str, names: tuple[str, ...], over: tuple[str, ...]):
    """Reader: the least ``column`` (a sparsity measure) of ``names`` over the greatest of ``over``
    (mosaic, largest count; None where one was not run).
    """

    def read(tables) -> float | None:
        mine, theirs = ([_sparsity(name, column)(tables) for name in group] for group in (names, over))
        return None if None in mine or None in theirs or not max(theirs) else min(mine) / max(theirs)

    return read


_SPARSE = (
    "the paper's sparse codes are its x4, x16 and x64 codes of Appendix A2, each patch's minimum-norm "
    "least-squares coefficients on an overcomplete Gabor dictionary"
)
_BOTH = (
    'the paper, after Figure 3: "These results confirm that computationally efficient image representations '
    'must be both overcomplete and sparse to increase the storage capacity of a linear network."'
)
_RANK = (
    'the paper, after Figure 3: "The key role of sparsity is discussed in [loxley2], where it is shown how a '
    "sparse code decorrelates neighbouring pixels in an image and leads to an increase in the column-space "
    'dimension (rank) of the design matrix for the associated least squares problem."'
)
_GABOR = (
    'the paper, caption of Figure 1: "The network storage capacity has increased from d to (close to) m by '
    'using an overcomplete sparse code."; the code is made "using an overcomplete basis of Gabor functions '
    'adapted to natural image statistics"'
)
_MINIMUM = (
    'the paper, Conclusion and Discussion: "Decorrelation techniques do not usually generalize to overcomplete '
    'representations, so sparsity and overcompleteness seem to be minimum requirements to achieve this effect."'
)
_HESSIAN = (
    'the paper, after Figure 3: "A sparse code also leads to a well-conditioned Hessian matrix, reducing the '
    'number of least squares iterations required for convergence."'
)
_D19 = {"patch": 19}
CLAIMS = [
    Claim(
        "with aligned extraction no linear code's design matrix has rank above d = 361, however overcomplete "
        "(raw, whitened, sparse-xK, random-linear-xK): the largest such rank",
        361,
        _aligned_linear_rank,
        requires=_D19,
        fitted=True,
        ours=True,
        kind="by-construction",
        note=f"a theorem: the design matrix is the n x d patches times a fixed matrix; {_RANK}",
    ),
    Claim(
        "sparsity and overcompleteness alone add no capacity: with aligned extraction the sparse codes store none "
        "of the counts above d = 361 (pairs of code and count stored)",
        0,
        _aligned_sparse_stored,
        requires=_D19,
        fitted=True,
        ours=True,
        kind="by-rank",
        note=f"their rank is at most d; {_BOTH}",
    ),
    Claim(
        "the capacity comes from the mosaic extraction: with it every overcomplete linear code stores more than "
        "d = 361 values (the least of their largest stored counts)",
        361,
        _least_mosaic_overcomplete_linear,
        compare=">",
        requires=_D19,
        fitted=True,
        ours=True,
        note=f"a state's mosaic block holds parts of neighbouring patches' codes; {_BOTH}",
    ),
    Claim(
        "Gabor functions add no capacity: with mosaic extraction random-linear-x4 stores as many values as "
        "sparse-x4 (ratio of their largest counts stored by every image, on a sweep holding the largest count at or "
        "below their features)",
        1,
        _random_over_sparse("stored"),
        requires={"representations": ["sparse-x4", "random-linear-x4"], "extractions": ["mosaic"]},
        fitted=True,
        ours=True,
        note="above the features rank alone decides, so the ratio is read only where the sweep holds the largest "
        "count at or below them (1323 for 1444 features), which either code could fail to store; the images: "
        "images and ratio_images (three at paper scale); "
        f"random-linear-x4 is a Gaussian random projection, neither sparse nor Gabor; {_GABOR}",
    ),
    Claim(
        "the paper's 'sparse' codes have no coefficient exactly zero: sparse-x4's and sparse-x16's share of zero "
        "coefficients (the larger)",
        0,
        _most_zeros(("sparse-x4", "sparse-x16")),
        requires={"representations": ["sparse-x4", "sparse-x16"], "extractions": ["mosaic"]},
        fitted=True,
        ours=True,
        note=f"zero: exactly 0.0 in the design matrix; {_SPARSE}",
    ),
    Claim(
        "codes that are sparse by construction, omp-x4 and lasso-x4, are sparser than sparse-x4 by Hoyer's measure "
        "(the lesser of theirs over sparse-x4's)",
        1,
        _sparser("hoyer", ("omp-x4", "lasso-x4"), ("sparse-x4",)),
        compare=">",
        requires={"representations": ["sparse-x4", "omp-x4", "lasso-x4"], "extractions": ["mosaic"]},
        fitted=True,
        ours=True,
        note="Hoyer's measure of a design row: 1 for one nonzero, 0 for equal magnitudes (mechanism.csv's hoyer)",
    ),
    Claim(
        "sparse-x4 is sparser than the random projection random-linear-x4 by Hoyer's measure, which stores as many "
        "values (ratio)",
        1,
        _sparser("hoyer", ("sparse-x4",), ("random-linear-x4",)),
        compare=">",
        requires={"representations": ["sparse-x4", "random-linear-x4"], "extractions": ["mosaic"]},
        fitted=True,
        ours=True,
        note="so equal capacity with a denser code: the capacity does not need sparsity",
    ),
    *[
        Claim(
            f"the paper's sparse codes are sparse by {measure}: sparse-x4's and sparse-x16's {what} exceeds the "
            "dense codes' (whitened, random-linear-x4) (the least of theirs over the greatest of the dense ones)",
            1,
            _sparser(column, ("sparse-x4", "sparse-x16"), ("whitened", "random-linear-x4")),
            compare=">",
            requires={
                "representations": ["whitened", "sparse-x4", "sparse-x16", "random-linear-x4"],
                "extractions": ["mosaic"],
            },
            fitted=True,
            ours=True,
            note=f"{note}; {_SPARSE}",
        )
        for measure, what, column, note in (
            (
                "near zeros",
                "share of coefficients below 1% of their row's largest magnitude",
                "small_fraction",
                "mechanism.csv's small_fraction; a coefficient exactly zero is rare in any of them",
            ),
            (
                "heavy tails",
                "excess kurtosis of the coefficients",
                "kurtosis",
                "mechanism.csv's kurtosis: 0 for Gaussian coefficients, large for a few large ones among many small",
            ),
        )
    ],
    Claim(
        "nonlinearity escapes the pixel bound: with aligned extraction a nonlinear code (omp, lasso, random-relu) "
        "stores more than d = 361 values (the largest count one stores)",
        361,
        _aligned_nonlinear_stored,
        compare=">",
        requires=_D19,
        fitted=True,
        ours=True,
        note=f"a nonlinear code is no fixed matrix times the patch; {_MINIMUM}",
    ),
    Claim(
        "the Gabor sparse code needs fewer iterations: at the largest count both store with mosaic extraction, "
        "random-linear-x4 takes more LSQR iterations than sparse-x4 (ratio)",
        1,
        _random_over_sparse("iterations"),
        compare=">",
        requires={"representations": ["sparse-x4", "random-linear-x4"], "extractions": ["mosaic"]},
        fitted=True,
        ours=True,
        note=f"this supports the paper: {_HESSIAN}",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    d = settings["patch"] ** 2
    rows = tables["rows"]
    largest = max(r["states"] for r in rows)
    counts = ", ".join(str(n) for n in sorted({r["states"] for r in rows}))
    images = sorted({r["image"] for r in rows})
    return (
        f"Per code, for mosaic extraction (a state's block of the stitched representation image) and aligned "
        f"extraction (the code of the state's own patch): left, the numerical rank of the design matrix at the "
        f"largest state count run (n = {largest}), beside the pixel bound d = {d} and n itself; right, the "
        f"largest state count whose N = 1 values LSQR stores (relres <= {STORED_RELRES:g}, at most "
        f"{settings['maxit']} iterations) among those run ({counts}){' by every image' if len(images) > 1 else ''}. "
        "An aligned linear code has rank at most d whatever its overcompleteness, so the bars to compare are "
        "each linear code's mosaic bar against its aligned one, and the nonlinear codes' aligned bars against d. "
        "Where the rank equals the number of states and every state is trained, fitted value iteration "
        "interpolates its targets, so its policy equals the exact one up to rounding and ties. Where the one SVD "
        f"shows the targets' least residual within the rank (residual_floor) above {STORED_RELRES:g}, they cannot "
        "be stored and LSQR is not run (iterations empty in mechanism.csv). mechanism.csv also gives each "
        "design matrix's sparsity: its share of exact zeros, of coefficients below 1% of their row's largest "
        "magnitude, Hoyer's measure and the excess kurtosis of its coefficients."
    )


EXTRACTION_COLOURS = {"mosaic": "tab:blue", "aligned": "tab:orange"}


def plot(rows: list[dict], settings: dict):
    """Grouped horizontal bars, one group per code: the rank at the largest state count (left) and the
    largest stored count (right), one bar per extraction.
    """
    d = settings["patch"] ** 2
    extractions = list(dict.fromkeys(r["extraction"] for r in rows)) or settings["extractions"]
    names = list(dict.fromkeys(r["representation"] for r in rows))
    largest = max(r["states"] for r in rows)
    fig, axes = figure(ncols=2, width=5.0, height=1.9 + 0.45 * len(names))
    y = np.arange(len(names))
    height = 0.8 / len(extractions)
    for j, extraction in enumerate(extractions):
        offset = (j - (len(extractions) - 1) / 2) * height
        ranks, stored = [], []
        for name in names:
            mine = [r for r in rows if (r["representation"], r["extraction"]) == (name, extraction)]
            ranks.append(min((r["rank"] for r in mine if r["states"] == largest), default=0))
            stored.append(largest_stored(rows, name, extraction) or 0)
        colour = EXTRACTION_COLOURS.get(extraction, f"C{j + 2}")
        axes[0].barh(y + offset, ranks, height, color=colour, label=f"{extraction} extraction")
        axes[1].barh(y + offset, stored, height, color=colour)
        for k, count in enumerate(stored):
            if not count:  # no bar: say so
                axes[1].text(8, y[k] + offset, "none", va="center", fontsize=8, color=colour)
    for ax in axes:
        ax.axvline(d, color="black", ls="--", lw=1, label=f"d = {d} pixels (aligned linear bound)")
    axes[0].axvline(largest, color="0.4", ls=":", lw=1.2, label=f"n = {largest} states (rank n: every value storable)")
    linear = {r["representation"]: r["linear"] for r in rows}
    axes[0].set_yticks(y, [f"{name}{'' if linear[name] else ' (nonlinear)'}" for name in names])
    axes[1].set_yticks(y, [""] * len(names))
    for ax in axes:
        ax.invert_yaxis()
        ax.grid(axis="y", visible=False)
    axes[0].set(xlabel=f"rank of the design matrix at n = {largest}", title="rank: how many values can be stored")
    axes[1].set(xlabel="largest state count stored (LSQR)", title="largest count stored")
    legend_outside(fig, axes[0], fontsize=8)
    fig.suptitle(f"{TITLE}: {', '.join(sorted({r['image'] for r in rows}))}", fontsize=10)
    return fig


EXPERIMENT = Experiment(
    name=NAME,
    module=__name__,
    paper=PAPER,
    title=TITLE,
    columns=COLUMNS,
    schema=SCHEMA,
    units=units,
    run_unit=run_unit,
    plot=plot,
    caption=caption,
    cost=fitting_cost,
    needs=needs_from(requests),
    claims=CLAIMS,
    validate=validate,
    summary=summary,
)
