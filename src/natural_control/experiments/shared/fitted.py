"""Shared by the experiments that compare fitted value iteration with the exact solvers."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable

import numpy as np

from ...images import check_source, load_source
from ...infra.cache import Cache
from ...infra.errors import InputError
from ...infra.progress import bar
from ...infra.resources import ROW_BYTES, Needs, value_tables
from ...learning.fvi import check_fit_options, check_fraction, fitted_value_iteration
from ...learning.least_squares import cached_gram_bytes, solver_bytes
from ...model.solvers import DynamicProgram, dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ...model.task import OUTSIDE_PENALTY, TrackingTask, n_states_for_radius, radius_for_states, validate_parameters
from ...reporting.claims import state_label
from ...representations import (
    check_dtype,
    check_extraction,
    check_representation,
    check_states,
    design_matrix,
    design_needs,
    design_rows,
    get_representation,
    operator_needs,
)
from .needs import Request, Requests, check_requests
from .settings import BOUNDARY, EXTRACTION, MAXIT, PATCH, SEED, SOLVER, TOL

FIGURE7 = {"horizon": 30, "p": 0.75}
"""The settings Figure 7's claims are about (the paper's N and p): other values leave them not run."""


def unit_needs(
    settings: dict,
    image: str,
    name: str,
    n: int,
    sources: dict | None = None,
    fraction: float = 1.0,
    extra_bytes: Callable[[int, int], int] = lambda states, features: 0,
    operator: str = "dense",
) -> Needs:
    """The memory and disk of fitted value iteration with code ``name`` on ``n`` states of source
    ``image``: its design matrix (in the form ``operator`` gives, as ``design_operator``), fit,
    value tables and ``extra_bytes(states, features)``, with its files in the cache (``sources``:
    the image sources loaded so far, by spec, which it adds to).
    """
    sources = {} if sources is None else sources
    if image not in sources:
        sources[image] = load_source(image)
    source, dtype, cache = sources[image], check_dtype(settings.get("dtype", "float64")), Cache()
    rep = get_representation(name, random_state=settings["seed"])
    features, trained = (rep.scale * settings["patch"]) ** 2, int(fraction * n)
    read = operator == "dense" and reads_rows(settings, trained == n, n, features)
    if operator == "dense":
        design = design_needs(
            source,
            rep,
            n,
            patch=settings["patch"],
            extraction=settings["extraction"],
            dtype=dtype,
            cache=cache,
            allocate=not read,
        )
    else:  # LSQR's float64 operator
        design = operator_needs(
            source, rep, n, patch=settings["patch"], extraction=settings["extraction"], operator=operator, cache=cache
        )
    fit = Needs(
        solver_bytes(trained, features, settings["solver"], dtype.itemsize, read)
        + value_tables(n, settings["horizon"], 4)
        + n * ROW_BYTES
        + (trained * features * dtype.itemsize if trained < n else 0)
        + extra_bytes(n, features),
        gram_files(cache, settings, (image, name, n, str(dtype)), trained, features),
    )
    return design + fit


def reads_rows(settings: dict, every_state: bool, states: int, features: int) -> bool:
    """Whether a fit reads its design matrix a block at a time (``representations.DesignRows``), never
    holding it whole: the direct solver fitting ``every_state`` of no more ``states`` than ``features``
    (mosaic extraction) needs only the Gram matrix of its rows, which holds the predictions too.
    """
    return settings["solver"] == "direct" and settings["extraction"] == "mosaic" and every_state and states <= features


def fit_request(
    settings: dict,
    image: str,
    name: str,
    n: int,
    sources: dict,
    fraction: float = 1.0,
    work: str = "fitted value iteration",
    extra_bytes: Callable[[int, int], int] = lambda states, features: 0,
    operator: str = "dense",
) -> Request:
    """``unit_needs`` as a step of a unit (``needs.Request``), ``work`` naming what a refusal refuses."""
    return f"{work} on {n} states ({name}, {image})", unit_needs(
        settings, image, name, n, sources, fraction, extra_bytes, operator
    )


def check_units(settings: dict, trials: list[tuple[str, str, int]], requests: Requests, units: list[dict]) -> None:
    """Every setting of a fitted-VI experiment and each trial ``(image source, representation,
    states)`` it fits, then the memory and disk of each of ``units`` by the experiment's
    ``requests`` (``needs.check_requests``), then each trial's states against the source and the
    code (``check_states``: count, Proposition 1, an aligned code's image statistics, which draws
    the images); all before the first unit starts.
    """
    validate_horizon(settings["horizon"])
    check_fit_options(settings["solver"], settings["tol"], settings["maxit"])
    check_extraction(settings["extraction"])
    check_dtype(settings.get("dtype", "float64"))
    for image, name, n in trials:
        check_source(image)
        check_representation(name)
        validate_parameters(radius_for_states(n), settings["p"], settings["boundary"])
    Cache().prepare()  # a cache folder that cannot hold files is refused before its disk is estimated
    sources = check_requests(requests, settings, units)
    checked = set()
    for image, name, n in trials:  # after every memory check: these draw the images (once, the sources are kept)
        key = (image, n, name if settings["extraction"] == "aligned" else None)  # only aligned codes fit per image
        if key not in checked:
            if image not in sources:
                sources[image] = load_source(image)
            rep = get_representation(name, random_state=settings["seed"])
            check_states(sources[image], rep, n, patch=settings["patch"], extraction=settings["extraction"])
            checked.add(key)


def gram_files(cache: Cache, settings: dict, matrix: tuple, trained: int, features: int) -> dict:
    """The disk of the direct solver's cached Gram matrix and factor for one unit, keyed by its
    design matrix's recipe (``matrix``: image source, code, states, dtype; with the trained rows and
    the settings that shape it). The entry's own key, its bytes' SHA-256, is known only once the
    matrix is built; this one makes two matrices' entries add up and one matrix's count once, as
    ``resources.combined`` keeps each file once.
    """
    size = cached_gram_bytes(trained, features) if settings["solver"] == "direct" else 0
    if not size:
        return {}
    recipe = [*matrix, trained, settings["extraction"], settings["patch"], settings["seed"]]
    return {cache.root / f"gram-{hashlib.sha256(json.dumps(recipe).encode()).hexdigest()[:16]}": size}


def check_state_groups(settings: dict) -> None:
    """Every code of ``settings["representations"]`` exists and has its group of ``settings["states"]``."""
    for name in settings["representations"]:
        check_representation(name)
    if len(settings["states"]) != len(settings["representations"]):
        raise InputError(
            f"give one group of state counts per representation, separated by ';' "
            f"({len(settings['representations'])} representations), got {len(settings['states'])} groups."
        )


def check_radius_units(settings: dict, images: list[str], requests: Requests, units: list[dict]) -> None:
    """``check_units`` of fitting ``representation`` on the task of ``radius`` on each of ``images``
    (all-initial-states, partial-training).
    """
    validate_parameters(settings["radius"], settings["p"], settings["boundary"])
    if "fraction" in settings:
        check_fraction(settings["fraction"])
    n = n_states_for_radius(settings["radius"])
    check_units(settings, [(image, settings["representation"], n) for image in images], requests, units)


def fit_policy(settings: dict, task: TrackingTask, representation: str, training: np.ndarray | None = None):
    """Fitted value iteration over ``settings["horizon"]`` periods with the design matrix of
    ``representation`` on ``settings["images"]``, trained on ``training`` (every state if None).
    """
    horizon = settings["horizon"]
    if isinstance(representation, str):
        representation = get_representation(representation, random_state=settings["seed"])
    n, features = task.n_states, (representation.scale * settings["patch"]) ** 2
    common = {"patch": settings["patch"], "seed": settings["seed"], "dtype": np.dtype(settings["dtype"])}
    if reads_rows(settings, training is None, n, features):
        phi = design_rows(settings["images"], representation, n, **common)
    else:
        phi = design_matrix(settings["images"], representation, n, extraction=settings["extraction"], **common)
    with bar(
        total=horizon, desc=f"fitted value iteration ({settings['solver']})", unit="period", leave=False
    ) as periods:
        fit = fitted_value_iteration(
            task,
            phi,
            horizon,
            solver=settings["solver"],
            training=training,
            tol=settings["tol"],
            maxit=settings["maxit"],
            progress=periods.update,
            cache=Cache(),
        )
    return fit


def costs(
    settings: dict,
    task: TrackingTask,
    representation: str,
    training: np.ndarray | None = None,
    program: DynamicProgram | None = None,
):
    """Expected total cost from every start of the optimal, greedy and fitted policies, and the
    fit; the optimal ones from ``program`` when the caller has solved the task already.
    """
    fit = fit_policy(settings, task, representation, training)
    program = dynamic_programming(task, settings["horizon"]) if program is None else program
    optimal = program.values[0]
    greedy = evaluate_policy(task, greedy_controls(task), settings["horizon"])[0]
    return optimal, greedy, fit.policy_cost(task), fit


INTERPOLATES = (
    "every state is trained on no more states than features: where the design matrix has full row rank the "
    "fit interpolates its targets, so the fitted policy is the exact one up to rounding and ties"
)
"""Why a claim that fitted VI is optimal with every state trained is ``by-rank``."""

FIT_SCHEMA = {
    "boundary": BOUNDARY.at("reference"),
    "patch": PATCH.at(19),
    "extraction": EXTRACTION.at("mosaic"),
    "solver": SOLVER.at("direct"),
    "tol": TOL.at(1e-6),
    "maxit": MAXIT.at(50000),
    "seed": SEED.at(0),
}
"""Settings every fitted-value-iteration experiment shares: the paper's network and its least-squares solve."""
FITTED_RTOL = 1e-6
"""The fitted policy counts as optimal from a start when its cost is within this of the optimum."""


def is_optimal(cost: np.ndarray, optimal: np.ndarray) -> np.ndarray:
    """Where ``cost`` is the optimal one, to ``FITTED_RTOL``."""
    return np.isclose(cost, optimal, rtol=FITTED_RTOL, atol=0)


def subset_row(optimal: np.ndarray, greedy: np.ndarray, fitted: np.ndarray, starts: np.ndarray) -> dict:
    """The measures over the starts selected by the boolean mask ``starts`` (NaN where empty)."""
    o, g, f = optimal[starts], greedy[starts], fitted[starts]
    if o.size == 0:
        nan = float("nan")
        return {
            "starts": 0,
            "fitted_optimal_share": nan,
            "median_ratio": nan,
            "worst_ratio": nan,
            "greedy_optimal_share": nan,
        }
    ratio = f / o
    return {
        "starts": int(o.size),
        "fitted_optimal_share": float(is_optimal(f, o).mean()),
        "median_ratio": float(np.median(ratio)),
        "worst_ratio": float(ratio.max()),
        "greedy_optimal_share": float(is_optimal(g, o).mean()),
    }


COUNT_COLUMNS = [
    "group",
    "starts",
    "infeasible",
    "greedy_suboptimal",
    "greedy_optimal",
    "fitted_optimal",
    "fitted_worse",
    "median_excess_percent",
    "max_ratio",
]
EXTREME_COLUMNS = ["group", "extreme", "state", "optimal", "greedy", "fitted"]


def greedy_suboptimal_mask(optimal: np.ndarray, greedy: np.ndarray) -> np.ndarray:
    """Where a start is feasible and the greedy policy costs more than the optimal one."""
    return (optimal < OUTSIDE_PENALTY) & ~np.isclose(greedy, optimal, rtol=1e-9, atol=0)


def is_greedy_suboptimal(row: dict) -> bool:
    return bool(greedy_suboptimal_mask(row["optimal"], row["greedy"]))


def greedy_suboptimal(rows: list[dict]) -> list[dict]:
    """Feasible starts where the greedy policy costs more than the optimal one."""
    return [r for r in rows if is_greedy_suboptimal(r)]


def count_table(rows: list[dict], groups: dict[str, Callable[[dict], bool]]) -> list[dict]:
    """Per group of starts: how many, infeasible, greedy suboptimal or optimal (feasible), and
    where fitted values exist, how often the fitted policy is optimal and by how much it is worse.
    """
    table = []
    for name, member in groups.items():
        mine = [r for r in rows if member(r)]
        feasible = np.array([r["optimal"] < OUTSIDE_PENALTY for r in mine], dtype=bool)
        suboptimal = np.array([is_greedy_suboptimal(r) for r in mine], dtype=bool)
        optimal = np.array([r["optimal"] for r in mine])[feasible]
        fitted = np.array([r.get("fitted", np.nan) for r in mine], dtype=float)[feasible]
        worse = ~is_optimal(fitted, optimal)
        ratio = fitted[worse] / optimal[worse]
        has_fit = bool(len(fitted)) and not np.isnan(fitted).all()
        table.append(
            {
                "group": name,
                "starts": len(mine),
                "infeasible": int((~feasible).sum()),
                "greedy_suboptimal": int(suboptimal.sum()),
                "greedy_optimal": int((feasible & ~suboptimal).sum()),
                "fitted_optimal": int((~worse).sum()) if has_fit else math.nan,
                "fitted_worse": int(worse.sum()) if has_fit else math.nan,
                "median_excess_percent": float(np.median(ratio - 1) * 100) if has_fit and len(ratio) else math.nan,
                "max_ratio": float(ratio.max()) if has_fit and len(ratio) else math.nan,
            }
        )
    return table


def extreme_table(rows: list[dict], group: str) -> list[dict]:
    """The lowest and highest optimal cost among greedy-suboptimal and among greedy-optimal
    feasible starts (the paper's Figure 8 discussion).
    """
    table = []
    for kind, member in (
        ("greedy suboptimal", is_greedy_suboptimal),
        ("greedy optimal", lambda r: r["optimal"] < OUTSIDE_PENALTY and not is_greedy_suboptimal(r)),
    ):
        mine = [r for r in rows if member(r)]
        for extreme, pick in (("lowest", min), ("highest", max)):
            if mine:
                r = pick(mine, key=lambda r: r["optimal"])
                table.append(
                    {
                        "group": group,
                        "extreme": f"{extreme} optimal cost, {kind}",
                        "state": state_label(((r["ax"], r["ay"]), (r["bx"], r["by"]))),
                        **{k: r.get(k, math.nan) for k in ("optimal", "greedy", "fitted")},
                    }
                )
    return table


def plot_starts(rows: list[dict], title: str, window: tuple[int, int], every_start: bool = False, panels: int = 0):
    """Optimal, greedy and fitted cost for each start with a suboptimal greedy policy (the
    paper's view, with a close-up); with ``every_start``, a third panel of fitted over optimal
    cost from every feasible start, trained and untrained marked apart; ``panels`` empty axes
    after those, for the caller (the figure's last axes).
    """
    from matplotlib.ticker import FuncFormatter

    from ...reporting.plotting import FITTED, GREEDY, OPTIMAL, figure, legend_outside

    starts = greedy_suboptimal(rows)
    index = np.arange(1, len(starts) + 1)
    fig, axes = figure(ncols=(3 if every_start else 2) + panels, width=4.6, height=4.2)
    ax, zoom = axes[:2]
    series = [("optimal", OPTIMAL), ("greedy", GREEDY), ("fitted", FITTED)]
    lo, hi = window if window[1] <= len(starts) else (max(1, len(starts) // 2 - 25), len(starts) // 2 + 25)
    part = slice(lo - 1, hi)
    for key, style in series:
        ax.plot(index, [r[key] for r in starts], **{**style, "markersize": 2})
        zoom.plot(index[part], [r[key] for r in starts[part]], **{**style, "markersize": 5})
    ax.axvspan(lo, hi, color="0.85", zorder=0)
    ax.set(
        yscale="log",
        xlabel="greedy-suboptimal start (state order)",
        ylabel="expected total cost",
        title=f"the {len(starts)} starts with a suboptimal greedy policy",
    )
    zoom.set(
        xlabel="greedy-suboptimal start (state order)",
        ylabel="expected total cost",
        title=f"close-up: starts {lo}-{hi}",
    )
    legend = legend_outside(fig, ax, markerscale=2)
    if every_start:
        every = axes[2]
        feasible = [r for r in rows if r["optimal"] < OUTSIDE_PENALTY]
        for trained, style in (
            (True, {"color": "tab:green", "marker": "o", "label": "trained start"}),
            (False, {"color": "tab:purple", "marker": "s", "label": "untrained start"}),
        ):
            mine = [(i, r["fitted"] / r["optimal"]) for i, r in enumerate(feasible, start=1) if r["trained"] == trained]
            every.plot(*zip(*mine), linestyle="none", markersize=2.5, mfc="none", **style)
        every.axhline(1.0, color="black", lw=0.8)
        plain = FuncFormatter(lambda y, _: f"{y:g}")
        every.yaxis.set_major_formatter(plain)
        every.yaxis.set_minor_formatter(plain)
        every.set(
            yscale="log",
            xlabel="feasible start (state order)",
            ylabel="fitted / optimal expected cost",
            title=f"every feasible start ({len(feasible)})",
        )
        legend.remove()
        handles = [*ax.get_legend_handles_labels()[0], *every.get_legend_handles_labels()[0]]
        fig.legend(handles, [h.get_label() for h in handles], loc="outside lower center", ncols=5, markerscale=2)
    fig.suptitle(title)
    return fig
