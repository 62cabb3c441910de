"""Shared by `iterations` (figure result1) and `capacity` (figure result2, table t1): how many
least-squares iterations a linear network needs to store n cost-to-go values (N = 1, p = 0),
for each representation, image source and state count."""

from __future__ import annotations

import numpy as np

from ..infra.errors import InputError
from ..learning.fvi import fitted_value_iteration
from ..model.task import TrackingTask, n_states_for_radius, radius_for_states, validate_parameters
from ..reporting.claims import format_setting
from ..reporting.plotting import figure
from ..representations import OPERATORS, REPRESENTATIONS, check_operator, design_operator
from .fitted import check_units
from .schema import BOUNDARY, EXTRACTION, HORIZON, MAXIT, SEED, SOLVER, TOL, Choice, P, Setting

COLUMNS = ["representation", "image", "patch", "states", "features", "iterations", "relres", "stored"]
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
}
"""Settings of every storage sweep (capacity, iterations): one period of LSQR fits from a zero cost-to-go."""
STORED_RELRES = 1e-6


def validate(settings: dict) -> None:
    for radius in settings["radius"]:
        validate_parameters(radius, settings["p"], settings["boundary"])
    check_operator(settings["operator"])
    if settings["operator"] == "structured" and settings["solver"] != "lsqr":
        raise InputError("the structured operator needs the lsqr solver; use operator 'dense' or 'auto'.")
    check_units(
        settings,
        [(unit["image"], unit["representation"], unit["states"]) for unit in units(settings)],
        work="least squares of the stored values",
    )


def units(settings: dict) -> list[dict]:
    return [
        {"representation": name, "image": image, "states": n_states_for_radius(radius)}
        for name in settings["representations"]
        for image in settings["images"]
        for radius in settings["radius"]
    ]


def run_unit(settings: dict, representation: str, image: str, states: int) -> list[dict]:
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    operator = settings["operator"] if settings["solver"] == "lsqr" else "dense"
    phi = design_operator(
        image,
        representation,
        states,
        patch=settings["patch"],
        extraction=settings["extraction"],
        seed=settings["seed"],
        operator=operator,
    )
    fit = fitted_value_iteration(
        task, phi, settings["horizon"], solver=settings["solver"], tol=settings["tol"], maxit=settings["maxit"]
    )
    relres = float(fit.relres.max())
    return [
        {
            "representation": representation,
            "image": image,
            "patch": settings["patch"],
            "states": states,
            "features": phi.shape[1],
            "iterations": fit.total_iterations,
            "relres": relres,
            "stored": relres <= STORED_RELRES,
        }
    ]


def mean_curves(rows: list[dict]) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per representation: state counts, iterations averaged over images, stored by all images."""
    curves = {}
    for name in dict.fromkeys(r["representation"] for r in rows):
        mine = [r for r in rows if r["representation"] == name]
        states = np.array(sorted({r["states"] for r in mine}))
        iters = np.array(  # the direct solver has no iterations: NaN, not drawn
            [
                np.mean([np.nan if r["iterations"] is None else r["iterations"] for r in mine if r["states"] == n])
                for n in states
            ]
        )
        stored = np.array([all(r["stored"] for r in mine if r["states"] == n) for n in states])
        curves[name] = (states, iters, stored)
    return curves


def at_count(name: str, states: int, what: str):
    """Reader: ``"stored"`` (by every image) or mean ``"iterations"`` of ``name`` at ``states``."""

    def read(tables):
        curve = mean_curves(tables["rows"]).get(name)
        if curve is None or states not in curve[0]:
            return None
        j = list(curve[0]).index(states)
        return bool(curve[2][j]) if what == "stored" else float(curve[1][j])

    return read


def best_stored(name: str):
    """Reader: the largest count ``name`` stores by every image in the sweep (0 if none)."""

    def read(tables):
        curve = mean_curves(tables["rows"]).get(name)
        return None if curve is None else int(curve[0][curve[2]].max(initial=0))

    return read


def caption(tables: dict, settings: dict, extra: str) -> str:
    images = settings["images"]
    source = f"averaged over {len(images)} image sources" if len(images) > 1 else f"on {images[0]}"
    return (
        f"Least-squares (LSQR) iterations for a linear network to store n cost-to-go values (N = 1, p = "
        f"{settings['p']:g}), one curve per representation of {settings['patch']}x{settings['patch']}-pixel "
        f"patches, {source}"
        f"; run: {', '.join(settings['representations'])} at R = {format_setting(settings['radius'])}. "
        f"Stored means relative residual <= {STORED_RELRES:g}; the dashed lines mark each code's number of "
        f"features, the most values it can store. {extra}"
    )


def plot(rows: list[dict], settings: dict, title: str):
    from matplotlib.ticker import FuncFormatter, NullFormatter, NullLocator

    from ..reporting.plotting import legend_outside

    fig, (ax,) = figure(width=7.0, height=5.0)
    colours = dict(zip(REPRESENTATIONS, ["tab:gray", "tab:brown", "tab:blue", "tab:orange", "tab:green", "tab:red"]))
    sharing: dict[int, list[str]] = {}  # feature count -> the codes that have it, one labelled line each
    for name, (states, iters, stored) in mean_curves(rows).items():
        colour = colours.get(name, "black")
        ax.plot(states[stored], iters[stored], "o-", color=colour, label=f"{name} (stored)")
        if (~stored).any():
            ax.plot(states[~stored], iters[~stored], "x", color=colour, ms=8, label=f"{name} (not stored)")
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
        f"stored: relres <= {STORED_RELRES:g}",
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
