"""index.html as a reproduction report, parsed as a reader's browser would."""

import csv
import html
import re
from html.parser import HTMLParser

from natural_control.engine.compound import State
from natural_control.engine.registry import EXPERIMENTS
from natural_control.engine.runner import missing_requirements
from natural_control.reporting.claims import COLUMNS, KINDS
from natural_control.reporting.report import findings_html

from .plots import assert_texts_apart, assert_texts_clear_of_lines

REPR = re.compile(r"np\.\w+\(|array\(|PosixPath\(|<object |\bdtype\(")


class Page(HTMLParser):
    """Sections by id, each with its headings, paragraphs by class, images and table count."""

    def __init__(self):
        super().__init__()
        self.sections, self.current, self.tag, self.tables_before_sections = {}, None, [], 0
        self.classes = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self.current = self.sections.setdefault(attrs["id"], {"h2": "", "caption": "", "tables": 0, "img": []})
        elif tag == "table":
            if self.current is None:
                self.tables_before_sections += 1
                self.classes.append(attrs.get("class"))
            else:
                self.current["tables"] += 1
        elif tag == "img" and self.current is not None:
            self.current["img"].append(attrs["src"])
        self.tag.append((tag, attrs.get("class")))

    def handle_endtag(self, tag):
        if tag == "section":
            self.current = None
        while self.tag and self.tag.pop()[0] != tag:
            pass

    def handle_data(self, data):
        if self.current is not None and self.tag:
            tag, cls = self.tag[-1]
            if tag in ("h2", "small"):
                self.current["h2"] += data
            elif tag == "p" and cls == "caption":
                self.current["caption"] += data


def test_index_is_a_report(reproduced):
    text = (reproduced / "index.html").read_text()
    page = Page()
    page.feed(text)
    assert "claims" in page.classes and "meta" in page.classes
    for field in ("scale", "a reduced run", "images", "date", "machine", "usable CPUs", "memory budget"):
        assert field in text
    ran = [name for name, module in EXPERIMENTS.items() if not missing_requirements(module)]
    for name in ran:
        section = page.sections[name]
        paper = EXPERIMENTS[name].paper
        assert section["h2"].startswith(paper), (name, section["h2"])
        assert len(section["caption"].split(". ")) >= 2, name
        settings, schema = EXPERIMENTS[name].settings["quick"], EXPERIMENTS[name].schema
        for key in [k for k in settings if isinstance(schema[k].kind, State)]:  # captions name every start state
            assert schema[key].kind.text(settings[key]) in section["caption"], (name, key)
            assert f"<th>{key.replace('_', '-')}</th><td>{schema[key].kind.text(settings[key])}</td>" in text
        assert section["tables"] >= 2 and f"{name}.png" in section["img"]  # settings and data
        assert f"href='{name}.csv'" in text
    with open(reproduced / "claims.csv", newline="") as file:
        claims = list(csv.DictReader(file))
    for name in set(EXPERIMENTS) - set(ran):  # a skipped experiment's statements are listed, each saying why
        assert f"<b>{name}</b>: skipped, it needs" in text
        mine = [(c["verdict"], c["note"].split(",")[0]) for c in claims if c["experiment"] == name]
        assert mine == [("not-run", "skipped: it needs stable_baselines3")] * len(EXPERIMENTS[name].claims)
    order = [
        text.index(f"<section id='{name}'>")
        for name in (
            "iterations",
            "capacity",
            "table1-images",  # Table 1 alone: after Figure 4, which it sums up
            "horizon",
            "initial-states",
            "tracking-cost",
            "all-initial-states",
            "partial-training",
            "discounted",
        )
    ]
    assert order == sorted(order)
    assert not REPR.search(text), REPR.search(text)


def test_report_opens_with_the_findings_and_counts_measured_claims_apart(reproduced):
    text = (reproduced / "index.html").read_text()
    with open(reproduced / "claims.csv", newline="") as file:
        claims = list(csv.DictReader(file))
    start, end = text.index("<section id='findings'>"), text.index("</section>")
    assert start < text.index("<table class=meta>") < text.index("<h2>Claims</h2>")
    assert end < min(text.index(f"<section id='{name}'>") for name in ("horizon", "mechanism"))
    findings = text[start:end]
    ours = ("mechanism", "generalisation", "deep-baseline")  # deep-baseline's claims are not-run where it was skipped
    ran = [c for c in claims if c["experiment"] in ours]
    beyond = [c for c in ran if c["claim"].startswith("Ours: ")]
    assert {c["experiment"] for c in beyond} == set(ours)
    assert all(html.escape(c["claim"]) not in findings for c in ran if c not in beyond)  # the paper's, e.g. Figure 9
    for c in beyond:
        assert f"<span class=v>{c['verdict']}</span> {html.escape(c['claim'][6:])}" in findings
    assert findings.count("<li ") == len(beyond)  # the paper's experiments' Ours claims are in the table only
    measured = [c["verdict"] for c in claims if c["kind"] == "measured"]
    counts = f"measured: {measured.count('match')} match, {measured.count('differs')} differs"
    assert re.search(rf"\({counts}, \d+ not-run; by-construction: ", text)
    assert {c["kind"] for c in claims} == set(KINDS)
    assert "<th>kind</th>" in text and COLUMNS.index("kind") < COLUMNS.index("verdict")


def test_claims_table_is_coloured_by_verdict(reproduced):
    text = (reproduced / "index.html").read_text()
    with open(reproduced / "claims.csv", newline="") as file:
        verdicts = [row["verdict"] for row in csv.DictReader(file)]
    assert text.count("<tr class='match'>") >= verdicts.count("match")
    assert "tr.match td.v{background" in text


def test_partial_training_rows_cover_every_state_with_trained_on_each_image(reproduced):
    with open(reproduced / "partial-training.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    for image in ("builtin", "dead-leaves:800:1"):
        mine = [r for r in rows if r["image"] == image]
        assert len(mine) == 1323 and len({(r["ax"], r["ay"], r["bx"], r["by"]) for r in mine}) == 1323
        assert sum(r["trained"] == "True" for r in mine) == 1031
    assert len(rows) == 2 * 1323


def test_every_feature_count_line_is_labelled_once_with_all_its_codes():
    """Codes of equal width (raw and whitened: 400) share one dashed line, whose label names both."""
    from natural_control.experiments.shared import storage_report

    rows = [
        {
            "representation": name,
            "image": "builtin",
            "states": n,
            "features": features,
            **{"iterations": n, "stored": True, "iterations_feasible": n, "stored_feasible": True},
        }
        for name, features in (("raw", 400), ("whitened", 400), ("sparse-x4", 1600))
        for n in (27, 75)
    ]
    settings = {"images": ["builtin"], "radius": [1, 2], "patch": 20}
    fig = storage_report.plot(rows, settings, "iterations")
    ax = fig.axes[0]
    dashed = sorted(line.get_xdata()[0] for line in ax.get_lines() if line.get_linestyle() == "--")
    (top,) = ax.child_axes
    labels = sorted(zip(top.get_xticks(), (t.get_text() for t in top.get_xticklabels())))
    assert dashed == [400, 1600]
    assert labels == [(400, "raw, whitened: 400 features"), (1600, "sparse-x4: 1600 features")]


def test_feature_count_labels_cover_no_curve():
    """Each code's iterations rise steeply just below its feature count, where a label inside the axes, beside
    its line, would cover the curve: the labels cover no curve and no other text."""
    from natural_control.experiments.shared import storage_report

    curves = {  # the shape of the paper's Figure 4
        "whitened": (361, [27, 75, 147, 243, 363], [19, 35, 58, 110, 900]),
        "sparse-x4": (1444, [27, 243, 675, 1323, 1587], [22, 105, 820, 2963, 2800]),
        "sparse-x16": (5776, [27, 243, 1323, 5043, 5547, 6075], [20, 80, 1200, 4527, 6000, 300]),
        "sparse-x64": (23104, [27, 1323, 5043, 10443, 19683, 21675], [20, 600, 2000, 5000, 9679, 20009]),
    }
    rows = [
        {
            "representation": name,
            "image": "x",
            "states": n,
            "features": m,
            **{"iterations": i, "stored": n < m, "iterations_feasible": i, "stored_feasible": n < m},
        }
        for name, (m, counts, iterations) in curves.items()
        for n, i in zip(counts, iterations)
    ]
    fig = storage_report.plot(rows, {"images": ["x"], "radius": list(range(1, 43)), "patch": 19}, "capacity")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.child_axes[0].get_xticklabels()][-1] == "sparse-x64: 23104 features"
    assert_texts_clear_of_lines(ax, [line for line in ax.get_lines() if line.get_linestyle() != "--"])
    assert_texts_apart(fig)


def test_findings_section_lists_the_ours_claims_beyond_the_paper():
    claim = {"paper": "1", "measured": "2", "tolerance": "exact", "note": 'the paper: "so"', "kind": "measured"}
    manifests = [
        {
            "experiment": "horizon",
            "paper": "Figure 5",
            "claims": [{**claim, "claim": "Ours: a tie", "verdict": "match"}],
        },
        {
            "experiment": "mechanism",
            "paper": "Beyond the paper",
            "claims": [
                {**claim, "claim": "Ours: mosaic stores more", "verdict": "differs"},
                {**claim, "claim": "a statement of the paper's", "verdict": "match"},
            ],
        },
    ]
    page = findings_html(manifests)
    assert page.startswith("<section id='findings'><h2>What this reproduction found</h2>")
    assert "<li class='differs'><span class=v>differs</span> mosaic stores more" in page
    assert "a tie" not in page and "a statement of the paper's" not in page
    assert findings_html(manifests[:1]) == ""
