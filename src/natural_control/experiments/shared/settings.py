"""The settings several experiments share, each with one meaning wherever it appears; an
experiment gives each its own values with ``Setting.at``.
"""

from __future__ import annotations

from ...engine.compound import ListOf, State
from ...engine.kinds import Choice, Integer, Number, RepresentationName, Text
from ...engine.schema import REPRESENTATION_PARAMS, Setting
from ...model import task
from ...representations import Representation, representation_with

RADIUS = Setting(Integer(1), "R: positions {-R..R}^2, n = 3(2R+1)^2 states")
P = Setting(Number(0, 1), "target chain parameter p")
APPENDIX_P = [0.0, 0.25, 0.5, 0.75, 0.9, 0.99, 1.0]
"""Appendix A3's p: discounted evaluates the stationary policies at each, and horizon checks that
Tables 2 and 3 hold at each."""
HORIZON = Setting(Integer(1), "number of periods N")
BOUNDARY = Setting(Choice(("reference", "constrained")), "leaving-D rules: reference (the paper's) or constrained")
PATCH = Setting(Integer(1), "state patch side A in pixels")
SEED = Setting(Integer(0), "seed of random codes (the Gabor dictionary) and random training sets")
IMAGES = Setting(Text("a source spec"), "image source: builtin, a file or folder, dead-leaves:SIDE")
REPRESENTATION = Setting(RepresentationName(), "image representation of the fitted network")
REPRESENTATION_LIST = Setting(ListOf(RepresentationName()), "image representations compared")
EXTRACTION = Setting(Choice(("mosaic", "aligned")), "state features: mosaic (the paper's) or aligned")
SOLVER = Setting(Choice(("lsqr", "direct")), "least-squares solver: lsqr or direct")
TOL = Setting(Number(0, 1), "LSQR tolerance")
MAXIT = Setting(Integer(1), "most LSQR iterations per period")
DTYPE = Setting(Choice(("float64", "float32")), "floating type of the design matrix")
OPTIMAL_START = Setting(State(), "start state 'ax,ay,bx,by' of the optimal and fitted policies").at(
    [list(task.OPTIMAL_START[0]), list(task.OPTIMAL_START[1])]
)
GREEDY_START = Setting(State(), "start state 'ax,ay,bx,by' of the greedy policy").at(
    [list(task.GREEDY_START[0]), list(task.GREEDY_START[1])]
)
STATE_GROUPS = Setting(
    ListOf(ListOf(Integer(1)), sep=";"),
    "state counts, one comma-separated group per representation, groups separated by ';'",
)
FRACTION = Setting(Number(0, 1, open_low=True), "share of the states in the training set")
NONZEROS = Setting(Integer(1), "nonzeros k per code patch of the omp-xK codes")
LASSO_PENALTY = Setting(Number(0, open_low=True), "penalty of the lasso-xK codes (scikit-learn's alpha)")


def representation_for(name: str, settings: dict) -> Representation:
    """The representation ``name`` with an experiment's seed, nonzeros and lasso penalty, checked.

    Parameters
    ----------
    name : str
        A representation name, such as ``omp-x4``, or ``module:attribute`` (a plug-in gets
        those settings its factory takes).
    settings : dict
        Resolved settings holding ``seed`` and the keys of ``REPRESENTATION_PARAMS``.

    Returns
    -------
    Representation
        The code, its parameters checked (``check``) where it has any to check.

    Raises
    ------
    InputError
        If a parameter is out of the code's range.
    """
    code = representation_with(name, settings["seed"], **{p: settings[k] for k, p in REPRESENTATION_PARAMS.items()})
    getattr(code, "check", lambda: None)()
    return code
