"""What each experiment measures and what it costs, for ``natural-control experiments``.

Quick scale: the wall time, peak memory (resident set) and disk written that
``benchmarks/bench_experiments.py`` measured on the machine each figure names, read from ``measured.json``
(``$NATURAL_CONTROL_MEASURED`` names another file). Paper scale: the wall time and peak memory
that ``benchmarks/bench_reproduce_paper.py`` measured, where it did; otherwise, marked ``~``,
estimates: memory and disk are the package's own estimates (those ``run`` refuses requests by),
which the benchmark collected from each experiment's ``needs`` at the paper settings; the time is the quick time
scaled by the ratio of the dominant cost, ``sum over units of states x horizon x features``
(features: those of the unit's representation; 1 for the exact solvers), so it leaves out image
preparation and the growth of LSQR iterations with the number of states. Paper disk is always
the estimate.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..infra.resources import Needs, combined, human
from ..reporting.claims import setting_changes
from .registry import EXPERIMENTS, SCALES
from .schema import setting_text
from .units import unit_key

if TYPE_CHECKING:  # the contract imports the codes, which the command line's help does not need
    from .contract import Experiment

MEASURED = Path(__file__).with_name("measured.json")
COLUMNS = (
    "experiment",
    "paper",
    "measures",
    "quick time",
    "quick memory",
    "quick disk",
    "paper time",
    "paper memory",
    "paper disk",
)


def measured_path() -> Path:
    """The measurements file: ``$NATURAL_CONTROL_MEASURED`` or the one shipped with the package."""
    return Path(os.environ.get("NATURAL_CONTROL_MEASURED") or MEASURED)


def load_measured() -> dict[str, Any]:
    """The benchmarks' measurements (``experiments``); empty where there are none."""
    try:
        return json.loads(measured_path().read_text())
    except FileNotFoundError:
        return {"experiments": {}}


def work(experiment: Experiment, scale: str | dict, units: list[dict] | None = None) -> float:
    """The dominant cost of a run at ``scale`` (or of a run with the resolved settings ``scale``):
    the sum of its units' ``cost``, over ``units`` where given.
    """
    settings = experiment.settings[scale] if isinstance(scale, str) else scale
    units = experiment.units(settings) if units is None else units
    return sum(experiment.cost(settings, unit) for unit in units)


def expected_seconds(experiment: Experiment, settings: dict, units: list[dict] | None = None) -> float:
    """Seconds a serial run of ``units`` (default: all of them) with ``settings`` is expected to
    take: the experiment's quick-scale time measured by ``benchmarks/bench_experiments.py``,
    scaled by the ratio of their work (the experiment's ``cost``) to the quick run's; ``inf`` where the
    experiment was never measured.
    """
    entry = load_measured().get("experiments", {}).get(experiment.name, {})
    if "seconds" not in entry:
        return math.inf
    quick = work(experiment, "quick")
    return entry["seconds"] * (work(experiment, settings, units) / quick if quick else 1.0)


def longest_first(experiment: Experiment, settings: dict, units: list[dict]) -> list[int]:
    """The indices of ``units``, the longest first, so that the last to finish are short ones: by
    the seconds each took when ``benchmarks/bench_reproduce_paper.py`` last ran them (its
    ``unit_seconds``, stored by ``--write-measured``) where it ran every one, else by
    the experiment's ``cost``, which cannot see how many LSQR iterations an image's matrix takes (the builtin
    photographs' x16 unit of table1-images: about 46000 for one count, four times the dead-leaves ones).
    """
    ran = load_measured().get("experiments", {}).get(experiment.name, {}).get("paper", {}).get("unit_seconds", [])
    took = {unit_key({k: v for k, v in unit.items() if k != "seconds"}): unit["seconds"] for unit in ran}
    keys = [unit_key(unit) for unit in units]
    if all(key in took for key in keys):
        cost = [took[key] for key in keys]
    else:
        cost = [experiment.cost(settings, unit) for unit in units]
    return sorted(range(len(units)), key=lambda i: -cost[i])


def estimate(experiment: Experiment, scale: str | dict) -> Needs:
    """The package's estimate for the settings at ``scale`` (or for the resolved settings
    ``scale``): its units' ``needs`` combined (``resources.combined``): the largest memory of any
    unit, and the disk of all of them, each file once (the units of one image and code share its
    cached representation image).
    """
    settings = dict(experiment.settings[scale] if isinstance(scale, str) else scale)
    return combined(experiment.needs(settings, unit) for unit in experiment.units(settings))


def leaves_out(experiment: Experiment) -> str:
    """The settings quick scale changes, with their paper values; empty if it changes none."""
    quick, paper = (experiment.settings[scale] for scale in SCALES)
    return setting_changes(quick, paper, text=setting_text(experiment.schema))


def rows(measured: dict[str, Any] | None = None) -> list[dict[str, str]]:
    """One row per experiment (COLUMNS), its numbers from ``measured`` (default: the file's)."""
    measured = load_measured() if measured is None else measured
    table = []
    for name, experiment in EXPERIMENTS.items():
        entry = measured.get("experiments", {}).get(name, {})
        row = {"experiment": name, "paper": experiment.paper, "measures": experiment.title}
        if "needs" in entry or not entry:
            missing = f"needs [{entry['needs']}]" if "needs" in entry else "not measured"
            row.update(dict.fromkeys(("quick time", "quick memory", "quick disk", "paper time"), missing))
        else:
            ratio = work(experiment, "paper") / work(experiment, "quick")
            row["quick time"] = duration(entry["seconds"])
            row["quick memory"] = human(entry["peak_rss_bytes"])
            row["quick disk"] = human(entry["disk_bytes"])
            row["paper time"] = f"~{duration(entry['seconds'] * ratio)}"
        if "paper" in entry:
            row["paper time"] = duration(entry["paper"]["seconds"])
        est = entry.get("estimates")
        if est and not est["paper"]["memory_bytes"]:  # the experiment checks no request: nothing to scale by
            est = None
        if est and "peak_rss_bytes" in entry:  # the quick run's peak, plus what the estimates add at paper scale
            memory = max(entry["peak_rss_bytes"] + est["paper"]["memory_bytes"] - est["quick"]["memory_bytes"], 0)
            disk = max(entry["disk_bytes"] + est["paper"]["disk_bytes"] - est["quick"]["disk_bytes"], 0)
        elif est:
            memory, disk = est["paper"]["memory_bytes"], est["paper"]["disk_bytes"]
        row["paper memory"] = f"~{human(memory)}" if est else "no estimate"
        if "paper" in entry:
            row["paper memory"] = human(entry["paper"]["peak_rss_bytes"])
        row["paper disk"] = f"~{human(disk)}" if est else "no estimate"
        table.append(row)
    return table


def card_lines(measured: dict[str, Any] | None = None) -> list[str]:
    """One sentence per scorecard ``benchmarks/bench_scorecard_paper.py`` measured (``scorecards``
    of ``measured``, default the file's): its command, wall time, peak memory and the estimate the
    card printed before it ran, on the machine it ran on.
    """
    measured = load_measured() if measured is None else measured
    return [
        f"`{card['command']}`: {duration(card['seconds'])}, peak {human(card['peak_rss_bytes'])} (estimated "
        f"{duration(card['estimated_seconds'])} and at most {human(card['estimated_memory_bytes'])}), "
        f"{card['machine']['cores']} cores, {card['machine']['date']}"
        for card in measured.get("scorecards", [])
    ]


def summary(measured: dict[str, Any] | None = None, markdown: bool = False) -> str:
    """Where the figures were measured, the table of ``rows`` and the measured scorecards
    (``card_lines``): what ``natural-control experiments`` prints and the docs show.
    """
    measured = load_measured() if measured is None else measured
    text = f"{machine_line(measured)}\n\n{format_table(rows(measured), markdown=markdown)}"
    cards = card_lines(measured)
    if cards:
        text += "\n\nScorecards measured at paper scale (benchmarks/bench_scorecard_paper.py):\n\n"
        text += "\n".join(f"- {line}" for line in cards)
    return text


def duration(seconds: float) -> str:
    """Seconds as '4.2 s', '12 min' or '3.5 h'."""
    for unit, size in (("h", 3600), ("min", 60)):
        if seconds >= 2 * size:
            value = seconds / size
            return f"{value:.2g} {unit}" if value < 10 else f"{value:.0f} {unit}"
    return f"{seconds:.2g} s" if seconds < 10 else f"{seconds:.0f} s"


def machine_line(measured: dict[str, Any]) -> str:
    """Where and when the quick and paper numbers were measured: each experiment's figures carry the
    machine they came from (``machine``, and ``machine`` of ``paper``), so figures from several days
    give a range of dates.
    """
    lines = []
    for scale, bench in (("quick", "bench_experiments"), ("paper", "bench_reproduce_paper")):
        places: dict[tuple[Any, ...], list[str]] = {}
        for entry in measured.get("experiments", {}).values():
            machine = (entry.get("paper", {}) if scale == "paper" else entry).get("machine")
            if machine:
                key = (machine["cores"], human(machine["memory_bytes"]), machine["version"])
                places.setdefault(key, []).append(machine["date"])
        if not places:
            lines.append(f"{scale} scale: not measured yet (run benchmarks/{bench}.py)")
            continue
        where = [
            f"{cores} cores, {memory} of memory, {min(dates)}{f' to {max(dates)}' if max(dates) != min(dates) else ''} "
            f"(natural-control {version})"
            for (cores, memory, version), dates in places.items()
        ]
        lines.append(f"{scale} scale measured on {' and '.join(where)}")
    return "; ".join(lines) + "; ~ marks an estimate"


def format_table(table: list[dict[str, str]], markdown: bool = False) -> str:
    """The rows as a Markdown table or as aligned plain text."""
    if markdown:
        lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        return "\n".join([*lines, *("| " + " | ".join(row[c] for c in COLUMNS) + " |" for row in table)])
    widths = {c: max(len(c), *(len(row[c]) for row in table)) for c in COLUMNS}
    lines = ["  ".join(c.ljust(widths[c]) for c in COLUMNS).rstrip()]
    return "\n".join([*lines, *("  ".join(row[c].ljust(widths[c]) for c in COLUMNS).rstrip() for row in table)])
