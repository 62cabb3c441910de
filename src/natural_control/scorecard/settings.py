"""The scorecard's settings: their schema, with each part's quick and paper values, and how a
run's are resolved, its codes checked and its sweeps cut to what the image source holds.
"""

from __future__ import annotations

from ..engine.kinds import Choice
from ..engine.registry import SCALES
from ..engine.schema import Setting, scales
from ..experiments import capacity, generalisation, partial_training, tracking_cost
from ..experiments.generalisation import TRAINING_SETS
from ..experiments.shared.settings import FRACTION, HORIZON, IMAGES, RADIUS, REPRESENTATION_LIST, SEED
from ..images import check_source, load_source
from ..infra.errors import InputError, echo, unknown
from ..model.task import n_states_for_radius
from ..representations import check_representation

SCHEMA = {
    "references": Setting(
        REPRESENTATION_LIST.kind, "reference codes, measured beside the code under test on the same images"
    ).at(
        tracking_cost.EXPERIMENT.settings["quick"]["representations"],
        capacity.EXPERIMENT.settings["paper"]["representations"],
    ),
    "images": IMAGES.at(
        tracking_cost.EXPERIMENT.settings["quick"]["images"], tracking_cost.EXPERIMENT.settings["paper"]["images"]
    ),
    "capacity_radius": RADIUS.many(
        "R of the capacity sweep (the counts stored and their iterations; tracking cost at the largest stored and the next)"
    ).at(capacity.EXPERIMENT.settings["quick"]["radius"], capacity.EXPERIMENT.settings["paper"]["radius"]),
    "mechanism_radius": RADIUS.many("R of the mechanism row: rank and condition at these counts").at([5, 7], [10, 20]),
    "partial_radius": RADIUS.at(
        partial_training.EXPERIMENT.settings["quick"]["radius"], partial_training.EXPERIMENT.settings["paper"]["radius"]
    ),
    "partial_horizon": HORIZON.at(
        partial_training.EXPERIMENT.settings["quick"]["horizon"],
        partial_training.EXPERIMENT.settings["paper"]["horizon"],
    ),
    "generalisation_radius": RADIUS.at(
        generalisation.EXPERIMENT.settings["quick"]["radius"], generalisation.EXPERIMENT.settings["paper"]["radius"]
    ),
    "generalisation_horizon": HORIZON.at(
        generalisation.EXPERIMENT.settings["quick"]["horizon"], generalisation.EXPERIMENT.settings["paper"]["horizon"]
    ),
    "generalisation_training_set": Setting(
        Choice(TRAINING_SETS), "training set of the generalisation part: ordered (SPEC's) or random (seeded)"
    ).at("random"),
    "generalisation_fraction": FRACTION.at(partial_training.EXPERIMENT.settings["quick"]["fraction"]),
    "seed": SEED.at(0),
}
SETTINGS = scales(SCHEMA)


def _trimmed(settings: dict, overrides: dict, key: str, holds: int, notes: list[str], what: str) -> list[int] | int:
    """``settings[key]`` (a radius or a list of them) cut to the counts the source holds, with a note.

    A scale's value is cut; a value the user gave is left for the experiment to refuse.
    """
    value = settings[key]
    radii = value if isinstance(value, list) else [value]
    kept = [r for r in radii if n_states_for_radius(r) <= holds]
    if key in overrides or kept == radii:
        return value
    if isinstance(value, list):
        if not kept:
            raise InputError(
                f"the image source holds at most {holds} states, fewer than the {n_states_for_radius(min(radii))} "
                f"of the smallest {what} count; use a larger image or more images."
            )
        notes.append(
            f"the image source holds at most {holds} states, so the {what} runs at R = "
            f"{', '.join(map(str, kept))} only (the scale asks for R = {', '.join(map(str, radii))})."
        )
        return kept
    largest = max((r for r in range(1, value) if n_states_for_radius(r) <= holds), default=None)
    if largest is None:
        raise InputError(f"the image source holds at most {holds} states, too few for any {what}; use a larger image.")
    notes.append(
        f"the image source holds at most {holds} states, so {what} runs at R = {largest} "
        f"({n_states_for_radius(largest)} states) instead of R = {value}."
    )
    return largest


def no_setting(key: str) -> str:
    """The message for a setting the scorecard does not have, naming those it has.

    Parameters
    ----------
    key : str
        The setting asked for (underscores or hyphens).

    Returns
    -------
    str
        One sentence, settings written as their options are.
    """
    return (
        f"scorecard has no setting {echo('--' + str(key).replace('_', '-'))}; its settings are "
        f"{', '.join('--' + k.replace('_', '-') for k in SCHEMA)}."
    )


def resolve(representations: list[str], scale: str = "quick", overrides: dict | None = None) -> tuple[dict, list[str]]:
    """The scorecard's settings at ``scale`` with ``overrides``, its codes checked, cut to the source.

    Parameters
    ----------
    representations : list of str
        The codes under test: built-in names, installed plug-ins' or ``module:attribute``.
    scale : {"quick", "paper"}, default "quick"
        The scale of every part's settings.
    overrides : dict, optional
        Scorecard settings (``SCHEMA``) to replace the scale's, as strings or Python values.

    Returns
    -------
    settings : dict
        Every scorecard setting's value.
    notes : list of str
        What was cut to the counts the source holds (the scale's sweeps only).

    Raises
    ------
    InputError
        For an unknown scale or setting, a value its declaration refuses, a code that cannot be
        used (a plug-in that breaks the protocol, probed), or an image source that cannot be read
        or holds too few states.
    """
    if scale not in SCALES:
        raise unknown("scale", scale, SCALES)
    overrides = dict(overrides or {})
    settings = dict(SETTINGS[scale])
    for key, value in overrides.items():
        if key not in SCHEMA:
            raise InputError(no_setting(key))
        settings[key] = SCHEMA[key].read(key, value)
    for name in [*representations, *settings["references"]]:
        check_representation(name)
    check_source(settings["images"])
    holds = load_source(settings["images"]).capacity(capacity.EXPERIMENT.settings[scale]["patch"])
    notes: list[str] = []
    for key, what in (
        ("capacity_radius", "capacity sweep"),
        ("mechanism_radius", "mechanism row"),
        ("partial_radius", "partial training"),
        ("generalisation_radius", "generalisation"),
    ):
        settings[key] = _trimmed(settings, overrides, key, holds, notes, what)
    return settings, notes
