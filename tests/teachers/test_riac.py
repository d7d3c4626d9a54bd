"""RIAC: the shared contract, splitting rules and sampling."""

from __future__ import annotations

import numpy as np
import pytest
from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
    space2d,
)

from baselines import ALPGMM, RIAC
from teacher_student_env import make_task_space


def riac(space, seed=None, **kw):
    kw.setdefault("max_region_size", 40)
    kw.setdefault("min_region_size", 5)
    return RIAC(space, seed=seed, **kw)


def test_contract():
    check_bounds(riac, 400)
    check_reproducible(riac, 300)
    check_round_trip(riac, 333, 200)
    check_batched(riac, 500, [1, 39, 100, 7, 253, 100])
    check_bad_inputs(riac, 300, other=ALPGMM, truncate=("lows", "sizes", "tasks", "returns", "parent"))


class ProgressLeft:
    """Returns grow with practice where ``x[dim] < 0.5`` and are constant elsewhere."""

    def __init__(self, dim: int):
        self.dim, self.count = dim, 0

    def __call__(self, task):
        if task[self.dim] < 0.5:
            self.count += 1
            return self.count / 100.0
        return 0.3


@pytest.mark.parametrize("dim", [0, 1])
def test_splits_along_the_dimension_where_alp_differs(dim):
    space = make_task_space([0, 0], [1, 1])
    first_dims = []
    for seed in range(5):
        t = RIAC(space, seed=seed)
        stu = ProgressLeft(dim)
        while t.snapshot()["n_splits"] == 0:
            task = t.sample_task()
            t.update(task, stu(task))
        assert t.n_updates == 200  # the first split attempt, at max_region_size pairs
        split = t.split_history()[0]
        first_dims.append(int(split[2]))
        assert abs(split[3] - 0.5) < 0.2
        regs = t.regions()
        lo_child, hi_child = regs[1], regs[2]
        assert lo_child["alp"] > 10 * max(hi_child["alp"], 1e-3)
        # children satisfy the size rules and partition the parent's pairs
        assert lo_child["n_points"] + hi_child["n_points"] == 200
        assert min(lo_child["n_points"], hi_child["n_points"]) >= 20
    assert first_dims == [dim] * 5


def test_children_respect_min_width_and_flush_when_no_split_is_valid():
    space = make_task_space([0, 0], [1, 1])
    # min_region_fraction 0.5: the only valid split is exactly at the middle -> never drawn
    t = RIAC(space, seed=0, min_region_fraction=0.5)
    t.update_many(np.random.default_rng(0).random((450, 2)), np.zeros(450))
    snap = t.snapshot()
    # a flush (200 -> 150 pairs) at 200 updates and then every 50: 200, 250, ..., 450
    assert snap["n_splits"] == 0 and snap["n_flushes"] == 6
    assert snap["n_points"][0] == 150
    np.testing.assert_array_equal(t.region_points(0)["tasks"], np.random.default_rng(0).random((450, 2))[300:])
    # with the default rules, every region is at least 1/6 of the range wide
    t = RIAC(space, seed=1)
    rng = np.random.default_rng(1)
    tasks = rng.random((4000, 2))
    t.update_many(tasks, tasks[:, 0] * np.arange(4000) / 4000)
    snap = t.snapshot()
    assert snap["n_splits"] >= 3
    assert np.all(snap["highs"] - snap["lows"] >= 1 / 6 - 1e-12)


def test_sampling_follows_region_alp():
    space = make_task_space([0, 0], [1, 1])
    t = RIAC(space, seed=3)
    stu = ProgressLeft(0)
    for _ in range(1500):
        task = t.sample_task()
        t.update(task, stu(task))
    x = t.sample_tasks(4000)
    # progress only on the left half: far more than the uniform half goes there
    assert np.mean(x[:, 0] < 0.5) > 0.75
    snap = t.snapshot()
    assert snap["probabilities"].sum() == pytest.approx(1.0)
    left = snap["highs"][:, 0] <= 0.5 + 1e-12
    assert snap["probabilities"][left].sum() > snap["probabilities"][~left].sum()


def test_mutation_stays_in_region_and_near_worst_task():
    space = make_task_space([0, 0], [1, 1])
    t = RIAC(space, seed=0, random_task_ratio=0.0, mutation_ratio=1.0, mutation_scale=0.01)
    tasks = np.array([[0.2, 0.2]] + [[0.8, 0.8]] * 9)
    t.update_many(tasks, np.r_[0.0, np.ones(9)])  # worst task is (0.2, 0.2); root only
    x = t.sample_tasks(500)
    assert np.all(np.abs(x - 0.2) < 0.06)
    y = np.array([t.sample_task() for _ in range(200)])
    assert np.all(np.abs(y - 0.2) < 0.06)


def test_bad_hyperparameters():
    space = space2d()
    for kw, word in [
        ({"max_region_size": 1}, "max_region_size"),
        ({"min_region_size": 101}, "min_region_size"),
        ({"n_split_attempts": 0}, "n_split_attempts"),
        ({"min_region_fraction": 0.6}, "min_region_fraction"),
        ({"flush_fraction": 1.0}, "flush_fraction"),
        ({"random_task_ratio": 0.95}, "mutation_ratio"),
        ({"mutation_scale": -1}, "mutation_scale"),
    ]:
        with pytest.raises(ValueError, match=word):
            RIAC(space, **kw)
    for kw, word in [  # wrong types: TypeError, as in gymnasium
        ({"sample_leaves_only": "yes"}, "sample_leaves_only"),
        ({"n_split_attempts": 2.5}, "n_split_attempts"),
        ({"seed": 1.5}, "seed"),
    ]:
        with pytest.raises(TypeError, match=word):
            RIAC(space, **kw)


def test_leaves_only_sampling():
    space = make_task_space([0, 0], [1, 1])
    t = RIAC(space, seed=2, sample_leaves_only=True)
    stu = ProgressLeft(0)
    for _ in range(600):
        task = t.sample_task()
        t.update(task, stu(task))
    snap = t.snapshot()
    assert snap["n_splits"] >= 1
    assert np.all(snap["probabilities"][~snap["leaf"]] == 0)


@pytest.mark.parametrize("trial", range(6))
def test_vectorised_update_many_equals_sequential_updates(trial):
    """Random region sizes, minimum widths, dimensions and batch sizes (grids for ties):
    the same regions, pairs, splits, flushes, generator and next tasks."""
    from teacher_student_env.serialization import to_json

    rng = np.random.default_rng(trial)
    d = int(rng.integers(1, 4))
    space = make_task_space([0] * d, [1] * d)
    cap = int(rng.integers(4, 60))
    kw = {
        "max_region_size": cap,
        "min_region_size": int(rng.integers(1, cap // 2 + 1)),
        "min_region_fraction": float(rng.choice([0.0, 0.05, 1 / 6, 0.3])),
    }
    n = 1000
    x = rng.random((n, d))
    if trial % 2 == 0:
        x = np.round(x * 4) / 4
    r = np.where(x[:, 0] < 0.5, np.arange(n) / n, 0.3) + 0.01 * rng.random(n)
    a, b = RIAC(space, seed=trial, **kw), RIAC(space, seed=trial, **kw)
    for task, ret in zip(x, r):
        a.update(task, ret)
    i = 0
    while i < n:
        m = int(rng.integers(1, 400))
        b.update_many(x[i : i + m], r[i : i + m])
        i += m
    assert a.snapshot()["n_splits"] + a.snapshot()["n_flushes"] > 5
    assert to_json(a.state_dict()) == to_json(b.state_dict())
    np.testing.assert_array_equal(a.snapshot()["probabilities"], b.snapshot()["probabilities"])
    np.testing.assert_array_equal(a.sample_tasks(50), b.sample_tasks(50))
