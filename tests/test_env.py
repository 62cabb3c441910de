"""The Gymnasium environment: API checks, seeding, and returns against the exact solvers."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import natural_control  # noqa: F401  (registers the environment)
from natural_control.env import ENV_ID, PIXELS, TrackingEnv
from natural_control.images import load_source
from natural_control.infra.errors import InputError
from natural_control.model.solvers import dynamic_programming, evaluate_policy
from natural_control.model.task import OUTSIDE_PENALTY, TrackingTask
from natural_control.representations import REPRESENTATIONS, design_matrix

IMAGES = "builtin:brick"  # one image loads fast and holds every state count used here
CHECK_IMAGES = "dead-leaves:156"  # radius 1 and 169 code patches: enough to whiten, quick to code
TRACKER_BLUE = (30, 80, 220)


def make(**kwargs) -> TrackingEnv:
    return TrackingEnv(**{"radius": 1, "horizon": 5, "p": 0.5, "images": IMAGES, "representation": "raw", **kwargs})


def episode(env, controls, seed=None, start=None):
    """Run one episode; ``controls(period, state index)`` picks the action. Returns (return, infos)."""
    obs, info = env.reset(seed=seed, options=None if start is None else {"start": start})
    total, infos = 0.0, [info]
    while True:
        action = controls(info["period"], env.task.index(*info["state"]))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        infos.append(info)
        if terminated or truncated:
            return total, infos


@pytest.mark.parametrize(
    "representation",
    [PIXELS, *(n for n in REPRESENTATIONS if n.endswith("-x4") or n.startswith(("raw", "whitened", "sparse-")))],
)
def test_check_env_passes(representation):
    env = gym.make(
        ENV_ID,
        radius=1,
        horizon=2,
        p=0.5,
        images=CHECK_IMAGES,
        representation=representation,
        render_mode="rgb_array",
        disable_env_checker=True,
    ).unwrapped
    check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype and env.observation_space.contains(obs)


def test_make_by_id_and_observations_are_the_states_codes():
    env = gym.make(ENV_ID, radius=2, horizon=3, p=0.75, images=IMAGES, representation="whitened")
    task = TrackingTask(2, 0.75)
    phi = design_matrix(IMAGES, "whitened", task.n_states, dtype=np.float32)
    start = ((1, -2), (1, 1))
    obs, info = env.reset(seed=0, options={"start": start})
    assert info["state"] == start and info["period"] == 0
    np.testing.assert_array_equal(obs, phi[task.index(*start)])
    pixels = make(radius=2, representation=PIXELS)
    obs, _ = pixels.reset(options={"start": start})
    patch = load_source(IMAGES).patches(load_source(IMAGES).cells(task.n_states, 19), 19)[task.index(*start)]
    assert obs.shape == (19, 19, 1) and obs.dtype == np.uint8
    np.testing.assert_array_equal(obs[..., 0], np.round(patch * 255))


def test_seeded_episodes_repeat_exactly():
    env = make(radius=2, horizon=15, p=0.4)
    actions = np.random.default_rng(1).integers(3, size=15)
    runs = []
    for seed in (7, 7, 8):
        obs, info = env.reset(seed=seed)
        trace = [(obs, info["state"])]
        for a in actions:
            obs, reward, terminated, truncated, info = env.step(int(a))
            trace.append((obs, info["state"], reward, terminated, truncated))
            if terminated or truncated:
                break
        runs.append(trace)
    same = (
        lambda s, t: (
            len(s) == len(t)
            and all(  # noqa: E731
                np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(s, t)
            )
        )
    )
    assert same(runs[0], runs[1])
    assert not same(runs[0], runs[2])


@pytest.mark.parametrize("p", [0.0, 1.0])
def test_deterministic_target_optimal_controls_return_minus_the_optimal_value(p):
    horizon = 12
    task = TrackingTask(2, p)
    dp = dynamic_programming(task, horizon)
    env = make(radius=2, horizon=horizon, p=p)
    feasible = np.flatnonzero(dp.values[0] < OUTSIDE_PENALTY)
    assert len(feasible) > task.n_states // 2
    for i in feasible:
        total, infos = episode(env, lambda k, s: int(dp.controls[k, s]), start=task.state(i))
        assert total == -dp.values[0, i]
        assert len(infos) == horizon + 1 and not infos[-1]["left_D"]
        assert [info["optimal_value"] for info in infos] == [
            dp.values[k, task.index(*info["state"])] for k, info in enumerate(infos)
        ]


def test_stochastic_target_mean_return_is_minus_the_optimal_value():
    horizon, p, start = 10, 0.75, ((0, 1), (0, 0))
    task = TrackingTask(3, p)
    dp = dynamic_programming(task, horizon)
    env = make(radius=3, horizon=horizon, p=p)
    env.reset(seed=123)
    returns = np.array([episode(env, lambda k, s: int(dp.controls[k, s]), start=start)[0] for _ in range(3000)])
    error = returns.std(ddof=1) / np.sqrt(len(returns))
    assert error > 0
    assert abs(returns.mean() + dp.values[0, task.index(*start)]) < 4 * error


def test_controls_attribute_names_each_actions_tracker_move():
    """SPEC's U = [(1,0), (0,1), (0,0)]; each step moves the tracker by a' = a + u - b'."""
    env = gym.make(ENV_ID, radius=2, horizon=5, p=0.5, images=IMAGES, representation="raw")
    assert env.unwrapped.controls == ((1, 0), (0, 1), (0, 0))
    for action, (dx, dy) in enumerate(env.unwrapped.controls):
        _, info = env.reset(seed=action, options={"start": ((0, 0), (0, 0))})
        _, _, _, _, info = env.step(action)
        (ax, ay), (bx, by) = info["state"]
        assert (ax + bx, ay + by) == (dx, dy)


def test_leaving_D_under_reference_drops_the_rest_as_policy_evaluation_does():
    """Always (0, 1) from the centre of R = 1 leaves D on some paths: the mean return is minus
    the policy's evaluated cost, in which a successor outside D contributes nothing."""
    horizon, p, start = 6, 0.5, ((0, 0), (0, 1))
    task = TrackingTask(1, p)
    expected = evaluate_policy(task, np.full(task.n_states, 1), horizon)[0, task.index(*start)]
    env = make(radius=1, horizon=horizon, p=p)
    env.reset(seed=5)
    runs = [episode(env, lambda k, s: 1, start=start) for _ in range(3000)]
    returns = np.array([total for total, _ in runs])
    left = np.array([infos[-1]["left_D"] for _, infos in runs])
    assert 0.1 < left.mean() < 0.9
    assert abs(returns.mean() + expected) < 4 * returns.std(ddof=1) / np.sqrt(len(returns))
    _, infos = runs[int(np.flatnonzero(left)[0])]
    (ax, ay), _ = infos[-1]["state"]
    assert max(abs(ax), abs(ay)) > 1 and infos[-1]["optimal_value"] == 0.0  # nothing more is charged
    assert all(info.keys() == infos[0].keys() for _, run in runs for info in run)


def test_constrained_leaving_terminates_reports_the_state_and_charges_leave_cost():
    env = make(radius=1, horizon=5, p=1.0, boundary="constrained", leave_cost=100.0)
    task = TrackingTask(1, 1.0, "constrained")
    # From a = (0, -1) after r, the target moves r = (0, 1) again; control (0, 0) gives a = (0, -2).
    obs, info = env.reset(options={"start": ((0, -1), (0, 1))})
    np.testing.assert_array_equal(info["action_mask"], task.allowed[task.index((0, -1), (0, 1))])
    obs2, reward, terminated, truncated, info = env.step(2)
    assert terminated and not truncated and info["left_D"]
    assert info["state"] == ((0, -2), (0, 1)) and reward == -1.0 - 100.0
    np.testing.assert_array_equal(obs2, obs)  # the last state inside D
    with pytest.raises(InputError):
        env.step(0)


def test_render_draws_a_uint8_rgb_frame_with_the_tracker():
    env = make(radius=2, render_mode="rgb_array")
    env.reset(options={"start": ((1, 1), (0, 0))})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame == TRACKER_BLUE).all(axis=2).any()
    with pytest.warns(UserWarning, match="render_mode"):
        assert make(radius=2).render() is None  # no render_mode: nothing to draw


def test_vector_environment_steps_and_autoresets():
    envs = gym.make_vec(
        ENV_ID, num_envs=3, vectorization_mode="sync", radius=1, horizon=2, p=0.5, images=IMAGES, representation=PIXELS
    )
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3, 19, 19, 1) and info["period"].tolist() == [0, 0, 0]
    for _ in range(3):
        obs, reward, terminated, truncated, info = envs.step(np.array([0, 1, 2]))
        assert obs.shape == (3, 19, 19, 1) and reward.shape == (3,)
    envs.close()


@pytest.mark.parametrize(
    "kwargs, call",
    [
        ({"representation": "sparse"}, None),
        ({"leave_cost": -1.0}, None),
        ({"horizon": 0}, None),
        ({"render_mode": "human"}, None),
        ({}, lambda env: env.reset(options={"start": ((5, 0), (0, 0))})),
        ({}, lambda env: env.reset(options={"begin": ((0, 0), (0, 0))})),
        ({}, lambda env: env.step(0)),
        ({}, lambda env: (env.reset(), env.step(3))),
    ],
)
def test_bad_input_raises_input_error(kwargs, call):
    with pytest.raises(InputError):
        env = make(**kwargs)
        call(env)


@pytest.mark.parametrize("boundary", ["reference", "constrained"])
@pytest.mark.parametrize("radius", [1, 2, 3, 4, 5])
def test_check_env_passes_at_every_radius_and_boundary(radius, boundary):
    """Gymnasium's checker compares two seeded steps' infos with ==: at small radii its step leaves
    D, where the info must still compare equal to itself (NaN did not)."""
    env = gym.make(
        ENV_ID,
        radius=radius,
        horizon=3,
        p=0.5,
        images=IMAGES,
        representation="raw",
        boundary=boundary,
        disable_env_checker=True,
    ).unwrapped
    check_env(env, skip_render_check=True)
