"""Parity of the pymunk and Box2D walker backends, side by side on the same tasks and seeds.

The engines differ in their solvers (see docs/physics_backends.md), so trajectories drift apart
after a while; what must agree is the geometry, the observation at reset, and the qualitative
behaviour: settling, collisions, termination and the direction an action sequence moves a walker.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import teacher_student_env  # noqa: F401 - registers the ids

pytest.importorskip("Box2D")
pytest.importorskip("pymunk")

IDS = {"stump": "teacher_student_env/StumpTracks-v0", "hexagon": "teacher_student_env/HexagonTracks-v0"}
WALKERS = ("default", "short", "quadruped")
BACKENDS = ("box2d", "pymunk")


def pair(kind="stump", **kw):
    return {b: gym.make(IDS[kind], backend=b, **kw).unwrapped for b in BACKENDS}


def leg_slots(env):
    """Observation indices of (hip angle, knee angle, contact) per leg."""
    return [(4 + 5 * k, 6 + 5 * k, 8 + 5 * k) for k in range(len(env.morphology.legs))]


def gait(n_legs, steps, period, phase):
    """An open-loop sinusoidal gait: hips in antiphase between legs, knees ``phase`` behind."""
    t = np.arange(steps)[:, None]
    k = np.arange(n_legs)[None, :]
    offset = math.pi * (k % 2) + (math.pi / 2) * (k >= 2)
    w = 2 * math.pi * t / period
    actions = np.empty((steps, 2 * n_legs))
    actions[:, 0::2] = np.sin(w + offset)
    actions[:, 1::2] = np.sin(w + offset + phase)
    return actions


@pytest.mark.parametrize(
    "kind,task,bounds",
    [("stump", [2.5, 0.4], None), ("stump", [4.5, 2.0], [[0, 5], [0, 6]]), ("hexagon", np.full(12, 2.0), None)],
)
def test_same_task_and_seed_give_identical_terrain_geometry(kind, task, bounds):
    envs = pair(kind, task_bounds=bounds)
    for seed in (0, 3):
        for env in envs.values():
            env.reset(seed=seed, options={"task": task})
        tb, tp = envs["box2d"].track, envs["pymunk"].track
        assert np.array_equal(tb.ground, tp.ground) and len(tb.obstacles) == len(tp.obstacles) > 5
        assert all(np.array_equal(a.vertices, b.vertices) for a, b in zip(tb.obstacles, tp.obstacles))
        # what each engine's static world looks like to rays: vertical rays over the whole track,
        # and horizontal rays at three heights into the obstacles' sides
        g = tb.ground_y
        xs = np.arange(0.0512, tb.length, 0.07)  # off the vertices: no ray grazes a face
        readings = {}
        for b, env in envs.items():
            down = [env.world.cast_rays((x, g + 3.5), [(0.0, -4.0)])[0] for x in xs]
            side = [
                env.world.cast_rays((x, g + h), [(2.0, 0.0)])[0]
                for x in xs[::20] for h in (0.05, 0.4, 1.2)
            ]
            readings[b] = np.array(down + side)
        assert np.abs(readings["box2d"] - readings["pymunk"]).max() < 1e-4  # Box2D is float32
        assert (readings["box2d"] < 1.0).mean() > 0.5  # the rays did hit something
        assert len(np.unique(np.round(readings["box2d"], 3))) > 3  # ground and obstacle tops


@pytest.mark.parametrize("kind", ["stump", "hexagon"])
@pytest.mark.parametrize("walker", WALKERS)
def test_observation_at_reset_matches(kind, walker):
    envs = pair(kind, walker=walker)
    task = [1.0, 3.0] if kind == "stump" else np.full(12, 1.0)
    for seed in (0, 1):
        obs = {b: env.reset(seed=seed, options={"task": task})[0] for b, env in envs.items()}
        ob, op = obs["box2d"], obs["pymunk"]
        n_legs = len(envs["box2d"].morphology.legs)
        lidar = slice(4 + 5 * n_legs, None)
        assert np.abs(ob[lidar] - op[lidar]).max() < 1e-4
        for hip, knee, contact in leg_slots(envs["box2d"]):
            assert abs(ob[hip] - op[hip]) < 1e-3 and abs(ob[knee] - op[knee]) < 1e-3
            assert ob[contact] == op[contact]
        assert np.abs(ob[:4] - op[:4]).max() < 1e-3  # hull angle and velocities
        assert np.abs(ob - op).max() < 0.02  # joint speeds too


@pytest.mark.parametrize("walker", WALKERS)
def test_zero_actions_settle_on_the_ground_alike(walker):
    """With zero torque both walkers land and stand on their legs (the hull off the ground) for
    the first second, at the same height; neither reaches the end. The bipeds then buckle and
    fall onto their hull at about the same time on both engines."""
    envs = pair("stump", walker=walker)
    for seed in (0, 1):
        ends = {}
        for b, env in envs.items():
            env.reset(seed=seed, options={"task": [0.0, 6.0]})
            zero = np.zeros(env.action_space.shape)
            end, heights, touching = None, [], []
            for t in range(300):
                obs, _r, term, _trunc, info = env.step(zero)
                if t < 50:
                    assert not term and not env.world.hull_contact()
                    heights.append(env.world.hull_state()[1])
                    touching.append([obs[c] == 1.0 for _h, _k, c in leg_slots(env)])
                if term:
                    end = t
                    break
            touching = np.array(touching[10:])  # landed: every leg on the ground at once
            assert touching.all(axis=1).any() and np.all(touching.mean(axis=0) > 0.5)
            assert not info["reached_end"]
            assert env.world.hull_state()[1] > env.track.ground_y
            ends[b] = (end, np.array(heights))
        (end_b, h_b), (end_p, h_p) = ends["box2d"], ends["pymunk"]
        assert np.abs(h_b - h_p).max() < 0.1
        if walker == "quadruped":
            # Box2D may lock the crouching quadruped in place (docs/physics_backends.md)
            assert (end_b is None or end_b > 150) and (end_p is None or end_p > 150)
        else:
            assert end_b is not None and end_p is not None
            assert abs(end_b - end_p) <= 0.25 * end_b


def test_hull_pushed_into_a_stump_ends_with_minus_100_on_both():
    envs = pair("stump", task_bounds=[[0, 8], [0, 6]])
    result = {}
    for b, env in envs.items():
        env.reset(seed=0, options={"task": [7.5, 6.0]})  # stumps higher than the walker
        stump = env.track.obstacles[0].vertices
        nose = env.morphology.bodies[env.morphology.hull].vertices[:, 0].max()
        dx = stump[:, 0].min() - 0.15 - nose - env.world.hull_state()[0]
        for i, (x, y, _a) in enumerate(env.world.body_poses()):
            env.world.set_body_state(i, position=(x + dx, y), velocity=(4.0, 0.0))
        for t in range(25):
            _, r, term, _, _ = env.step(np.zeros(4))
            if term:
                break
        assert term and r == -100
        result[b] = (t, env.world.hull_state()[0] + nose - stump[:, 0].min())
    (tb, gap_b), (tp, gap_p) = result["box2d"], result["pymunk"]
    assert abs(tb - tp) <= 1 and abs(gap_b - gap_p) < 0.03


@pytest.mark.parametrize(
    "walker,period,phase,direction",
    [
        ("default", 40, 1.0, -1),
        ("default", 60, -1.0, +1),
        ("short", 60, -1.0, +1),
        ("quadruped", 25, -1.0, +1),
    ],
)
def test_same_open_loop_actions_move_the_hull_the_same_way(walker, period, phase, direction):
    envs = pair("stump", walker=walker)
    for seed in (0, 1):
        moved = {}
        for b, env in envs.items():
            env.reset(seed=seed, options={"task": [0.0, 6.0]})
            x0 = env.world.hull_state()[0]
            for a in gait(len(env.morphology.legs), 120, period, phase):
                _, _, term, _, _ = env.step(a)
                if term:
                    break
            moved[b] = env.world.hull_state()[0] - x0
        assert direction * moved["box2d"] > 0.1 and direction * moved["pymunk"] > 0.1, moved
