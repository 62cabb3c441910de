"""What a code costs by itself: the time and peak memory of one ``transform_image``.

For each representation, a fresh object codes the usable square of the first image of the
source once, as every run codes an image (BLAS on one thread; a code of one's own guarded, so
that whatever it does is one line), timed with ``time.perf_counter``; a second fresh object codes it again under
``tracemalloc``, whose peak, less what was traced before the call, is the memory the call
allocated through Python and NumPy (its result included; memory a compiled library allocates
by itself, such as BLAS's work buffers, is not traced). The two calls are apart because tracing
slows code that allocates many small objects several times over. Both objects are new, so a
code that fits itself to the image it sees (a learned dictionary, a PCA basis) pays for the fit
in both.

The scorecard (``natural-control scorecard``) runs it through the runner like any experiment, so
a rerun with the same settings reuses its rows; it is not one of the paper's experiments.
"""

from __future__ import annotations

import gc
import time
import tracemalloc

from ..engine.contract import Experiment
from ..experiments.shared.needs import no_estimate
from ..experiments.shared.settings import IMAGES, REPRESENTATION_LIST, SEED
from ..images import check_source, load_source
from ..reporting.plotting import figure
from ..representations import check_representation, representation_image, representation_with

NAME = "code-cost"
PAPER = "Beyond the paper"
TITLE = "Time and peak memory of one transform_image"
COLUMNS = ["representation", "image", "side", "scale", "seconds", "peak_bytes"]
SCHEMA = {
    "representations": REPRESENTATION_LIST.at(["whitened", "sparse-x4"]),
    "images": IMAGES.at("builtin"),
    "seed": SEED.at(0),
}


def validate(settings: dict) -> None:
    """The source and every code (a plug-in is probed), before the first unit.

    Parameters
    ----------
    settings : dict
        Resolved settings.

    Raises
    ------
    InputError
        For a source that names no images, or a code that cannot be used.
    """
    check_source(settings["images"])
    for name in settings["representations"]:
        check_representation(name)


def units(settings: dict) -> list[dict]:
    """One unit per representation.

    Parameters
    ----------
    settings : dict
        Resolved settings.

    Returns
    -------
    list of dict
        ``{"representation": name}`` in the settings' order.
    """
    return [{"representation": name} for name in settings["representations"]]


def cost(settings: dict, unit: dict) -> float:
    """Every unit codes one image twice, whatever the code: one share of the work each (the
    code's own time is what the unit measures, so it cannot be known before).
    """
    return 1.0


def traced_peak(call) -> int:
    """Bytes ``call()`` allocates at its peak, as ``tracemalloc`` traces them.

    Parameters
    ----------
    call : callable
        Called once without arguments; what it returns is dropped after the peak is read.

    Returns
    -------
    int
        The traced peak during the call less what was traced when it began (0 if less).
    """
    started = not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        before = tracemalloc.get_traced_memory()[0]
        result = call()
        peak = tracemalloc.get_traced_memory()[1]
        del result
    finally:
        if started:
            tracemalloc.stop()
    return max(int(peak - before), 0)


def run_unit(settings: dict, representation: str) -> list[dict]:
    """Time and peak memory of one ``transform_image`` of the source's first image.

    Parameters
    ----------
    settings : dict
        Resolved settings.
    representation : str
        The code.

    Returns
    -------
    list of dict
        One row of ``COLUMNS``.
    """
    image = load_source(settings["images"]).images[0]
    code = representation_with(representation, settings["seed"])
    gc.collect()
    started = time.perf_counter()
    representation_image(image, code)
    seconds = time.perf_counter() - started
    fresh = representation_with(representation, settings["seed"])
    gc.collect()
    peak = traced_peak(lambda: representation_image(image, fresh))
    return [
        {
            "representation": representation,
            "image": image.name,
            "side": image.usable_side,
            "scale": int(code.scale),
            "seconds": seconds,
            "peak_bytes": peak,
        }
    ]


def caption(tables: dict, settings: dict) -> str:
    """What the figure compares.

    Parameters
    ----------
    tables : dict
        ``{"rows": rows}``.
    settings : dict
        Resolved settings.

    Returns
    -------
    str
        One paragraph.
    """
    rows = tables["rows"]
    where = f"{rows[0]['image']} ({rows[0]['side']} x {rows[0]['side']} pixels)" if rows else settings["images"]
    return (
        f"Wall time (left) and peak memory traced by tracemalloc (right) of one transform_image of {where}, "
        f"one bar per code: {', '.join(settings['representations'])}. Each is a fresh object's first call, "
        "so a code that fits itself to the image pays for the fit; the memory counts what the call allocates "
        "through Python and NumPy, its result included."
    )


def plot(rows: list[dict], settings: dict):
    """Seconds and peak MiB per code, side by side.

    Parameters
    ----------
    rows : list of dict
        The run's rows.
    settings : dict
        Resolved settings.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (left, right) = figure(ncols=2, width=4.2, height=3.4)
    names = [r["representation"] for r in rows]
    for ax, values, label in (
        (left, [r["seconds"] for r in rows], "seconds"),
        (right, [r["peak_bytes"] / 2**20 for r in rows], "peak memory (MiB)"),
    ):
        ax.barh(range(len(rows)), values, color="tab:blue")
        ax.set_yticks(range(len(rows)), names, fontsize=8)
        ax.invert_yaxis()
        ax.set(xlabel=label)
    image = f"{rows[0]['image']}, {rows[0]['side']} x {rows[0]['side']}" if rows else settings["images"]
    fig.suptitle(f"{TITLE} ({image})", fontsize=10)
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
    cost=cost,
    needs=no_estimate,
    validate=validate,
)
