"""Table 1 (t1) over many images: each code's count of the paper's table and the next one, one LSQR
trial per image source that holds the count; mean, min and max iterations over the trials, and
LSQR's condition estimate beside them, the quantity that sets the count.

The paper's iterations are means over 48 images, and one image cannot check a mean: the counts
depend on the image by a factor of about 8. This experiment runs only the counts the table needs,
so that many images fit in the time capacity's whole sweep takes on one.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

from ..engine.contract import Experiment
from ..images import load_source
from ..infra.errors import InputError
from ..reporting.claims import Claim, format_setting, value_at
from ..reporting.plotting import figure, legend_outside
from ..representations import feature_count
from .shared import fitted, storage, storage_report
from .shared.settings import IMAGES, PATCH, REPRESENTATION_LIST, STATE_GROUPS
from .shared.storage import LARGEST_NOTES, STORAGE_SCHEMA, TABLE1, table1_rows
from .shared.storage_report import ITERATIONS_BAND, at_count, best_stored, largest_count
from .shared.task import fitting_cost

NAME = "table1-images"
PAPER = "Table 1"
TITLE = "Table 1 over many images: LSQR iterations to store each code's count"
PAPER_IMAGES = ["builtin", *(f"dead-leaves:2844:{seed}" for seed in range(8))]
SCHEMA = {
    "patch": PATCH.at(19),
    **STORAGE_SCHEMA,
    "representations": REPRESENTATION_LIST.at(
        ["whitened", "sparse-x4"], ["whitened", "sparse-x4", "sparse-x16", "sparse-x64"]
    ),
    "states": STATE_GROUPS.at([[243, 363], [1323, 1587]], [[243, 363], [1323, 1587], [5043, 5547], [19683, 21675]]),
    "images": IMAGES.many("image sources, one trial each at every count it holds").at(
        ["builtin", "dead-leaves:800:1", "dead-leaves:800:2"], PAPER_IMAGES
    ),
    "lockstep": STORAGE_SCHEMA["lockstep"].at(4, 8),
}
COLUMNS = [*storage.COLUMNS, "low_contrast"]
"""A trial's row: capacity's, and an image statistic of its states (``ImageSource.low_contrast``)."""
SUMMARY = f"{NAME}-summary"
TABLE_COLUMNS = [
    "representation",
    "states",
    "criterion",
    "images",
    "stored_by",
    *storage_report.SPREAD,
    "acond_mean",
]
"""``table1-images-summary.csv``: per code, count and criterion, the trials (``images``), how many of
them store the values, and the iterations (mean, least, most, the mean's standard error) and condition
estimate over the trials."""


def holds(image: str, states: int, patch: int) -> bool:
    """Whether the source ``image`` has room for ``states`` state patches (geometry only, no pixels)."""
    try:
        load_source(image).cells(states, patch)
    except InputError:
        return False
    return True


def trials(settings: dict) -> list[dict]:
    """Every trial: a code, an image source and a count it holds (a source's counts one after the other)."""
    return [
        {"representation": name, "image": image, "states": n}
        for name, counts in zip(settings["representations"], settings["states"])
        for image in settings["images"]
        for n in counts
        if holds(image, n, settings["patch"])
    ]


def units(settings: dict) -> list[dict]:
    return storage.group(trials(settings), settings["lockstep"])


def recipe(settings: dict, unit: dict) -> dict:
    """A storage unit's recipe (``storage.recipe``) for rows with ``low_contrast`` beside capacity's."""
    return storage.recipe(settings, unit, rows=NAME)


def run_unit(settings: dict, representation: str, **unit) -> list[dict]:
    rows = storage.run_unit(settings, representation, **unit)
    return [
        {**row, "low_contrast": load_source(row["image"]).low_contrast(row["states"], settings["patch"])}
        for row in rows
    ]


def validate(settings: dict) -> None:
    fitted.check_state_groups(settings)
    for image in settings["images"]:
        load_source(image)
    for counts in settings["states"]:
        for n in counts:
            if not any(holds(image, n, settings["patch"]) for image in settings["images"]):
                raise InputError(
                    f"no image source of {format_setting(settings['images'])} holds {n} states of "
                    f"{settings['patch']} x {settings['patch']} pixels; add a larger image or ask for fewer states."
                )
    storage.validate(settings, trials(settings))


def summary_rows(rows: list[dict]) -> list[dict]:
    """``TABLE_COLUMNS`` per code, count and criterion, in the order of the rows."""
    table = []
    for name, n in dict.fromkeys((r["representation"], r["states"]) for r in rows):
        mine = [r for r in rows if (r["representation"], r["states"]) == (name, n)]
        acond = [r["acond"] for r in mine if r["acond"] is not None]
        for criterion, (iterations, verdict) in storage.CRITERIA.items():
            counts = [r[iterations] for r in mine if r[iterations] is not None]
            table.append(
                {
                    "representation": name,
                    "states": n,
                    "criterion": criterion,
                    "images": len(mine),
                    "stored_by": sum(bool(r[verdict]) for r in mine),
                    **storage_report.spread(counts),
                    "acond_mean": float(np.mean(acond)) if acond else None,
                }
            )
    return table


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    return {SUMMARY: (summary_rows(rows), TABLE_COLUMNS)}


def rank_correlation(rows: list[dict], x: str = "acond", y: str = "iterations") -> float | None:
    """Spearman's rank correlation of ``x`` and ``y`` over the trials that store their values and have
    both (None below three, or where either is constant): the iterations of the others end at
    LSQR's normal-equations rule.
    """
    pairs = np.array([(r[x], r[y]) for r in rows if r["stored"] and r[x] is not None and r[y] is not None], dtype=float)
    if len(pairs) < 3 or (pairs.min(axis=0) == pairs.max(axis=0)).any():
        return None
    return float(spearmanr(pairs[:, 0], pairs[:, 1]).statistic)


def within_range(name: str, states: int, iterations: int):
    """Reader: whether the paper's mean ``iterations`` lies between the least and the most iterations over
    the trials of ``name`` at ``states`` (the summary's paper-criterion row; None with fewer than two trials).
    """
    where = {"representation": name, "states": states, "criterion": "paper"}
    trials, least, most = (
        value_at(column, SUMMARY, **where) for column in ("images", "iterations_min", "iterations_max")
    )

    def read(tables):
        if (trials(tables) or 0) < 2 or least(tables) is None:
            return None
        return least(tables) <= iterations <= most(tables)

    return read


def standard_errors_off(name: str, states: int, iterations: int):
    """Reader: how many standard errors of the mean over images the paper's mean ``iterations`` lies
    from ours (the summary's paper-criterion row; None below two trials or with no spread).
    """
    where = {"representation": name, "states": states, "criterion": "paper"}
    mean, error = (value_at(column, SUMMARY, **where) for column in ("iterations_mean", "iterations_se"))

    def read(tables):
        m, se = mean(tables), error(tables)
        return abs(iterations - m) / se if m is not None and se else None

    return read


def correlations(rows: list[dict], x: str) -> dict[str, float]:
    """Per code and stored count with three trials or more: Spearman's correlation of the iterations with ``x``."""
    found = {}
    for name, n in dict.fromkeys((r["representation"], r["states"]) for r in rows):
        rho = rank_correlation([r for r in rows if (r["representation"], r["states"]) == (name, n)], x)
        if rho is not None:
            found[f"{name} at {n}"] = rho
    return found


def group_correlations(rows: list[dict], x: str) -> str:
    """``correlations`` as the caption writes them."""
    found = correlations(rows, x)
    return ", ".join(f"{group}: {rho:.2f}" for group, rho in found.items()) or "no count with three stored trials"


def _flatness_predicts(tables) -> float | None:
    """Reader: the largest, over codes and counts, of Spearman's correlation of the iterations with
    ``low_contrast`` (None without a count of three stored trials).
    """
    found = correlations(tables["rows"], "low_contrast")
    return max(found.values()) if found else None


def _claims(name: str, states: int, iterations: int, largest: bool) -> list[Claim]:
    needs = {"representations": [name]}
    stored = Claim(
        f"Table 1 over images: every image stores {name}'s {states} values",
        True,
        at_count(name, states, "stored"),
        requires=needs,
        fitted=True,
    )
    note = "; ".join(filter(None, ["among the counts run: this one and the next", LARGEST_NOTES.get(name)]))
    return [
        *(
            largest_count(
                name,
                states,
                feature_count(name, SCHEMA["patch"].quick),
                f"Table 1 over images: the largest count {name} stores by every image is {states}",
                best_stored(name),
                stored,
                prefix="Table 1 over images: ",
                requires=needs,
                fitted=True,
                note=note,
            )
            if largest
            else []
        ),
        Claim(
            f"Table 1 over images: {name} stores {states} values in {iterations} LSQR iterations (mean over images)",
            iterations,
            at_count(name, states, "iterations"),
            tolerance=0.25,
            relative=True,
            why=ITERATIONS_BAND,
            requires=needs,
            fitted=True,
        ),
        Claim(
            f"Table 1 over images: the paper's mean of {iterations} iterations for {name} at {states} lies within "
            "the range over images",
            True,
            within_range(name, states, iterations),
            requires=needs,
            fitted=True,
            ours=True,
        ),
        Claim(
            f"Table 1 over images: the paper's mean of {iterations} iterations for {name} at {states} lies within "
            "two standard errors of our mean over images (how many it lies off)",
            2,
            standard_errors_off(name, states, iterations),
            compare="<",
            requires=needs,
            fitted=True,
            ours=True,
            note="the standard error of the mean over the images run (table1-images-summary.csv's iterations_se); "
            "the paper's 48 Geisler-Perry images are other images than ours",
        ),
    ]


def _widest_spread(tables) -> float | None:
    """Reader: over each code and count with two stored trials or more, the largest ratio of the
    most LSQR iterations to the least (None without such a count).
    """
    groups: dict[tuple, list[int]] = {}
    for r in tables["rows"]:
        if r["stored"] and r["iterations"]:
            groups.setdefault((r["representation"], r["states"]), []).append(r["iterations"])
    ratios = [max(found) / min(found) for found in groups.values() if len(found) > 1]
    return max(ratios) if ratios else None


CLAIMS = [
    *(
        claim
        for name, states, iterations, largest in table1_rows()
        for claim in _claims(name, states, iterations, largest)
    ),
    Claim(
        "LSQR's iterations at one code and count spread over images by more than the 25% band the Table 1 "
        "claims allow (the widest ratio of most to least iterations over the images run)",
        1.25 / 0.75,
        _widest_spread,
        compare=">",
        fitted=True,
        ours=True,
        note="where this matches, a Table 1 iteration claim's verdict on one image says which image more than "
        "whether the paper's mean holds; the range over images is claimed beside each mean",
    ),
    Claim(
        "what predicts an image's count: the flatter its flattest state patches, the more LSQR iterations: "
        "Spearman's correlation of iterations with low_contrast is negative within every code and count with "
        "three stored trials or more (the largest of them)",
        0,
        _flatness_predicts,
        compare="<",
        fitted=True,
        ours=True,
        note="low_contrast: the 5th percentile of the states' patch contrast over its median, measured on the "
        "image before any LSQR run, unlike LSQR's own condition estimate",
    ),
]


def caption(tables: dict, settings: dict) -> str:
    rows = tables["rows"]
    trials = {
        f"{r['representation']} at {r['states']}": sorted({u["image"] for u in rows if u["states"] == r["states"]})
        for r in rows
    }
    fewer = [f"{key} ({len(images)})" for key, images in trials.items() if len(images) < len(settings["images"])]
    rho = rank_correlation(rows)
    return (
        f"LSQR iterations to store n cost-to-go values (N = 1, p = {settings['p']:g}, relres <= "
        f"{storage.STORED_RELRES:g} over all targets, the paper's criterion) of {settings['patch']}x"
        f"{settings['patch']}-pixel patches, one trial per image source: {format_setting(settings['images'])}. "
        "Left: every trial's iterations at each code's count of Table 1 and the next (open markers: not stored), "
        "the mean over trials as a bar and the paper's mean over 48 images as a star. Right: the same trials' "
        "iterations against LSQR's running estimate of the design matrix's condition number (acond), "
        f"Spearman's rank correlation over the stored trials {'n/a' if rho is None else f'{rho:.2f}'} (a "
        "description, not a claim: LSQR accumulates acond over the very iterations it is set against); within "
        f"each code and count: {group_correlations(rows, 'acond')}. Of the image statistics, the flatness of the "
        "flattest states' patches (low_contrast: the 5th percentile of patch contrast over its median, low where "
        f"patches are nearly flat) gives within each code and count: {group_correlations(rows, 'low_contrast')} "
        "(a negative value: flatter patches, more iterations). "
        + (
            f"Counts not every source holds (trials): {', '.join(fewer)}. "
            if fewer
            else "Every source holds every count. "
        )
        + storage_report.lockstep_words(settings)
        + " table1-images-summary.csv gives mean, min and max over the trials by each criterion."
    )


def plot(rows: list[dict], settings: dict):
    fig, (left, right) = figure(ncols=2, width=10.0, height=4.6)
    images = list(dict.fromkeys(r["image"] for r in rows))
    markers = dict(zip(images, "osD^v<>ph*"))
    colours = {name: f"C{k}" for k, name in enumerate(dict.fromkeys(r["representation"] for r in rows))}
    groups = list(dict.fromkeys((r["representation"], r["states"]) for r in rows))
    paper = {(name, n): iterations for name, n, iterations in TABLE1}
    for x, (name, n) in enumerate(groups):
        mine = [r for r in rows if (r["representation"], r["states"]) == (name, n)]
        counts = [r["iterations"] for r in mine if r["iterations"] is not None]
        if counts:
            left.bar(x, np.mean(counts), 0.7, color=colours[name], alpha=0.3)
        for j, r in enumerate(mine):
            if r["iterations"] is None:
                continue
            left.plot(
                x + 0.5 * (j / max(1, len(mine) - 1) - 0.5) * 0.6,
                r["iterations"],
                markers[r["image"]],
                color=colours[name],
                mfc=colours[name] if r["stored"] else "none",
                ms=6,
            )
        if (name, n) in paper:
            left.plot(x, paper[name, n], "*", color="black", ms=12)
    left.set_xticks(range(len(groups)), [f"{name}\n{n}" for name, n in groups], fontsize=8)
    left.set(yscale="log", ylabel="LSQR iterations", title="per trial; bar: mean; star: the paper's mean")
    for name in colours:
        mine = [r for r in rows if r["representation"] == name and r["acond"] is not None and r["iterations"]]
        right.plot([], [], "o", color=colours[name], label=name)
        for r in mine:
            right.plot(
                r["acond"],
                r["iterations"],
                markers[r["image"]],
                color=colours[name],
                mfc=colours[name] if r["stored"] else "none",
                ms=6,
            )
    for image in images:
        right.plot([], [], markers[image], color="0.5", label=image)
    right.plot([], [], "o", color="0.5", mfc="none", label="open: not stored")
    right.plot([], [], "*", color="black", ms=10, label="the paper's mean (48 images)")
    right.set(
        xscale="log",
        yscale="log",
        xlabel="LSQR's condition estimate acond",
        ylabel="LSQR iterations",
        title="iterations against the condition estimate",
    )
    legend_outside(fig, right, fontsize=8)
    fig.suptitle(f"{TITLE}\n{settings['patch']}x{settings['patch']}-pixel patches, N = 1, p = {settings['p']:g}")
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
    needs=storage.needs,
    claims=CLAIMS,
    tables=tables,
    validate=validate,
    recipe=recipe,
)
