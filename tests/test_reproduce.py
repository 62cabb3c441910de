"""``reproduce --scale quick`` end to end (the shared, trimmed run of ``conftest.reproduced``):
the CSVs it writes, and so the tables index.html shows, hold the paper's values and values
computed independently, state by state, by the oracle."""

import csv
import json
import math

import pytest

from . import oracle


def csv_rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def test_index_links_every_csv_it_shows(reproduced):
    text = (reproduced / "index.html").read_text()
    for path in reproduced.glob("*.csv"):
        if path.stem != "claims":
            assert f"href='{path.name}'" in text, path.name


def test_index_values_are_the_papers_and_independent_ones(reproduced):
    out = reproduced
    horizon = {(float(r["p"]), int(r["horizon"])): r for r in csv_rows(out / "horizon.csv")}
    assert (float(horizon[0.0, 30]["optimal"]), float(horizon[0.0, 30]["greedy"])) == (10, 20)  # SPEC, p = 0
    assert (float(horizon[1.0, 30]["optimal"]), float(horizon[1.0, 30]["greedy"])) == (1, 29)  # SPEC, p = 1

    near = {int(r["horizon"]): r for r in csv_rows(out / "initial-states.csv") if r["start"] == "((0,1),(0,0))"}
    assert (float(near[30]["optimal"]), float(near[30]["greedy"])) == (10, 19)  # see test_experiment_values

    shown = csv_rows(out / "discounted.csv")
    assert len(shown) > 20
    for r in shown:
        a, p = float(r["alpha"]), float(r["p"])
        assert float(r["ratio"]) == pytest.approx(a + a**2 / (1 - a * p), rel=1e-10)  # appendix A3
        assert float(r["limit"]) == (pytest.approx(1 + 1 / (1 - p), rel=1e-12) if p < 1 else math.inf)

    stored = {(r["representation"], r["criterion"]): int(r["states"]) for r in csv_rows(out / "table1.csv")}
    assert stored["whitened", "paper"] == 243  # table t1: whitened stores 243 (not 363)
    assert stored["whitened", "feasible"] == 243  # and so over the feasible targets alone

    settings = json.loads((out / "all-initial-states.json").read_text())["settings"]
    radius, horizon, p = settings["radius"], settings["horizon"], settings["p"]
    curve = oracle.dynamic_programming(radius, p, horizon)[0]  # state by state
    suboptimal = 0
    for name in ("all-initial-states",):
        rows = [r for r in csv_rows(out / f"{name}.csv") if "radius" not in r or int(r["radius"]) == radius]
        assert len(rows) == 3 * (2 * radius + 1) ** 2
        for r in rows:
            a = (int(r["ax"]), int(r["ay"]))
            assert float(r["optimal"]) == pytest.approx(
                curve[oracle.index(radius, a, oracle.MOVES.index((int(r["bx"]), int(r["by"]))))], rel=1e-12
            )
            optimal, greedy, fitted = float(r["optimal"]), float(r["greedy"]), float(r["fitted"])
            if optimal >= 1e6:
                continue  # infeasible start (leaves D)
            assert greedy >= optimal - 1e-9
            assert fitted == pytest.approx(optimal, rel=1e-6)  # sparse-x4 stores every value at this size
            suboptimal += greedy > optimal + 1e-9
    assert suboptimal > 0

    for r in csv_rows(out / "iterations.csv"):
        assert r["stored"] == "True" and int(r["iterations"]) > 0 and math.isfinite(float(r["relres"]))


def test_reproduce_is_a_python_function_that_reports_each_experiment_as_it_finishes(tmp_path, monkeypatch):
    from natural_control import experiments
    from natural_control.engine.executors import SerialExecutor
    from natural_control.engine.reproduce import reproduce

    monkeypatch.setattr(experiments, "MODULES", {k: experiments.MODULES[k] for k in ("horizon", "deep-baseline")})
    told = []
    done = reproduce(tmp_path / "out", executor=SerialExecutor, progress=False, report=told.append)
    ran = [m["experiment"] for m in done.manifests]
    assert done.index == tmp_path / "out" / "index.html" and done.index.exists() and done.failed == []
    assert {m["experiment"] for m in told} == set(ran) == {"horizon", "deep-baseline"}
    assert told == sorted(told, key=lambda m: "skipped" not in m)  # a skipped one is told before any runs
    assert {c["experiment"] for c in done.claims} == set(ran)
    assert (tmp_path / "out" / "claims.csv").read_text().count("\n") == len(done.claims) + 1


def strict_load(text: str):
    """JSON as a strict parser (RFC 8259) reads it: NaN, Infinity and -Infinity are refused."""

    def refuse(constant: str):
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_every_json_file_a_reproduction_writes_is_strict_json(reproduced):
    written = sorted(reproduced.rglob("*.json"))
    assert len(written) >= 14  # a manifest per experiment and claims.json
    for path in written:
        strict_load(path.read_text())


def test_a_manifest_writes_nan_and_infinity_as_null(tmp_path):
    from natural_control.reporting.results import write_manifest

    write_manifest(tmp_path / "m.json", summary={"ratio": float("nan"), "worst": [1.0, float("inf"), -float("inf")]})
    assert strict_load((tmp_path / "m.json").read_text())["summary"] == {"ratio": None, "worst": [1.0, None, None]}
