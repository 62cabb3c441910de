"""Claims: verdicts from plain data, and every exact claim of the paper matched at quick scale."""

import csv
import math

import pytest

from natural_control.experiments import EXPERIMENTS, horizon, initial_states
from natural_control.experiments.schema import Integer, Setting, setting_text
from natural_control.reporting.claims import COLUMNS, Claim, at, check, format_setting

TABLES = {"rows": [{"p": 0.0, "horizon": 30, "optimal": 10.0, "control": "(1,0) or (0,1)", "fit": math.nan}]}


def verdict(claim, settings=None, paper_settings=None):
    settings = settings or {"images": "builtin", "radius": 4}
    return check([claim], "x", TABLES, settings, paper_settings or settings)[0]


@pytest.mark.parametrize(
    "claim,expected",
    [
        (Claim("exact", 10, at("optimal", p=0.0, horizon=30)), "match"),
        (Claim("off by one", 11, at("optimal", p=0.0)), "differs"),
        (Claim("within tolerance", 11, at("optimal", p=0.0), tolerance=1), "match"),
        (Claim("relative", 10.5, at("optimal", p=0.0), tolerance=0.1, relative=True), "match"),
        (Claim("above", 9, at("optimal", p=0.0), compare=">"), "match"),
        (Claim("below", 9, at("optimal", p=0.0), compare="<"), "differs"),
        (Claim("one of tied controls", "(0,1)", at("control", p=0.0)), "match"),
        (Claim("the tie itself", "(1,0) or (0,1)", at("control", p=0.0)), "match"),
        (Claim("another control", "(0,0)", at("control", p=0.0)), "differs"),
        (Claim("no such row", 1, at("optimal", p=0.5)), "not-run"),
        (Claim("nan is not measured", 1, at("fit", p=0.0)), "not-run"),
        (Claim("needs a setting", 10, at("optimal", p=0.0), requires={"radius": 42}), "not-run"),
    ],
)
def test_verdicts(claim, expected):
    assert verdict(claim)["verdict"] == expected


def test_notes_say_why():
    needs = Claim("r42", 1, at("optimal"), requires={"radius": 42})
    assert verdict(needs, paper_settings={"radius": 42})["note"] == "needs --scale paper"
    assert verdict(needs, paper_settings={"radius": 10})["note"] == "needs radius 42"
    fitted = verdict(Claim("fit", 10, at("optimal", p=0.0), fitted=True, ours=True))
    assert fitted["claim"] == "Ours: fit"
    assert "48 Geisler-Perry images; this run used builtin" in fitted["note"] and "our finding" in fitted["note"]


def test_settings_read_as_the_paper_writes_them():
    assert format_setting(list(range(1, 43))) == "1..42"
    assert format_setting([[243, 363], [1323, 1587]]) == "243, 363; 1323, 1587"
    assert format_setting([0.05, 0.1]) == "0.05, 0.1"
    assert setting_text(horizon.SCHEMA)("optimal_start", [[0, 1], [0, 0]]) == "((0,1),(0,0))"
    text = setting_text(initial_states.SCHEMA)  # states by their kind, whatever their name
    assert text("starts", [[[0, 1], [0, 0]], [[1, 1], [0, 0]]]) == "((0,1),(0,0)); ((1,1),(0,0))"
    assert text("radius", 10) == "10"
    assert setting_text({"start_here": Setting(Integer(0), "not a state")})("start_here", [1, 2]) == "1, 2"


def exact_claims():
    """(experiment, claim text as claims.csv writes it) of every claim that is not about a fitted network."""
    return [
        (name, f"Ours: {c.text}" if c.ours else c.text)
        for name, module in EXPERIMENTS.items()
        for c in getattr(module, "CLAIMS", [])
        if not c.fitted
    ]


def test_every_experiment_of_the_paper_states_claims():
    assert {name for name, _ in exact_claims()} >= {
        "horizon",
        "initial-states",
        "discounted",
        "all-initial-states",
        "partial-training",
    }


def test_reproduce_quick_matches_every_exact_claim(reproduced):
    with open(reproduced / "claims.csv", newline="") as file:
        reader = csv.DictReader(file)
        rows = list(reader)
    assert reader.fieldnames == COLUMNS
    by = {(r["experiment"], r["claim"]): r for r in rows}
    wanted = exact_claims()
    assert all(key in by for key in wanted)
    assert [(key, by[key]["verdict"]) for key in wanted if by[key]["verdict"] != "match"] == []
    assert by["partial-training", "greedy is suboptimal from 672 starts (R=10, N=400, p=0.4)"]["measured"] == "672"
    assert (
        by["all-initial-states", "greedy is suboptimal from 10880 of 21675 starts (R=42, N=200, p=0.4)"]["measured"]
        == "10880"
    )
    assert {r["verdict"] for r in rows} <= {"match", "differs", "not-run"}
    assert all(r["note"] for r in rows if r["verdict"] == "not-run")
