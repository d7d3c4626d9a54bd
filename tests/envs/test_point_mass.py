"""PointMassReach-v0: the parametric-env contract and a learnable-but-curriculum-worthy task space."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import teacher_student_env  # noqa: F401  (registers the ids)
from teacher_student_env.envs.parametric import get_task_space, is_parametric, task_from_options
from teacher_student_env.envs.point_mass import PointMassReachEnv


def _run(env, task, policy, seed=0):
    obs, info = env.reset(seed=seed, options={"task": task})
    total, done, min_dist = 0.0, False, np.inf
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
        min_dist = min(min_dist, info["distance"])
        done = term or trunc
    return total, info, min_dist


def _controller(obs):
    return np.clip(3.0 * obs[:2] - 1.5 * obs[2:4] * (1 - 0.2 * obs[4]), -1, 1)


def test_passes_gymnasium_check_env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded observation Box warnings
        check_env(PointMassReachEnv())
        check_env(gym.make("teacher_student_env/PointMassReach-v0").unwrapped)


def test_registered_id_and_task_space_through_wrappers():
    env = gym.make("teacher_student_env/PointMassReach-v0")
    assert is_parametric(env)
    space = get_task_space(env)
    assert space.dtype == np.float64 and space.shape == (2,)
    assert space.dim_names == ("goal_distance", "drag")
    obs, info = env.reset(seed=1, options={"task": [1.0, 2.0]})
    np.testing.assert_array_equal(info["task"], [1.0, 2.0])
    assert obs.dtype == np.float32 and obs.shape == (6,)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    "bad", [[6.0, 1.0], [-0.1, 1.0], [1.0, np.nan], [1.0, 2.0, 3.0], [np.inf, 0.0]]
)
def test_bad_task_raises_and_changes_nothing(bad):
    env = PointMassReachEnv()
    env.reset(seed=0, options={"task": [1.0, 1.0]})
    env.step(np.zeros(2))
    before = env._obs().copy()
    with pytest.raises(ValueError, match="task"):
        env.reset(options={"task": bad})
    np.testing.assert_array_equal(env._obs(), before)
    np.testing.assert_array_equal(env.task, [1.0, 1.0])


def test_task_drawn_from_np_random_when_not_given():
    env = PointMassReachEnv()
    _, a = env.reset(seed=3)
    _, b = env.reset(seed=3)
    _, c = env.reset(seed=4)
    np.testing.assert_array_equal(a["task"], b["task"])
    assert not np.array_equal(a["task"], c["task"])
    assert env.task_space.contains(a["task"])
    with pytest.raises(ValueError, match="options"):
        task_from_options("task", env.task_space, np.random.default_rng(0))


def test_seeded_episodes_are_identical():
    rng_actions = np.random.default_rng(0).uniform(-1, 1, (100, 2))
    out = []
    for _ in range(2):
        env = PointMassReachEnv()
        obs, _ = env.reset(seed=7, options={"task": [2.0, 1.0]})
        traj = [obs]
        for a in rng_actions:
            obs, r, _, trunc, _ = env.step(a)
            traj.append(np.append(obs, r))
            if trunc:
                break
        out.append(np.concatenate(traj))
    np.testing.assert_array_equal(out[0], out[1])


def test_easy_task_mastered_by_a_controller_but_not_by_random_actions():
    env = PointMassReachEnv()
    ret, info, _ = _run(env, [1.0, 1.0], _controller)
    assert info["mastered"] and ret >= env.mastered_threshold
    rng = np.random.default_rng(0)
    rand = [_run(env, [1.0, 1.0], lambda o: rng.uniform(-1, 1, 2), seed=s)[0] for s in range(5)]
    assert max(rand) < env.mastered_threshold
    assert ret > np.mean(rand) + 50


def test_far_goal_in_strong_drag_is_unfeasible():
    # Full force straight at the goal is the fastest approach, and it never arrives.
    env = PointMassReachEnv()
    _, info, min_dist = _run(env, [5.0, 6.0], lambda o: o[:2] / (np.linalg.norm(o[:2]) + 1e-9))
    assert min_dist > env.goal_radius and not info["mastered"]


def test_truncates_after_max_steps_and_refuses_to_continue():
    env = PointMassReachEnv(max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2))


def test_render_rgb_array_and_argument_checks():
    env = PointMassReachEnv(render_mode="rgb_array", render_size=64)
    env.reset(seed=0, options={"task": [2.0, 1.0]})
    img = env.render()
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    assert (img == (60, 180, 75)).all(axis=-1).any()  # the goal is drawn
    assert PointMassReachEnv().render() is None
    for kwargs in ({"render_mode": "human"}, {"max_episode_steps": 0}, {"goal_radius": -1.0}):
        with pytest.raises(ValueError):
            PointMassReachEnv(**kwargs)
