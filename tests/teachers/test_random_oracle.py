"""Random and Oracle teachers: the shared contract plus their own behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from _teacher_contract import (
    FakeStudent,
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
    space2d,
)

from baselines import OracleTeacher, RandomTeacher
from teacher_student_env import make_task_space


def oracle(space, seed=None, **kw):
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("memory", 10)
    return OracleTeacher(space, seed=seed, **kw)


TEACHERS = {"random": RandomTeacher, "oracle": oracle}


@pytest.mark.parametrize("name", TEACHERS)
def test_contract(name):
    make = TEACHERS[name]
    other = oracle if name == "random" else RandomTeacher
    check_bounds(make, 300)
    check_reproducible(make, 200)
    check_round_trip(make, 137, 120)
    check_batched(make, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(make, 55, other=other, truncate=("window_low",) if name == "oracle" else ())


def test_random_is_uniform():
    space = make_task_space([0.0, 10.0], [1.0, 30.0])
    t = RandomTeacher(space, seed=0)
    x = t.sample_tasks(20000)
    np.testing.assert_allclose(x.mean(axis=0), [0.5, 20.0], atol=0.1)
    np.testing.assert_allclose(x.std(axis=0), [1 / np.sqrt(12), 20 / np.sqrt(12)], rtol=0.03)
    assert t.sampling_horizon() is None


def test_oracle_defaults_follow_the_paper():
    t = OracleTeacher(make_task_space([0, 0], [3, 6]))
    assert t.success_threshold == 230 and t.memory == 50
    lo, hi = t.window()
    np.testing.assert_allclose(lo, [0, 0])
    np.testing.assert_allclose(hi - lo, [0.5, 1.0])  # 1/6 of the ranges


def test_oracle_moves_only_past_threshold():
    space = make_task_space([0, 0], [3, 6])
    t = OracleTeacher(space, seed=0, direction=(1, -1))
    lo0, hi0 = t.window()
    np.testing.assert_allclose(lo0, [0.0, 5.0])  # low height, high spacing (Stump Tracks expert)
    x = t.sample_tasks(1000)
    assert np.all(x >= lo0) and np.all(x <= hi0)
    # 49 great returns: the block is not complete, no move
    for _ in range(49):
        t.update(t.sample_task(), 300.0)
    np.testing.assert_array_equal(t.window()[0], lo0)
    assert t.sampling_horizon() == 1
    t.update(t.sample_task(), 300.0)
    np.testing.assert_allclose(t.window()[0], [0.1, 4.8])  # step 1/30 of the ranges
    # a block whose mean equals the threshold does not move it; one just above does
    t.update_many(t.sample_tasks(50), np.full(50, 230.0))
    np.testing.assert_allclose(t.window()[0], [0.1, 4.8])
    t.update_many(t.sample_tasks(50), np.r_[np.full(49, 230.0), 231.0])
    np.testing.assert_allclose(t.window()[0], [0.2, 4.6])
    assert t.snapshot()["n_moves"] == 2
    # it never leaves the task space
    t.update_many(t.sample_tasks(50 * 200), np.full(50 * 200, 1000.0))
    lo, hi = t.window()
    np.testing.assert_allclose(lo, [2.5, 0.0])
    np.testing.assert_allclose(hi, [3.0, 1.0])


def test_oracle_bad_hyperparameters():
    space = space2d()
    for kw, word in [
        ({"memory": 0}, "memory"),
        ({"window_fraction": 0.0}, "window_fraction"),
        ({"window_fraction": 1.5}, "window_fraction"),
        ({"step_fraction": -0.1}, "step_fraction"),
        ({"direction": (1, 2)}, "direction"),
        ({"direction": (1, 1, 1)}, "direction"),
        ({"start": (0.95, 0.0)}, "start"),
        ({"success_threshold": float("nan")}, "success_threshold"),
        ({"return_bounds": (1, 0)}, "return_bounds"),
        ({"seed": -1}, "seed"),
    ]:
        with pytest.raises(ValueError, match=word):
            OracleTeacher(space, **kw)


def test_oracle_start_and_return_bounds():
    """The threshold is a raw return, as every teacher's (issue 31), whatever the scaling."""
    space = space2d()
    t = OracleTeacher(space, seed=0, start=(0.5, 0.0), memory=2, success_threshold=50.0,
                      return_bounds=(0, 100))
    np.testing.assert_allclose(t.window()[0], [0.5, 0.0])
    t.update_many(t.sample_tasks(2), [40.0, 40.0])  # raw 40 < 50 (scaled 0.4 > 0.5 would not move either)
    np.testing.assert_allclose(t.window()[0], [0.5, 0.0])
    t.update_many(t.sample_tasks(2), [60.0, 60.0])  # raw 60 > 50
    np.testing.assert_allclose(t.window()[0], [0.5 + 1 / 30, 4 / 30])
    snap = t.snapshot()
    assert snap["kind"] == "oracle" and snap["window_high"].shape == (2,)


def test_fake_student_is_deterministic():
    s1, s2 = FakeStudent(space2d()), FakeStudent(space2d())
    x = np.array([[0.1, -0.5], [0.9, 2.0]])
    np.testing.assert_array_equal(s1.many(x), s2.many(x))


def test_oracle_threshold_and_reward_bounds_are_deprecated_names():
    """``threshold`` (Oracle) and ``reward_bounds`` (every teacher) keep working for one
    release, with a DeprecationWarning, as ``success_threshold`` and ``return_bounds``; a state
    written under the old names loads."""
    space = space2d()
    with pytest.warns(DeprecationWarning, match="success_threshold"):
        old = OracleTeacher(space, seed=0, threshold=50.0, memory=2)
    with pytest.warns(DeprecationWarning, match="return_bounds"):
        scaled = OracleTeacher(space, seed=0, success_threshold=50.0, reward_bounds=(0, 100), memory=2)
    assert old.success_threshold == 50.0 and scaled.return_bounds == (0.0, 100.0)
    assert "threshold" not in old.get_params() and "reward_bounds" not in scaled.get_params()
    with pytest.warns(DeprecationWarning):
        assert scaled.reward_bounds == (0.0, 100.0) and old.threshold == 50.0
    with pytest.raises(TypeError, match="not both"), pytest.warns(DeprecationWarning):
        OracleTeacher(space, return_bounds=(0, 1), reward_bounds=(0, 2))
    state = scaled.state_dict()
    state["params"] = {("reward_bounds" if k == "return_bounds" else k): v for k, v in state["params"].items()}
    fresh = OracleTeacher(space, seed=1, success_threshold=50.0, return_bounds=(0, 100), memory=2)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.sample_task(), scaled.sample_task())
