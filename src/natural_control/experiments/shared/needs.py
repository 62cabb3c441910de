"""An experiment's memory and disk per unit, from one function of its own: ``requests(settings,
unit, sources)``, the steps of a unit that need memory or disk, each with the words its refusal
starts with. The contract's ``needs`` combines them (``needs_from``); ``validate`` checks each
of them before any work (``check_requests``), so the estimate a worker and the catalog read is
the one a run is refused by.
"""

from __future__ import annotations

from collections.abc import Callable

from ...infra.resources import Needs, combined

Request = tuple[str, Needs]
"""A step of a unit in words ("fitted value iteration on 243 states (sparse-x4, builtin)") and what it needs."""
Requests = Callable[[dict, dict, dict], list[Request]]
"""``requests(settings, unit, sources) -> [Request, ...]``; ``sources``: the image sources loaded
so far, by spec, which it reads and adds to, so that checking many units loads each once."""


def needs_from(requests: Requests) -> Callable[[dict, dict], Needs]:
    """The contract's ``needs(settings, unit)`` of an experiment whose units' steps ``requests`` gives.

    A unit's steps run one after another: it needs the largest memory of any and every file's
    disk once (``resources.combined``).

    Parameters
    ----------
    requests : callable
        The experiment's ``requests(settings, unit, sources)``.

    Returns
    -------
    callable
        ``needs(settings, unit) -> Needs``.
    """

    def needs(settings: dict, unit: dict) -> Needs:
        return combined(step for _, step in requests(settings, unit, {}))

    needs.__doc__ = f"One unit's memory and disk: its steps' by ``{requests.__module__}.{requests.__name__}``."
    return needs


def check_requests(requests: Requests, settings: dict, units: list[dict]) -> dict:
    """Refuse, before any work, the first step of ``units`` whose memory or disk falls short, in its own words.

    Parameters
    ----------
    requests : callable
        The experiment's ``requests(settings, unit, sources)``.
    settings : dict
        The run's resolved settings.
    units : list of dict
        The units to check, each with all its steps.

    Returns
    -------
    dict
        The image sources loaded, by spec (for the checks that follow, which draw their images).

    Raises
    ------
    InputError
        From ``Needs.check``: one sentence naming the step, its estimate and what is free.
    """
    sources: dict = {}
    for unit in units:
        for what, step in requests(settings, unit, sources):
            step.check(what)
    return sources


def no_estimate(settings: dict, unit: dict) -> Needs:
    """The contract's ``needs`` of an experiment that makes no estimate: what its units use is not
    known before they run (``deep-baseline``'s DQN in PyTorch, ``code-cost``'s codes, whose peak
    it measures), so no worker refuses them and the catalog lists no estimate.

    Parameters
    ----------
    settings : dict
        The run's resolved settings.
    unit : dict
        One of its units.

    Returns
    -------
    Needs
        ``Needs()``: nothing.
    """
    return Needs()
