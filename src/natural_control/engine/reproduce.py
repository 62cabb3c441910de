"""``reproduce``: every experiment at one scale into one folder, with ``claims.csv``,
``unchecked.csv`` and the report ``index.html``; the command line's ``reproduce`` calls it.

Every setting and unit, then the executor (a cluster is started only now), then every output is
checked before the first experiment runs. One that fails midway is reported (its claims
``failed``) and the others still run; one whose extra is missing is skipped, its claims
``not-run`` with the reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..infra.errors import one_line
from ..infra.files import check_replaceable, writable_path
from ..reporting import unchecked
from ..reporting.claims import COLUMNS as CLAIM_COLUMNS
from ..reporting.report import write_index
from ..reporting.results import write_csv, write_manifest
from .executors import make_executor
from .registry import EXPERIMENTS
from .runner import check_outputs, failed_manifest, missing_requirements, resolve_and_estimate, run_resolved
from .schema import setting_text

if TYPE_CHECKING:
    from .executors import Executor


@dataclass(frozen=True)
class Reproduction:
    """What a ``reproduce`` wrote.

    Attributes
    ----------
    manifests : list of dict
        Each experiment's manifest, in the order they ran, then the skipped ones'.
    claims : list of dict
        Every row of ``claims.csv``.
    index : Path
        The report, ``index.html``.
    failed : list of str
        The experiments that failed midway.
    """

    manifests: list[dict]
    claims: list[dict]
    index: Path
    failed: list[str]


def reproduce(
    out: str | Path,
    scale: str = "quick",
    images: str | None = None,
    executor: Callable[[], Executor] = make_executor,
    progress: bool = True,
    report: Callable[[dict], None] = lambda manifest: None,
) -> Reproduction:
    """Run every experiment at ``scale`` into ``out`` and write the claims and the report.

    Parameters
    ----------
    out : str or Path
        The output folder, made if missing.
    scale : {"quick", "paper"}, default "quick"
        The scale of every experiment's settings.
    images : str, optional
        An image source for every experiment that takes one (default: each experiment's own).
    executor : callable, default ``executors.make_executor``
        Makes the executor every experiment runs on (one cluster for all), once every setting is checked.
    progress : bool, default True
        Whether to show progress.
    report : callable, optional
        Called with each manifest as soon as it is known: a skipped experiment's once every input is
        checked, then each experiment's as it finishes or fails.

    Returns
    -------
    Reproduction
        The manifests, the claims, the report's path and the experiments that failed.

    Raises
    ------
    InputError
        Before any experiment runs: a setting, a unit's needs, the executor or an output refused.
    """
    started = time.perf_counter()
    experiments, skipped = {}, []
    for name, experiment in EXPERIMENTS.items():
        missing = missing_requirements(experiment)
        if missing:
            reason = f"it needs {', '.join(missing)}: pip install 'natural-control[deep]'"
            skipped.append(failed_manifest(experiment, scale, experiment.settings[scale], reason, skipped=True))
        else:
            experiments[name] = experiment
    settings, needs = {}, {}
    for name, experiment in experiments.items():
        given = {"images": images} if images and "images" in experiment.settings[scale] else {}
        settings[name], needs[name] = resolve_and_estimate(experiment, scale, given)
    manifests = []
    with executor() as runs_on:  # one cluster for every experiment
        for name, experiment in experiments.items():
            runs_on.check(experiment, settings[name], needs[name].memory)
        folder = writable_path(out, directory=True)
        for name in ("claims.csv", "unchecked.csv", "claims.json", "index.html"):
            check_replaceable(folder / name)
        for experiment in experiments.values():
            check_outputs(experiment, folder)
        for manifest in skipped:  # said once every input is checked, so that bad input is the only line
            report(manifest)
        for name, experiment in experiments.items():
            try:  # settings, units and outputs were checked above: not again
                manifests.append(run_resolved(experiment, folder, scale, settings[name], progress, runs_on))
            except Exception as error:  # one experiment's failure must not cost the others' report
                manifests.append(failed_manifest(experiment, scale, settings[name], one_line(error)))
            report(manifests[-1])
    manifests += skipped  # a skipped experiment's statements stay in the claims, each saying why it was not run
    claims = [claim for manifest in manifests for claim in manifest.get("claims", [])]
    write_csv(folder / "claims.csv", claims, CLAIM_COLUMNS)
    write_csv(folder / "unchecked.csv", unchecked.rows(), unchecked.COLUMNS)
    write_manifest(
        folder / "claims.json", command="reproduce", scale=scale, files=["claims.csv", "unchecked.csv"], claims=claims
    )
    index = write_index(
        folder,
        manifests,
        scale=scale,
        paper_settings={name: experiment.settings["paper"] for name, experiment in experiments.items()},
        seconds=time.perf_counter() - started,
        texts={name: setting_text(experiment.schema) for name, experiment in experiments.items()},
    )
    return Reproduction(manifests, claims, index, [m["experiment"] for m in manifests if "failed" in m])
