"""Claims: the paper's numbers (and our own findings) checked against a run's rows.

Each experiment lists its claims as data, ``CLAIMS = [Claim(...), ...]``: the sentence, the
expected value, the tolerance and how to read the measured value from the experiment's
tables (``{"rows": rows, **tables}``). ``check`` turns them into rows of ``claims.csv``; ``unrun`` gives the rows of an experiment
whose run failed or was skipped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

COLUMNS = ["claim", "experiment", "kind", "paper", "measured", "tolerance", "verdict", "note"]
VERDICTS = ("match", "differs", "not-run", "failed")
KINDS = {
    "measured": "evidence about the statement: the run could have found it false",
    "by-construction": "true because the code builds it so (a set the code selects, a theorem about a code)",
    "by-rank": "follows from the design matrix's rank alone (more states than its rank cannot all be stored; "
    "at full row rank with every state trained the fit interpolates its targets)",
    "derived": "arithmetic of other claims' values",
    "calculated": "computed from the definition of the task or of a code alone, without a run (what the paper's "
    "criterion allows on the feasible targets, the target chain's steady state, a code's number of features)",
}
"""What kind of evidence a claim is, and what each kind means."""
PAPER_IMAGES = "the paper averages 48 Geisler-Perry images"
OURS = "Ours: "
"""How ``claims.csv`` begins the text of a claim that is our finding rather than the paper's."""

Tables = Mapping[str, list[dict]]
Value = float | int | str | None


@dataclass(frozen=True)
class Claim:
    """One checkable statement.

    ``read(tables)`` gives the measured value, ``None`` when the run holds no such value.
    Numbers match within ``tolerance`` (relative if ``relative``), or one-sided for
    ``compare`` ``">"``/``"<"``; ``why`` says why the tolerance is what it is, and a claim with a
    tolerance must say; a text matches when ``paper`` is one of its alternatives
    separated by ``" or "`` (tied controls). ``requires`` names settings the claim needs
    (a list setting must contain the values, any other must equal it); ``fitted`` marks a
    claim about a fitted network, whose result depends on the images (``first_image``: on the
    first of the run's image sources alone, as a figure drawn from one is); ``ours`` a finding of
    this package rather than the paper's. ``kind`` says what kind of evidence it is (one of
    ``KINDS``): only a ``measured`` claim could have come out otherwise in a correct run.
    """

    text: str
    paper: float | str
    read: Callable[[Tables], Value]
    tolerance: float = 0.0
    relative: bool = False
    compare: str = "="
    requires: dict[str, Any] = field(default_factory=dict)
    fitted: bool = False
    first_image: bool = False
    ours: bool = False
    kind: str = "measured"
    note: str = ""
    why: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"claim {self.text!r}: kind {self.kind!r} is not one of {', '.join(KINDS)}")
        if self.tolerance and not self.why:
            raise ValueError(f"claim {self.text!r}: a tolerance needs its reason (why=...), which the note shows")


def value_at(column: str, table: str = "rows", **where: Any) -> Callable[[Tables], Value]:
    """Reader: ``column`` of the one row of ``table`` whose fields equal ``where`` (None if none)."""

    def read(tables: Tables) -> Value:
        found = [r[column] for r in tables.get(table, []) if all(r.get(k) == v for k, v in where.items())]
        return found[0] if len(found) == 1 else None

    return read


def state_label(state) -> str:
    """``((ax,ay),(bx,by))`` as the paper writes a state."""
    (ax, ay), (bx, by) = state
    return f"(({ax},{ay}),({bx},{by}))"


def format_number(value: Value) -> str:
    """A value as the report shows it: integral numbers without decimals, others to 6 digits."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return str(value).lower()
    value = float(value)
    if math.isfinite(value) and value.is_integer():
        return str(int(value))
    return f"{value:.6g}"


def format_setting(value: Any) -> str:
    """A setting's value as plain text: lists comma-separated (groups by ';'), runs of consecutive
    integers as ``a..b``, numbers without trailing zeros (a schema's kind may write its own).
    """
    if isinstance(value, list):
        if len(value) > 3 and all(type(v) is int for v in value) and value == list(range(value[0], value[-1] + 1)):
            return f"{value[0]}..{value[-1]}"
        return ("; " if any(isinstance(v, list) for v in value) else ", ").join(format_setting(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


SettingText = Callable[[str, Any], str]
"""``text(key, value)``: a setting's value as its experiment's schema writes it."""


def plain_text(key: str, value: Any) -> str:
    """``format_setting(value)`` for any key: the text of a setting no schema describes."""
    return format_setting(value)


def tolerance_text(claim: Claim) -> str:
    """A claim's tolerance as ``claims.csv`` writes it: above or below the paper's value, exact, a percentage or ±."""
    if claim.compare != "=":
        return f"{'above' if claim.compare == '>' else 'below'} {format_number(claim.paper)}"
    if isinstance(claim.paper, str) or claim.tolerance == 0:
        return "exact"
    return f"{claim.tolerance * 100:g}%" if claim.relative else f"±{format_number(claim.tolerance)}"


def agrees(claim: Claim, measured: Value) -> bool:
    """Whether ``measured`` matches the claim: a text among ``paper``'s alternatives, a number on the claimed side
    or within the tolerance (give or take rounding).
    """
    if isinstance(claim.paper, str):
        return claim.paper == str(measured) or claim.paper in str(measured).split(" or ")
    measured = float(measured)
    if claim.compare == ">":
        return measured > claim.paper
    if claim.compare == "<":
        return measured < claim.paper
    allowed = claim.tolerance * (abs(claim.paper) if claim.relative else 1.0)
    return abs(measured - claim.paper) <= allowed + 1e-9 * max(1.0, abs(claim.paper))


def satisfied(requires: dict[str, Any], settings: Mapping[str, Any]) -> bool:
    """Whether ``settings`` are those a claim ``requires``: a list setting contains the values, any other equals it."""

    def has(key: str, value: Any) -> bool:
        given = settings.get(key)
        if isinstance(given, list):
            return all(v in given for v in (value if isinstance(value, list) else [value]))
        return given == value

    return all(has(k, v) for k, v in requires.items())


def check(
    claims: list[Claim],
    experiment: str,
    tables: Tables,
    settings: Mapping[str, Any],
    paper_settings: Mapping[str, Any],
    text: SettingText = plain_text,
) -> list[dict]:
    """One ``claims.csv`` row per claim for a run of ``experiment`` with ``settings`` (whose
    values ``text`` writes).
    """
    out = []
    for claim in claims:
        notes = ["our finding, not the paper's"] if claim.ours else []
        if not satisfied(claim.requires, settings):
            measured, verdict = None, "not-run"
            needs = ", ".join(f"{k.replace('_', '-')} {text(k, v)}" for k, v in claim.requires.items())
            notes.append("needs --scale paper" if satisfied(claim.requires, paper_settings) else f"needs {needs}")
        else:
            measured = claim.read(tables)
            if isinstance(measured, float) and math.isnan(measured):
                measured = None
            verdict = "not-run" if measured is None else "match" if agrees(claim, measured) else "differs"
            if measured is None:
                wider = "; --scale paper covers it" if settings != paper_settings else ""
                notes.append(f"not in this run's sweep{wider}")
            if claim.fitted:
                images = settings.get("images")
                used = (
                    f"this claim reads {text('images', images[:1])}, the first of the run's image sources"
                    if claim.first_image and isinstance(images, list) and len(images) > 1
                    else f"this run used {text('images', images)}"
                )
                notes.append(f"{PAPER_IMAGES}; {used}")
        notes += [claim.note] if claim.note else []
        notes += [f"tolerance {tolerance_text(claim)}: {claim.why}"] if claim.why else []
        out.append(_row(claim, experiment, measured, verdict, notes))
    return out


def verdict_counts(rows: list[dict]) -> str:
    """``'12 match, 1 differs, 3 not-run'`` for claim rows (``failed`` only where some failed)."""
    counts = {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}
    return ", ".join(f"{n} {v}" for v, n in counts.items() if n or v != "failed")


def kind_counts(rows: list[dict]) -> str:
    """The verdicts of claim rows counted per kind, in the order of ``KINDS``, kinds without claims
    left out: ``'measured: 12 match, 1 differs, 3 not-run; by-rank: 2 match, 0 differs, 0 not-run'``.
    """
    return "; ".join(
        f"{kind}: {verdict_counts(mine)}" for kind in KINDS if (mine := [r for r in rows if r["kind"] == kind])
    )


def unrun(claims: list[Claim], experiment: str, verdict: str, reason: str) -> list[dict]:
    """One ``claims.csv`` row per claim of an experiment that did not run to the end: verdict
    ``failed`` (its run failed) or ``not-run`` (it was skipped), the reason as the note.
    """
    return [_row(claim, experiment, None, verdict, [reason]) for claim in claims]


def _row(claim: Claim, experiment: str, measured: Value, verdict: str, notes: list[str]) -> dict:
    return {
        "claim": f"{OURS}{claim.text}" if claim.ours else claim.text,
        "experiment": experiment,
        "kind": claim.kind,
        "paper": format_number(claim.paper),
        "measured": format_number(measured),
        "tolerance": tolerance_text(claim),
        "verdict": verdict,
        "note": "; ".join(notes),
    }


def setting_changes(settings: dict, paper: dict, label: str = "paper", text: SettingText = plain_text) -> str:
    """The settings whose values differ from ``paper``'s, each with the paper value:
    ``'radius 10 (paper 42); images builtin (paper dead-leaves:2844)'``; empty if none differ.
    """
    return "; ".join(
        f"{key.replace('_', '-')} {text(key, value)} ({label} {text(key, paper[key])})"
        for key, value in settings.items()
        if key in paper and paper[key] != value
    )
