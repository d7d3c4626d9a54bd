"""Cell-LP, the reference learning-progress bandit: the shared contract and its mechanism."""

from __future__ import annotations

import numpy as np
import pytest
from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
)

import baselines
from baselines import CellLP, RandomTeacher
from teacher_student_env import make_task_space
from teacher_student_env.serialization import from_json, to_json
from teacher_student_env.toy import ToyStudent


def cell_lp(space, seed=None, **kw):
    return CellLP(space, seed=seed, **kw)


def test_contract():
    check_bounds(cell_lp, 300)
    check_reproducible(cell_lp, 200)
    check_round_trip(cell_lp, 137, 120)
    check_batched(cell_lp, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(cell_lp, 55, other=RandomTeacher, truncate=("returns", "cells", "n_returns"))


def test_registered_and_validated():
    space = make_task_space([0, 0], [1, 1])
    t = baselines.make("cell-lp", space, seed=0)
    assert isinstance(t, CellLP)
    assert (t.n_cells, t.window, t.random_task_ratio) == (5, 20, 0.2)
    for kw, err in (({"n_cells": 0}, ValueError), ({"n_cells": 2.0}, TypeError),
                    ({"window": 1}, ValueError), ({"random_task_ratio": 1.5}, ValueError),
                    ({"random_task_ratio": "0.2"}, TypeError)):
        with pytest.raises(err):
            CellLP(space, **kw)


def _progress_student(cell, n_cells=5):
    """Returns grow with practice in one cell (then plateau at 1), constant 0.3 elsewhere."""
    count = [0]

    def play(task):
        c = tuple(np.minimum((task * n_cells).astype(int), n_cells - 1).tolist())
        if c == cell:
            count[0] += 1
            return min(1.0, count[0] / 300.0)
        return 0.3

    return play


def test_mechanism_greedy_on_the_cell_with_progress():
    """The teacher puts its greedy share (80%) on the one cell whose returns change, and the
    LP it reports is |mean(newer half) - mean(older half)| of that cell's last returns."""
    space = make_task_space([0, 0], [1, 1])
    t = CellLP(space, seed=0)
    play = _progress_student((3, 1))
    tasks = []
    for _ in range(600):
        x = t.sample_task()
        t.update(x, play(x))
        tasks.append(x)
    last = np.asarray(tasks[100:250])
    in_cell = np.all(np.floor(last * 5) == [3, 1], axis=1).mean()
    assert in_cell > 0.7  # 0.8 greedy + 0.2 * 1/25 uniform, minus the first visits
    snap = from_json(to_json(t.snapshot()))
    assert len(snap["cells"]) == t.n_visited <= 25
    # once the cell's returns plateau (count >= 300) its LP falls to 0 and sampling spreads
    late = np.asarray(tasks[-150:])
    assert np.all(np.floor(late * 5) == [3, 1], axis=1).mean() < 0.5
    # the reported LP of a cell is that of its last `window` returns
    t2 = CellLP(space, seed=1, window=4, random_task_ratio=1.0)
    for r in (0.1, 0.2, 0.4, 0.8, 1.6):
        t2.update(np.array([0.05, 0.05]), r)
    assert t2.snapshot()["lp"][0] == pytest.approx((0.8 + 1.6) / 2 - (0.2 + 0.4) / 2)


def test_state_is_sparse_over_visited_cells():
    """With 10 dimensions and 5 cells each (about 1e7 cells) the state holds only the cells
    that received tasks."""
    space = make_task_space(np.zeros(10), np.ones(10))
    t = CellLP(space, seed=0)
    rng = np.random.default_rng(0)
    tasks = rng.random((300, 10))
    t.update_many(tasks, rng.random(300))
    cells = np.unique(np.floor(tasks * 5).astype(int), axis=0)
    assert t.n_visited == cells.shape[0] <= 300
    state = t.state_dict()["algorithm"]
    assert np.asarray(state["cells"]).shape == (t.n_visited, 10)
    assert np.asarray(state["returns"]).shape == (300,)


def test_beats_random_on_the_reference_toy():
    """On the paper's toy (2-D, 10 cubes) Cell-LP masters far more cubes than Random in 6,000
    episodes: its cells (5 per dimension) need not line up with the cubes."""
    out = {}
    for name in ("cell-lp", "random"):
        toy = ToyStudent(2, 10, seed=0)
        t = baselines.make(name, toy.task_space, seed=0)
        for _ in range(6000):
            x = t.sample_task()
            t.update(x, toy.run_episode(x))
        out[name] = toy.percent_mastered()
    assert out["cell-lp"] >= 20 and out["random"] <= 5, out
