"""Experiment rows against the paper's numbers (SPEC) and against independent computation."""

import math

import pytest

from natural_control.engine.runner import resolve_settings
from natural_control.experiments import discounted, initial_states

from . import oracle

MOVE = {(0, 1): 0, (0, 0): 1, (1, 1): 2}


def test_initial_states_rows_match_oracle_and_paper():
    """Figure result6 (p = 0, R = 4): optimal from the oracle's state-by-state DP, greedy by
    following the greedy tracker step by step; SPEC's N = 30 optimum 10 from ((0,1),(0,0))."""
    settings = resolve_settings(initial_states.EXPERIMENT, "quick")
    assert settings["starts"] == [[[0, 1], [0, 0]], [[3, 0], [0, 0]], [[4, 0], [0, 0]]]
    assert (settings["radius"], settings["p"], settings["horizon"]) == (4, 0.0, 30)
    curve = oracle.value_curve(4, 0.0, 30)
    first_gap = {}
    for start in settings["starts"]:
        label = initial_states.state_label(start)
        rows = initial_states.run_unit(settings, label)
        (ax, ay), b = start
        i = oracle.index(4, (ax, ay), MOVE[tuple(b)])
        assert [r["horizon"] for r in rows] == list(range(1, 31))
        assert all(r["start"] == label and (r["ax"], r["ay"], r["bx"], r["by"]) == (ax, ay, *b) for r in rows)
        assert [r["optimal"] for r in rows] == pytest.approx([curve[h - 1][i] for h in range(1, 31)], rel=1e-12)
        greedy = [oracle.greedy_path_cost(4, (ax, ay), MOVE[tuple(b)], h) for h in range(1, 31)]
        assert [r["greedy"] for r in rows] == pytest.approx(greedy, rel=1e-12)
        first_gap[label] = next(r["horizon"] for r in rows if r["greedy"] > r["optimal"] + 1e-9)
        assert all(r["greedy"] >= r["optimal"] - 1e-9 for r in rows)
    near = {r["horizon"]: r for r in initial_states.run_unit(settings, "((0,1),(0,0))")}
    # SPEC: optimal 10 at N = 30; the greedy tracker, worked by hand: 1 + 0 + 0 from the start,
    # then nine loops (0,0)s -> (0,-1)d -> (0,-1)r costing 0 + 1 + 1: 19
    assert (near[30]["optimal"], near[30]["greedy"]) == (10, 19)
    # the paper: the farther the start, the longer greedy stays optimal (top pair until ~14)
    assert first_gap["((0,1),(0,0))"] < first_gap["((3,0),(0,0))"] < first_gap["((4,0),(0,0))"]
    assert 12 <= first_gap["((4,0),(0,0))"] <= 16


def test_discounted_rows_are_appendix_a3():
    """Every row against the appendix's closed forms, written out here: J* = (1 - a p)/det at
    ((0,1),(0,0)), J^G = (a + a^2 (1-p))/det at ((0,0),(0,0)), det = 1 - a p - a^3 (1-p)."""
    settings = resolve_settings(discounted.EXPERIMENT, "quick")
    rows = [row for unit in discounted.units(settings) for row in discounted.run_unit(settings, **unit)]
    assert len(rows) == len(settings["p"]) * len(settings["alpha"]) >= 100
    for r in rows:
        a, p = r["alpha"], r["p"]
        det = 1 - a * p - a**3 * (1 - p)
        assert r["optimal"] == pytest.approx((1 - a * p) / det, rel=1e-10)
        assert r["greedy"] == pytest.approx((a + a**2 * (1 - p)) / det, rel=1e-10)
        assert r["ratio"] == pytest.approx(a + a**2 / (1 - a * p), rel=1e-10)
        assert r["closed_form"] == pytest.approx(r["ratio"], rel=1e-10)
        assert r["limit"] == (pytest.approx(1 + 1 / (1 - p), rel=1e-12) if p < 1 else math.inf)  # p = 1 diverges
    # the paper's limits: 2 at p = 0 and 5 at p = 0.75 (ratio -> limit as alpha -> 1)
    limit = {r["p"]: r["limit"] for r in rows}
    assert limit[0.0] == 2 and limit[0.75] == 5
    for p in settings["p"]:
        ratios = [r["ratio"] for r in sorted((r for r in rows if r["p"] == p), key=lambda r: r["alpha"])]
        assert all(x < y for x, y in zip(ratios, ratios[1:])) and ratios[-1] < limit[p]
