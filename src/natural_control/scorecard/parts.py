"""What a scorecard run is made of: its parts, each an experiment run for one code into a folder
of its own, and the checked plan that holds them.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..engine.catalog import duration, expected_seconds, load_measured
from ..engine.checkpoints import finished
from ..engine.contract import Experiment
from ..experiments import capacity, generalisation, mechanism, partial_training, tracking_cost
from ..infra.resources import Needs, combined, human
from . import code_cost

PARTS = {  # part -> (experiment, words for the progress bar), in the order they run for each code
    "capacity": (capacity.EXPERIMENT, "capacity"),
    "tracking-cost": (tracking_cost.EXPERIMENT, "tracking cost"),
    "mechanism": (mechanism.EXPERIMENT, "mechanism"),
    "partial-training": (partial_training.EXPERIMENT, "partial training"),
    "generalisation": (generalisation.EXPERIMENT, "generalisation"),
    "code-cost": (code_cost.EXPERIMENT, "time and memory of the code"),
}


def slug(name: str) -> str:
    """A folder name for a code: its name where that is safe, else a safe form and a digest.

    Parameters
    ----------
    name : str
        A representation name (``module:attribute`` included).

    Returns
    -------
    str
        Letters, digits, ``.``, ``_`` and ``-`` only; two names never share one.
    """
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "code"
    return safe if safe == name else f"{safe}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


@dataclass
class Part:
    """One experiment run of the scorecard: a part of one code's row.

    Attributes
    ----------
    code : str
        The code the run measures.
    name : str
        The part, a key of ``PARTS``.
    experiment : Experiment
        The experiment.
    folder : Path
        Where its files go, ``DIR/<experiment>/<code>``.
    overrides : dict
        The settings it overrides at the scale.
    settings : dict
        Its resolved settings (tracking cost's are resolved again once capacity has run).
    needs : Needs
        The memory and disk its units need (see ``catalog.estimate``).
    """

    code: str
    name: str
    experiment: Experiment
    folder: Path
    overrides: dict
    settings: dict
    needs: Needs = field(default_factory=Needs)


@dataclass(frozen=True)
class OwnTransform:
    """What a code will spend in its own ``transform_image`` in a run where the measured times leave
    it out: a code of one's own or a learned one (``plan.own_transforms``).

    Attributes
    ----------
    seconds : float
        The time of its transforms the run will do, from the one timed on ``image``; where not
        ``cached``, the time of that one transform.
    image : str
        The name of the real image it was timed on.
    cached : bool, default True
        Whether its representation images are cached (it has ``get_params``); if not, each unit
        computes them again, which the estimate cannot count.
    """

    seconds: float
    image: str
    cached: bool = True


@dataclass
class Plan:
    """A checked scorecard run: its settings, codes, parts and output folder.

    Attributes
    ----------
    representations : list of str
        The codes under test of this run.
    scale : str
        The scale the settings come from.
    settings : dict
        The scorecard's resolved settings, after trimming to the source.
    notes : list of str
        What was trimmed to fit the image source, one sentence each.
    codes : list of str
        The codes this run measures: those under test, then the references (each once).
    out : Path
        The output folder.
    parts : dict
        Code to its parts, in running order.
    scored : list of str
        Every code under test of the folder's card once this run is written: those of the card
        already there, in their order, then this run's new ones.
    kept : dict
        Each code of the card already there that this run does not measure, to what the card holds
        of it: ``row`` (its row of ``scorecard.csv``), ``record`` and ``parts`` (its entries of
        ``scorecard.json``'s ``codes`` and ``parts``).
    transforms : dict
        Each code of one's own or learned to its ``OwnTransform``, once ``plan.own_transforms``
        has timed it (the paper's codes' transforms are in their parts' measured times).
    """

    representations: list[str]
    scale: str
    settings: dict
    notes: list[str]
    codes: list[str]
    out: Path
    parts: dict[str, list[Part]] = field(default_factory=dict)
    scored: list[str] = field(default_factory=list)
    kept: dict[str, dict] = field(default_factory=dict)
    transforms: dict[str, OwnTransform] = field(default_factory=dict)

    def card_codes(self) -> list[str]:
        """The codes of the card, in its order: every code under test, then the references.

        Returns
        -------
        list of str
            ``scored``, then this run's other codes.
        """
        return list(dict.fromkeys([*self.scored, *self.codes]))

    def pending(self) -> list[Part]:
        """The parts whose earlier run (same settings, same version) is not in their folder.

        Returns
        -------
        list of Part
            In running order.
        """
        return [
            part
            for parts in self.parts.values()
            for part in parts
            if finished(part.experiment, part.folder, part.settings) is None
        ]

    def estimate(self) -> str:
        """What the run will cost, in one line, before it starts.

        Time: each pending part's experiment's quick-scale time measured by
        ``benchmarks/bench_experiments.py`` (``natural-control experiments``), scaled by the
        ratio of its work to the quick run's (``catalog.expected_seconds``); memory and disk: the package's
        own estimates (``catalog.estimate``). Tracking cost is counted as if each code stored as
        many values as the sweep holds up to its number of features. A code of one's own adds the
        time of its own transforms (``transforms``), which the measured times cannot know.

        Returns
        -------
        str
            One sentence.
        """
        pending = self.pending()
        if not pending:
            return f"scorecard: every part is up to date in {self.out}."
        measured = load_measured().get("experiments", {})
        seconds, unmeasured = 0.0, set()
        for part in pending:
            expected = expected_seconds(part.experiment, part.settings)
            if math.isfinite(expected):
                seconds += expected
            else:
                unmeasured.add(part.experiment.name)
        counted = {code: transform for code, transform in self.transforms.items() if transform.cached}
        own = sum(transform.seconds for transform in counted.values())
        seconds += own
        timed = ", ".join(dict.fromkeys(transform.image for transform in counted.values()))
        whose = f"the own transform{'s' * (len(counted) > 1)} of {', '.join(counted)}"
        mine = f", of which about {duration(own)} is {whose}, timed on image {timed}" if counted else ""
        needs = combined(part.needs for part in pending)
        names = {part.experiment.name for part in pending}
        cores = sorted({measured[name]["machine"]["cores"] for name in names if "machine" in measured.get(name, {})})
        where = f" on a machine like the one measured ({' or '.join(map(str, cores))} cores)" if cores else ""
        left = f"; the {', '.join(sorted(unmeasured))} part is not counted" if unmeasured else ""
        left += "".join(
            f"; {code}'s own transform, {duration(transform.seconds)} on image {transform.image}, is not counted: "
            "without get_params() its representation images are not cached, so every unit computes them again"
            for code, transform in self.transforms.items()
            if not transform.cached
        )
        done = sum(len(parts) for parts in self.parts.values()) - len(pending)
        return (
            f"scorecard at {self.scale} scale: {len(pending)} parts to run ({done} up to date), about "
            f"{duration(seconds)}{where}{mine}, at most {human(needs.memory)} of memory and {human(sum(needs.disk.values()))} "
            f"of cache disk (estimates; tracking cost as if each code stored up to its number of features{left})."
        )
