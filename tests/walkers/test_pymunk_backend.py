"""Stump Tracks and Hexagon Tracks on the pymunk backend (``backend="pymunk"``)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import teacher_student_env  # noqa: F401 - registers the ids

pytest.importorskip("pymunk")

from gymnasium.utils.env_checker import check_env

from teacher_student_env.envs.walkers import tracks
from teacher_student_env.envs.walkers.backend import get_backend
from teacher_student_env.envs.walkers.pymunk_backend import ANGULAR_SLOP

IDS = {"stump": "teacher_student_env/StumpTracks-v0", "hexagon": "teacher_student_env/HexagonTracks-v0"}
WALKERS = ("default", "short", "quadruped")
TASKS = {"stump": [1.5, 1.0], "hexagon": np.full(12, 1.0)}


def make(kind="stump", **kw):
    return gym.make(IDS[kind], backend="pymunk", **kw).unwrapped


def episode(env, seed, task, n, action_seed=7):
    """Observations and rewards of ``n`` seeded random-action steps (or until the end)."""
    obs, _ = env.reset(seed=seed, options={"task": task})
    rng = np.random.default_rng(action_seed)
    out, rewards = [obs], []
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_registered_under_pymunk_and_keeps_pymunk_types_inside():
    from teacher_student_env.envs.walkers.pymunk_backend import PymunkWorld

    assert get_backend("pymunk") is PymunkWorld and PymunkWorld.name == "pymunk"
    env = make("stump", walker="quadruped")
    env.reset(seed=0, options={"task": [1.0, 2.0]})
    world = env.world
    assert isinstance(world, PymunkWorld)
    hull = world.hull_state()
    joints = world.joint_states()
    assert len(hull) == 6 and all(type(v) is float for v in hull)
    assert len(joints) == 16 and all(type(v) is float for v in joints)
    assert all(type(c) is bool for c in world.leg_contacts()) and type(world.hull_contact()) is bool
    rays = world.cast_rays(hull[:2], env.morphology.lidar.offsets)
    assert len(rays) == 10 and all(type(v) is float for v in rays)
    poses = world.body_poses()
    assert poses.dtype == np.float64 and poses.shape == (9, 3)
    env.close()


@pytest.mark.parametrize("kind", ["stump", "hexagon"])
@pytest.mark.parametrize("walker", WALKERS)
def test_check_env(kind, walker):
    env = make(kind, walker=walker)
    check_env(env, skip_render_check=True)
    d = 24 if walker != "quadruped" else 34
    assert env.observation_space.shape == (d,)
    assert env.action_space.shape == ((d - 14) // 5 * 2,)
    env.close()


def test_check_env_with_rendering(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = make("hexagon", render_mode="rgb_array")
    check_env(env)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (400, 600, 3)
    env.close()


@pytest.mark.parametrize("kind", ["stump", "hexagon"])
@pytest.mark.parametrize("walker", WALKERS)
def test_same_seed_and_task_give_identical_episodes(kind, walker):
    env1, env2 = make(kind, walker=walker), make(kind, walker=walker)
    o1, r1 = episode(env1, 42, TASKS[kind], 120)
    o2, r2 = episode(env2, 42, TASKS[kind], 120)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = episode(env1, 43, TASKS[kind], 120)  # another seed: another initial push and track
    n = min(len(o1), len(o3))
    assert not np.array_equal(o1[:n], o3[:n])


def test_public_api_fallback_gives_the_same_episode():
    """The fast paths (Chipmunk's C functions behind pymunk's properties and queries) change
    nothing: with them switched off an episode is identical, bit for bit."""
    envs = [make("hexagon", walker="quadruped"), make("hexagon", walker="quadruped")]
    for env in envs:
        env.reset(seed=4, options={"task": np.full(12, 1.5)})
    world = envs[1].world
    if not (world._fast_rays and world._fast_bodies and world._fast_joints):  # pragma: no cover
        pytest.skip("this pymunk build has no fast paths")
    world._fast_rays = world._fast_bodies = world._fast_joints = False
    rng = np.random.default_rng(3)
    for _ in range(150):
        a = rng.uniform(-1, 1, 8)
        (o1, r1, t1, *_), (o2, r2, t2, *_) = (env.step(a) for env in envs)
        assert np.array_equal(o1, o2) and r1 == r2 and t1 == t2
        if t1:
            break


def test_lidar_sees_the_exact_ground_and_stump_geometry():
    """Rays hit the description's shapes, not the collision skin of the walker parts."""
    env = make("stump", task_bounds=[[0, 8], [0, 6]])
    env.reset(seed=0, options={"task": [6.0, 6.0]})
    world = env.world
    g = tracks.TERRAIN_HEIGHT
    # straight down onto the flat start pad, from three heights
    for h in (0.5, 1.7, 3.9):
        (frac,) = world.cast_rays((2.0, g + h), [(0.0, -5.0)])
        assert frac == pytest.approx(h / 5.0, abs=1e-12)
    # slanted rays onto the ground: distance along the ray = h / cos(angle)
    for angle in (0.3, 0.9):
        (frac,) = world.cast_rays((2.0, g + 1.0), [(5.0 * math.sin(angle), -5.0 * math.cos(angle))])
        assert frac == pytest.approx(1.0 / math.cos(angle) / 5.0, abs=1e-12)
    # horizontally into the first stump's left face, and over it (nothing to hit)
    left, top = env.track.obstacles[0].vertices[:, 0].min(), env.track.obstacles[0].vertices[:, 1].max()
    (frac,) = world.cast_rays((left - 1.0, g + 0.5), [(4.0, 0.0)])
    assert frac == pytest.approx(0.25, abs=1e-12)
    (frac,) = world.cast_rays((left - 1.0, top + 0.01), [(0.9, 0.0)])
    assert frac == 1.0
    # walker bodies are invisible to the rays: cast through the hull and legs
    x, y = world.hull_state()[:2]
    (frac,) = world.cast_rays((x - 2.0, y - 1.0), [(4.0, 0.0)])
    assert frac == 1.0


def test_fast_paths_equal_the_public_api_and_rays_ignore_shapes_around_the_origin():
    env = make("hexagon", walker="quadruped")
    env.reset(seed=3, options={"task": np.full(12, 2.0)})
    world = env.world
    rng = np.random.default_rng(0)
    g = tracks.TERRAIN_HEIGHT
    origins = np.stack([rng.uniform(0, tracks.TRACK_LENGTH, 300), g + rng.uniform(-0.2, 3.0, 300)], 1)
    offsets = env.morphology.lidar.offsets
    fast = [world.cast_rays(tuple(o), offsets) for o in origins]
    if not world._fast_rays:  # pragma: no cover - a pymunk build without the C entry point
        pytest.skip("this pymunk build has no fast ray path")
    world._fast_rays = False
    slow = [world.cast_rays(tuple(o), offsets) for o in origins]
    assert fast == slow
    # body states through Chipmunk's getters equal pymunk's properties
    for _ in range(5):
        world.step([4.0, -6.0] * 4, [100.0] * 8)
        states = world._all_states()
        world._states, world._fast_bodies = None, False
        assert world._all_states() == states
        world._fast_bodies = True
    # from inside an obstacle, that obstacle is ignored (as Box2D does); the ground is still seen
    v = env.track.obstacles[0].vertices
    inside = (float(v[:, 0].mean()), float(g + 0.05))
    down, right = world.cast_rays(inside, [(0.0, -1.0), (20.0, 0.0)])
    assert down == pytest.approx(0.05, abs=1e-9)
    right_edge = v[:, 0].max()
    assert right > (right_edge - inside[0]) / 20.0  # not stopped by its own obstacle's side
    env.close()


def test_a_bent_ground_polyline_is_built_as_its_merged_runs():
    """Descriptions with a non-flat ground work too: collinear edges merge, bends stay."""
    import dataclasses

    from teacher_student_env.envs.walkers.backend import WorldDescription
    from teacher_student_env.envs.walkers.bodies import make_morphology
    from teacher_student_env.envs.walkers.pymunk_backend import PymunkWorld, _merged_runs

    flat = tracks.stump_track([0.0, 6.0], 0)
    assert _merged_runs(flat.ground) == [(tuple(flat.ground[0]), tuple(flat.ground[-1]))]
    ground = flat.ground.copy()
    ground[100:, 1] += (ground[100:, 0] - ground[100, 0]) * 0.25  # a 1:4 ramp from x = 46.7
    ground[150:, 1] = ground[150, 1]  # and a plateau
    assert len(_merged_runs(ground)) == 3
    track = dataclasses.replace(flat, ground=ground, obstacles=())
    morph = make_morphology("default")
    world = PymunkWorld(WorldDescription(track=track, morphology=morph, spawn=(4.0, 6.0)))
    for x in (20.0, 50.0, 60.0, 80.0):
        y = float(np.interp(x, ground[:, 0], ground[:, 1]))
        (frac,) = world.cast_rays((x, y + 2.0), [(0.0, -4.0)])
        assert frac == pytest.approx(0.5, abs=1e-9)
    world.step([0.0] * 4, [0.0] * 4)
    world.close()


def test_set_body_state_is_reported_back_exactly():
    env = make("stump", walker="quadruped")
    env.reset(seed=0, options={"task": [1.0, 2.0]})
    world = env.world
    hull = env.morphology.hull
    world.set_body_state(hull, position=(7.0, 6.5), angle=0.3, velocity=(1.5, -0.5), angular_velocity=2.0)
    x, y, a, vx, vy, w = world.hull_state()
    assert (x, y, a, vx, vy, w) == pytest.approx((7.0, 6.5, 0.3, 1.5, -0.5, 2.0), abs=1e-12)
    assert world.body_poses()[hull] == pytest.approx([7.0, 6.5, 0.3], abs=1e-12)
    # a velocity change alone leaves the reported pose where it was
    world.set_body_state(hull, velocity=(-3.0, 0.0))
    assert world.hull_state()[:3] == pytest.approx((7.0, 6.5, 0.3), abs=1e-12)
    # a step later the centre of mass and the angle have moved by the *new* velocities (Box2D's
    # order: velocities solved, then positions moved with them)
    v = env.morphology.bodies[hull].vertices
    xs, ys = v[:, 0], v[:, 1]
    cross = xs * np.roll(ys, -1) - np.roll(xs, -1) * ys
    cog = np.array([((xs + np.roll(xs, -1)) * cross).sum(), ((ys + np.roll(ys, -1)) * cross).sum()])
    cog /= 3.0 * cross.sum()

    def com(state):
        c, s_ = math.cos(state[2]), math.sin(state[2])
        return np.array([state[0] + c * cog[0] - s_ * cog[1], state[1] + s_ * cog[0] + c * cog[1]])

    for _ in range(3):
        before = world.hull_state()
        world.step([4.0, 6.0] * 4, [300.0] * 8)
        after = world.hull_state()
        assert after[2] == pytest.approx(before[2] + after[5] * 0.02, abs=1e-9)
        assert com(after) == pytest.approx(com(before) + np.array(after[3:5]) * 0.02, abs=1e-9)
    env.close()


def test_hull_within_box2d_time_of_impact_distance_touches_at_once():
    """A hull ending a step closer than Box2D's time-of-impact distance (0.005) to the ground
    counts as touching it in that step (Box2D stops it there and begins the contact)."""
    env = make("stump")
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    world, hull = env.world, env.morphology.hull
    lowest = env.morphology.bodies[hull].vertices[:, 1].min()
    x = world.hull_state()[0]
    for gap, touching in ((0.05, False), (0.008, False), (0.003, True), (0.05, False)):
        world.set_body_state(hull, position=(x, tracks.TERRAIN_HEIGHT - lowest + gap), angle=0.0)
        assert world.hull_contact() is touching, gap
    env.close()


def test_motor_turns_the_joint_at_its_target_speed_within_its_torque():
    """An unloaded knee turns at the commanded 6 rad/s; a zero-torque motor does nothing."""
    env = make("stump")
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    world = env.world
    for i in range(len(env.morphology.bodies)):  # lift the walker: no ground reaction
        x, y, _a = world.body_poses()[i]
        world.set_body_state(i, position=(x, y + 10.0), velocity=(0.0, 0.0), angular_velocity=0.0)
    knee = env.morphology.legs[0].knee
    speeds = [0.0] * 4
    torques = [0.0] * 4
    speeds[knee], torques[knee] = -6.0, 80.0
    angle0 = world.joint_states()[2 * knee]
    for _ in range(5):
        world.step(speeds, torques)
    angle, speed = world.joint_states()[2 * knee : 2 * knee + 2]
    assert speed == pytest.approx(-6.0, abs=0.05)
    assert angle == pytest.approx(angle0 - 5 * 6.0 * 0.02, abs=0.02)
    # the knee stops at its lower limit (-1.6 rad), within Box2D's 2-degree slop beyond it
    for _ in range(50):
        world.step(speeds, torques)
    assert -1.6 - ANGULAR_SLOP - 1e-3 < world.joint_states()[2 * knee] < -1.59
    env.close()
