"""One figure style for every experiment: legible at paper size."""

from __future__ import annotations

STYLE = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
}
OPTIMAL = {"color": "tab:blue", "marker": "o", "markerfacecolor": "none", "linestyle": "none", "label": "optimal"}
GREEDY = {"color": "tab:red", "marker": "+", "markersize": 8, "linestyle": "none", "label": "greedy"}
FITTED = {"color": "black", "marker": "x", "markersize": 5, "linestyle": "none", "label": "fitted VI"}


def figure(ncols: int = 1, width: float = 5.5, height: float = 4.0):
    """A new figure with ``ncols`` axes in the package style; returns (figure, list of axes)."""
    import matplotlib  # imported when a figure is made, so that running or listing experiments starts fast

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False, layout="constrained")
    return fig, list(axes.ravel())


def legend_outside(fig, ax, **kwargs):
    """The curves of ``ax`` in one legend below the figure's axes, where it covers no data."""
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))  # a label shared by several artists is listed once
    return fig.legend(
        list(unique.values()), list(unique), loc="outside lower center", ncols=min(len(unique), 3), **kwargs
    )
