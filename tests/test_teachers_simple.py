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
    kw.setdefault("threshold", 0.5)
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
    assert t.threshold == 230 and t.memory == 50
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
        ({"threshold": float("nan")}, "threshold"),
        ({"reward_bounds": (1, 0)}, "reward_bounds"),
        ({"seed": -1}, "seed"),
    ]:
        with pytest.raises(ValueError, match=word):
            OracleTeacher(space, **kw)


def test_oracle_start_and_reward_bounds():
    space = space2d()
    t = OracleTeacher(space, seed=0, start=(0.5, 0.0), memory=2, threshold=0.5, reward_bounds=(0, 100))
    np.testing.assert_allclose(t.window()[0], [0.5, 0.0])
    t.update_many(t.sample_tasks(2), [60.0, 60.0])  # scaled to 0.6 > 0.5
    np.testing.assert_allclose(t.window()[0], [0.5 + 1 / 30, 4 / 30])
    snap = t.snapshot()
    assert snap["kind"] == "oracle" and snap["window_high"].shape == (2,)


def test_fake_student_is_deterministic():
    s1, s2 = FakeStudent(space2d()), FakeStudent(space2d())
    x = np.array([[0.1, -0.5], [0.9, 2.0]])
    np.testing.assert_array_equal(s1.many(x), s2.many(x))
