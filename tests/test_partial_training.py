"""Figure 9 over several image sources: the figure on the first, the counts of every one, and the
claims that compare them."""

import csv

import numpy as np
import pytest

from natural_control.experiments import partial_training
from natural_control.reporting.claims import check

from .plots import assert_texts_apart

ONE_IMAGE = {"rows": [], partial_training.IMAGES_TABLE: []}


def read_rows(folder, name):
    with open(folder / name, newline="") as file:
        return list(csv.DictReader(file))


def test_each_image_source_gets_its_counts_and_the_figure_those_of_the_first(reproduced):
    """The counts are recounted here from the state rows: per image, feasible starts, greedy-suboptimal
    ones, and where the fitted cost is the optimal one to 1e-6."""
    rows = read_rows(reproduced, "partial-training.csv")
    table = read_rows(reproduced, "partial-training-images.csv")
    assert [r["image"] for r in table] == ["builtin", "dead-leaves:800:1"]
    assert [r["figure"] for r in table] == ["True", "False"]
    for line in table:
        mine = [r for r in rows if r["image"] == line["image"]]
        optimal, greedy, fitted = (np.array([float(r[k]) for r in mine]) for k in ("optimal", "greedy", "fitted"))
        feasible = optimal < 1e6
        suboptimal = feasible & (np.abs(greedy - optimal) > 1e-9 * optimal)
        right = np.abs(fitted - optimal) <= 1e-6 * optimal
        assert int(line["feasible"]) == feasible.sum() == 1322
        assert int(line["greedy_suboptimal"]) == suboptimal.sum() == 672
        assert int(line["fitted_optimal"]) == (right & feasible).sum()
        assert int(line["fitted_optimal_greedy_suboptimal"]) == (right & suboptimal).sum()
        assert float(line["relres_max"]) == float(mine[0]["relres_max"]) < 1e-9
    assert [int(r["fitted_optimal_greedy_suboptimal"]) for r in table] == [672, 0]
    counts = {r["group"]: r for r in read_rows(reproduced, "partial-training-counts.csv")}
    assert counts["every start"]["fitted_optimal"] == table[0]["fitted_optimal"]


def test_the_figure_draws_the_first_source_and_a_panel_of_every_source(reproduced):
    rows = [
        {
            **r,
            **{k: float(r[k]) for k in ("optimal", "greedy", "fitted", "relres_max")},
            **{k: int(r[k]) for k in ("ax", "ay", "bx", "by")},
            "trained": r["trained"] == "True",
        }
        for r in read_rows(reproduced, "partial-training.csv")
    ]
    settings = {
        "representation": "sparse-x4",
        "radius": 10,
        "horizon": 400,
        "p": 0.4,
        "images": ["builtin", "dead-leaves:800:1"],
    }
    fig = partial_training.plot(rows, settings)
    assert len(fig.axes) == 4
    every = fig.axes[2]  # the figure's own image: 1322 feasible starts, not both images' 2644
    assert sum(len(line.get_xdata()) for line in every.get_lines() if line.get_linestyle() == "None") == 1322
    sources = fig.axes[3]
    at = {t.get_text(): y for t, y in zip(sources.get_yticklabels(), sources.get_yticks())}
    assert at == {"builtin": 1, "dead-leaves:800:1": 0}  # the figure's source on top
    assert [round(bar.get_width(), 6) for bar in sources.patches] == [1.0, 0.0]
    assert_texts_apart(fig)


def test_the_image_claims_read_match_in_the_quick_run(reproduced):
    claims = {r["claim"]: r for r in read_rows(reproduced, "claims.csv") if r["experiment"] == "partial-training"}
    for claim in partial_training.CLAIMS[-3:]:
        assert claims[f"Ours: {claim.text}"]["verdict"] == "match"


def image_table(*trials):
    """The per-image table of trials ``(greedy-suboptimal starts where fitted VI is optimal, relres_max)``, of 672."""
    return {
        "rows": [],
        partial_training.IMAGES_TABLE: [
            {
                "image": f"i{k}",
                "greedy_suboptimal": 672,
                "fitted_optimal_greedy_suboptimal": right,
                "relres_max": relres,
            }
            for k, (right, relres) in enumerate(trials)
        ],
    }


@pytest.mark.parametrize(
    "tables,verdicts",
    [
        (image_table((672, 1e-12), (0, 1e-13)), ["match", "match", "match"]),
        (image_table((672, 1e-12), (672, 1e-13)), ["differs", "match", "match"]),  # the same on every image
        (image_table((672, 1e-12), (300, 1e-13)), ["match", "differs", "match"]),  # some of the starts, not all
        (image_table((672, 1e-12), (0, 1e-3)), ["match", "match", "differs"]),  # one fit does not interpolate
        (ONE_IMAGE, ["not-run", "not-run", "not-run"]),
    ],
)
def test_the_image_claims_can_fail(tables, verdicts):
    settings = {"radius": 10, "horizon": 400, "p": 0.4, "images": ["builtin"]}
    rows = check(partial_training.CLAIMS[-3:], "partial-training", tables, settings, settings)
    assert [r["verdict"] for r in rows] == verdicts
