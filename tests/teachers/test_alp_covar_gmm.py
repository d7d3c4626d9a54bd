"""ALP-GMM and Covar-GMM: the shared contract plus their learning-progress behaviour."""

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

from baselines import ALPGMM, CovarGMM, RandomTeacher
from teacher_student_env import make_task_space


def alp_gmm(space, seed=None, **kw):
    kw.setdefault("fit_rate", 60)
    kw.setdefault("window", 60)
    return ALPGMM(space, seed=seed, **kw)


def covar_gmm(space, seed=None, **kw):
    kw.setdefault("fit_rate", 60)
    kw.setdefault("window", 60)
    return CovarGMM(space, seed=seed, **kw)


TEACHERS = {"alp-gmm": alp_gmm, "covar-gmm": covar_gmm}


@pytest.mark.parametrize("name", TEACHERS)
def test_contract(name):
    make = TEACHERS[name]
    check_bounds(make, 250)
    check_reproducible(make, 200)
    check_round_trip(make, 150, 130)  # restored between refits, continued across two
    check_round_trip(make, 120, 70)  # restored right after a refit
    # chunks straddling refit points, one chunk spanning three of them
    check_batched(make, 400, [1, 58, 1, 1, 59, 200, 5, 75])
    trunc = ("alp", "alp_database/tasks", "alp_database/returns") if name == "alp-gmm" else ("tasks", "returns")
    check_bad_inputs(make, 130, other=RandomTeacher, truncate=trunc + ("mixture/weights",))


class ProgressLeft:
    """Returns grow with practice from 0.5 where ``x[0] < 0.3`` and stay 0.5 elsewhere."""

    def __init__(self):
        self.count = 0

    def __call__(self, task):
        if task[0] < 0.3:
            self.count += 1
            return 0.5 + self.count / 2000.0
        return 0.5


@pytest.mark.parametrize("cls", [ALPGMM, CovarGMM])
def test_focuses_where_returns_change(cls):
    space = make_task_space([0, 0], [1, 1])
    t = cls(space, seed=0)
    stu = ProgressLeft()
    n = 0
    while n < 1500:  # batched loop at the teacher's own horizon: 6 refits
        h = t.sampling_horizon()
        tasks = t.sample_tasks(h)
        t.update_many(tasks, [stu(x) for x in tasks])
        n += h
    assert n == 1500 and t.snapshot()["fitted_at"] == 1500
    x = t.sample_tasks(4000)
    # uniform sampling would put 30% there; the non-random 80% should mostly go there
    assert np.mean(x[:, 0] < 0.3) > 0.6
    snap = t.snapshot()
    score = snap["alp"] if cls is ALPGMM else snap["covariance_score"]
    left = snap["means"][:, 0] < 0.3
    assert left.any() and (~left).any()
    assert score[left].max() > 5 * max(score[~left].max(), 1e-6)


def test_alp_gmm_bootstrap_and_refit_schedule():
    space = space2d()
    t = ALPGMM(space, seed=0)
    assert t.sampling_horizon() == 250 and t.snapshot()["bootstrap"]
    rng = np.random.default_rng(0)
    tasks = space.low + rng.random((249, 2)) * (space.high - space.low)
    t.update_many(tasks, rng.random(249))
    assert t.mixture is None and t.sampling_horizon() == 1
    t.update(t.sample_task(), 0.5)
    assert t.mixture is not None and t.sampling_horizon() == 250
    snap = t.snapshot()
    assert snap["fitted_at"] == 250 and 2 <= snap["n_components"] <= 10
    assert snap["means"].shape == (snap["n_components"], 3)
    assert snap["covariances"].shape == (snap["n_components"], 3, 3)
    assert snap["weights"].sum() == pytest.approx(1.0)
    assert snap["window_tasks"].shape == (250, 2) and snap["window_alp"].shape == (250,)
    assert snap["candidate_ks"] == list(range(2, 11))
    best = np.nanargmin(np.array(snap["candidate_aic"], dtype=float))
    assert snap["candidate_ks"][best] == snap["n_components"]
    # means reported in task units: inside (or near) the task box
    assert np.all(snap["means"][:, 1] > -1.5) and np.all(snap["means"][:, 1] < 3.5)
    hist = t.history()
    np.testing.assert_allclose(hist["tasks"][:249], tasks, rtol=0, atol=1e-12)
    assert hist["alp"][0] == 0.0 and hist["alp"].shape == (250,)
    # the ALP of a pair is |r - r of the nearest earlier task|
    d2 = ((tasks[:10, None] - tasks[None, :10]) / (space.high - space.low)) ** 2
    j = np.argmin(np.where(np.tri(10, k=-1, dtype=bool), d2.sum(-1), np.inf)[9])
    assert hist["alp"][9] == pytest.approx(abs(hist["returns"][9] - hist["returns"][j]))


def test_covar_gmm_window_and_times():
    space = space2d()
    t = CovarGMM(space, seed=0, fit_rate=100, window=150)
    rng = np.random.default_rng(1)
    tasks = space.low + rng.random((320, 2)) * (space.high - space.low)
    t.update_many(tasks, rng.random(320))
    win = t.window_data()
    np.testing.assert_allclose(win["tasks"], tasks[-150:], atol=1e-12)
    np.testing.assert_allclose(win["times"], np.arange(150) / 150)
    assert t.snapshot()["fitted_at"] == 300 and t.sampling_horizon() == 80
    assert t.snapshot()["means"].shape[1] == 4


def test_random_ratio_and_sampling_from_the_mixture():
    space = make_task_space([0, 0], [1, 1])
    t = ALPGMM(space, seed=0, random_task_ratio=0.0, fit_rate=100, window=100)
    rng = np.random.default_rng(0)
    # ALP only in a small corner: all mass of the mixture's ALP-weighted choice goes there
    tasks = rng.random((100, 2))
    corner = np.all(tasks < 0.2, axis=1)
    returns = np.where(corner, rng.random(100), 0.5)
    t.update_many(tasks, returns)
    x = t.sample_tasks(2000)
    y = np.array([t.sample_task() for _ in range(500)])
    assert np.mean(np.all(x < 0.3, axis=1)) > 0.8
    assert np.mean(np.all(y < 0.3, axis=1)) > 0.8
    assert np.all((x >= 0) & (x <= 1))


def test_gmm_bad_hyperparameters():
    space = space2d()
    for cls in (ALPGMM, CovarGMM):
        for kw, word in [
            ({"fit_rate": 0}, "fit_rate"),
            ({"window": 5}, "window"),
            ({"n_components": (3, 2)}, "n_components"),
            ({"n_components": (0, 2)}, "n_components"),
            ({"random_task_ratio": 1.2}, "random_task_ratio"),
            ({"gmm_backend": "torch"}, "gmm_backend"),
        ]:
            with pytest.raises(ValueError, match=word):
                cls(space, **kw)
        for kw, word in [  # wrong types: TypeError, as in gymnasium
            ({"n_components": "many"}, "n_components"),
            ({"fit_rate": 2.5}, "fit_rate"),
            ({"random_task_ratio": "0.2"}, "random_task_ratio"),
            ({"seed": -1.0}, "seed"),
        ]:
            with pytest.raises(TypeError, match=word):
                cls(space, **kw)


def test_sklearn_backend_runs_and_round_trips():
    check_round_trip(lambda s, seed=None: alp_gmm(s, seed=seed, gmm_backend="sklearn"), 130, 70)
