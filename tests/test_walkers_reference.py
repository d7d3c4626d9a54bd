"""Paper mode against the original walker env's recorded rollouts (tests/data/README.md).

Tolerances, from what Box2D's determinism allows here: the original code itself (teachDeepRL at
747cda2, unchanged, Box2D 2.3.10), replayed on this machine on the exact tracks with the
recorded actions, agrees with its own recording to 1e-3 until step 96 at the earliest (case 47;
121 and 276 for two other gaits) and not beyond: the recording was made on another machine,
and Box2D's float32 solver (180 velocity iterations, contacts) amplifies differences of one
float32 rounding to 1e-3 within about a hundred steps of contact-rich walking. Our paper mode
equals that replay of the original to 8e-8 (the float32 rounding of the observation) at every
step of all 48 cases (measured side by side, see docs/walkers.md). So the tests ask for 1e-3
up to step 95 on every case, the same episode end on every case, and a summed-return
difference under 0.5 (the largest measured is 0.21, from a divergence at step 276).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("Box2D")

import gymnasium as gym

import teacher_student_env  # noqa: F401
from teacher_student_env.envs.walkers.reference import (
    load_reference,
    original_stump_track,
    recorded_track,
    replay,
)

DATA = os.path.join(os.path.dirname(__file__), "data", "walker_reference.json.gz")
#: steps up to which every case must agree to 1e-3 (the original itself departs at 96)
HORIZON = 95
TOL = 1e-3


@pytest.fixture(scope="module")
def ref():
    return load_reference(DATA)


def test_exact_tracks_are_the_recorded_ones(ref):
    """The full-precision tracks rebuilt from (task, seed) with the original's generator are
    the recorded ones to the recording's 7 significant digits; the paper layout's vertices are
    the original's."""
    from teacher_student_env.envs.walkers.tracks import stump_track

    for case in ref["cases"]:
        exact, rec = original_stump_track(case["task"], case["seed"]), recorded_track(case)
        assert exact.ground.shape == rec.ground.shape
        assert np.abs(exact.ground - rec.ground).max() < 1e-5
        assert len(exact.obstacles) == len(rec.obstacles)
        for a, b in zip(exact.obstacles, rec.obstacles):
            assert np.abs(np.sort(a.vertices, axis=0) - np.sort(b.vertices, axis=0)).max() < 1e-5
        layout = stump_track(case["task"], 0, fidelity="paper")
        assert np.array_equal(layout.ground, exact.ground)
        assert np.array_equal(layout.details["stump_lefts"], [o.vertices[:, 0].min() for o in exact.obstacles])


def test_paper_spawn_pose_and_joints(ref):
    """After reset the bodies are where the original's were (legs snapped from 16/30 above
    their anchors), and the joints have the original's reference angles and limits."""
    for case in ref["cases"][::6]:
        env = gym.make("teacher_student_env/StumpTracks-v0", walker=case["walker"],
                       fidelity="paper", initial_push=0.0).unwrapped
        env.reset(seed=0, options={"track": original_stump_track(case["task"], case["seed"])})
        poses = env.world.body_poses()
        m = env.morphology
        order = [i for i in range(len(m.bodies)) if i != m.hull] + [m.hull]
        assert np.abs(poses[order] - np.asarray(case["pose_after_creation"])).max() < 1e-5
        for spec, rj in zip(m.joints, case["joints"]):
            assert spec.reference_angle == pytest.approx(rj["reference_angle"], abs=1e-7)
            assert (spec.lower, spec.upper) == (rj["lower"], rj["upper"])
        env.close()


@pytest.mark.parametrize("track", ["exact", "recorded"])
def test_box2d_paper_replays_the_original(ref, track):
    """Every case within 1e-3 up to HORIZON, and ending where the original's ended.

    On the recorded (7-digit) track a few rays read another fixture from the start (the
    broad-phase tree Box2D traverses is built from geometry 1e-6 off), so there only the
    rewards and the episode ends are compared, the end to within one step."""
    firsts = []
    for i, case in enumerate(ref["cases"]):
        if track == "exact":
            r = replay(ref, i, backend="box2d", track=track, tolerance=TOL)
            assert r.first_departure is None or r.first_departure > HORIZON, (i, r)
            assert r.end == r.reference_end, (i, r)
            assert r.reset_error < 1e-5
            firsts.append(r.first_departure)
        else:
            r = replay(ref, i, backend="box2d", track=track, tolerance=np.inf)
            ends = (r.end, r.reference_end)
            assert ends == (None, None) or (None not in ends and abs(r.end - r.reference_end) <= 1), (i, r)
        assert abs(r.return_difference) < 0.5, (i, r)
    if track == "exact":
        assert sum(f is None for f in firsts) >= 30  # most cases agree at every recorded step


def test_pymunk_paper_starts_like_the_original(ref):
    """pymunk cannot replay Box2D's solver step for step (docs/walkers.md); in paper mode its
    reset observation (Box2D's first step, emulated) is the original's to 0.02, contact flags
    included, and the quadruped's second pair reads no contact."""
    pytest.importorskip("pymunk")
    for i in range(len(ref["cases"])):
        r = replay(ref, i, backend="pymunk", track="exact", tolerance=np.inf)
        # Box2D's first step (joint snap, time-of-impact stop) emulated: within 0.02
        assert r.reset_error < 0.02, (i, r)
        assert abs(r.return_difference) < 130.0  # a fall (-100) at another step at most
    env = gym.make("teacher_student_env/StumpTracks-v0", walker="quadruped", backend="pymunk",
                   fidelity="paper").unwrapped
    obs, _ = env.reset(seed=0, options={"task": [0.0, 6.0]})
    env.action_space.seed(0)  # (unseeded, a random gait could fall and end the episode early)
    for _ in range(60):
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert obs[18] == 0.0 and obs[23] == 0.0
        assert not (terminated or truncated)
    env.close()
