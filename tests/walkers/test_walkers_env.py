"""Stump Tracks and Hexagon Tracks envs on the Box2D backend."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest

import teacher_student_env  # noqa: F401 - registers the ids

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

pytest.importorskip("Box2D")

from gymnasium.utils.env_checker import check_env

from teacher_student_env.envs.walkers import tracks
from teacher_student_env.envs.walkers.walker_env import MAX_EPISODE_STEPS

IDS = {"stump": "teacher_student_env/StumpTracks-v0", "hexagon": "teacher_student_env/HexagonTracks-v0"}
WALKERS = ("default", "short", "quadruped")
BACKENDS = ("box2d", "pymunk")  # the physics-sanity checks both engines must pass
INFO_KEYS = {"task", "distance", "episode_return", "mastered", "reached_end"}


def make(kind="stump", **kw):
    return gym.make(IDS[kind], **kw).unwrapped


def contacts(env, obs):
    n = len(env.morphology.legs)
    return obs[8 : 8 + 5 * n : 5]


@pytest.mark.parametrize("kind", ["stump", "hexagon"])
@pytest.mark.parametrize("walker", WALKERS)
def test_check_env(kind, walker):
    env = make(kind, walker=walker)
    check_env(env, skip_render_check=True)
    d = 24 if walker != "quadruped" else 34
    assert env.observation_space.shape == (d,)
    assert env.action_space.shape == ((d - 14) // 5 * 2,)
    assert env.task_space.shape == ((2,) if kind == "stump" else (12,))
    env.close()


def test_check_env_with_rendering():
    env = make("stump", render_mode="rgb_array")
    check_env(env)
    env.close()


def test_spaces_and_defaults():
    env = make("stump")
    assert np.array_equal(env.task_space.low, [0, 0]) and np.array_equal(env.task_space.high, [3, 6])
    env = make("hexagon", walker="quadruped")
    assert np.array_equal(env.task_space.low, np.zeros(12))
    assert np.array_equal(env.task_space.high, np.full(12, 4.0))
    assert env.mastered_threshold == 230


@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="quadruped"):
        make(walker="tripod")
    with pytest.raises(ValueError, match="box2d"):
        make(backend="bullet")
    with pytest.raises(ValueError, match="render_mode"):
        make(render_mode="ascii")
    for bad in ([[0, 3]], [[3, 0], [0, 6]], [[-1, 3], [0, 6]], [[0, np.nan], [0, 6]], "wide"):
        with pytest.raises(ValueError, match="task_bounds"):
            make(task_bounds=bad)


def test_widened_bounds_accepted_out_of_bounds_rejected():
    env = make("stump")
    for bad in ([3.5, 1.0], [1.0, -0.1], [np.nan, 1.0], [1.0, 2.0, 3.0]):
        with pytest.raises(ValueError, match="task"):
            env.reset(seed=0, options={"task": bad})
    wide = make("stump", task_bounds=[[0, 4], [0, 6]])
    assert wide.task_space.high[0] == 4
    _, info = wide.reset(seed=0, options={"task": [3.5, 1.0]})
    assert np.allclose(info["task"], [3.5, 1.0])
    with pytest.raises(ValueError):
        wide.reset(seed=0, options={"task": [4.5, 1.0]})
    five = make("stump", task_bounds=[[0, 5], [0, 6]])
    five.reset(seed=0, options={"task": [5.0, 1.0]})
    heights = [(o.vertices[:, 1].max() - tracks.TERRAIN_HEIGHT) / tracks.TERRAIN_STEP for o in five.track.obstacles]
    assert np.mean(heights) == pytest.approx(5.0, abs=0.05)


def test_task_without_options_is_drawn_from_the_env_generator():
    env = make("hexagon")
    _, a = env.reset(seed=3)
    _, b = env.reset(seed=3)
    _, c = env.reset(seed=4)
    assert np.array_equal(a["task"], b["task"]) and not np.array_equal(a["task"], c["task"])
    assert env.task_space.contains(a["task"])


def _episode(env, seed, task, n, action_seed=0):
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed, options={"task": task})
    out = [obs]
    rewards = []
    for _ in range(n):
        obs, r, term, trunc, _info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("kind,task", [("stump", [1.5, 1.0]), ("hexagon", np.full(12, 1.0))])
def test_same_seed_and_task_give_identical_episodes(kind, task):
    env1, env2 = make(kind, walker="quadruped"), make(kind, walker="quadruped")
    o1, r1 = _episode(env1, 42, task, 150)
    o2, r2 = _episode(env2, 42, task, 150)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = _episode(env1, 43, task, 150)
    assert not np.array_equal(o1[: len(o3)], o3[: len(o1)])


def test_different_tasks_give_different_tracks():
    env = make("stump")
    env.reset(seed=1, options={"task": [1.0, 2.0]})
    a = [o.vertices for o in env.track.obstacles]
    env.reset(seed=1, options={"task": [2.0, 0.5]})
    b = [o.vertices for o in env.track.obstacles]
    assert len(a) != len(b) or not all(np.allclose(x, y) for x, y in zip(a, b))
    env = make("hexagon")
    env.reset(seed=1, options={"task": np.full(12, 0.5)})
    a = env.track.obstacles[0].vertices
    env.reset(seed=1, options={"task": np.full(12, 2.5)})
    assert not np.allclose(a, env.track.obstacles[0].vertices)


def test_hexagon_colour_dims_leave_the_physics_unchanged():
    base = np.full(12, 1.0)
    other = base.copy()
    other[[1, 11]] = [3.9, 0.0]
    env = make("hexagon", walker="quadruped")
    o1, r1 = _episode(env, 5, base, 400)
    fill1 = env.track.obstacles[0].fill
    o2, r2 = _episode(env, 5, other, 400)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert fill1 != env.track.obstacles[0].fill


def test_reset_observation_and_info():
    env = make("stump")
    obs, info = env.reset(seed=0, options={"task": [1.0, 2.0]})
    assert set(info) == INFO_KEYS
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert abs(info["distance"]) < 0.01 and info["episode_return"] == 0 and not info["mastered"]
    lidar = obs[14:]
    assert np.all((lidar > 0) & (lidar <= 1))
    # the straight-down ray sees the ground one hull height below the hull: 2.56 of 5.33 units
    hull_y = env.world.hull_state()[1]
    assert lidar[0] == pytest.approx((hull_y - tracks.TERRAIN_HEIGHT) / (160 / 30), abs=1e-4)
    _, _, _, _, info = env.step(np.zeros(4))
    assert set(info) == INFO_KEYS


def test_reward_is_progress_minus_angle_change_minus_torque():
    env = make("stump", walker="quadruped")
    env.reset(seed=2, options={"task": [0.5, 5.0]})
    x0, angle0 = env.world.hull_state()[0], env.world.hull_state()[2]
    rng = np.random.default_rng(1)
    total, cost = 0.0, 0.0
    for _ in range(40):
        a = rng.uniform(-1.3, 1.3, 8)
        _obs, r, term, _trunc, info = env.step(a)
        assert not term
        total += r
        cost += 0.013125 * np.abs(np.clip(a, -1, 1)).sum()
    x1, angle1 = env.world.hull_state()[0], env.world.hull_state()[2]
    expected = 130 / 30 * (x1 - x0) - 5 * (abs(angle1) - abs(angle0)) - cost
    assert total == pytest.approx(expected, abs=1e-6)
    assert info["episode_return"] == pytest.approx(total)
    assert info["mastered"] == (total > 230)
    assert info["distance"] == pytest.approx(x1 - env.track.start_x)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("walker", WALKERS)
def test_every_leg_reports_contact_standing_on_flat_ground(walker, backend):
    env = make("stump", walker=walker, backend=backend)
    obs, _ = env.reset(seed=0, options={"task": [0.0, 6.0]})
    seen = []
    for _ in range(60):  # zero torque: the walker lands on the flat start pad
        obs, _, term, _, _ = env.step(np.zeros(env.action_space.shape))
        if term:
            break
        seen.append(contacts(env, obs))
    seen = np.array(seen)
    assert len(seen) >= 40 and set(np.unique(seen)) <= {0.0, 1.0}
    assert seen.all(axis=1).sum() >= 10  # every leg touches the ground at once
    assert np.all(seen.mean(axis=0) > 0.5)  # and each one most of the time
    # lifted off the ground, no leg reports contact
    for i in range(len(env.morphology.bodies)):
        x, y, _a = env.world.body_poses()[i]
        env.world.set_body_state(i, position=(x, y + 2.0), velocity=(0.0, 0.0))
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    assert not contacts(env, obs).any()


@pytest.mark.parametrize("walker", WALKERS)
def test_zero_actions_do_not_reach_the_end(walker):
    env = make("stump", walker=walker)
    env.reset(seed=0, options={"task": [0.3, 3.0]})
    for t in range(MAX_EPISODE_STEPS):
        _, _r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        if term or trunc:
            break
    assert not info["reached_end"] and info["distance"] < 2.0
    assert t + 1 <= MAX_EPISODE_STEPS
    if not term:
        assert trunc and t + 1 == MAX_EPISODE_STEPS


def test_episodes_are_truncated_at_2000_steps():
    assert gym.spec(IDS["stump"]).max_episode_steps == MAX_EPISODE_STEPS == 2000
    env = make("hexagon", walker="quadruped")  # the quadruped stands still on zero actions
    env.reset(seed=0)
    for t in range(MAX_EPISODE_STEPS + 5):
        _, _, term, trunc, _ = env.step(np.zeros(8))
        if term or trunc:
            break
    assert trunc and not term and t + 1 == MAX_EPISODE_STEPS


def test_reaching_the_finish_line_terminates_without_penalty():
    env = make("stump", walker="quadruped")
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    dx = env.track.finish_x + 0.5 - env.world.hull_state()[0]
    for i, (x, y, a) in enumerate(env.world.body_poses()):
        env.world.set_body_state(i, position=(x + dx, y))
    _, r, term, _trunc, info = env.step(np.zeros(8))
    assert term and info["reached_end"] and r > -100


@pytest.mark.parametrize("backend", BACKENDS)
def test_hull_pushed_into_a_stump_ends_with_minus_100(backend):
    env = make("stump", task_bounds=[[0, 8], [0, 6]], backend=backend)
    env.reset(seed=0, options={"task": [7.5, 6.0]})  # stumps higher than the walker
    stump = env.track.obstacles[0].vertices
    hull = env.morphology.bodies[env.morphology.hull]
    nose = hull.vertices[:, 0].max()
    dx = stump[:, 0].min() - 0.15 - nose - env.world.hull_state()[0]
    for i, (x, y, a) in enumerate(env.world.body_poses()):
        env.world.set_body_state(i, position=(x + dx, y), velocity=(4.0, 0.0))
    for t in range(25):
        _, r, term, _, _info = env.step(np.zeros(4))
        if term:
            break
    assert term and r == -100
    assert env.world.hull_contact()
    assert env.world.hull_state()[0] + nose == pytest.approx(stump[:, 0].min(), abs=0.1)


def test_falling_back_off_the_start_ends_with_minus_100():
    env = make("stump")
    env.reset(seed=0, options={"task": [1.0, 2.0]})
    dx = -0.2 - env.world.hull_state()[0]
    for i, (x, y, a) in enumerate(env.world.body_poses()):
        env.world.set_body_state(i, position=(x + dx, y + 0.05))
    _, r, term, _, _ = env.step(np.zeros(4))
    assert term and r == -100


def test_bad_actions():
    env = make("stump")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="4 values"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        env.step([0.0, np.nan, 0.0, 0.0])


def test_rgb_array_frames_follow_the_walker():
    env = make("hexagon", walker="quadruped", render_mode="rgb_array")
    env.reset(seed=0)
    f0 = env.render()
    assert f0.shape == (400, 600, 3) and f0.dtype == np.uint8
    for i, (x, y, a) in enumerate(env.world.body_poses()):
        env.world.set_body_state(i, position=(x + 20.0, y))
    env.step(np.zeros(8))
    f1 = env.render()
    assert f1.shape == (400, 600, 3) and not np.array_equal(f0, f1)
    # the hull stays at the same place on screen: the hull's colour is in the same columns
    hull_rgb = np.array([0.5, 0.4, 0.9]) * 255
    cols = [np.nonzero(np.all(np.abs(f - hull_rgb) < 2, axis=2).any(axis=0))[0] for f in (f0, f1)]
    assert abs(cols[0].mean() - cols[1].mean()) < 15
    env.close()


def test_human_mode_renders_to_a_window():
    env = make("stump", render_mode="human")
    env.metadata = dict(env.metadata, render_fps=1000)
    env.reset(seed=0)
    assert env.render() is None
    env.close()
