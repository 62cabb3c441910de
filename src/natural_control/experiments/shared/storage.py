"""Shared by `iterations` (figure result1) and `capacity` (figure result2, table t1): how many
least-squares iterations a linear network needs to store n cost-to-go values (N = 1, p = 0),
for each representation, image source and state count.

Two criteria of "stored". The paper's (the published code's): relative residual <= 1e-6 over
all targets. One state's target is the leaving-D penalty 1e6 (every control of it can leave D),
and it dominates their norm, so on the other, feasible targets the paper's criterion allows a
relative residual of ``feasible_tolerance`` (4e-3 at R = 4, 5e-6 at R = 42). The uniform
criterion asks for <= 1e-6 on the feasible targets: LSQR runs on, in the same pass, until their
residual is within tol (``iterations_feasible``, ``relres_feasible``, ``stored_feasible``).
"""

from __future__ import annotations

import numpy as np

from ...engine.kinds import Choice, Integer
from ...engine.schema import Setting
from ...images import load_source
from ...infra.errors import InputError
from ...infra.resources import Needs
from ...learning.fvi import check_design, fitted_value_iteration, targets
from ...learning.lsqr import lsqr_many
from ...model.task import OUTSIDE_PENALTY, TrackingTask, n_states_for_radius, radius_for_states, validate_parameters
from ...representations import OPERATORS, check_operator, design_operator, design_rows, feature_count
from . import fitted
from .fitted import check_units, fit_request, unit_needs
from .needs import Request, needs_from
from .settings import BOUNDARY, EXTRACTION, HORIZON, MAXIT, SEED, SOLVER, TOL, P

COLUMNS = [
    "representation",
    "image",
    "patch",
    "states",
    "features",
    "iterations",
    "relres",
    "stored",
    "iterations_feasible",
    "relres_feasible",
    "stored_feasible",
    "acond",
]
"""A unit's row; ``acond`` is LSQR's running estimate of the design matrix's condition number at the
paper's stop (empty for the direct solver), the quantity that predicts its iterations."""
STORAGE_SCHEMA = {
    "horizon": HORIZON.at(1),
    "p": P.at(0.0),
    "boundary": BOUNDARY.at("reference"),
    "extraction": EXTRACTION.at("mosaic"),
    "solver": SOLVER.at("lsqr"),
    "operator": Setting(
        Choice(OPERATORS), "LSQR's design operator: dense, structured (linear codes, no matrix) or auto (the faster)"
    ).at("auto"),
    "tol": TOL.at(1e-6),
    "maxit": MAXIT.at(50000),
    "seed": SEED.at(0),
    "lockstep": Setting(
        Integer(1),
        "trials per unit: consecutive trials of one code run as one lockstep LSQR, each step's products of all "
        "of them together (faster; their iterations agree with a trial alone to rounding)",
    ).at(1, 4),
}
"""Settings of every storage sweep (capacity, iterations): one period of LSQR fits from a zero cost-to-go."""
STORED_RELRES = 1e-6
CRITERIA = {"paper": ("iterations", "stored"), "feasible": ("iterations_feasible", "stored_feasible")}
"""The columns of each criterion's iterations and verdict: the paper's (relres <= 1e-6 over all
targets) and the uniform one (relres <= 1e-6 over the feasible targets, those below 1e6)."""
TABLE1 = (
    ("whitened", 243, 177),
    ("sparse-x4", 1323, 2963),
    ("sparse-x16", 5043, 4527),
    ("sparse-x64", 19683, 9679),
    ("sparse-x64", 21675, 20009),
)
"""The paper's Table 1: code, a count it stores, and the mean LSQR iterations (48 images); each
code's last row is the largest count it stores."""


def table1_rows() -> list[tuple[str, int, int, bool]]:
    """``TABLE1``'s rows with a last field: whether the row is its code's largest count."""
    return [
        (name, states, iterations, k + 1 == len(TABLE1) or TABLE1[k + 1][0] != name)
        for k, (name, states, iterations) in enumerate(TABLE1)
    ]


LARGEST_NOTES = {"sparse-x16": "the paper's Figure 7 text also uses 5547 states for sparse-x16"}
"""What the paper says elsewhere of a code's largest stored count: noted beside its Table 1 row."""


CRITERION_WORDS = {"paper": "over all targets (the paper's criterion)", "feasible": "over the feasible targets"}


def feasible_tolerance(radius: int, p: float = 0.0, boundary: str = "reference", tol: float = STORED_RELRES) -> float:
    """The relative residual on the feasible targets that relres <= ``tol`` over all targets allows.

    The targets are those of the last period, ``g + min_u |E[J_N]|`` with ``J_N = 0`` (all of them
    at N = 1), on the states fitted value iteration trains; feasible are those below
    ``OUTSIDE_PENALTY``. Since ``|r_F| <= |r| <= tol |beta|``, the bound is ``tol |beta| / |beta_F|``.

    Parameters
    ----------
    radius : int
        ``R``, the task's radius.
    p : float, default 0.0
        The target chain's parameter.
    boundary : {"reference", "constrained"}, default "reference"
        The leaving-D semantics.
    tol : float, default 1e-6
        The criterion over all targets.

    Returns
    -------
    float
        ``tol |beta| / |beta_F|`` (``tol`` where every target is feasible; inf where none is).

    Raises
    ------
    InputError
        For a radius, p or boundary the task does not take.
    """
    task = TrackingTask(radius, p, boundary)
    beta = targets(task, np.zeros(task.n_states))[0][task.allowed.any(axis=1)]
    feasible = np.linalg.norm(beta[beta < OUTSIDE_PENALTY])
    return tol * float(np.linalg.norm(beta)) / float(feasible) if feasible else float("inf")


def validate(settings: dict, swept: list[dict] | None = None) -> None:
    """Every setting, then every trial of ``swept`` (default: ``trials(settings)``) and the steps of
    each of their units (``requests``), before any work.
    """
    for radius in settings["radius"] if swept is None else sorted({radius_for_states(u["states"]) for u in swept}):
        validate_parameters(radius, settings["p"], settings["boundary"])
    swept = trials(settings) if swept is None else swept
    check_operator(settings["operator"])
    if settings["operator"] == "structured" and settings["solver"] != "lsqr":
        raise InputError("the structured operator needs the lsqr solver; use operator 'dense' or 'auto'.")
    check_units(
        settings,
        [(unit["image"], unit["representation"], unit["states"]) for unit in swept],
        requests,
        group(swept, settings["lockstep"]),
    )


def requests(settings: dict, unit: dict, sources: dict) -> list[Request]:
    """A unit's steps (``needs.Requests``): each of its trials as least squares alone (a lockstep
    unit's too: it runs them one after another where lockstep LSQR does not apply) and a lockstep
    unit's trials together (``lockstep_request``).
    """
    trials = unit["trials"] if "trials" in unit else [(unit["image"], unit["states"])]
    found = [
        fit_request(
            settings,
            image,
            unit["representation"],
            n,
            sources,
            work="least squares of the stored values",
            operator=unit_operator(settings),
        )
        for image, n in trials
    ]
    if "trials" in unit:
        found.append(lockstep_request(settings, unit["representation"], unit["trials"], sources))
    return found


needs = needs_from(requests)


SWEEP = ("representations", "images", "radius", "states", "lockstep")
"""Settings that only choose a storage sweep's units: each unit names its code and trials itself."""


def recipe(settings: dict, unit: dict, rows: str = "storage") -> dict:
    """What determines a storage unit's ``rows`` (the contract's ``recipe``): its code, its trials
    (each image source by name and by what fixes its pixels: a drawn image's recipe, else the
    pixels' digest) and every setting but those of ``SWEEP``. A one-trial unit and a lockstep unit
    of that one trial run the same LSQR, so they share a recipe; a lockstep unit's rows depend on
    all of its trials (they share an operator and products), so it is keyed by them all.
    """
    trials = unit["trials"] if "trials" in unit else [[unit["image"], unit["states"]]]
    sources = {image: load_source(image) for image, _ in trials}
    pixels = {name: [image.recipe or image.digest() for image in source.images] for name, source in sources.items()}
    return {
        "rows": rows,
        "representation": unit["representation"],
        "trials": [[image, pixels[image], states] for image, states in trials],
        "settings": {key: value for key, value in settings.items() if key not in SWEEP},
    }


def unit_operator(settings: dict) -> str:
    """The design operator a unit asks for: the ``operator`` setting for LSQR, the dense matrix for the direct solver."""
    return settings["operator"] if settings["solver"] == "lsqr" else "dense"


def trials(settings: dict) -> list[dict]:
    """Every trial: a code, an image source and a count."""
    return [
        {"representation": name, "image": image, "states": n_states_for_radius(radius)}
        for name in settings["representations"]
        for image in settings["images"]
        for radius in settings["radius"]
    ]


def units(settings: dict) -> list[dict]:
    return group(trials(settings), settings["lockstep"])


def group(swept: list[dict], lockstep: int) -> list[dict]:
    """The units of the trials ``swept``: each trial alone (``lockstep`` 1), or each code's
    consecutive trials ``lockstep`` at a time, as ``[image, states]`` pairs (``run_unit``'s
    ``trials``); a code's first unit takes the remainder, so that its last, largest ones are whole.
    """
    if lockstep == 1:
        return list(swept)
    found = []
    for name in dict.fromkeys(t["representation"] for t in swept):
        mine = [[t["image"], t["states"]] for t in swept if t["representation"] == name]
        cuts = [0, *range(len(mine) % lockstep or lockstep, len(mine) + 1, lockstep)]
        found += [{"representation": name, "trials": mine[lo:hi]} for lo, hi in zip(cuts, cuts[1:])]
    return found


def run_unit(
    settings: dict, representation: str, image: str | None = None, states: int | None = None, trials: list | None = None
) -> list[dict]:
    """The row of one trial (``image``, ``states``), or of each of a lockstep unit's ``trials`` (``run_lockstep``)."""
    return run_lockstep(settings, representation, [(image, states)] if trials is None else [tuple(t) for t in trials])


def run_trial(settings: dict, representation: str, image: str, states: int) -> list[dict]:
    """The row of one trial by fitted value iteration."""
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    phi = trial_operator(settings, representation, image, states)
    fit = fitted_value_iteration(
        task,
        phi,
        settings["horizon"],
        solver=settings["solver"],
        tol=settings["tol"],
        maxit=settings["maxit"],
        feasible=True,
    )
    fit_numbers = (
        fit.total_iterations,
        fit.relres.max(),
        fit.total_iterations_feasible,
        fit.relres_feasible.max(),
        None if fit.acond is None else fit.acond.max(),
    )
    return [stored_row(settings, representation, image, states, phi.shape[1], fit_numbers)]


def trial_operator(settings: dict, representation: str, image: str, states: int):
    """The design operator of a trial: ``design_operator`` in the form ``unit_operator`` gives, or
    ``design_rows`` where the direct solver needs only the Gram matrix of its rows (``fitted.reads_rows``).
    """
    if fitted.reads_rows(settings, True, states, feature_count(representation, settings["patch"])):
        return design_rows(image, representation, states, patch=settings["patch"], seed=settings["seed"])
    return design_operator(
        image,
        representation,
        states,
        patch=settings["patch"],
        extraction=settings["extraction"],
        seed=settings["seed"],
        operator=unit_operator(settings),
    )


def largest_counts(trials: list[tuple[str, int]]) -> dict[str, int]:
    """Per image source of ``trials`` ``(image, states)``, its largest count."""
    largest: dict[str, int] = {}
    for image, states in trials:
        largest[image] = max(largest.get(image, 0), states)
    return largest


def run_lockstep(settings: dict, representation: str, trials: list[tuple[str, int]]) -> list[dict]:
    """``run_trial``'s row for each trial ``(image, states)``, their LSQRs in lockstep (``lsqr_many``).

    The trials on one image share one design operator, that of its largest count: a smaller
    count's states are among its rows. Each step's products of every trial are taken together,
    far faster than one after another (the LSQR iterations agree with ``run_trial``'s to rounding:
    a few in ten thousand). One period from a zero cost-to-go is one LSQR, so other horizons,
    solvers or boundaries run each trial by ``run_trial``.
    """
    tasks = [TrackingTask(radius_for_states(n), settings["p"], settings["boundary"]) for _, n in trials]
    if settings["horizon"] != 1 or settings["solver"] != "lsqr" or not all(t.allowed.any(axis=1).all() for t in tasks):
        return [row for image, states in trials for row in run_trial(settings, representation, image, states)]
    largest = largest_counts(trials)
    bases = {image: trial_operator(settings, representation, image, n) for image, n in largest.items()}
    problems = []
    for (image, states), task in zip(trials, tasks):
        phi, beta = bases[image], targets(task, np.zeros(task.n_states))[0]
        if states == largest[image]:
            check_design(task, phi)
        index = None if states == largest[image] else rows_among(image, states, largest[image], settings["patch"])
        problems.append((phi, index, beta, beta < OUTSIDE_PENALTY))
    results = lsqr_many(problems, tol=settings["tol"], maxit=settings["maxit"])
    return [
        stored_row(
            settings,
            representation,
            image,
            states,
            bases[image].shape[1],
            (r.iterations, r.relres, r.restricted.iterations, r.restricted.relres, r.acond),
        )
        for (image, states), r in zip(trials, results)
    ]


def lockstep_request(settings: dict, representation: str, trials: list[tuple[str, int]], sources: dict) -> Request:
    """The trials that ``run_lockstep`` holds at once, as a step of a unit (``needs.Request``): the
    design operator of each image's largest count (``fitted.unit_needs``), all held together.
    """
    largest = largest_counts(trials)
    held = Needs()
    for image, n in largest.items():
        held += unit_needs(settings, image, representation, n, sources, operator=unit_operator(settings))
    return f"lockstep LSQR of {len(trials)} trials ({representation}, {len(largest)} image sources)", held


def rows_among(image: str, states: int, larger: int, patch: int) -> np.ndarray:
    """The rows, among the ``larger`` states' of source ``image``, of its first ``states`` states' cells."""
    source = load_source(image)
    small, big = (source.cells(n, patch) @ np.array([1 << 42, 1 << 21, 1]) for n in (states, larger))
    order = np.argsort(big)
    index = order[np.searchsorted(big, small, sorter=order)]
    if not np.array_equal(big[index], small):
        raise ValueError(f"the cells of {states} states of {image} are not among those of {larger}")
    return index


def stored_row(settings: dict, representation: str, image: str, states: int, features: int, fit: tuple) -> dict:
    """A unit's row (``COLUMNS``) from its ``fit``: iterations, relres, and the same on the feasible
    targets, and acond (iterations and acond None for the direct solver).
    """
    iterations, relres, iterations_feasible, relres_feasible, acond = fit
    return {
        "representation": representation,
        "image": image,
        "patch": settings["patch"],
        "states": states,
        "features": features,
        "iterations": iterations,
        "relres": float(relres),
        "stored": float(relres) <= STORED_RELRES,
        "iterations_feasible": iterations_feasible,
        "relres_feasible": float(relres_feasible),
        "stored_feasible": float(relres_feasible) <= STORED_RELRES,
        "acond": None if acond is None else float(acond),
    }
