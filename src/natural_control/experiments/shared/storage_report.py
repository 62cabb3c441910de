"""What the storage trials' rows say (``storage`` runs them): the spread over images, the mean
curves by criterion, the readers the claims of `iterations`, `capacity` and `table1-images` use,
and the caption and figure the first two share.
"""

from __future__ import annotations

import numpy as np

from ...model.task import OUTSIDE_PENALTY, n_states_for_radius, radius_for_states
from ...reporting.claims import Claim, format_setting
from ...reporting.plotting import figure
from ...representations import REPRESENTATIONS
from .storage import CRITERIA, STORED_RELRES, feasible_tolerance

ITERATIONS_BAND = (
    "a band, not a precision: this run's images against the paper's mean over 48 Geisler-Perry images, whose "
    "spread the paper does not give; table1-images measures the spread over images at 361-pixel patches"
)
"""Why an iteration count is claimed within 25%: the reason every such claim shows."""


SPREAD = ["iterations_mean", "iterations_min", "iterations_max", "iterations_se"]
"""``spread``'s columns."""


def spread(counts: list[int]) -> dict[str, float | None]:
    """Mean, least and most of the iterations of several trials, and the mean's standard error
    (None without any: the direct solver; the error None below two trials).
    """
    if not counts:
        return dict.fromkeys(SPREAD, None)
    return {
        "iterations_mean": float(np.mean(counts)),
        "iterations_min": int(min(counts)),
        "iterations_max": int(max(counts)),
        "iterations_se": float(np.std(counts, ddof=1) / np.sqrt(len(counts))) if len(counts) > 1 else None,
    }


def mean_curves(rows: list[dict], criterion: str = "paper") -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per representation: state counts, iterations averaged over images, stored by all images,
    under ``criterion`` (a key of ``CRITERIA``).
    """
    iterations, verdict = CRITERIA[criterion]
    curves = {}
    for name in dict.fromkeys(r["representation"] for r in rows):
        mine = [r for r in rows if r["representation"] == name]
        states = np.array(sorted({r["states"] for r in mine}))
        iters = np.array(  # the direct solver has no iterations: NaN, not drawn
            [
                np.mean([np.nan if r[iterations] is None else r[iterations] for r in mine if r["states"] == n])
                for n in states
            ]
        )
        stored = np.array([all(r[verdict] for r in mine if r["states"] == n) for n in states])
        curves[name] = (states, iters, stored)
    return curves


def reading(read, *counts: tuple[str, int]):
    """``read``, marked with the ``(code, state count)`` pairs whose storage it judges (``counts``),
    so that a test can tell a claim about a count above its code's features from a measured one.
    """
    read.counts = counts
    return read


def at_count(name: str, states: int, what: str, criterion: str = "paper"):
    """Reader: ``"stored"`` (by every image) or mean ``"iterations"`` of ``name`` at ``states``,
    under ``criterion``.
    """

    def read(tables):
        curve = mean_curves(tables["rows"], criterion).get(name)
        if curve is None or states not in curve[0]:
            return None
        j = list(curve[0]).index(states)
        return bool(curve[2][j]) if what == "stored" else float(curve[1][j])

    return reading(read, (name, states))


def largest_count(
    name: str,
    states: int,
    features: int,
    text: str,
    read,
    stored: Claim | None,
    end: bool = False,
    prefix: str = "",
    **fields,
) -> list[Claim]:
    """The claim that ``states`` is the largest count ``name`` stores (``text``, read by ``read``).

    Where the grid's next count ``3 (2R + 1)^2`` is within the code's ``features``, one measured
    claim; where ``states`` is the ``end`` of the sweep, one measured claim that reads it alone.
    Where the next count is more than the features, only the lower half could fail, so the claim
    is split: ``stored``, the measured half (``states`` is stored; None where the caller claims it
    already), and the by-rank half (the next count is not), which no design matrix of
    ``features`` columns can store.
    ``prefix`` begins the by-rank half's text; ``fields`` go to every claim.
    """
    following = n_states_for_radius(radius_for_states(states) + 1)
    if end or following <= features:
        counts = [(name, states)] if end else [(name, states), (name, following)]
        return [Claim(text, states, reading(read, *counts), **fields)]
    note = f"{features} features give a design matrix of rank at most {features} < {following}"
    beyond = Claim(
        f"{prefix}{name} stores no count of the grid above {states}: the next, {following}, is more than its "
        f"{features} features",
        False,
        at_count(name, following, "stored"),
        **{**fields, "kind": "by-rank", "note": note},
    )
    return [*([stored] if stored else []), beyond]


def best_stored(name: str, criterion: str = "paper"):
    """Reader: the largest count ``name`` stores by every image in the sweep (0 if none), under ``criterion``."""

    def read(tables):
        curve = mean_curves(tables["rows"], criterion).get(name)
        return None if curve is None else int(curve[0][curve[2]].max(initial=0))

    return read


def criterion_changes(tables) -> str | None:
    """Reader: the codes whose largest stored count differs under the uniform criterion,
    ``"sparse-x16 5547 -> 5043"`` (``"; "`` between codes), ``"none"`` if none (None without rows).
    """
    rows = tables["rows"]
    if not rows:
        return None
    changes = [
        f"{name} {paper} -> {feasible}"
        for name in dict.fromkeys(r["representation"] for r in rows)
        if (paper := best_stored(name)(tables)) != (feasible := best_stored(name, "feasible")(tables))
    ]
    return "; ".join(changes) or "none"


def criterion_changes_claim(note: str = "") -> Claim:
    """Ours: the uniform criterion changes no code's largest stored count (``criterion_changes``)."""
    return Claim(
        "the uniform criterion changes no code's largest stored count (codes whose count changes: paper -> uniform)",
        "none",
        criterion_changes,
        fitted=True,
        ours=True,
        note=note,
    )


def iterations_ratio(name: str, states: int):
    """Reader: mean LSQR iterations of ``name`` at ``states`` under the uniform criterion over those
    under the paper's (None where either is missing, or with the direct solver).
    """

    def read(tables):
        paper = at_count(name, states, "iterations")(tables)
        feasible = at_count(name, states, "iterations", "feasible")(tables)
        if paper is None or feasible is None or not np.isfinite([paper, feasible]).all() or paper == 0:
            return None
        return feasible / paper

    return read


def lockstep_words(settings: dict) -> str:
    """How the trials ran, for a caption: each alone, or ``lockstep`` at a time in one lockstep LSQR."""
    if settings["lockstep"] == 1:
        return "Each trial ran alone."
    return (
        f"A code's consecutive trials ran {settings['lockstep']} at a time as one lockstep LSQR (each step's "
        "products of all of them together); their iterations agree with a trial alone to rounding."
    )


def caption(tables: dict, settings: dict, extra: str) -> str:
    images = settings["images"]
    source = f"averaged over {len(images)} image sources" if len(images) > 1 else f"on {images[0]}"
    allowed = " and ".join(
        f"{feasible_tolerance(r, settings['p'], settings['boundary'], STORED_RELRES):.1g} at R = {r}"
        for r in dict.fromkeys((min(settings["radius"]), max(settings["radius"])))
    )
    penalty = f"{OUTSIDE_PENALTY:.0e}".replace("e+0", "e")
    dominated = (
        f"The one target of {penalty} (the leaving-D penalty) dominates their norm, so on the feasible targets "
        f"that allows a relative residual up to {allowed}. "
        if settings["boundary"] == "reference"
        else "With constrained semantics every target is feasible. "
    )
    return (
        f"Least-squares (LSQR) iterations for a linear network to store n cost-to-go values (N = 1, p = "
        f"{settings['p']:g}), one curve per representation of {settings['patch']}x{settings['patch']}-pixel "
        f"patches, {source}"
        f"; run: {', '.join(settings['representations'])} at R = {format_setting(settings['radius'])}. "
        f"Stored means relative residual <= {STORED_RELRES:g} over all targets, the paper's criterion; the "
        f"dashed lines mark each code's number of features, the most values it can store. {dominated}"
        f"Dotted: the iterations to <= {STORED_RELRES:g} over the feasible targets (below {penalty}), the "
        f"uniform criterion (columns *_feasible); codes whose largest stored count it changes: "
        f"{criterion_changes(tables)}. {lockstep_words(settings)} {extra}"
    )


def plot(rows: list[dict], settings: dict, title: str):
    from matplotlib.ticker import FuncFormatter, NullFormatter, NullLocator

    from ...reporting.plotting import legend_outside

    fig, (ax,) = figure(width=7.0, height=5.0)
    colours = dict(zip(REPRESENTATIONS, ["tab:gray", "tab:brown", "tab:blue", "tab:orange", "tab:green", "tab:red"]))
    sharing: dict[int, list[str]] = {}  # feature count -> the codes that have it, one labelled line each
    uniform = mean_curves(rows, "feasible")
    for name, (states, iters, stored) in mean_curves(rows).items():
        colour = colours.get(name, "black")
        ax.plot(states[stored], iters[stored], "o-", color=colour, label=f"{name} (stored)")
        if (~stored).any():
            ax.plot(states[~stored], iters[~stored], "x", color=colour, ms=8, label=f"{name} (not stored)")
        _, iters_f, stored_f = uniform[name]
        ax.plot(
            states[stored_f], iters_f[stored_f], ":", color=colour, lw=1.2, label=f"{name} (stored, feasible targets)"
        )
        if (stored & ~stored_f).any():
            ax.plot(
                states[stored & ~stored_f],
                iters[stored & ~stored_f],
                "o",
                mfc="none",
                ms=11,
                color=colour,
                label=f"{name} (stored by the paper's criterion only)",
            )
        sharing.setdefault(next(r["features"] for r in rows if r["representation"] == name), []).append(name)
    line_colours = {f: colours.get(names[0], "black") if len(names) == 1 else "0.3" for f, names in sharing.items()}
    for features, colour in line_colours.items():
        ax.axvline(features, color=colour, ls="--", lw=0.8)
    counted = any(r["iterations"] is not None for r in rows)  # none with the direct solver
    ax.set(
        xscale="log",
        yscale="log" if counted else "linear",
        xlabel="number of stored cost-to-go values (states n)",
        ylabel="least-squares iterations" + (" (mean over images)" if len(settings["images"]) > 1 else ""),
        title=f"{title}\nrun: R = {format_setting(settings['radius'])} on {format_setting(settings['images'])}; "
        f"stored: relres <= {STORED_RELRES:g} over all targets; dotted: over the feasible targets",
    )
    top = ax.secondary_xaxis("top")  # the feature counts label their lines above the axes, where no curve runs
    top.set_ticks(list(sharing), [f"{', '.join(names)}: {features} features" for features, names in sharing.items()])
    top.xaxis.set_minor_locator(NullLocator())  # after the scale is set, which resets the secondary axis's ticks
    top.tick_params(axis="x", length=0, labelsize=7, labelrotation=90)
    for label, colour in zip(top.get_xticklabels(), line_colours.values()):
        label.set_color(colour)
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(NullFormatter())
    legend_outside(fig, ax, fontsize=8)
    return fig
