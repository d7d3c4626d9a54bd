"""Backend-neutral track and morphology data (numpy only, no physics engine)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from teacher_student_env.envs.walkers import bodies, tracks
from teacher_student_env.envs.walkers.tracks import (
    MIN_STUMP_GAP,
    TERRAIN_HEIGHT,
    TERRAIN_STEP,
    hexagon_track,
    stump_track,
)


def _stump_heights(track):
    return np.array([(o.vertices[:, 1].max() - TERRAIN_HEIGHT) / TERRAIN_STEP for o in track.obstacles])


def test_track_constants_match_the_paper_world():
    assert tracks.SCALE == 30 and tracks.FPS == 50
    assert tracks.TERRAIN_STEP == pytest.approx(14 / 30)
    assert tracks.TERRAIN_LENGTH == 200 and tracks.TERRAIN_STARTPAD == 20
    assert tracks.FRICTION == 2.5
    t = stump_track([1.0, 2.0], 0)
    assert t.ground.shape == (201, 2)
    assert np.allclose(t.ground[:, 1], TERRAIN_HEIGHT)
    assert t.ground[-1, 0] == pytest.approx(200 * 14 / 30)


@pytest.mark.parametrize("spacing", [0.5, 1.7, 4.0])
def test_stump_spacing_equals_delta_s(spacing):
    t = stump_track([1.0, spacing], np.random.default_rng(1))
    lefts = np.array([o.vertices[:, 0].min() for o in t.obstacles])
    rights = np.array([o.vertices[:, 0].max() for o in t.obstacles])
    assert lefts[0] == pytest.approx(tracks.TERRAIN_STARTPAD * TERRAIN_STEP)
    assert np.allclose(rights - lefts, TERRAIN_STEP)
    assert np.allclose(lefts[1:] - rights[:-1], spacing)
    # the whole track is paved: the next stump would start past the end
    assert rights[-1] + spacing >= tracks.TRACK_LENGTH - 1e-9
    # stumps sit on the ground
    assert np.allclose([o.vertices[:, 1].min() for o in t.obstacles], TERRAIN_HEIGHT)


def test_zero_spacing_keeps_a_minimal_gap():
    t = stump_track([1.0, 0.0], 0)
    lefts = np.array([o.vertices[:, 0].min() for o in t.obstacles])
    assert np.allclose(np.diff(lefts), TERRAIN_STEP + MIN_STUMP_GAP)


@pytest.mark.parametrize("mu_h", [0.6, 1.5, 2.8])
def test_mean_stump_height_approaches_mu_h(mu_h):
    rng = np.random.default_rng(7)
    heights = np.concatenate([_stump_heights(stump_track([mu_h, 0.2], rng)) for _ in range(10)])
    assert heights.size > 1000
    # N(mu_h, 0.1): the standard error of the mean is about 0.003
    assert abs(heights.mean() - mu_h) < 0.015
    assert 0.07 < heights.std() < 0.13


def test_stumps_are_at_least_the_minimum_height():
    heights = _stump_heights(stump_track([0.0, 0.5], 3))
    assert heights.min() >= tracks.MIN_STUMP_HEIGHT - 1e-12
    assert np.mean(heights > tracks.MIN_STUMP_HEIGHT + 1e-9) == pytest.approx(0.5, abs=0.2)


def test_same_seed_same_track_different_task_different_track():
    a = stump_track([1.2, 2.0], 5)
    b = stump_track([1.2, 2.0], 5)
    assert len(a.obstacles) == len(b.obstacles)
    assert all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a.obstacles, b.obstacles))
    c = stump_track([2.2, 2.0], 5)
    assert not np.allclose(_stump_heights(a), _stump_heights(c))
    d = stump_track([1.2, 3.0], 5)
    assert len(d.obstacles) != len(a.obstacles)
    h1 = hexagon_track(np.full(12, 1.0), 5)
    h2 = hexagon_track(np.full(12, 2.0), 5)
    assert not np.allclose(h1.obstacles[0].vertices, h2.obstacles[0].vertices)


def test_hexagon_tracks_do_not_use_the_global_generator():
    np.random.seed(0)
    a = hexagon_track(np.full(12, 1.0), 11)
    np.random.seed(123)
    b = hexagon_track(np.full(12, 1.0), 11)
    assert all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a.obstacles, b.obstacles))


def test_hexagon_offsets_are_positive_and_move_vertices_outwards():
    task = np.zeros(12)  # offsets centred on 0: the folded normal keeps them positive
    t = hexagon_track(task, 2)
    offsets = t.details["hexagon_offsets"]
    assert offsets.shape == (len(t.obstacles), 6, 2)
    assert np.all(offsets > 0)
    for anchor, ob in zip(t.details["hexagon_anchors"], t.obstacles):
        rel = (ob.vertices - [anchor, TERRAIN_HEIGHT]) / TERRAIN_STEP
        assert rel[:, 1].min() == pytest.approx(0.0)  # one edge on the ground
        assert rel[:, 0].min() >= -0.5 - 1e-9  # only positive x offsets
        assert rel[:, 1].max() >= 0.5 - 1e-9


def test_hexagon_geometry_follows_the_offsets():
    task = np.array([1.0, 0.0, 0.0, 2.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    t = hexagon_track(task, 4)
    mean = t.details["hexagon_offsets"].mean(axis=0)
    assert np.allclose(mean, task.reshape(6, 2), atol=0.12)  # |N(0, 0.1)| has mean 0.08
    # vertex 1 (dy = 2) is the highest point of the default shape + offset
    v = tracks.hexagon_vertices(t.details["hexagon_offsets"][0], t.details["hexagon_anchors"][0])
    assert np.argmax(v[:, 1]) == 1


def test_hexagon_colour_dims_leave_geometry_unchanged():
    base = np.full(12, 1.5)
    other = base.copy()
    other[[1, 11]] = [0.0, 4.0]
    a = hexagon_track(base, 9)
    b = hexagon_track(other, 9)
    assert all(np.array_equal(x.vertices, y.vertices) for x, y in zip(a.obstacles, b.obstacles))
    assert a.obstacles[0].fill != b.obstacles[0].fill
    moved = base.copy()
    moved[3] = 3.0  # dy of vertex 1 does move the obstacle
    c = hexagon_track(moved, 9)
    assert not np.array_equal(a.obstacles[0].vertices, c.obstacles[0].vertices)


def test_obstacles_are_convex_and_counter_clockwise():
    rng = np.random.default_rng(0)
    for _ in range(20):
        t = hexagon_track(rng.uniform(0, 4, 12), rng)
        for ob in t.obstacles:
            v = ob.vertices
            e = np.roll(v, -1, axis=0) - v
            cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
            assert np.all(cross > 0)
            assert 3 <= len(v) <= 8


def test_morphologies():
    sizes = {}
    for name in bodies.WALKERS:
        m = bodies.make_morphology(name)
        upper = m.bodies[m.joints[m.legs[0].hip].body_b]
        sizes[name] = np.ptp(upper.vertices, axis=0)
        assert m.n_actions == 2 * len(m.legs)
        assert m.lidar.n_rays == 10 and m.lidar.range == pytest.approx(160 / 30)
        assert np.allclose(m.lidar.angles, 1.5 * np.arange(10) / 10)
        assert m.bodies[m.hull].name == "hull"
        assert {m.legs[k].contact_body for k in range(len(m.legs))} == {
            i for i, b in enumerate(m.bodies) if b.name.endswith("_lower")
        }
    assert np.allclose(sizes["default"], (8 / 30, 34 / 30))
    assert np.allclose(sizes["short"], (8 / 30, 17 / 30))
    assert np.allclose(sizes["quadruped"], (10 / 30, 51 / 30))
    d, q = bodies.make_morphology("default"), bodies.make_morphology("quadruped")
    assert (d.obs_dim, q.obs_dim) == (24, 34)
    assert (d.n_actions, q.n_actions) == (4, 8)
    assert d.joints[0].max_torque == 80 and q.joints[0].max_torque == 300
    assert d.torque_penalty == pytest.approx(0.028) and q.torque_penalty == pytest.approx(0.013125)
    assert np.ptp(q.bodies[q.hull].vertices[:, 0]) > np.ptp(d.bodies[d.hull].vertices[:, 0])
    with pytest.raises(ValueError, match="default"):
        bodies.make_morphology("tripod")


def test_spawn_pose_is_consistent_with_the_joints():
    for name in bodies.WALKERS:
        m = bodies.make_morphology(name)
        for j in m.joints:
            a, b = m.bodies[j.body_a], m.bodies[j.body_b]

            def world(body, p):
                c, s = np.cos(body.angle), np.sin(body.angle)
                return np.array(body.offset) + [c * p[0] - s * p[1], s * p[0] + c * p[1]]

            assert np.allclose(world(a, j.anchor_a), world(b, j.anchor_b))
            assert j.lower <= b.angle - a.angle <= j.upper


def test_data_modules_import_no_physics_engine():
    code = (
        "import sys; import teacher_student_env.envs.walkers.walker_env, "
        "teacher_student_env.envs.walkers.rendering; "
        "assert 'Box2D' not in sys.modules and 'pymunk' not in sys.modules, sorted(sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
