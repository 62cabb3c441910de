"""Figures 7 and 9 with the paper's LSQR solver: each unit fits LSQR and the direct solver on the
same design matrix and compares their policies from every start."""

import csv
import json

from natural_control.engine.runner import resolve_settings
from natural_control.experiments import paper_solver
from natural_control.reporting.claims import check


def verdicts(rows, settings):
    found = check(paper_solver.CLAIMS, paper_solver.NAME, {"rows": rows}, settings, settings)
    return {r["claim"]: r for r in found}


def test_one_unit_per_figure_7_count_and_one_for_figure_9():
    settings = resolve_settings(paper_solver.EXPERIMENT, "quick", {})
    assert paper_solver.units(settings) == [
        {"figure": "7", "representation": "whitened", "states": 243},
        {"figure": "7", "representation": "sparse-x4", "states": 1323},
        {"figure": "9", "representation": "sparse-x4", "states": 1323},
    ]


def test_lsqr_and_the_direct_solver_on_figure_9s_training_set():
    """Figure 9's unit at R = 4: 78% of the states trained, LSQR iterations every period, and LSQR at
    1e-6 optimal from the same starts as the exact fit."""
    settings = resolve_settings(paper_solver.EXPERIMENT, "quick", {"partial_radius": "4", "partial_horizon": "30"})
    (row,) = paper_solver.run_unit(settings, "9", "sparse-x4", 243)
    assert (row["trained"], row["horizon"], row["p"]) == (189, 30, 0.4)  # 78% of the 243 states, one infeasible out
    assert row["iterations_mean"] > 1 and row["periods_at_maxit"] == 0
    assert row["fitted_optimal_share"] == row["direct_optimal_share"] and row["same_cost_share"] == 1
    capped = paper_solver.run_unit({**settings, "maxit": 3}, "9", "sparse-x4", 243)[0]
    assert capped["periods_at_maxit"] == 30 and capped["iterations_max"] == 3
    assert capped["fitted_optimal_share"] < capped["direct_optimal_share"]  # three iterations a period are too few


def test_the_claim_that_lsqr_loses_no_start_reads_differs_where_it_does():
    settings = resolve_settings(paper_solver.EXPERIMENT, "quick", {})
    row = {"figure": "7", "representation": "whitened", "states": 243, "start_optimal": True}
    same = [{**row, "fitted_optimal_share": 1.0, "direct_optimal_share": 1.0}]
    worse = [{**row, "fitted_optimal_share": 0.9, "direct_optimal_share": 1.0}]
    text = next(c.text for c in paper_solver.CLAIMS if c.ours)
    assert verdicts(same, settings)[f"Ours: {text}"]["verdict"] == "match"
    assert verdicts(worse, settings)[f"Ours: {text}"]["verdict"] == "differs"


def test_a_run_in_reproduce_writes_its_rows_and_claims(reproduced):
    with open(reproduced / "paper-solver.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert [(r["figure"], r["representation"], r["states"]) for r in rows] == [
        ("7", "whitened", "243"),
        ("9", "sparse-x4", "243"),
    ]
    manifest = json.loads((reproduced / "paper-solver.json").read_text())
    found = {c["claim"]: c["verdict"] for c in manifest["claims"]}
    assert (
        found[
            "Figure 7 with the paper's solver (LSQR, tol 1e-6): fitted VI with whitened is optimal at 243 states "
            "from ((0,1),(0,0)) (N=30, p=0.75)"
        ]
        == "match"
    )
    assert "LSQR iterations per period" in manifest["caption"]
