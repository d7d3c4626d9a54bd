"""Walker fidelity: the hip reference angle (both modes, both backends), the paper mode's
differences from the default mode, explicit tracks, and the paper experiment files."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip("Box2D")

import gymnasium as gym
from gymnasium.utils.env_checker import check_env

import teacher_student_env  # noqa: F401
from teacher_student_env.envs.walkers.backend import WorldDescription, get_backend
from teacher_student_env.envs.walkers.bodies import make_morphology
from teacher_student_env.envs.walkers.tracks import (
    FINISH_X,
    TRACK_LENGTH,
    hexagon_track,
    make_track,
    stump_track,
)

STUMP = "teacher_student_env/StumpTracks-v0"
HEXAGON = "teacher_student_env/HexagonTracks-v0"
BACKENDS = ["box2d"] + (["pymunk"] if __import__("importlib").util.find_spec("pymunk") else [])


def _make(env_id=STUMP, **kw):
    return gym.make(env_id, **kw).unwrapped


@pytest.mark.parametrize("env_id", [STUMP, HEXAGON])
def test_fidelity_is_checked(env_id):
    with pytest.raises(ValueError, match=r"fidelity must be one of \['default', 'paper'\]"):
        gym.make(env_id, fidelity="original")
    with pytest.raises(ValueError, match="initial_push"):
        gym.make(env_id, initial_push=-1.0)
    with pytest.raises(ValueError, match="fidelity"):
        stump_track([0, 1], 0, fidelity="exact")
    with pytest.raises(ValueError, match="fidelity"):
        make_morphology("default", "Paper")


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("fidelity", ["default", "paper"])
def test_check_env(backend, fidelity):
    for env_id, walker in ((STUMP, "default"), (HEXAGON, "quadruped")):
        env = gym.make(env_id, walker=walker, backend=backend, fidelity=fidelity).unwrapped
        check_env(env, skip_render_check=True)
        env.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_hip_reference_angle_and_limits(backend):
    """The hips read angle(upper) - angle(hull) - (-0.05 | +0.05), as the original and
    gymnasium's BipedalWalker, so their ranges in absolute angle differences are
    [-0.85, 1.05] for the first leg and [-0.75, 1.15] for the second."""
    m = make_morphology("default")
    assert [j.reference_angle for j in m.joints] == [-0.05, 0.0, 0.05, 0.0]
    env = _make(walker="default", backend=backend, initial_push=0.0)
    obs, _ = env.reset(seed=0, options={"task": [0.0, 6.0]})
    hull = m.hull
    for direction, bound in ((+1.0, "upper"), (-1.0, "lower")):
        for _ in range(40):  # dangle the legs: hold the hull still, high above the ground
            env.world.set_body_state(hull, position=(4.67, 8.0), angle=0.0, velocity=(0.0, 0.0),
                                     angular_velocity=0.0)
            obs, *_ = env.step(np.array([direction, 0.0, direction, 0.0], np.float32))
        poses = env.world.body_poses()
        absolute = []
        for k, (hip, ref) in enumerate(((4, -0.05), (9, 0.05))):
            upper = m.joints[m.legs[k].hip].body_b
            absolute.append(poses[upper, 2] - poses[hull, 2])
            limit = getattr(m.joints[m.legs[k].hip], bound)
            assert obs[hip] == pytest.approx(absolute[k] - ref, abs=1e-4)
            # the motor holds the joint at its limit, up to the engines' slop (2 degrees)
            assert obs[hip] == pytest.approx(limit, abs=0.05)
        # both hips at the same limit: the same observation, absolute angles 0.1 apart
        assert obs[4] == pytest.approx(obs[9], abs=2e-3)
        assert absolute[1] - absolute[0] == pytest.approx(0.1, abs=2e-3)
    env.close()


def test_paper_spawn_pose():
    """The original's spawn: legs 16/30 above their anchors, knees at 0 (outside their
    limits), the quadruped's legs at x 3.07 and 6.03 (anchors at 3.47 and 5.52)."""
    spawn_x = 20 * 14 / 30 / 2
    m = make_morphology("quadruped", "paper")
    xs = sorted({round(spawn_x + b.offset[0], 2) for b in m.bodies if b.name != "hull"})
    assert xs == [3.07, 6.03]
    for leg in m.legs:
        hip, knee = m.joints[leg.hip], m.joints[leg.knee]
        upper = m.bodies[hip.body_b]
        assert upper.offset[1] + hip.anchor_b[1] - hip.anchor_a[1] == pytest.approx(16 / 30)
        assert m.bodies[knee.body_b].angle - upper.angle == 0.0 > knee.upper
    assert [leg.sensed for leg in m.legs] == [True, True, False, False]
    assert all(leg.sensed for leg in make_morphology("quadruped").legs)
    d = make_morphology("default")
    for leg in d.legs:  # default: consistent pose, knees at their straightest allowed angle
        knee = d.joints[leg.knee]
        assert d.bodies[knee.body_b].angle - d.bodies[knee.body_a].angle == pytest.approx(knee.upper)


def test_paper_ground_ends_where_the_original_did():
    paper = stump_track([0.0, 6.0], 0, fidelity="paper")
    assert paper.length == pytest.approx(87.4, abs=1e-6)
    assert paper.length < FINISH_X  # a cliff before the finish
    assert paper.ground[1, 0] == paper.ground[2, 0]  # the original repeated the pad's end
    assert stump_track([0.0, 6.0], 0).length == pytest.approx(TRACK_LENGTH)
    spacings = np.linspace(0.0, 6.0, 601)
    cliffs = np.mean([stump_track([0.0, s], 0, fidelity="paper").length < FINISH_X for s in spacings])
    assert 0.005 < cliffs < 0.05  # "about 2% of the spacings"
    env = _make(fidelity="paper")
    env.reset(seed=0, options={"task": [0.0, 6.0]})
    assert env.track.ground[-1, 0] == pytest.approx(87.4, abs=1e-6)
    env.close()


def test_paper_hexagon_offsets_are_signed():
    task = np.zeros(12)
    paper = hexagon_track(task, 0, fidelity="paper").details["hexagon_offsets"]
    default = hexagon_track(task, 0).details["hexagon_offsets"]
    assert (paper < 0).any() and (default >= 0).all()
    assert np.array_equal(np.abs(paper), default)  # same draws, the default folds them


def test_paper_lidar_reports_the_first_fixture_not_the_closest():
    """On a dense track the paper lidar's reading is never closer than the closest hit, and is
    farther for some rays (the original's first-reported fixture)."""
    env = _make(walker="default", fidelity="paper")
    env.reset(seed=0, options={"task": [2.0, 0.5]})
    closest = get_backend("box2d")(WorldDescription(env.track, env.morphology, (4.67, 6.0)))
    rng = np.random.default_rng(0)
    farther = total = 0
    for _ in range(150):
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        x, y = env.world.hull_state()[:2]
        best = np.array(closest.cast_rays((x, y), env.morphology.lidar.offsets))
        paper = obs[14:24]
        assert np.all(paper >= best.astype(np.float32) - 1e-6)
        farther += int(np.sum(paper > best + 1e-3))
        total += 10
        if term or trunc:
            env.reset(options={"task": [2.0, 0.5]})
    assert farther > 0
    default = _make(walker="default")
    obs, _ = default.reset(seed=0, options={"track": env.track})
    x, y = default.world.hull_state()[:2]
    assert np.allclose(obs[14:24], closest.cast_rays((x, y), default.morphology.lidar.offsets), atol=1e-6)
    for e in (env, default):
        e.close()
    closest.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_quadruped_contacts(backend):
    """Paper: the quadruped's second pair never reads contact; default: every leg does."""
    seen = {}
    for fidelity in ("default", "paper"):
        env = _make(walker="quadruped", backend=backend, fidelity=fidelity)
        obs, _ = env.reset(seed=1, options={"task": [0.0, 6.0]})
        contacts = np.zeros(4)
        for _ in range(100):
            obs, _, term, trunc, _ = env.step(np.zeros(8, np.float32))
            contacts = np.maximum(contacts, obs[[8, 13, 18, 23]])
            if term or trunc:
                break
        seen[fidelity] = contacts
        env.close()
    assert seen["default"].tolist() == [1, 1, 1, 1]
    assert seen["paper"].tolist() == [1, 1, 0, 0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_explicit_track(backend):
    """reset(options={"track": ...}) builds the episode on the given ground and obstacles."""
    env = _make(walker="default", backend=backend)
    ground = [[0.0, 3.0], [20.0, 3.0], [95.0, 3.0]]
    wall = [[5.4, 3.0], [6.0, 3.0], [6.0, 6.0], [5.4, 6.0]]  # right in front of the walker
    obs, info = env.reset(seed=0, options={"track": {"ground": ground, "obstacles": [wall]},
                                           "task": [1.0, 2.0]})
    assert info["task"].tolist() == [1.0, 2.0]
    assert env.track.ground.tolist() == ground and len(env.track.obstacles) == 1
    _x, y = env.world.hull_state()[:2]
    assert y < 3.0 + 3.0  # spawned on this ground (3.0), not on the default one (3.33)
    assert obs[-1] < 1.0  # the last, near-horizontal ray sees the wall
    # a generated track carries its task; a custom one needs "task"
    generated = stump_track([1.0, 3.0], 0)
    _, info = env.reset(options={"track": generated})
    assert info["task"].tolist() == [1.0, 3.0]
    before = env.track
    bad = [
        ({"ground": ground, "obstacles": [wall]}, "pass options"),
        ({"ground": [[0, 3], [10, 3], [5, 3]]}, "non-decreasing"),
        ({"ground": [[0, 3], [4, 3]]}, "spawn point"),
        ({"ground": ground, "obstacles": [[[6, 3], [7, 3], [6.5, 3.2], [6.5, 4], [6, 4]]]}, "convex"),
        ({"ground": ground, "obstacles": [[[6, 3], [7, 3]]]}, "3 <= k"),
        ({"ground": ground, "obstacles": [[[6, 3], [7, 3], [7, np.nan]]]}, "finite"),
        ({"ground": ground, "colour": 1}, "keys"),
        ("flat", "Track or a dict"),
    ]
    for track, msg in bad:
        options = {"track": track} if "pass options" in msg else {"track": track, "task": [1.0, 2.0]}
        with pytest.raises(ValueError, match=msg):
            env.reset(options=options)
        assert env.track is before  # a refused track changes nothing
    with pytest.raises(ValueError, match="task"):
        env.reset(options={"track": generated, "task": [9.0, 9.0]})
    track = make_track(ground, [wall], task=[0.5, 0.5])
    _, info = env.reset(options={"track": track})
    assert info["task"].tolist() == [0.5, 0.5]
    env.close()


def _experiment_file(name: str) -> str:
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    for folder in ("teacher_student_env/experiments/files", "benchmarks/experiments"):
        path = os.path.join(root, folder, f"{name}.json")
        if os.path.exists(path):
            return path
    raise FileNotFoundError(name)


@pytest.mark.parametrize("name", ["stump_tracks_walkers", "unfeasibility", "hexagon_tracks"])
def test_paper_experiments_run_in_paper_mode(name):
    with open(_experiment_file(name)) as f:
        spec = json.load(f)
    env = spec["defaults"]["env"]
    assert env["kwargs"]["fidelity"] == "paper"
    for config in spec.get("configs", []):
        kwargs = {**env["kwargs"], **config.get("env", {}).get("kwargs", {})}
        assert kwargs["fidelity"] == "paper"
    made = gym.make(env["id"], **env["kwargs"])
    assert made.unwrapped.fidelity == "paper"
    made.close()


@pytest.mark.parametrize("name", ["stump_tracks_walkers", "unfeasibility", "hexagon_tracks"])
def test_paper_fidelity_reaches_the_env_through_the_run_builder(name):
    """The experiment file's env kwarg ``fidelity`` travels through the run spec
    (``env_kwargs``) and the builder's env factory to the walker env."""
    from teacher_student_env.experiments.spec import load_experiment
    from teacher_student_env.experiments.student_runs import train_spec
    from teacher_student_env.run import builder

    spec = load_experiment(name).expand(scale=0.001, seeds=1)[0]
    run_spec = train_spec(spec)
    assert run_spec.env_kwargs["fidelity"] == "paper"
    env = gym.make(run_spec.env_id, **builder._env_kwargs(run_spec))
    assert env.unwrapped.fidelity == "paper"
    env.close()
