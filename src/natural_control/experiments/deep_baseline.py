"""Deep-RL baseline: Stable-Baselines3 DQN on the Gymnasium environment, on raw pixels and on
a sparse code, beside fitted value iteration and the exact optimum (needs ``natural-control[deep]``).

One experiment kept whole (about 500 lines): DQN's training on the task, the exact and fitted
rows it is scored against, its claims and its three-panel figure are read together.

Every policy's expected total cost is computed exactly, by policy evaluation on the model,
from the standard starts: ``((0,1),(0,0))`` for the learned and optimal trackers and
``((0,0),(0,0))`` for the greedy one (as in tracking-cost); ``optimal_share`` is the share of
all feasible starts from which the policy's cost is the optimum's (to ``fitted.FITTED_RTOL``),
the measure the claims compare. DQN's policy is the greedy action
of its Q-network at every state's observation (one batch), a stationary policy; the optimal
policy varies with the period, so over a finite horizon the best stationary policy can cost a
little more than the optimum. A learned policy that can leave D from its start is reported
with cost inf: under the benchmark's model (dynamic programming's penalty) leaving D is never
worth it, while policy evaluation alone would count the rest of such a path as free.

DQN trains on episodes from uniformly drawn starts, with ``leave_cost = 2 R^2 N`` charged on
leaving D (more than staying could ever cost), so that ending an episode early does not pay.
``train_seconds`` is wall-clock training time (fitted VI: the fit; exact rows: the solve);
``env_steps`` counts environment steps, 0 for the rows that use the known model instead.

DQN trains once per seed of ``seeds`` (its network, exploration, replay sampling and episode
starts), each one unit of work, and its row carries that ``seed``. The sparse code is drawn
once, with ``seed``, for DQN's observations and fitted VI alike, so the spread over seeds is
DQN's own; fitted VI, the exact optimum and greedy draw nothing else, so each has one row per
state count with an empty ``seed``. ``spread`` gives each learned agent's mean and min-max
over its rows, for the plot and the derived table ``deep-baseline-spread``.

What it shows and what it does not: one DQN architecture (``net_arch``) with one budget of
environment steps (``dqn_steps``), at p = 0.75, where the greedy policy is optimal from every
feasible start, so a stationary policy can be optimal; fitted VI uses the known model (no
environment steps), and at these counts its code has more features than states (it interpolates).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..engine.compound import ListOf
from ..engine.contract import Experiment
from ..engine.kinds import Integer, Number
from ..engine.schema import Setting
from ..env import PIXELS, TrackingEnv
from ..images import check_source, load_source
from ..infra.errors import InputError
from ..learning.fvi import fitted_value_iteration
from ..model.solvers import dynamic_programming, evaluate_policy, greedy_controls, validate_horizon
from ..model.task import OUTSIDE_PENALTY, TrackingTask, radius_for_states, validate_parameters
from ..reporting.claims import Claim, format_setting, state_label
from ..representations import check_representation, design_matrix
from .shared.fitted import is_optimal
from .shared.needs import no_estimate
from .shared.settings import (
    BOUNDARY,
    GREEDY_START,
    HORIZON,
    IMAGES,
    OPTIMAL_START,
    PATCH,
    REPRESENTATION,
    REPRESENTATION_LIST,
    SEED,
    P,
)

NAME = "deep-baseline"
PAPER = "not in the paper (a deep-RL baseline)"
TITLE = "DQN against fitted value iteration and the exact optimum"
COLUMNS = [
    "agent",
    "representation",
    "states",
    "seed",
    "expected_cost",
    "optimal_share",
    "optimal",
    "greedy",
    "train_seconds",
    "env_steps",
]
SCHEMA = {
    "p": P.at(0.75),
    "boundary": BOUNDARY.at("reference"),
    "patch": PATCH.at(19),
    "seed": SEED.at(0),
    "optimal_start": OPTIMAL_START,
    "greedy_start": GREEDY_START,
    "representations": REPRESENTATION_LIST.at([PIXELS, "sparse-x4"]),
    "fvi_representation": Setting(REPRESENTATION.kind, "representation of the fitted-VI comparison").at("sparse-x4"),
    "learning_rate": Setting(Number(0, open_low=True), "DQN learning rate").at(1e-3),
    "gamma": Setting(Number(0, 1, open_low=True), "DQN discount factor").at(0.95),
    "buffer_size": Setting(Integer(1), "DQN replay buffer size").at(50000),
    "learning_starts": Setting(Integer(0), "DQN steps before learning starts").at(1000),
    "batch_size": Setting(Integer(1), "DQN minibatch size").at(64),
    "train_freq": Setting(Integer(1), "DQN steps between updates").at(4),
    "target_update_interval": Setting(Integer(1), "DQN steps between target-network updates").at(500),
    "exploration_fraction": Setting(Number(0, 1), "DQN share of training spent lowering exploration").at(0.3),
    "exploration_final_eps": Setting(Number(0, 1), "DQN final exploration rate").at(0.05),
    "net_arch": Setting(ListOf(Integer(1), unique=False), "DQN hidden layer sizes").at([64, 64]),
    "torch_threads": Setting(Integer(1), "PyTorch threads").at(1),
    "images": IMAGES.at("builtin", "dead-leaves:2844"),
    "states": Setting(ListOf(Integer(1)), "state counts n = 3(2R+1)^2").at([27, 75], [27, 75, 147, 243]),
    "horizon": HORIZON.at(20, 30),
    "dqn_steps": Setting(Integer(1), "DQN environment steps").at(20000, 200000),
    "seeds": Setting(
        ListOf(Integer(0)), "DQN seeds, one training run each (network, exploration, replay, episode starts)"
    ).at([0, 1, 2], [0, 1, 2, 3, 4]),
}
AGENTS = ("dqn", "fitted-vi", "optimal", "greedy")
LEARNED = ("dqn", "fitted-vi")
SPREAD = "deep-baseline-spread"
SPREAD_OF = ("expected_cost", "optimal_share", "train_seconds")
"""The columns whose mean and min-max over a learned agent's rows the spread gives."""
SPREAD_COLUMNS = [
    "agent",
    "representation",
    "states",
    "runs",
    "leaving",
    *(f"{column}_{stat}" for column in SPREAD_OF for stat in ("mean", "min", "max")),
    "optimal",
    "greedy",
]
REQUIRES = ("stable_baselines3", "torch")
"""Modules of the optional ``deep`` extra; ``reproduce`` skips this experiment without them."""


def validate(settings: dict) -> None:
    validate_parameters(1, settings["p"], settings["boundary"])
    validate_horizon(settings["horizon"])
    check_source(settings["images"])
    for n in settings["states"]:
        task = TrackingTask(radius_for_states(n), settings["p"], settings["boundary"])
        task.index(*settings["optimal_start"])
        task.index(*settings["greedy_start"])
        load_source(settings["images"]).state_cells(n, settings["patch"])
    for name in settings["representations"]:
        if name != PIXELS:
            check_representation(name, others=(PIXELS,))
    check_representation(settings["fvi_representation"])


def units(settings: dict) -> list[dict]:
    """Per state count: DQN on each representation with each seed first (so a missing extra fails
    at once), then fitted VI, optimal and greedy once each (no seed).
    """
    out = []
    for n in settings["states"]:
        out += [
            {"states": n, "agent": "dqn", "representation": r, "seed": seed}
            for r in settings["representations"]
            for seed in settings["seeds"]
        ]
        out += [
            {"states": n, "agent": "fitted-vi", "representation": settings["fvi_representation"], "seed": None},
            {"states": n, "agent": "optimal", "representation": "", "seed": None},
            {"states": n, "agent": "greedy", "representation": "", "seed": None},
        ]
    return out


def cost(settings: dict, unit: dict) -> float:
    """Relative work of a unit: DQN's environment steps; an exact row or fitted VI costs less than
    one DQN step (about 0.4 ms here) in seconds, counted as one.
    """
    return float(settings["dqn_steps"]) if unit["agent"] == "dqn" else 1.0


def leave_cost(task: TrackingTask, horizon: int) -> float:
    """A charge for leaving D above anything staying could cost: ``2 R^2 N``."""
    return 2.0 * task.radius**2 * horizon


def feasible_cost(task: TrackingTask, controls: np.ndarray, horizon: int) -> np.ndarray:
    """Expected total cost from every start, inf where the policy can leave D (constrained evaluation)."""
    strict = TrackingTask(task.radius, task.p, "constrained")
    return evaluate_policy(strict, controls, horizon)[0]


def train_dqn(settings: dict, task: TrackingTask, representation: str, seed: int) -> tuple[np.ndarray, float, int]:
    """Train DQN with ``seed`` on the environment; returns its greedy control at every state, seconds, env steps."""
    try:
        import torch
        from stable_baselines3 import DQN
        from stable_baselines3.common.logger import Logger
    except ImportError:
        raise InputError(
            "the DQN baseline needs the deep extra: install natural-control[deep] (Stable-Baselines3 and torch)."
        ) from None
    torch.set_num_threads(settings["torch_threads"])
    horizon = settings["horizon"]
    env = TrackingEnv(
        task.radius,
        horizon,
        task.p,
        settings["images"],
        representation,
        task.boundary,
        patch=settings["patch"],
        code_seed=settings["seed"],
        leave_cost=leave_cost(task, horizon),
    )
    model = DQN(
        "MlpPolicy",
        env,
        seed=seed,
        verbose=0,
        device="cpu",
        policy_kwargs={"net_arch": list(settings["net_arch"])},
        **{
            key: settings[key]
            for key in (
                "learning_rate",
                "gamma",
                "buffer_size",
                "learning_starts",
                "batch_size",
                "train_freq",
                "target_update_interval",
                "exploration_fraction",
                "exploration_final_eps",
            )
        },
    )
    model.set_logger(Logger(folder=None, output_formats=[]))  # the default makes a folder in /tmp per run
    started = time.perf_counter()
    model.learn(total_timesteps=settings["dqn_steps"])
    seconds = time.perf_counter() - started
    controls, _ = model.predict(env.observations, deterministic=True)
    return np.asarray(controls, dtype=np.intp), seconds, int(model.num_timesteps)


def run_unit(settings: dict, states: int, agent: str, representation: str, seed: int | None) -> list[dict]:
    """One row: ``agent``'s expected cost at ``states`` (DQN trained with ``seed``; the others take
    None), and the share of feasible starts from which its policy is optimal.
    """
    task = TrackingTask(radius_for_states(states), settings["p"], settings["boundary"])
    horizon = settings["horizon"]
    start, greedy_start = task.index(*settings["optimal_start"]), task.index(*settings["greedy_start"])
    started = time.perf_counter()
    dp = dynamic_programming(task, horizon)
    dp_seconds = time.perf_counter() - started
    optimal = dp.values[0]
    greedy = evaluate_policy(task, greedy_controls(task), horizon)[0]
    steps = 0
    if agent == "dqn":
        controls, seconds, steps = train_dqn(settings, task, representation, seed)
        costs = feasible_cost(task, controls, horizon)
    elif agent == "fitted-vi":
        phi = design_matrix(settings["images"], representation, states, patch=settings["patch"], seed=settings["seed"])
        started = time.perf_counter()
        fit = fitted_value_iteration(task, phi, horizon, solver="direct")
        seconds = time.perf_counter() - started
        costs = feasible_cost(task, fit.controls, horizon)
    elif agent == "optimal":
        costs, seconds = optimal, dp_seconds
    elif agent == "greedy":
        costs, seconds = greedy, 0.0
    else:
        raise InputError(f"unknown agent {agent!r}; choose one of {', '.join(AGENTS)}.")
    feasible = optimal < OUTSIDE_PENALTY
    return [
        {
            "agent": agent,
            "representation": representation,
            "states": states,
            "seed": seed,
            "expected_cost": float(costs[greedy_start if agent == "greedy" else start]),
            "optimal_share": float(is_optimal(costs[feasible], optimal[feasible]).mean()),
            "optimal": float(optimal[start]),
            "greedy": float(greedy[greedy_start]),
            "train_seconds": round(seconds, 3),
            "env_steps": steps,
        }
    ]


def spread(rows: list[dict]) -> list[dict]:
    """Per learned agent, representation and state count: the mean, min and max over its rows (one
    per seed for DQN, one for fitted VI) of each of ``SPREAD_OF``; ``runs``
    counts the rows, ``leaving`` those whose policy can leave D (cost inf, so the mean and max are inf).
    """
    out = []
    for key in dict.fromkeys((r["agent"], r["representation"], r["states"]) for r in rows if r["agent"] in LEARNED):
        mine = [r for r in rows if (r["agent"], r["representation"], r["states"]) == key]
        row = dict(zip(("agent", "representation", "states"), key))
        row["runs"] = len(mine)
        row["leaving"] = sum(math.isinf(r["expected_cost"]) for r in mine)
        for column in SPREAD_OF:
            values = np.array([r[column] for r in mine], dtype=float)
            row.update({f"{column}_{stat}": float(getattr(values, stat)()) for stat in ("mean", "min", "max")})
        out.append({**row, "optimal": mine[0]["optimal"], "greedy": mine[0]["greedy"]})
    return out


def tables(rows: list[dict], settings: dict) -> dict[str, tuple[list[dict], list[str]]]:
    """deep-baseline-spread.csv: ``spread`` of the rows."""
    return {SPREAD: (spread(rows), SPREAD_COLUMNS)}


def bars(ax, pos: np.ndarray, width: float, counts: list, rows: list[dict], group: dict, column: str, style: dict):
    """One agent's bars at the mean of ``column`` over its rows at each state count (none where
    inf), black whiskers from min to max where it has several rows, a faint dot for each seed's row.
    """
    summary = [group.get(n) for n in counts]
    mean = np.array([s[f"{column}_mean"] if s else math.nan for s in summary])
    mean[np.isinf(mean)] = math.nan
    ax.bar(pos, mean, width, alpha=0.8, **style)
    several = [i for i, s in enumerate(summary) if s and s["runs"] > 1 and math.isfinite(s[f"{column}_max"])]
    if several:
        low, high = (np.array([summary[i][f"{column}_{stat}"] for i in several]) for stat in ("min", "max"))
        centre = mean[several]
        ax.errorbar(
            pos[several],
            centre,
            [centre - low, high - centre],
            fmt="none",
            ecolor="black",
            capsize=3,
            label="min-max over seeds",
        )
    for i, n in enumerate(counts):
        seeded = sorted((r["seed"], r[column]) for r in rows if r["states"] == n and r["seed"] is not None)
        values = np.array([v for _, v in seeded], dtype=float)
        offsets = width * np.linspace(-0.3, 0.3, len(values)) if len(values) > 1 else np.zeros(len(values))
        shown = np.isfinite(values)
        if shown.any():
            ax.plot(pos[i] + offsets[shown], values[shown], "o", color="black", alpha=0.45, ms=3.5, label="one seed")


def plot(rows: list[dict], settings: dict):
    """Expected cost per learned agent at each state count (mean over seeds, min-max, each seed)
    with the exact optimum and greedy; the share of feasible starts where each is optimal, and
    training time, likewise.
    """
    from ..reporting.plotting import figure, legend_outside

    fig, (cost_ax, share_ax, time_ax) = figure(ncols=3, width=4.6, height=4.2)
    counts = list(dict.fromkeys(r["states"] for r in rows))
    summary = spread(rows)
    learned = list(dict.fromkeys((s["agent"], s["representation"]) for s in summary))
    width = 0.8 / max(len(learned), 1)
    colours = ["tab:orange", "tab:purple", "tab:green", "tab:brown", "tab:pink"]
    start, greedy_start = state_label(settings["optimal_start"]), state_label(settings["greedy_start"])
    x = np.arange(len(counts))
    for j, (agent, rep) in enumerate(learned):
        pos = x - 0.4 + width * (j + 0.5)
        group = {s["states"]: s for s in summary if (s["agent"], s["representation"]) == (agent, rep)}
        mine = [r for r in rows if (r["agent"], r["representation"]) == (agent, rep)]
        name = f"DQN ({rep}), mean of {len(settings['seeds'])} seeds" if agent == "dqn" else f"fitted VI ({rep})"
        style = {"color": colours[j % len(colours)], "label": f"{name}, from {start}"}
        for ax, column in ((cost_ax, "expected_cost"), (share_ax, "optimal_share"), (time_ax, "train_seconds")):
            bars(ax, pos, width, counts, mine, group, column, style)
        for xp, n in zip(pos, counts):
            if n in group and group[n]["leaving"]:
                s = group[n]
                text = "leaves D" if s["runs"] == 1 else f"{s['leaving']} of {s['runs']} seeds leave D"
                cost_ax.annotate(text, (xp, 0), rotation=90, ha="center", va="bottom", fontsize=8)
            steps = sorted({r["env_steps"] for r in mine if r["states"] == n} - {0})
            if steps:
                time_ax.annotate(
                    "/".join(f"{v // 1000}k" for v in steps) + " steps",
                    (xp, group[n]["train_seconds_mean"] / 1.5),
                    rotation=90,
                    ha="center",
                    va="top",
                    fontsize=7,
                    color="white",
                )
    reference = [next(r for r in rows if r["states"] == n) for n in counts]
    for key, style, label in (
        ("optimal", {"colors": "black", "linestyles": "--"}, f"exact optimal, from {start}"),
        ("greedy", {"colors": "tab:red", "linewidths": 2}, f"exact greedy, from {greedy_start}"),
    ):  # one level across each group of bars, so no marker hides a seed's dot
        cost_ax.hlines([r[key] for r in reference], x - 0.45, x + 0.45, label=label, **style)
    greedy = [
        next((r["optimal_share"] for r in rows if (r["agent"], r["states"]) == ("greedy", n)), math.nan) for n in counts
    ]
    share_ax.hlines(greedy, x - 0.45, x + 0.45, colors="tab:red", linewidths=2)
    for ax in (cost_ax, share_ax, time_ax):
        ax.set_xticks(x, [str(n) for n in counts])
        ax.set_xlabel("number of states")
    cost_ax.set(ylabel="expected total cost (exact)", title=f"N = {settings['horizon']}, p = {settings['p']:g}")
    share_ax.set(
        ylabel="share of feasible starts where optimal", ylim=(0, 1.05), title="optimal from every start? (red: greedy)"
    )
    time_ax.set(ylabel="training wall-clock seconds", yscale="log", title="training time (wall clock)")
    legend_outside(fig, cost_ax, fontsize=8)
    fig.suptitle(TITLE)
    return fig


def caption(tables: dict, settings: dict) -> str:
    seeds = settings["seeds"]
    return (
        f"Expected total cost over N = {settings['horizon']} periods (p = {settings['p']:g}), by exact policy "
        f"evaluation, of DQN ({settings['dqn_steps']} steps, trained with each of {len(seeds)} seeds: "
        f"{', '.join(map(str, seeds))}) and fitted VI ({settings['fvi_representation']}, one deterministic fit) "
        f"policies from {state_label(settings['optimal_start'])}, beside the exact optimal policy from the same "
        f"start and the exact greedy policy from {state_label(settings['greedy_start'])}. "
        f"DQN's bars are the mean over its {len(seeds)} seeds, its whiskers the min-max over them (not a standard "
        f"deviation) and the faint dots each seed; the sparse code is drawn once (seed {settings['seed']}), so the "
        "spread is DQN's own. Middle: the share of all feasible starts from which each policy's cost is the optimum's "
        "(the red level: the greedy policy's), shown likewise. Right: training time, shown likewise; fitted VI's is "
        "the fit alone, on the known model, with no environment steps. A learned policy that can leave D has cost inf "
        "and is marked 'leaves D' (with several seeds: how many of them); a mean over seeds with one such seed is inf. "
        f"This compares one DQN architecture (hidden layers {format_setting(settings['net_arch'])}) and one budget of "
        "environment steps, at one p; it does not show that no deep network would do better, or as well with fewer "
        "steps."
    )


def _share_ratio(representation: str):
    """Reader: DQN's mean share of optimal starts on ``representation`` over fitted VI's, at the
    largest state count run (None where either is missing or fitted VI is optimal from none).
    """

    def read(tables) -> float | None:
        summary = tables.get(SPREAD, [])
        if not summary:
            return None
        largest = max(r["states"] for r in summary)
        found = {(r["agent"], r["representation"]): r["optimal_share_mean"] for r in summary if r["states"] == largest}
        fitted = [share for (agent, _), share in found.items() if agent == "fitted-vi"]
        dqn = found.get(("dqn", representation))
        return dqn / fitted[0] if dqn is not None and fitted and fitted[0] > 0 else None

    return read


def _least_time_ratio(tables) -> float | None:
    """Reader: the least, over the state counts and DQN's representations, of DQN's mean training
    seconds over fitted VI's fit seconds (None where either is missing).
    """
    summary = tables.get(SPREAD, [])
    fitted = {r["states"]: r["train_seconds_mean"] for r in summary if r["agent"] == "fitted-vi"}
    ratios = [
        r["train_seconds_mean"] / max(fitted[r["states"]], 1e-3)  # the CSV rounds seconds to 1 ms
        for r in summary
        if r["agent"] == "dqn" and r["states"] in fitted
    ]
    return min(ratios) if ratios else None


SCOPE = (
    "one DQN architecture and one budget of environment steps at p = 0.75, where greedy is optimal from every "
    "feasible start; fitted VI uses the known model, and at these counts its code has more features than states; "
    "the min-max over seeds is in deep-baseline-spread.csv"
)
"""What the DQN comparison shows and what it does not, for the notes of its claims."""
CLAIMS = [
    *(
        Claim(
            "deep learning is not necessary for efficient optimal control with natural images (Abstract, Sec. 5): "
            f"at the largest state count run, DQN on {name} is optimal from a smaller share of feasible starts than "
            "fitted VI with a linear network (DQN's mean over seeds over fitted VI's share)",
            1,
            _share_ratio(name),
            compare="<",
            requires={"representations": [name]},
            fitted=True,
            ours=True,
            note=SCOPE,
        )
        for name in (PIXELS, "sparse-x4")
    ),
    Claim(
        "DQN's training takes longer than fitted VI's fit at every state count run, on each representation (the "
        "least ratio of DQN's mean training seconds to the fit's)",
        1,
        _least_time_ratio,
        compare=">",
        fitted=True,
        ours=True,
        note="wall-clock seconds on the run's machine, the representation images built before either starts; "
        "DQN also needs its environment steps (dqn-steps), fitted VI none",
    ),
]


EXPERIMENT = Experiment(
    name=NAME,
    module=__name__,
    paper=PAPER,
    title=TITLE,
    columns=COLUMNS,
    schema=SCHEMA,
    units=units,
    run_unit=run_unit,
    plot=plot,
    caption=caption,
    cost=cost,
    needs=no_estimate,
    claims=CLAIMS,
    tables=tables,
    validate=validate,
    requires=REQUIRES,
)
