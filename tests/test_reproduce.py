"""``reproduce --scale quick`` end to end, on reduced settings: index.html must show every
experiment's figure and tables, and the values in them must be right."""

import csv
import math
from html.parser import HTMLParser

import pytest

import natural_control.experiments as experiments
from natural_control.cli import main
from natural_control.report import MAX_ROWS

from . import oracle

REDUCED = {  # the experiments that fit or sweep many sizes, cut to seconds: one image, no sparse codes
    "iterations": {"images": ["builtin:camera"], "representations": ["raw", "whitened"], "radius": [1, 2]},
    "capacity": {"images": ["builtin:camera"], "representations": ["whitened"], "radius": [2, 4, 5]},
    "tracking-cost": {"images": "builtin:camera", "representations": ["whitened"], "states": [[243, 363]]},
    "all-initial-states": {"images": "builtin:camera", "representation": "whitened", "radius": 2, "horizon": 20},
    "partial-training": {"images": "builtin:camera", "representation": "whitened", "radius": 2, "horizon": 20},
}


class Page(HTMLParser):
    """Sections by id: their images, and their tables (after an h3 naming the CSV) as rows."""

    def __init__(self):
        super().__init__()
        self.sections, self.section, self.h3, self.row, self.cell, self.table = {}, None, None, None, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self.section = self.sections.setdefault(attrs["id"], {"images": [], "tables": {}})
        elif tag == "img":
            self.section["images"].append(attrs["src"])
        elif tag == "h3":
            self.h3 = ""
        elif tag == "table":
            self.table = self.section["tables"].setdefault(self.h3, [])
        elif tag == "tr":
            self.row = []
        elif tag in ("td", "th"):
            self.cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.row.append(self.cell)
            self.cell = None
        elif tag == "tr":
            self.table.append(self.row)
        elif tag == "table":
            self.table = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell += data
        elif self.h3 == "" and self.table is None:
            self.h3 = data


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    with pytest.MonkeyPatch.context() as patch:
        # deep-baseline trains DQN (minutes, and an optional extra): left out here
        chosen = {name: module for name, module in experiments.EXPERIMENTS.items() if name != "deep-baseline"}
        patch.setattr(experiments, "EXPERIMENTS", chosen)
        for name, change in REDUCED.items():
            module = chosen[name]
            patch.setitem(module.SETTINGS, "quick", {**module.SETTINGS["quick"], **change})
        assert main(["reproduce", "--out", str(out), "--scale", "quick", "--no-progress"]) == 0
    page = Page()
    page.feed((out / "index.html").read_text())
    return out, page.sections, list(chosen)


def csv_rows(path):
    with open(path, newline="") as file:
        return list(csv.reader(file))


def table(sections, name, file):
    """The table as shown, as dicts by column name."""
    header, *body = sections[name]["tables"][file]
    return [dict(zip(header, row)) for row in body]


def test_index_shows_every_experiment_figure_and_every_table_as_written(reproduced):
    out, sections, names = reproduced
    assert list(sections) == names
    for name in names:
        assert sections[name]["images"] == [f"{name}.png"]
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        csvs = sorted(p.name for p in out.glob("*.csv") if p.stem == name or (name == "capacity" and p.stem == "table1"))
        assert sorted(sections[name]["tables"]) == csvs
        for file in csvs:
            written = csv_rows(out / file)
            assert sections[name]["tables"][file] == written[: MAX_ROWS + 1]  # header and the first rows
    text = (out / "index.html").read_text()
    assert f"first {MAX_ROWS} of 60 rows" in text  # horizon: 2 x 30 rows


def test_index_values_are_the_papers_and_independent_ones(reproduced):
    out, sections, _ = reproduced
    horizon = {(float(r["p"]), int(r["horizon"])): r for r in table(sections, "horizon", "horizon.csv")}
    assert (float(horizon[0.0, 30]["optimal"]), float(horizon[0.0, 30]["greedy"])) == (10, 20)  # SPEC, p = 0
    full = {(float(r[0]), int(r[1])): r for r in csv_rows(out / "horizon.csv")[1:]}
    assert (float(full[1.0, 30][2]), float(full[1.0, 30][3])) == (1, 29)  # SPEC, p = 1 (beyond the page's rows)

    near = {int(r["horizon"]): r for r in table(sections, "initial-states", "initial-states.csv")
            if r["start"] == "((0,1),(0,0))"}
    assert (float(near[30]["optimal"]), float(near[30]["greedy"])) == (10, 19)  # see test_experiment_values

    shown = table(sections, "discounted", "discounted.csv")
    assert len(shown) == MAX_ROWS
    for r in shown:
        a, p = float(r["alpha"]), float(r["p"])
        assert float(r["ratio"]) == pytest.approx(a + a**2 / (1 - a * p), rel=1e-10)  # appendix A3
        assert float(r["limit"]) == pytest.approx(1 + 1 / (1 - p), rel=1e-12)

    stored = {r["representation"]: int(r["states"]) for r in table(sections, "capacity", "table1.csv")}
    assert stored == {"whitened": 243}  # table t1: whitened stores 243 (not 363)

    cost = {int(r["states"]): r for r in table(sections, "tracking-cost", "tracking-cost.csv")}
    assert float(cost[243]["fitted"]) == pytest.approx(float(cost[243]["optimal"]), rel=1e-9)  # SPEC
    assert float(cost[363]["fitted"]) > float(cost[363]["greedy"])

    curve = oracle.dynamic_programming(2, 0.4, 20)[0]  # R = 2, N = 20, p = 0.4, state by state
    suboptimal = 0
    for name in ("all-initial-states", "partial-training"):
        rows = table(sections, name, f"{name}.csv")
        assert len(rows) == MAX_ROWS
        for r in rows:
            a = (int(r["ax"]), int(r["ay"]))
            assert float(r["optimal"]) == pytest.approx(curve[oracle.index(2, a, oracle.MOVES.index(
                (int(r["bx"]), int(r["by"]))))], rel=1e-12)
            optimal, greedy, fitted = float(r["optimal"]), float(r["greedy"]), float(r["fitted"])
            if optimal >= 1e6:
                continue  # infeasible start (leaves D)
            assert greedy >= optimal - 1e-9
            if name == "all-initial-states":  # whitened stores 75 cost-to-go values exactly
                assert fitted == pytest.approx(optimal, rel=1e-6)
            else:
                # SPEC: 58 = floor(0.78 * 75) trained, all of them ahead (a_x >= 0 or a_y >= 0); those
                # among the page's first 40 rows are 28, fewer than 58, so each ahead row is trained
                assert r["trained"] == str(max(a) >= 0)
                if greedy > optimal + 1e-9:  # the paper: optimal where greedy is suboptimal
                    assert fitted == pytest.approx(optimal, rel=1e-6)
                    suboptimal += 1
    assert suboptimal > 0

    for r in table(sections, "iterations", "iterations.csv"):
        assert r["stored"] == "True" and int(r["iterations"]) > 0 and math.isfinite(float(r["relres"]))
