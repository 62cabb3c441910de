"""The scorecard's figure, the capacity curves of every code, and its caption."""

from __future__ import annotations

import numpy as np

from ..experiments import capacity
from ..experiments.shared import storage
from ..reporting.plotting import figure, legend_outside
from ..representations import feature_count
from .columns import criteria, curve
from .parts import Plan


def caption(plan: Plan) -> str:
    """What the card's figure and table compare.

    Parameters
    ----------
    plan : Plan
        The run.

    Returns
    -------
    str
        One paragraph.
    """
    others = [c for c in plan.card_codes() if c not in plan.scored]
    s = plan.settings
    return (
        f"LSQR iterations for a linear network to store n cost-to-go values (N = 1, p = 0) against n, for the codes "
        f"under test, {', '.join(plan.scored)} (thick lines), and the reference codes {', '.join(others) or 'none'}, "
        f"all on {s['images']} at R = {', '.join(map(str, s['capacity_radius']))} ({plan.scale} scale). Filled "
        f"circles on each code's line: stored (relres <= {storage.STORED_RELRES:g}); crosses: not stored, at the "
        "iterations where LSQR stopped; dashed lines: each code's number of features (grey where codes share it). "
        "The table compares the same codes on every part of the paper's protocol."
    )


def plot(curves: dict[str, list[dict]], plan: Plan):
    """The card's capacity figure: iterations against states, one curve per code.

    Parameters
    ----------
    curves : dict of str to list of dict
        Each code of the card to its capacity rows (empty where capacity failed).
    plan : Plan
        The run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, its legend below the axes.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, (ax,) = figure(width=6.4, height=4.2)
    iterations, stored = criteria()["paper"]
    patch = capacity.EXPERIMENT.settings[plan.scale]["patch"]
    drawn, sharing = False, {}
    for k, code in enumerate(plan.card_codes()):
        colour = f"C{k}"
        mine = code in plan.scored
        points = curve(curves.get(code, []), iterations, stored)
        label = f"{code}{' (under test)' if mine else ''}, {feature_count(code, patch)} features"
        states = np.array([p[0] for p in points], dtype=float)
        iters = np.array([p[1] for p in points], dtype=float)
        ok = np.array([p[2] for p in points], dtype=bool)
        width, order = (2.8, 3) if mine else (1.2, 2)
        ax.plot(states[ok], iters[ok], "o-", color=colour, lw=width, ms=5, label=label, zorder=order)
        ax.plot(states[~ok], iters[~ok], "x", color=colour, ms=8, mew=2, zorder=order)
        sharing.setdefault(feature_count(code, patch), []).append(colour)
        drawn = drawn or bool(np.isfinite(iters).any())
    for count, colours in sharing.items():  # one line per feature count, grey where codes share it
        ax.axvline(count, color=colours[0] if len(colours) == 1 else "0.4", ls="--", lw=0.9)
    ax.plot([], [], "o", color="0.3", label="stored")
    ax.plot([], [], "x", color="0.3", mew=2, label="not stored")
    ax.set(
        xscale="log",
        yscale="log" if drawn else "linear",
        xlabel="number of stored cost-to-go values (states n)",
        ylabel="least-squares iterations",
        title=f"Capacity on {plan.settings['images']}, {plan.scale} scale",
    )
    plain = FuncFormatter(lambda v, _: f"{v:g}")
    for axis in (ax.xaxis, ax.yaxis):
        if drawn or axis is ax.xaxis:
            axis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(NullFormatter())
    legend_outside(fig, ax, fontsize=8)
    return fig
