"""The paper's experiments, one module each; ``EXPERIMENTS`` maps CLI names to modules."""

from __future__ import annotations

from types import ModuleType

from ..errors import InputError
from . import (  # issue 9
    all_initial_states,
    capacity,
    deep_baseline,
    discounted,
    generalisation,
    horizon,
    initial_states,
    iterations,
    mechanism,
    partial_training,
    tracking_cost,
)

EXPERIMENTS: dict[str, ModuleType] = {
    m.NAME: m
    for m in (
        horizon,
        initial_states,
        discounted,
        iterations,
        capacity,
        tracking_cost,
        all_initial_states,
        partial_training,
        mechanism,
        generalisation,
        deep_baseline,
    )
}


def get_experiment(name: str) -> ModuleType:
    """The experiment module called ``name``; InputError naming the known ones otherwise."""
    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}; choose one of {', '.join(EXPERIMENTS)}.")
    return EXPERIMENTS[name]
