"""Paper mode against the original walker env's recorded rollouts (tests/data/README.md).

Tolerances, from what was measured: the recording stores the actions rounded to 7 significant
digits, and Box2D's float32 motor torques are sensitive to that rounding, so replayed with the
rounded actions a contact-rich rollout departs from the recording after 96-276 steps (cases 47,
38 and 2 at 1e-3). Rebuilt at full precision (``reference.gait_actions``: the recordings' sine
gaits and their ``RandomState(0)`` noise; each rebuilt action rounds to the stored one) and
played on the exact tracks, paper mode agrees with the recording to 5.3e-7 (the recording's
own 7-digit rounding of the observations) at every compared step of all 48 cases, and every
episode ends on the original's step. So the tests ask for 1e-6 at every compared step (the
reward at every step, the observation at every recorded one, every 3rd) and the same end.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytest.importorskip("Box2D")

import gymnasium as gym

import teacher_student_env  # noqa: F401
from teacher_student_env.envs.walkers.reference import (
    gait_actions,
    load_reference,
    original_stump_track,
    recorded_track,
    replay,
)

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "walker_reference.json.gz")
#: every compared step of every case agrees this closely (measured: 5.3e-7, the recording's rounding)
TOL = 1e-6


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


def test_gait_actions_round_to_the_recorded_ones(ref):
    """The gaits rebuilt at full precision round (7 significant digits) to every stored action,
    and are not the stored (rounded) ones themselves."""
    n_act = {"default": 4, "short": 4, "quadruped": 8}
    differs = 0
    for key, stored in ref["gaits"].items():
        walker, gait = key.split("/")
        stored = np.asarray(stored)
        exact = gait_actions(gait, n_act[walker], steps=len(stored))
        assert exact.shape == stored.shape
        assert np.array_equal(np.vectorize(lambda v: float(f"{v:.7g}"))(exact), stored), key
        differs += int(np.sum(exact != stored))
    assert differs > 0


def test_gait_actions_checks_its_arguments():
    with pytest.raises(ValueError, match="gait"):
        gait_actions("walk", 4)
    with pytest.raises(TypeError, match="gait"):
        gait_actions(3, 4)
    with pytest.raises(ValueError, match="n_actuators"):
        gait_actions("zero", 3)
    with pytest.raises(TypeError, match="steps"):
        gait_actions("zero", 4, steps=2.0)
    with pytest.raises(ValueError, match="noise"):
        gait_actions("sine_a0.5_p30", 4)
    with pytest.raises(ValueError, match="noise"):
        gait_actions("sine_a0.5_p30", 4, noise=-0.1)
    with pytest.raises(ValueError, match="period"):
        gait_actions("sine_a0.5_p0", 4, noise=0.0)
    with pytest.raises(ValueError, match="gait"):
        gait_actions("sine_a._p.", 4, noise=0.0)
    state = np.random.get_state()
    a = gait_actions("sine_a0.5_p30", 4, steps=5, noise=0.0)
    assert np.allclose(a[:, 0], 0.5 * np.sin(2 * np.pi * np.arange(5) / 30))
    assert np.allclose(a[:, 1], 0.5 * np.cos(2 * np.pi * np.arange(5) / 30))
    assert np.array_equal(np.random.get_state()[1], state[1])  # a private generator


def test_box2d_paper_replays_the_original_exactly(ref):
    """With exact actions on the exact tracks: every case within 1e-6 at every compared step,
    ending on the original's step."""
    for i in range(len(ref["cases"])):
        r = replay(ref, i, backend="box2d", track="exact", tolerance=TOL)
        assert r.first_departure is None and r.max_error < TOL, (i, r)
        assert r.end == r.reference_end, (i, r)
        assert abs(r.return_difference) < 1e-5, (i, r)


def test_rounded_actions_are_what_departs(ref):
    """The cause of the old departures: the recording's 7-digit actions. Played instead of the
    exact ones, they part from the recording within 96-276 steps (cases 47, 38, 2)."""
    for i in (2, 38, 47):
        r = replay(ref, i, track="exact", actions="recorded", tolerance=1e-3)
        assert r.first_departure is not None and 90 < r.first_departure < 290, (i, r)


def test_box2d_paper_on_the_recorded_tracks(ref):
    """On the recorded (7-digit) tracks a few rays read another fixture from the start (the
    broad-phase tree Box2D traverses is built from geometry 1e-6 off), so there only the
    returns and the episode ends are compared, the end to within one step."""
    for i, case in enumerate(ref["cases"]):
        r = replay(ref, i, backend="box2d", track="recorded", tolerance=np.inf)
        ends = (r.end, r.reference_end)
        assert ends == (None, None) or (None not in ends and abs(r.end - r.reference_end) <= 1), (i, r)
        assert abs(r.return_difference) < 0.5, (i, r)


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
