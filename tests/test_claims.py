"""Claims: verdicts from plain data, and every exact claim of the paper matched at quick scale."""

import csv
import math

import pytest

from natural_control.engine.kinds import Integer
from natural_control.engine.registry import EXPERIMENTS
from natural_control.engine.schema import Setting, setting_text
from natural_control.experiments import horizon, initial_states
from natural_control.reporting.claims import COLUMNS, KINDS, Claim, check, format_setting, kind_counts, value_at

from . import oracle

TABLES = {"rows": [{"p": 0.0, "horizon": 30, "optimal": 10.0, "control": "(1,0) or (0,1)", "fit": math.nan}]}


def verdict(claim, settings=None, paper_settings=None):
    settings = settings or {"images": "builtin", "radius": 4}
    return check([claim], "x", TABLES, settings, paper_settings or settings)[0]


@pytest.mark.parametrize(
    "claim,expected",
    [
        (Claim("exact", 10, value_at("optimal", p=0.0, horizon=30)), "match"),
        (Claim("off by one", 11, value_at("optimal", p=0.0)), "differs"),
        (Claim("within tolerance", 11, value_at("optimal", p=0.0), tolerance=1, why="w"), "match"),
        (Claim("relative", 10.5, value_at("optimal", p=0.0), tolerance=0.1, relative=True, why="w"), "match"),
        (Claim("above", 9, value_at("optimal", p=0.0), compare=">"), "match"),
        (Claim("below", 9, value_at("optimal", p=0.0), compare="<"), "differs"),
        (Claim("one of tied controls", "(0,1)", value_at("control", p=0.0)), "match"),
        (Claim("the tie itself", "(1,0) or (0,1)", value_at("control", p=0.0)), "match"),
        (Claim("another control", "(0,0)", value_at("control", p=0.0)), "differs"),
        (Claim("no such row", 1, value_at("optimal", p=0.5)), "not-run"),
        (Claim("nan is not measured", 1, value_at("fit", p=0.0)), "not-run"),
        (Claim("needs a setting", 10, value_at("optimal", p=0.0), requires={"radius": 42}), "not-run"),
    ],
)
def test_verdicts(claim, expected):
    assert verdict(claim)["verdict"] == expected


def test_notes_say_why():
    needs = Claim("r42", 1, value_at("optimal"), requires={"radius": 42})
    assert verdict(needs, paper_settings={"radius": 42})["note"] == "needs --scale paper"
    assert verdict(needs, paper_settings={"radius": 10})["note"] == "needs radius 42"
    fitted = verdict(Claim("fit", 10, value_at("optimal", p=0.0), fitted=True, ours=True))
    assert fitted["claim"] == "Ours: fit"
    assert "48 Geisler-Perry images; this run used builtin" in fitted["note"] and "our finding" in fitted["note"]


def test_kind_is_a_column_measured_unless_said():
    assert verdict(Claim("exact", 10, value_at("optimal", p=0.0)))["kind"] == "measured"
    assert verdict(Claim("rank", 10, value_at("optimal", p=0.0), kind="by-rank"))["kind"] == "by-rank"
    assert COLUMNS.index("kind") == COLUMNS.index("experiment") + 1
    with pytest.raises(ValueError, match="kind 'guessed' is not one of measured, by-construction, by-rank, derived"):
        Claim("x", 1, value_at("optimal"), kind="guessed")


def test_verdicts_are_counted_per_kind_measured_first():
    rows = [
        {"kind": kind, "verdict": v}
        for kind, v in [("derived", "match"), ("measured", "match"), ("measured", "differs"), ("by-rank", "match")]
    ]
    assert kind_counts(rows) == (
        "measured: 1 match, 1 differs, 0 not-run; by-rank: 1 match, 0 differs, 0 not-run; "
        "derived: 1 match, 0 differs, 0 not-run"
    )


def kinds() -> dict[tuple[str, str], str]:
    return {(name, c.text): c.kind for name, module in EXPERIMENTS.items() for c in module.claims}


def test_claims_that_cannot_come_out_otherwise_say_so():
    """The count the code selects, the arithmetic of two counts, and what rank alone decides."""
    by = kinds()
    assert set(by.values()) == set(KINDS)
    assert by["partial-training", "1031 of 1323 states form the 78% training set (R=10, N=400, p=0.4)"] == (
        "by-construction"
    )
    assert by["all-initial-states", "greedy is optimal from the remaining 10795 starts (R=42, N=200, p=0.4)"] == (
        "derived"
    )
    assert by[
        "capacity",
        "Table 1: whitened stores no count of the grid above 243: the next, 363, is more than its 361 features",
    ] == ("by-rank")
    assert by["iterations", "raw-x4 stores fewer than 400 cost-to-go values"] == "by-rank"
    assert by[
        "all-initial-states", "fitted VI (sparse-x64) is optimal from every feasible start (R=42, N=200, p=0.4)"
    ] == ("by-rank")
    assert by["tracking-cost", "fitted VI with sparse-x4 is optimal at 1323 states (N=30, p=0.75)"] == "by-rank"
    assert (
        by["tracking-cost", "fitted VI with sparse-x4 costs more than greedy from the same start at 1587 states"]
        == "measured"
    )
    assert by["capacity", "Table 1: sparse-x4 stores 1323 values in 2963 least-squares iterations"] == "measured"


def reads_no_run(claim: Claim) -> bool:
    """Whether the claim's reader gives a value with no table of a run at all."""
    try:
        return claim.read({}) is not None
    except (KeyError, TypeError, ValueError):  # it looked for a run's table
        return False


def test_a_claim_is_calculated_exactly_when_its_reader_reads_no_run():
    """A value that needs no run cannot be evidence a run gives (nor arithmetic of other claims,
    which read runs): ``calculated``; and a claim said ``calculated`` must need no run."""
    claims = [(name, c) for name, module in EXPERIMENTS.items() for c in module.claims]
    wrong = [(name, c.text, c.kind) for name, c in claims if reads_no_run(c) != (c.kind == "calculated")]
    assert wrong == []
    # the criterion allowances at R = 4, 10, 21, 42, the target chain's steady state and aperiodicity, and
    # the sparse codes' feature counts
    assert sum(c.kind == "calculated" for _, c in claims) == 7


@pytest.mark.parametrize("scale", ["quick", "paper"])
def test_no_claim_judging_a_count_above_its_codes_features_is_measured(scale):
    """Storing more values than a design matrix has columns cannot happen, so a correct run cannot
    find such a claim false: the readers say which code and count they judge (``reading``)."""
    from natural_control.representations import feature_count

    judged = [
        (name, claim.kind, code, count, feature_count(code, module.settings[scale]["patch"]))
        for name, module in EXPERIMENTS.items()
        for claim in module.claims
        for code, count in getattr(claim.read, "counts", ())
    ]
    assert len(judged) > 30  # the storage claims of capacity, iterations, table1-images
    assert [j for j in judged if j[3] > j[4] and j[1] == "measured"] == []
    assert {(j[0], j[2], j[3]) for j in judged if j[3] > j[4]} >= {
        ("capacity", "whitened", 363),
        ("capacity", "sparse-x4", 1587),
        ("table1-images", "sparse-x4", 1587),
        ("iterations", "raw", 507),
    }


def test_a_tolerance_needs_its_reason_and_the_note_shows_it():
    with pytest.raises(ValueError, match="a tolerance needs its reason"):
        Claim("x is 2", 2, lambda tables: 2.1, tolerance=0.5)
    claim = Claim("x is 2", 2, lambda tables: 2.1, tolerance=0.5, why="the paper rounds to the nearest one")
    [row] = check([claim], "e", {}, {}, {})
    assert (row["verdict"], row["note"]) == ("match", "tolerance ±0.5: the paper rounds to the nearest one")


def number(text: str) -> float | None:
    """A measured value of ``claims.csv`` as a number; None for text (a state, "true", empty)."""
    try:
        return float(text)
    except ValueError:
        return None


def test_no_real_valued_claim_is_decided_by_an_exact_tolerance(reproduced):
    """A real number equals the paper's only by chance: every claim this run measured as a
    non-integral number has a tolerance (with its reason) or is one-sided."""
    with open(reproduced / "claims.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    real = [
        r for r in rows if r["measured"] and r["measured"].lstrip("-").replace(".", "", 1).replace("e-", "").isdigit()
    ]
    real = [r for r in real if not float(r["measured"]).is_integer()]
    assert len(real) > 10
    assert [r["claim"] for r in real if r["tolerance"] == "exact"] == []
    assert all("tolerance " in r["note"] for r in real if r["tolerance"][0].isdigit() or r["tolerance"][0] == "±")


def test_a_claim_read_off_the_figures_one_image_says_so_and_one_over_every_image_names_them_all():
    from natural_control.experiments import partial_training

    settings = partial_training.EXPERIMENT.settings["quick"]
    first, *_ = settings["images"]
    rows = {
        r["claim"]: r["note"]
        for r in check(partial_training.CLAIMS, "partial-training", {"rows": []}, settings, settings)
    }
    figure = next(note for claim, note in rows.items() if "is optimal from all 672 greedy-suboptimal starts" in claim)
    assert f"this claim reads {first}, the first of the run's image sources" in figure
    every = next(note for claim, note in rows.items() if "Figure 9's result depends on the image" in claim)
    assert f"this run used {', '.join(settings['images'])}" in every


def test_the_guide_names_every_experiment_with_a_claim_that_reads_differs(reproduced):
    """docs/guide/claims.md lists the paper's statements that do not hold (in every run, or on
    some images): each experiment with a claim that differs in the quick run is among them."""
    import re
    from pathlib import Path

    guide = (Path(__file__).parents[1] / "docs" / "guide" / "claims.md").read_text()
    section = guide.split("## Where the paper's statements do not hold")[1].split("\n## ")[0]
    named = set(re.findall(r"`([a-z0-9-]+)`", section))
    with open(reproduced / "claims.csv", newline="") as file:
        differing = {r["experiment"] for r in csv.DictReader(file) if r["verdict"] == "differs"}
    assert differing and differing <= named


def test_on_the_papers_own_table_1_x4_is_not_the_code_closest_to_its_limit_by_either_reading():
    """By the paper's counts, sparse-x64's 21675 of 23104 features is nearer by ratio (0.938 against
    1323/1444 = 0.916) and whitened's 243 of 361 by difference (118 against 121)."""
    from natural_control.experiments import capacity
    from natural_control.experiments.shared.storage import TABLE1

    claims = [c for c in capacity.CLAIMS if "closer to its 1444 features" in c.text]
    paper = capacity.EXPERIMENT.settings["paper"]

    def verdicts(largest):
        table = [{"representation": n, "states": s, "criterion": "paper"} for n, s in largest.items()]
        return [(r["verdict"], r["measured"]) for r in check(claims, "capacity", {"table1": table}, paper, paper)]

    largest = {name: states for name, states, _ in TABLE1}  # each code's last row is its largest count
    assert verdicts(largest) == [("differs", "sparse-x64"), ("differs", "whitened")]
    assert verdicts({**largest, "sparse-x64": 19683, "whitened": 75}) == [("match", "sparse-x4")] * 2


def test_at_p_0_greedy_costs_twice_optimal_at_every_whole_number_of_cycles():
    from natural_control.experiments import horizon

    [claim] = [c for c in horizon.CLAIMS if "complete cycles" in c.text]
    rows = [{"p": 0.0, "horizon": n, "optimal": n // 3, "greedy": 2 * (n // 3) + (n % 3)} for n in range(1, 31)]
    settings = horizon.EXPERIMENT.settings["quick"]
    assert check([claim], "horizon", {"rows": rows}, settings, settings)[0]["verdict"] == "match"
    rows[5]["greedy"] += 1  # N = 6
    assert check([claim], "horizon", {"rows": rows}, settings, settings)[0]["measured"] == "1"


def test_raw_x4_cannot_store_any_count_the_grid_has_from_400_up():
    """Why "raw-x4 stores fewer than 400" is by-rank: the state counts 3 (2R + 1)^2 go from 363 to 507, and
    the raw-x4 mosaic design matrix (400-pixel patches) has rank below 507 at 507 and at 675 states."""
    import numpy as np

    from natural_control.model.task import n_states_for_radius
    from natural_control.representations import design_matrix

    assert [n_states_for_radius(r) for r in (5, 6)] == [363, 507]
    for n in (507, 675):
        phi = design_matrix("builtin", "raw-x4", n, patch=20, cache=None)
        assert phi.shape == (n, 1600) and np.linalg.matrix_rank(phi) < 507, n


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
        for c in module.claims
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


BAND = "for 0 < p < 1 the optimal cost lies between its curves for p = 0 and p = 1 (p = {}: the horizons N where it does not)"
RATIO = "Figure 7's exact columns show the greedy/optimal cost ratio 5 of p = 0.75 (N = 30)"


def band_leaves(p: float) -> str:
    """The horizons N = 1..30 at which the optimal cost from ((0,1),(0,0)) at ``p`` (R = 4) leaves
    the band of its p = 0 and p = 1 curves, by plain-Python dynamic programming."""
    at = oracle.index(4, (0, 1), 1)  # ((0,1),(0,0)), as the other tests index it
    low, mid, high = ([values[at] for values in oracle.value_curve(4, q, 30)] for q in (0.0, p, 1.0))
    out = [n + 1 for n, (a, b, c) in enumerate(zip(low, mid, high)) if not min(a, c) - 1e-9 <= b <= max(a, c) + 1e-9]
    return ", ".join(map(str, out)) or "none"


def greedy_suboptimal_share(p: float) -> float:
    """The share of feasible starts (R = 4, N = 30) from which greedy costs more than optimal, by
    plain-Python dynamic programming and policy evaluation."""
    optimal, _ = oracle.dynamic_programming(4, p, 30)
    greedy = oracle.evaluate(4, p, 30, [oracle.greedy_controls(4, p)] * 30)
    feasible = [(o, g) for o, g in zip(optimal, greedy) if o < 1e6]
    return sum(not math.isclose(g, o, rel_tol=1e-9) for o, g in feasible) / len(feasible)


def sequence_ties() -> str:
    """The horizons N = 2..30 at which greedy costs no more than optimal at p = 0 from Figure 1's start
    (the tracker on the target, whose last move was r: ((0,0),(0,1))), by plain Python: the greedy
    tracker followed step by step, the optimal values by dynamic programming."""
    at = oracle.index(4, (0, 0), 0)
    optimal = [values[at] for values in oracle.value_curve(4, 0.0, 30)]
    ties = [n for n in range(2, 31) if oracle.greedy_path_cost(4, (0, 0), 0, n) <= optimal[n - 1] + 1e-9]
    return ", ".join(map(str, ties)) or "none"


SEQUENCE = (
    "A greedy tracker will always be suboptimal for this sequence (Sec. 4.3, Figure 1: p = 0, from ((0,0),(0,1)), "
    "the tracker on the target before its s and d moves): the horizons N >= 2 of the sweep at which greedy costs "
    "no more than optimal"
)
SUBOPTIMAL = "greedy policies should be suboptimal (Sec. 3): at p = {:g} greedy is suboptimal from some feasible start (the share of them, N=30, R=4)"


def false_in_the_paper() -> dict:
    """The paper's exact statements that are false, and the values that show it, each by plain
    Python (beside Section 4.6's partition, whose counts ``partition_crossings`` finds): the optimal
    curve for 0 < p < 1 leaves the band of the p = 0 and p = 1 curves (the paper does not show
    these curves; at N = 4, 7, 10, 13 for p = 0.25, 4, 7 for 0.5 and 4 for 0.75); greedy is optimal
    from every feasible start at p = 0.5, 0.75 and 1 (R = 4, N = 30); and Figure 7's exact costs
    over 30 periods, 24.42 and 5.58, have the ratio 4.37, not the infinite-horizon 5; and from Figure
    1's start greedy ties with optimal over the sequence's own periods (N = 2, 3). Computed in
    the test that reads them, not when the module is collected (a second of dynamic programming)."""
    return {
        **{("horizon", BAND.format(p)): band_leaves(p) for p in (0.25, 0.5, 0.75)},
        **{
            ("horizon", SUBOPTIMAL.format(p)): "0"
            for p in (0.0, 0.25, 0.5, 0.75, 1.0)
            if greedy_suboptimal_share(p) == 0
        },
        ("tracking-cost", RATIO): pytest.approx(24.42 / 5.58, abs=0.01),
        ("horizon", SEQUENCE): sequence_ties(),
    }


PARTITION = (
    "the states with at least one non-negative coordinate of c - t are independent of those where the tracker is "
    "both behind and to the left of the target: the optimal policy never moves one into the other (R=10, N=400, p=0.4)",
    "where the tracker is both behind and to the left of the target it never reaches the other states (the paper: "
    "it never reaches the target) (R=10, N=400, p=0.4)",
)


def partition_crossings() -> tuple[str, str]:
    """Section 4.6's partition, transition by transition in plain Python: the starts of each side
    (a non-negative coordinate of c - t; both negative) that the exact optimal policy of some
    period moves to the other side."""
    radius, p, horizon = 10, 0.4, 400
    _, controls = oracle.dynamic_programming(radius, p, horizon)
    states = oracle.states(radius)
    ahead = [a[0] >= 0 or a[1] >= 0 for a, _ in states]
    counts = [0, 0]
    for i, (a, m) in enumerate(states):
        moved = any(
            j is not None and ahead[j] != ahead[i]
            for period in controls
            if period[i] >= 0
            for _, j in oracle.successors(radius, p, a, m, period[i])
        )
        counts[0 if ahead[i] else 1] += moved
    return str(counts[0]), str(counts[1])


def test_reproduce_quick_matches_every_exact_claim(reproduced):
    with open(reproduced / "claims.csv", newline="") as file:
        reader = csv.DictReader(file)
        rows = list(reader)
    assert reader.fieldnames == COLUMNS
    assert {(r["experiment"], r["claim"].removeprefix("Ours: ")): r["kind"] for r in rows} == kinds()
    by = {(r["experiment"], r["claim"]): r for r in rows}
    wanted = exact_claims()
    assert all(key in by for key in wanted)
    measured = {key: by[key]["measured"] for key in wanted if by[key]["verdict"] != "match"}
    false = {**false_in_the_paper(), **{("partial-training", c): n for c, n in zip(PARTITION, partition_crossings())}}
    assert {key: float(v) if key == ("tracking-cost", RATIO) else v for key, v in measured.items()} == false
    assert all(by[key]["verdict"] == "differs" for key in false)
    assert by["partial-training", "greedy is suboptimal from 672 starts (R=10, N=400, p=0.4)"]["measured"] == "672"
    assert (
        by["all-initial-states", "greedy is suboptimal from 10880 of 21675 starts (R=42, N=200, p=0.4)"]["measured"]
        == "10880"
    )
    assert {r["verdict"] for r in rows} <= {"match", "differs", "not-run"}
    assert all(r["note"] for r in rows if r["verdict"] == "not-run")


def test_fitted_vi_gives_the_dynamic_programming_curves_of_figures_5_and_6(reproduced):
    """The paper: both 'yielding identical results'; sparse-x4's 1444 features interpolate R = 4's 243 states."""
    with open(reproduced / "claims.csv", newline="") as file:
        by = {(r["experiment"], r["claim"][:8]): r for r in csv.DictReader(file)}
    for experiment, figure in (("horizon", "Figure 5"), ("initial-states", "Figure 6")):
        row = by[experiment, figure]
        assert "fitted VI (sparse-x4) and dynamic programming give the same optimal cost at every N" in row["claim"]
        assert (row["verdict"], row["measured"], row["kind"]) == ("match", "none", "by-rank")


def test_table1_rows_claim_the_largest_count_stored_where_the_sweep_holds_the_next():
    """A Table 1 row says its count is the code's largest: sparse-x16 storing 5547 too differs.
    Where the next count is more than the code's features (whitened's 363, sparse-x4's 1587), that
    half is by-rank on its own: it reads the next count's trials."""
    from natural_control.experiments import capacity

    claims = [c for c in capacity.CLAIMS if c.text.startswith("Table 1: the largest count") or "no count" in c.text]
    largest = {"sparse-x16": 5547, "sparse-x64": 21675}
    tables = {
        "rows": [
            {"representation": name, "image": "x", "states": n, "iterations": 9, "stored": False}
            for name, n in (("whitened", 363), ("sparse-x4", 1587))
        ],
        "table1": [{"representation": n, "states": s, "criterion": "paper"} for n, s in largest.items()],
    }
    paper, quick = capacity.EXPERIMENT.settings["paper"], capacity.EXPERIMENT.settings["quick"]
    verdicts = {r["claim"].split(" stores")[0]: r["verdict"] for r in check(claims, "capacity", tables, paper, paper)}
    assert verdicts == {
        "Table 1: whitened": "match",
        "Table 1: sparse-x4": "match",
        "Table 1: the largest count sparse-x16": "differs",
        "Table 1: the largest count sparse-x64": "match",
    }
    tables["rows"][0]["stored"] = True  # a run that stored more values than whitened has features
    assert check(claims[:1], "capacity", tables, paper, paper)[0]["verdict"] == "differs"
    quick_rows = check(claims, "capacity", tables, quick, paper)
    assert [r["verdict"] for r in quick_rows if "x16" in r["claim"] or "x64" in r["claim"]] == ["not-run"] * 2


def test_figure_3s_statements_read_the_curves_of_each_code():
    """Raw and whitened reach 363 (the grid's last count below 400), whitened needs an order of
    magnitude fewer iterations, raw-x4's best costs about as many as sparse-x4's best, 1323."""
    from natural_control.experiments import iterations

    def curve(name, counts):  # counts: {states: (iterations, stored)}
        return [
            {"representation": name, "image": "x", "states": n, "iterations": i, "stored": ok}
            for n, (i, ok) in counts.items()
        ]

    def verdicts(whitened_iterations):
        rows = [
            *curve("raw", {243: (900, True), 363: (3000, True), 507: (400, False)}),
            *curve("whitened", {243: (90, True), 363: (whitened_iterations, True), 507: (40, False)}),
            *curve("raw-x4", {363: (2000, True), 507: (900, False)}),
            *curve("sparse-x4", {1323: (2500, True), 1587: (900, False)}),
        ]
        paper = iterations.EXPERIMENT.settings["paper"]
        claims = iterations.CLAIMS[:7]  # each of raw and whitened: stores 363, and by rank not 507; then three
        return [r["verdict"] for r in check(claims, "iterations", {"rows": rows}, paper, paper)]

    assert verdicts(300) == ["match"] * 7
    assert verdicts(3000) == ["match"] * 4 + ["differs", "match", "match"]  # no faster than raw


def test_reproduce_lists_the_statements_no_claim_checks_each_with_its_reason(reproduced):
    import html
    import json

    with open(reproduced / "unchecked.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    assert rows and all(r["where"] and r["statement"] and r["reason"] for r in rows)
    assert any(r["where"] == "Sec. 3, Proposition 1" for r in rows)  # a proposition: no measurement checks it
    assert "unchecked.csv" in json.loads((reproduced / "claims.json").read_text())["files"]
    page = (reproduced / "index.html").read_text()
    assert "<h2>Statements not checked</h2>" in page
    assert all(html.escape(r["statement"]) in page and html.escape(r["reason"]) in page for r in rows)


@pytest.mark.parametrize("name", ["tracking-cost", "paper-solver"])
@pytest.mark.parametrize("change", [{"p": 0.5}, {"horizon": 20}])
def test_figure_7_claims_are_not_run_at_another_horizon_or_p(name, change):
    """Figure 7's claims are about N = 30 and p = 0.75: a run at other values does not check them."""
    module = EXPERIMENTS[name]
    figure7 = [c for c in module.claims if name == "tracking-cost" or "Figure 7" in c.text]  # all of tracking-cost
    assert figure7
    rows = check(figure7, name, {"rows": []}, {**module.settings["quick"], **change}, module.settings["paper"])
    assert {row["verdict"] for row in rows} == {"not-run"}
    assert all("needs --scale paper" in row["note"] for row in rows)  # its requires, not an empty sweep


def test_figure_6s_pairs_reach_the_stationary_policies_bottom_first_then_middle_then_top():
    from natural_control.experiments import initial_states

    [claim] = [c for c in initial_states.CLAIMS if "the bottom pair reaches" in c.text]
    settings = initial_states.EXPERIMENT.settings["quick"]

    def verdict(until):  # start -> the horizon up to which greedy costs the optimal amount
        rows = [
            {"start": start, "horizon": n, "optimal": 1.0, "greedy": 1.0 + (n > last)}
            for start, last in until.items()
            for n in range(1, 31)
        ]
        return check([claim], "initial-states", {"rows": rows}, settings, settings)[0]["verdict"]

    assert verdict({"((0,1),(0,0))": 5, "((3,0),(0,0))": 11, "((4,0),(0,0))": 14}) == "match"
    assert verdict({"((0,1),(0,0))": 12, "((3,0),(0,0))": 11, "((4,0),(0,0))": 14}) == "differs"


def test_tables_2_and_3_hold_at_every_p_of_appendix_a3_and_one_other_control_at_one_p_differs():
    settings = {name: setting.quick for name, setting in horizon.SCHEMA.items()}
    tables = {name: rows for name, (rows, _) in horizon.tables([], settings).items()}
    claims = [c for c in horizon.CLAIMS if c.text.startswith("Tables 2 and 3 are stationary")]
    assert len(claims) == 2
    assert [r["verdict"] for r in check(claims, "horizon", tables, settings, settings)] == ["match"] * 2
    for table in ("table2", "table3"):
        changed = {name: [dict(row) for row in rows] for name, rows in tables.items()}
        row = next(r for r in changed[table] if r["p"] == 0.5 and r["control"] == "(0,1)")
        row["control"] = "(0,0)"
        verdicts = [r["verdict"] for r in check(claims, "horizon", changed, settings, settings)]
        assert verdicts == (["differs", "match"] if table == "table2" else ["match", "differs"])


def test_the_chains_steady_state_and_aperiodicity_hold_at_the_papers_p_and_fail_where_they_should_not_hold():
    from natural_control.experiments import discounted

    claims = [c for c in discounted.CLAIMS if c.kind == "calculated"]
    assert [r["verdict"] for r in check(claims, "discounted", {}, {}, {})] == ["match", "match"]
    assert discounted._steady_state_gap(0.25) == pytest.approx(0.1)  # r has 1/(3 - 2p) = 0.4 at p = 0.25
    assert not discounted._aperiodic([0.0]) and not discounted._aperiodic([1.0])


def test_three_orders_of_magnitude_in_base_4_holds_on_the_papers_table_1_and_not_at_x16s_count():
    from natural_control.experiments import capacity

    (claim,) = [c for c in capacity.CLAIMS if "orders of magnitude" in c.text]
    settings = {"representations": ["whitened", "sparse-x64"]}

    def verdict(x64: int) -> str:
        rows = [
            {"representation": name, "states": n, "criterion": "paper"}
            for name, n in (("whitened", 243), ("sparse-x64", x64))
        ]
        return check([claim], "capacity", {"table1": rows}, settings, settings)[0]["verdict"]

    assert verdict(19683) == "match"  # log4(81) = 3.17
    assert verdict(5043) == "differs"  # log4(20.8) = 2.19


def test_over_figure_1s_four_grids_greedy_costs_more_and_a_tie_there_differs():
    (claim,) = [c for c in horizon.CLAIMS if c.text.startswith("over Figure 1's four grids")]
    row = {"p": 0.0, "horizon": 4, "optimal_at_sequence_start": 1.0, "greedy_at_sequence_start": 2.0}
    settings = {"p": [0.0]}
    assert check([claim], "horizon", {"rows": [row]}, settings, settings)[0]["verdict"] == "match"
    tie = {**row, "greedy_at_sequence_start": 1.0}
    assert check([claim], "horizon", {"rows": [tie]}, settings, settings)[0]["verdict"] == "differs"


def test_always_suboptimal_for_figure_1s_sequence_lists_the_horizons_where_greedy_ties():
    claim = next(c for c in horizon.CLAIMS if c.text.startswith("A greedy tracker will always be suboptimal"))
    rows = [
        {"p": 0.0, "horizon": n, "optimal_at_sequence_start": 1.0, "greedy_at_sequence_start": 1.0 + (n > 3)}
        for n in range(1, 7)
    ]
    settings = {"p": [0.0]}
    found = check([claim], "horizon", {"rows": rows}, settings, settings)[0]
    assert (found["verdict"], found["measured"]) == ("differs", "2, 3")  # N = 1 is left out
    always = [{**r, "greedy_at_sequence_start": 2.0} for r in rows]
    assert check([claim], "horizon", {"rows": always}, settings, settings)[0]["verdict"] == "match"
