"""The tracking benchmark as a Gymnasium environment, registered as ``natural_control/Tracking-v0``
when this module is imported (Gymnasium's ``"module:id"`` form imports it for you).

>>> import gymnasium
>>> env = gymnasium.make("natural_control.env:natural_control/Tracking-v0", radius=2, horizon=20, p=0.75)
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(0)

Observation: the current state's representation vector (float32), or with
``representation="pixels"`` its raw ``A x A x 1`` patch as uint8. Action: an index into the
controls ``U = [(1,0), (0,1), (0,0)]`` (``docs/guide/task.md``). Reward: minus the period's cost
``|a|^2``. An episode starts at period 0 and is truncated after ``horizon`` periods.

Leaving D. A move that takes the tracker outside ``D`` ends the episode (``terminated``), with
``info["left_D"] = True``, ``info["state"]`` the off-grid ``(a, b)`` and the observation of the
last state inside D. Nothing more is charged (unless ``leave_cost`` is set), which is what the
model's policy evaluation does: under ``reference`` semantics a successor outside D contributes
nothing, so the expected return of any policy is minus ``natural_control.model.solvers.evaluate_policy``.
Under ``constrained`` semantics leaving D is a violation (the model's value is inf); the episode
ends the same way and ``info["action_mask"]`` says which controls cannot leave D.
Because rewards are costs, ending early is attractive to a learning agent: give ``leave_cost``
(charged on the step that leaves D) when training one.

``env.unwrapped.controls[i]`` is the tracker move ``(dx, dy)`` of action ``i``. ``info`` has the
same keys at every step: ``state`` ``((ax, ay), (bx, by))``, ``period``, ``left_D``,
``action_mask`` (int8, the controls the task allows here) and ``optimal_value``, the exact
optimal cost-to-go from this state and period (dynamic programming); once the tracker has left D,
what the model charges for the rest: 0 under ``reference`` semantics (a successor outside D
contributes nothing) and inf under ``constrained`` (leaving D is a violation). The optimal policy is
time-varying; the period is in ``info``, not in the observation.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .infra.errors import InputError
from .model.task import CONTROLS, MOVES, OUTSIDE, TrackingTask

ENV_ID = "natural_control/Tracking-v0"

PIXELS = "pixels"
"""Representation name for the raw uint8 patch."""
RENDER_SIDE = 360
"""Height in pixels of each panel of a rendered frame."""


class TrackingEnv(gym.Env):
    """The tracking task driven one period at a time (see the module docstring).

    ``images``: an image source spec; ``representation``: a name from
    ``natural_control.representations.REPRESENTATIONS``, an installed plug-in's name,
    ``"module:attribute"`` for a code of your own, or ``"pixels"``; ``patch``: the
    state patch side ``A``; ``code_seed``: the seed of random codes (the Gabor dictionary).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        radius: int = 4,
        horizon: int = 30,
        p: float = 0.0,
        images: str = "builtin",
        representation: str = "sparse-x4",
        boundary: str = "reference",
        *,
        patch: int = 19,
        code_seed: int = 0,
        leave_cost: float = 0.0,
        render_mode: str | None = None,
    ):
        # Imported here: the module Gymnasium imports for the entry point stays light until an environment is made.
        from .images import load_source
        from .model.solvers import dynamic_programming, validate_horizon
        from .representations import check_representation, design_matrix

        self.task = TrackingTask(radius, p, boundary)
        self._after_leaving = 0.0 if boundary == "reference" else math.inf  # comparable with ==, unlike NaN
        validate_horizon(horizon)
        if representation != PIXELS:  # a plug-in is imported and probed here, before any state is coded
            check_representation(representation, others=(PIXELS,))
        if not (math.isfinite(leave_cost) and leave_cost >= 0):
            raise InputError(f"leave_cost must be a finite number >= 0, got {leave_cost}.")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InputError(f"unknown render_mode {render_mode!r}; choose 'rgb_array' or None.")
        self.horizon = int(horizon)
        self.leave_cost = float(leave_cost)
        self.render_mode = render_mode
        self.patch = patch
        self.source = load_source(images)
        self.cells = self.source.cells(self.task.n_states, patch)
        if representation == PIXELS:
            self.source.check_distinct(self.cells, patch)
            pixels = np.round(self.source.patches(self.cells, patch) * 255)
            self.observations = pixels.astype(np.uint8)[..., None]
            self.observation_space = spaces.Box(0, 255, (patch, patch, 1), np.uint8)
        else:
            self.observations = design_matrix(
                self.source, representation, self.task.n_states, patch=patch, seed=code_seed, dtype=np.float32
            )
            low, high = self.observations.min(), self.observations.max()  # the range of this code's vectors
            self.observation_space = spaces.Box(low, high, self.observations.shape[1:], np.float32)
        self.action_space = spaces.Discrete(len(CONTROLS))
        self.controls: tuple[tuple[int, int], ...] = tuple((int(dx), int(dy)) for dx, dy in CONTROLS)
        """The tracker move ``(dx, dy)`` of each action, in the order of ``U`` (``docs/guide/task.md``)."""
        self.optimal_values = dynamic_programming(self.task, self.horizon).values
        kept = np.where(self.task.exists, self.task.probabilities, 0.0)  # transitions at the floor do not exist
        self._next_move = kept / kept.sum(axis=1, keepdims=True)
        self._index = 0  # the current state, or after leaving D the last state inside it
        self._live = False
        self._period = 0
        self._shown: tuple[tuple[int, int], tuple[int, int]] = self.task.state(0)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start at ``options["start"] = ((ax, ay), (bx, by))`` or at a state drawn uniformly."""
        super().reset(seed=seed)
        options = dict(options or {})
        start = options.pop("start", None)
        if options:
            raise InputError(f"unknown reset option(s) {', '.join(map(repr, options))}; the only option is 'start'.")
        if start is None:
            self._index = int(self.np_random.integers(self.task.n_states))
        else:
            try:
                (ax, ay), (bx, by) = start
            except (TypeError, ValueError):
                raise InputError(f"start must be ((ax, ay), (bx, by)), got {start!r}.") from None
            self._index = self.task.index((int(ax), int(ay)), (int(bx), int(by)))
        self._live, self._period = True, 0
        self._shown = self.task.state(self._index)
        return self.observations[self._index].copy(), self._info(left=False)

    def step(self, action):
        """Gymnasium's ``step``: the tracker makes control ``action`` and the target a random move; the reward is
        minus the state's cost (and ``leave_cost`` on leaving D, which ends the episode; ``horizon`` truncates it).
        """
        if not self._live:
            raise InputError("the episode has ended (or never began); call reset() before step().")
        if not self.action_space.contains(action):
            raise InputError(f"action must be a control index 0, 1 or 2, got {action!r}.")
        i, u = self._index, int(action)
        b2 = int(self.np_random.choice(3, p=self._next_move[i]))
        nxt = int(self.task.successors[i, u, b2])
        reward = -float(self.task.cost[i])
        self._period += 1
        left = nxt == OUTSIDE
        if left:
            a2 = self.task.a[i] + CONTROLS[u] - MOVES[b2]
            self._shown = (tuple(int(v) for v in a2), tuple(int(v) for v in MOVES[b2]))
            reward -= self.leave_cost
        else:
            self._index = nxt
            self._shown = self.task.state(nxt)
        truncated = not left and self._period == self.horizon
        self._live = not (left or truncated)
        return self.observations[self._index].copy(), reward, left, truncated, self._info(left=left)

    def _info(self, left: bool) -> dict[str, Any]:
        return {
            "state": self._shown,
            "period": self._period,
            "left_D": left,
            "action_mask": self.task.allowed[self._index].astype(np.int8),
            "optimal_value": self._after_leaving if left else float(self.optimal_values[self._period, self._index]),
        }

    def render(self) -> np.ndarray | None:
        """An RGB frame: the parent image with the state's patch outlined, the patch itself
        enlarged, and the grid of positions with the target (green, at the centre since
        ``a = c - t``) and the tracker (blue); the period, state and cost are written below.
        """
        if self.render_mode is None:
            gym.logger.warn("render() needs render_mode='rgb_array' when the environment is made.")
            return None
        from PIL import Image, ImageDraw

        h, r = RENDER_SIDE, self.task.radius
        (ax, ay), (bx, by) = self._shown
        inside = max(abs(ax), abs(ay)) <= r
        image, row, col = self.cells[self._index]
        parent = self.source.images[image]
        scale = h / parent.side
        frame = Image.new("RGB", (3 * h + 40, h + 30), "white")
        gray = Image.fromarray(np.round(parent.pixels * 255).astype(np.uint8))
        frame.paste(gray.resize((h, h), Image.Resampling.BILINEAR).convert("RGB"), (0, 0))
        draw = ImageDraw.Draw(frame)
        x0, y0 = col * self.patch * scale, row * self.patch * scale
        size = max(self.patch * scale, 3)
        draw.rectangle([x0 - 2, y0 - 2, x0 + size + 2, y0 + size + 2], outline=(230, 30, 30), width=2)
        tile = parent.pixels[row * self.patch : (row + 1) * self.patch, col * self.patch : (col + 1) * self.patch]
        enlarged = Image.fromarray(np.round(tile * 255).astype(np.uint8)).resize((h, h), Image.Resampling.NEAREST)
        frame.paste(enlarged.convert("RGB"), (h + 20, 0))
        draw.rectangle([h + 20, 0, 2 * h + 19, h - 1], outline=(230, 30, 30), width=2)
        side = 2 * r + 1
        cell = h / side
        left = 2 * h + 40

        def box(x: int, y: int, pad: float) -> list[float]:
            cx, cy = left + (x + r) * cell, (r - y) * cell  # y grows upwards
            return [cx + pad, cy + pad, cx + cell - pad, cy + cell - pad]

        if cell >= 6:
            for j in range(side + 1):
                draw.line([left + j * cell, 0, left + j * cell, h], fill=(210, 210, 210))
                draw.line([left, j * cell, left + h, j * cell], fill=(210, 210, 210))
        draw.rectangle([left, 0, left + h - 1, h - 1], outline=(120, 120, 120))
        draw.ellipse(box(0, 0, 0), fill=(40, 170, 60))
        if inside:
            draw.rectangle(box(ax, ay, cell / 4), fill=(30, 80, 220))
        status = f"cost {ax * ax + ay * ay}" if inside else "left D"
        draw.text(
            (4, h + 8),
            f"period {self._period}/{self.horizon}   a = ({ax}, {ay})   b = ({bx}, {by})   {status}"
            "   [image | state patch | grid: target green, tracker blue]",
            fill=(0, 0, 0),
        )
        return np.asarray(frame)


if ENV_ID not in gym.registry:  # a reload must not register twice
    gym.register(id=ENV_ID, entry_point="natural_control.env:TrackingEnv")
