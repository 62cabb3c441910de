"""Shared by the experiments that compare fitted value iteration with the exact solvers."""

from __future__ import annotations

import numpy as np

from ..cache import Cache
from ..fvi import check_fit_options, check_fraction, fitted_value_iteration
from ..images import check_source, load_source
from ..progress import bar
from ..representations import check_dtype, check_extraction, check_representation, design_matrix, design_needs, get_representation
from ..resources import ROW_BYTES, Needs, gram_bytes, value_tables
from ..solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ..task import TrackingTask, n_states_for_radius, radius_for_states, validate_parameters

FEASIBLE = 1e6
"""Starts whose optimal value reaches this leave D under reference semantics: infeasible."""


def check_units(settings: dict, units: list[tuple[str, str, int]], fraction: float = 1.0) -> None:
    """Every setting of a fitted-VI experiment, then each unit ``(image source, representation,
    states)``: its states against the source (count and Proposition 1) and the memory and disk its
    design matrix, fit and value tables need; all before the first unit starts."""
    validate_horizon(settings["horizon"])
    check_fit_options(settings["solver"], settings["tol"], settings["maxit"])
    check_extraction(settings["extraction"])
    dtype = check_dtype(settings.get("dtype", "float64"))
    for image, name, n in units:
        check_source(image)
        check_representation(name)
        validate_parameters(radius_for_states(n), settings["p"], settings["boundary"])
    cache, checked = Cache(), set()
    cache.prepare()  # a cache folder that cannot hold files is refused before its disk is estimated
    for image, name, n in units:
        source = load_source(image)
        rep = get_representation(name, random_state=settings["seed"])
        design = design_needs(source, rep, n, patch=settings["patch"], extraction=settings["extraction"],
                              dtype=dtype, cache=cache)
        features, trained = (rep.scale * settings["patch"]) ** 2, int(fraction * n)
        fit = Needs(gram_bytes(trained, features, settings["solver"]) + value_tables(n, settings["horizon"], 4)
                    + n * ROW_BYTES + (trained * features * dtype.itemsize if trained < n else 0))
        (design + fit).check(f"fitted value iteration on {n} states ({name}, {image})")
        if (image, n) not in checked:
            source.state_cells(n, settings["patch"])
            checked.add((image, n))


def validate(settings: dict) -> None:
    """all-initial-states and partial-training: one unit on the task of ``radius``."""
    validate_parameters(settings["radius"], settings["p"], settings["boundary"])
    fraction = check_fraction(settings["fraction"]) if "fraction" in settings else 1.0
    check_units(settings, [(settings["images"], settings["representation"], n_states_for_radius(settings["radius"]))],
                fraction)


def costs(settings: dict, task: TrackingTask, representation: str, training: np.ndarray | None = None):
    """Expected total cost from every start of the optimal, greedy and fitted policies."""
    horizon = settings["horizon"]
    phi = design_matrix(settings["images"], representation, task.n_states, patch=settings["patch"],
                        extraction=settings["extraction"], seed=settings["seed"],
                        dtype=np.dtype(settings["dtype"]))
    with bar(total=horizon, desc=f"fitted value iteration ({settings['solver']})", unit="period",
             leave=False) as periods:
        fit = fitted_value_iteration(task, phi, horizon, solver=settings["solver"], training=training,
                                     tol=settings["tol"], maxit=settings["maxit"], progress=periods.update)
    del phi
    optimal = dynamic_programming(task, horizon).values[0]
    greedy = evaluate_policy(task, greedy_controls(task), horizon)[0]
    return optimal, greedy, fit.policy_cost(task), fit


def greedy_suboptimal(rows: list[dict]) -> list[dict]:
    """Feasible starts where the greedy policy costs more than the optimal one."""
    return [r for r in rows if r["optimal"] < FEASIBLE and not np.isclose(r["greedy"], r["optimal"], rtol=1e-9, atol=0)]


def plot_starts(rows: list[dict], title: str, window: tuple[int, int]):
    """Optimal, greedy and fitted cost for each start with a suboptimal greedy policy."""
    from ..plotting import FITTED, GREEDY, OPTIMAL, figure

    starts = greedy_suboptimal(rows)
    index = np.arange(1, len(starts) + 1)
    fig, (ax, zoom) = figure(ncols=2, width=5.0, height=4.2)
    series = [("optimal", OPTIMAL), ("greedy", GREEDY), ("fitted", FITTED)]
    lo, hi = window if window[1] <= len(starts) else (max(1, len(starts) // 2 - 25), len(starts) // 2 + 25)
    part = slice(lo - 1, hi)
    for key, style in series:
        ax.plot(index, [r[key] for r in starts], **{**style, "markersize": 2})
        zoom.plot(index[part], [r[key] for r in starts[part]], **{**style, "markersize": 5})
    ax.axvspan(lo, hi, color="0.85", zorder=0)
    ax.set(yscale="log", xlabel="initial state index", ylabel="expected total cost",
           title=f"all {len(starts)} starts with a suboptimal greedy policy")
    zoom.set(xlabel="initial state index", ylabel="expected total cost", title=f"close-up: starts {lo}-{hi}")
    ax.legend(loc="lower right", markerscale=3)
    fig.suptitle(title)
    return fig
