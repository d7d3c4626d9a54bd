"""Paper mode against the original's recorded Hexagon Tracks rollouts (tests/data/README.md).

48 cases: the 36 open-loop cases of the shared recording (default walker and quadruped; three
tasks; gaits zero, sine 0.3 and 0.9; seeds 0 and 1; only the quadruped reaches the first hexagon,
in 11 of its 18 cases, 1-27 steps) and 12 scripted open-loop gaits recorded from the original (the
same walkers, tasks and seeds) that walk into the first hexagon: the original's world reports a
walker body touching a hexagon at 9-33 steps of each. Measured: paper mode on Box2D agrees with every case to 5.8e-7 (the recording's 7-digit
rounding of the observations) at every compared step, on the recorded tracks and on the tracks
rebuilt by ``original_hexagon_track``, ends on the original's step, and touches the hexagons at
the original's steps. The tests ask for 1e-6.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from teacher_student_env.envs.walkers.reference import load_reference, original_hexagon_track
from teacher_student_env.envs.walkers.tracks import hexagon_track

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "walker_reference_hexagon.json.gz")
TOL = 1e-6


@pytest.fixture(scope="module")
def ref():
    return load_reference(DATA)


def test_original_hexagon_track_is_the_recorded_one(ref):
    """From (task, seed) alone: the original's draws to the last bit, its ground, and the
    hexagons Box2D held (float32, after its convex hull) exactly."""
    assert len(ref["tracks"]) == 6
    for rec in ref["tracks"]:
        tr = original_hexagon_track(rec["task"], rec["seed"])
        assert np.array_equal(tr.details["hexagon_offsets"], np.asarray(rec["hexagon_offsets"]))
        assert np.array_equal(tr.details["hexagon_anchors"], np.asarray(rec["hexagon_anchors"]))
        assert np.array_equal(tr.ground[:, 0], rec["terrain_x"])
        assert np.array_equal(tr.ground[:, 1], rec["terrain_y"])
        assert len(tr.obstacles) == len(rec["hexagons"]) == 10
        for ob, poly in zip(tr.obstacles, rec["hexagons"]):
            ours = np.sort(ob.vertices.astype(np.float32).astype(np.float64), axis=0)
            assert np.array_equal(ours, np.sort(np.asarray(poly), axis=0))
        assert tr.kind == "hexagon" and tr.length == rec["terrain_x"][-1]


def test_original_hexagon_track_leaves_numpy_global_state_alone():
    task = [1, 0.5, 0.5, 1, 0.8, 1.5, 1.2, 0.3, 0.4, 2, 1, 0.2]
    np.random.seed(123)
    before = np.random.get_state()
    a = original_hexagon_track(task, 0)
    after = np.random.get_state()
    assert np.array_equal(before[1], after[1]) and before[2:] == after[2:]
    np.random.seed(7)  # another global state: the same track
    b = original_hexagon_track(task, 0)
    assert np.array_equal(a.details["hexagon_offsets"], b.details["hexagon_offsets"])
    c = original_hexagon_track(task, 1)
    assert not np.array_equal(a.details["hexagon_offsets"], c.details["hexagon_offsets"])
    # the env's own paper generator makes another draw (its own seeded Generator)
    assert not np.array_equal(hexagon_track(task, 0, fidelity="paper").details["hexagon_offsets"],
                              a.details["hexagon_offsets"])


def test_original_hexagon_track_checks_its_arguments():
    with pytest.raises(ValueError, match="12"):
        original_hexagon_track([0.0] * 11, 0)
    with pytest.raises(TypeError, match="seed"):
        original_hexagon_track([0.0] * 12, None)
    with pytest.raises(ValueError, match="seed"):
        original_hexagon_track([0.0] * 12, -1)
    # the original clips the task to [0, 4] (np.interp in set_environment)
    assert np.array_equal(original_hexagon_track([5.0] * 12, 3).details["hexagon_offsets"],
                          original_hexagon_track([4.0] * 12, 3).details["hexagon_offsets"])


@pytest.fixture(scope="module")
def recorded_replays(ref):
    pytest.importorskip("Box2D")
    from teacher_student_env.envs.walkers.reference import replay

    return [replay(ref, i, backend="box2d", track="recorded", tolerance=TOL) for i in range(len(ref["cases"]))]


def test_box2d_paper_replays_the_original_hexagons(ref, recorded_replays):
    """On the recorded tracks, with exact actions: every case within 1e-6 at every compared
    step, ending on the original's step."""
    assert len(recorded_replays) == 48
    for i, r in enumerate(recorded_replays):
        assert r.first_departure is None and r.max_error < TOL, (i, r)
        assert r.end == r.reference_end, (i, r)
        assert abs(r.return_difference) < 1e-5, (i, r)


def test_paper_mode_touches_hexagons_where_the_original_did(ref, recorded_replays):
    """Contact with a hexagon, as the original's world reported it after each step: paper mode
    touches at the same steps in every case. The scripted cases exercise it (at least 5 steps
    each, both walkers); of the open-loop gaits only the quadruped reaches the first hexagon
    (falling onto it, or with its 0.9 gait), the default walker never does."""
    scripted = [i for i, c in enumerate(ref["cases"]) if f"{c['walker']}/{c['gait']}" in ref["scripted_gaits"]]
    assert len(scripted) == 12
    for i, (case, r) in enumerate(zip(ref["cases"], recorded_replays)):
        assert r.hexagon_contact_steps == tuple(case["hexagon_contact_steps"]), i
        if i in scripted:
            assert len(case["hexagon_contact_steps"]) >= 5, i
        elif case["walker"] == "default":
            assert case["hexagon_contact_steps"] == [], i
    assert sum(len(ref["cases"][i]["hexagon_contact_steps"]) for i in scripted) >= 200


def test_box2d_paper_on_original_hexagon_tracks(ref):
    """The env on ``original_hexagon_track(task, seed)`` (nothing recorded but the actions)
    replays the contact cases as closely."""
    pytest.importorskip("Box2D")
    from teacher_student_env.envs.walkers.reference import replay

    for i, case in enumerate(ref["cases"]):
        if f"{case['walker']}/{case['gait']}" not in ref["scripted_gaits"]:
            continue
        r = replay(ref, i, backend="box2d", track="exact", tolerance=TOL)
        assert r.first_departure is None and r.end == r.reference_end, (i, r)
        assert r.hexagon_contact_steps == tuple(case["hexagon_contact_steps"]), i
