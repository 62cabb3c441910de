"""The scorecard's columns: a code's row, each cell read from the rows its parts wrote, and what
each column holds in words.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..experiments import capacity, partial_training, tracking_cost
from ..experiments.shared import storage
from ..experiments.shared.fitted import FITTED_RTOL, is_optimal
from ..model.task import OUTSIDE_PENALTY, n_states_for_radius
from ..reporting.claims import state_label
from ..representations import feature_count, get_representation, is_linear, representation_origin
from .parts import Plan

TABLE1_STATES = (243, 1323, 5043, 19683, 21675)
"""The state counts of the paper's Table 1 (the capacity claims check the same counts)."""
TEXT_COLUMNS = ("representation", "image", "extraction", "training_set", "subset", "group")
"""Columns of the experiments' CSV files read back as strings (names)."""


def criteria() -> dict[str, tuple[str, str]]:
    """The stored criteria the capacity rows carry: name to (iterations column, stored column).

    Returns
    -------
    dict of str to tuple of str
        ``storage.CRITERIA``: the paper's criterion and the uniform one over the feasible targets.
    """
    return dict(storage.CRITERIA)


def curve(rows: list[dict], iterations: str, stored: str) -> list[tuple[int, float, bool]]:
    """A code's capacity curve: per count, iterations averaged over images and stored by all.

    Parameters
    ----------
    rows : list of dict
        The capacity rows of one code.
    iterations, stored : str
        The columns of a criterion (see ``criteria``).

    Returns
    -------
    list of (int, float, bool)
        ``(states, mean iterations, stored)`` in increasing states; iterations NaN where none
        were counted (the direct solver).
    """
    out = []
    for n in sorted({r["states"] for r in rows}):
        mine = [r for r in rows if r["states"] == n]
        counted = [r[iterations] for r in mine if r.get(iterations) is not None]
        out.append((n, float(np.mean(counted)) if counted else math.nan, all(r.get(stored) for r in mine)))
    return out


def capacity_columns(rows: list[dict]) -> dict[str, Any]:
    """Table 1's semantics from a code's capacity rows, for each criterion the rows carry.

    Parameters
    ----------
    rows : list of dict
        The capacity rows of one code.

    Returns
    -------
    dict
        ``stored_states`` (the largest count stored by every image, 0 if none),
        ``stored_iterations`` (the mean iterations there, None if none) and ``iterations_N``
        (at each of ``TABLE1_STATES`` in the sweep, None where not stored); for a criterion
        other than the paper's, the same names with ``_CRITERION`` after ``stored_states``,
        ``stored_iterations`` and ``iterations``.
    """
    out: dict[str, Any] = {}
    for criterion, (iterations, stored) in criteria().items():
        suffix = "" if criterion == "paper" else f"_{criterion}"
        points = curve(rows, iterations, stored)
        best = max((p for p in points if p[2]), key=lambda p: p[0], default=None)
        out[f"stored_states{suffix}"] = best[0] if best else 0
        out[f"stored_iterations{suffix}"] = best[1] if best and math.isfinite(best[1]) else None
        for n, mean, ok in points:
            if n in TABLE1_STATES:
                out[f"iterations{suffix}_{n}"] = mean if ok and math.isfinite(mean) else None
    return out


def finite(value: float | None) -> float | None:
    """A measure as a cell: None where it is missing or not finite (a share over no starts is NaN).

    Parameters
    ----------
    value : float or None
        The measure.

    Returns
    -------
    float or None
        ``value``, or None.
    """
    return value if value is not None and math.isfinite(value) else None


TRACKING_NEXT = {
    "tracking_next_optimal_all": "fitted_optimal_share",
    "tracking_next_median_over_optimal_all": "median_ratio",
    "tracking_next_worst_over_optimal_all": "worst_ratio",
}
"""The next count's columns over every feasible start, each the tracking-cost row's column it reads."""


def tracking_columns(rows: list[dict]) -> dict[str, Any]:
    """Figure 7's verdicts from a code's tracking-cost rows (the largest stored count first).

    Each ratio compares one start with itself (the paper's start of the optimal and fitted
    policies) or one set of starts (every feasible start, as the tracking-cost rows hold it).

    Parameters
    ----------
    rows : list of dict
        Tracking-cost rows, at most two: the largest count stored, then the next count.

    Returns
    -------
    dict
        ``tracking_states``, ``tracking_optimal`` (fitted cost from the paper's start optimal,
        ``is_optimal``), ``tracking_next_states``, ``tracking_next_cost`` (fitted, from that
        start), ``tracking_next_over_optimal_same_start`` (that cost over the optimal one from the
        same start) and the keys of ``TRACKING_NEXT`` (over every feasible start: the share where
        the fitted policy is optimal, the median and the worst fitted/optimal ratio); None where
        not run or over no start.
    """
    keys = ("tracking_states", "tracking_optimal", "tracking_next_states", "tracking_next_cost")
    out = dict.fromkeys((*keys, "tracking_next_over_optimal_same_start", *TRACKING_NEXT))
    rows = sorted(rows, key=lambda r: r["states"])
    if rows:
        first = rows[0]
        out["tracking_states"] = first["states"]
        out["tracking_optimal"] = bool(is_optimal(np.float64(first["fitted"]), np.float64(first["optimal"])))
    if len(rows) > 1:
        last = rows[1]
        out["tracking_next_states"] = last["states"]
        out["tracking_next_cost"] = last["fitted"]
        out["tracking_next_over_optimal_same_start"] = last["fitted"] / last["optimal"] if last["optimal"] else None
        out.update({key: finite(last[column]) for key, column in TRACKING_NEXT.items()})
    return out


def mechanism_columns(rows: list[dict], plan: Plan) -> dict[str, Any]:
    """Rank and condition number per extraction and count (None where not run).

    Parameters
    ----------
    rows : list of dict
        Mechanism rows of one code.
    plan : Plan
        The run (its mechanism counts).

    Returns
    -------
    dict
        ``rank_EXTRACTION_N`` and ``condition_EXTRACTION_N``.
    """
    out: dict[str, Any] = {}
    for extraction in ("mosaic", "aligned"):
        for n in mechanism_counts(plan):
            row = next((r for r in rows if r["extraction"] == extraction and r["states"] == n), None)
            out[f"rank_{extraction}_{n}"] = None if row is None else row["rank"]
            out[f"condition_{extraction}_{n}"] = None if row is None else row["condition"]
    return out


def partial_columns(rows: list[dict], settings: dict) -> dict[str, Any]:
    """Figure 9's shares: where the fitted policy with 78% training is optimal.

    Parameters
    ----------
    rows : list of dict
        Partial-training rows (one per state).
    settings : dict
        The partial-training run's settings.

    Returns
    -------
    dict
        ``partial_optimal_greedy_suboptimal`` (share of the greedy-suboptimal starts) and
        ``partial_optimal_all`` (share of the feasible starts); None where not run.
    """
    if not rows:
        return {"partial_optimal_greedy_suboptimal": None, "partial_optimal_all": None}
    table = partial_training.tables(rows, settings)[partial_training.COUNTS][0]
    by = {r["group"]: r for r in table}

    def share(group: str) -> float | None:
        feasible = by[group]["starts"] - by[group]["infeasible"]
        return by[group]["fitted_optimal"] / feasible if feasible else None

    return {
        "partial_optimal_greedy_suboptimal": share("greedy suboptimal"),
        "partial_optimal_all": share("every start"),
    }


def score_row(code: str, under_test: bool, results: dict[str, list[dict]], plan: Plan) -> dict[str, Any]:
    """A code's row of the scorecard, from the rows of its parts.

    Parameters
    ----------
    code : str
        The code.
    under_test : bool
        Whether it is the code under test.
    results : dict of str to list of dict
        Part name to the rows its run wrote (parts that failed are missing).
    plan : Plan
        The run.

    Returns
    -------
    dict
        Column name to value (None for a cell of a part that did not run).
    """
    patch = capacity.EXPERIMENT.settings[plan.scale]["patch"]
    rep = get_representation(code)
    row: dict[str, Any] = {
        "representation": code,
        "under_test": under_test,
        "origin": representation_origin(code).describe(),
        "linear": is_linear(rep),
        "features": feature_count(code, patch),
    }
    stored = capacity_columns(results.get("capacity", []))
    row.update(stored if "capacity" in results else dict.fromkeys(stored))  # not run: empty, not "stores none"
    row.update(tracking_columns(results.get("tracking-cost", [])))
    row.update(mechanism_columns(results.get("mechanism", []), plan))
    partial = next(p for p in plan.parts[code] if p.name == "partial-training")
    row.update(partial_columns(results.get("partial-training", []), partial.settings))
    untrained = [r for r in results.get("generalisation", []) if r["subset"] == "untrained"]
    row["untrained_optimal_share"] = finite(untrained[0]["fitted_optimal_share"]) if untrained else None
    cost = results.get("code-cost", [])
    row["transform_seconds"] = cost[0]["seconds"] if cost else None
    row["transform_peak_mib"] = cost[0]["peak_bytes"] / 2**20 if cost else None
    return row


def mechanism_counts(plan: Plan) -> list[int]:
    """The state counts of the mechanism row, in increasing order.

    Parameters
    ----------
    plan : Plan
        The run.

    Returns
    -------
    list of int
        ``n_states_for_radius`` of each mechanism radius.
    """
    return sorted(n_states_for_radius(r) for r in plan.settings["mechanism_radius"])


def scorecard_columns(plan: Plan, rows: list[dict]) -> dict[str, str]:
    """The scorecard's columns, in order, each with what it holds in words.

    Parameters
    ----------
    plan : Plan
        The run (its settings name the counts in the words).
    rows : list of dict
        The rows; the capacity columns are those the rows have.

    Returns
    -------
    dict of str to str
        Column name to its description.
    """
    s = plan.settings
    scale = plan.scale
    track = tracking_cost.EXPERIMENT.settings[scale]
    start = state_label(track["optimal_start"])
    part = partial_training.EXPERIMENT.settings[scale]
    crit = {
        "": "relres <= 1e-6 over all targets, the paper's criterion",
        **{f"_{c}": f"the capacity experiment's criterion {c!r}" for c in criteria() if c != "paper"},
    }
    words: dict[str, str] = {
        "representation": "the code",
        "under_test": "the code under test (True) or a reference",
        "origin": "where the code comes from",
        "linear": "whether the code declares itself linear in the patch",
        "features": "features per state, (scale x patch side)^2",
    }
    for suffix, rule in crit.items():
        words[f"stored_states{suffix}"] = f"largest count of the capacity sweep stored ({rule}; N = 1, p = 0; 0: none)"
        words[f"stored_iterations{suffix}"] = "mean LSQR iterations to store that count (Table 1)"
        for n in TABLE1_STATES:
            key = f"iterations{suffix}_{n}"
            if any(key in row for row in rows):
                words[key] = f"LSQR iterations to store {n} values, a count of Table 1 (empty: not stored)"
    words.update(
        {
            "tracking_states": "largest count stored, where fitted value iteration is run "
            f"(N = {track['horizon']}, p = {track['p']:g}, Figure 7)",
            "tracking_optimal": f"whether the fitted policy's cost there from {start} equals the optimal one "
            f"from {start} (relative {FITTED_RTOL:g})",
            "tracking_next_states": "the next count of the capacity sweep",
            "tracking_next_cost": f"expected total cost of the fitted policy from {start} at the next count",
            "tracking_next_over_optimal_same_start": f"that cost over the optimal policy's from {start} "
            "(1: optimal; at p = 0.75 greedy is optimal from every feasible start, so above 1 is worse than greedy)",
            "tracking_next_optimal_all": "share of the feasible starts (optimal cost below the leaving penalty "
            f"{OUTSIDE_PENALTY:g}) from which the fitted policy is optimal at the next count",
            "tracking_next_median_over_optimal_all": "median over those starts of the fitted cost over the optimal "
            "cost from the same start",
            "tracking_next_worst_over_optimal_all": "the largest such ratio over those starts",
        }
    )
    for extraction in ("mosaic", "aligned"):
        for n in mechanism_counts(plan):
            bound = f"pixel bound d = {capacity.EXPERIMENT.settings[scale]['patch'] ** 2}"
            words[f"rank_{extraction}_{n}"] = (
                f"numerical rank of the {n}-state design matrix, {extraction} extraction"
                + (f" ({bound}; empty: the code has no transform_patches)" if extraction == "aligned" else "")
            )
            words[f"condition_{extraction}_{n}"] = f"its condition number ({extraction} extraction)"
    words.update(
        {
            "partial_optimal_greedy_suboptimal": "share of the greedy-suboptimal starts where fitted VI is optimal, "
            f"trained on {part['fraction']:g} of the states (R = {s['partial_radius']}, "
            f"N = {s['partial_horizon']}, p = {part['p']:g}, Figure 9)",
            "partial_optimal_all": "the same share over every feasible start",
            "untrained_optimal_share": "share of the untrained feasible starts where fitted VI is optimal "
            f"({s['generalisation_training_set']} training set of {s['generalisation_fraction']:g}, "
            f"R = {s['generalisation_radius']}, N = {s['generalisation_horizon']})",
            "transform_seconds": "seconds of one transform_image of the source's first image",
            "transform_peak_mib": "peak memory of that call traced by tracemalloc (MiB)",
        }
    )
    return words
