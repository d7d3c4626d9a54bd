"""GoalGAN and Setter-Solver: the shared teacher contract plus their own mechanisms.

Small networks and few GAN iterations keep these fast; the defaults (the original's sizes)
are checked separately without training.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("torch")

from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
    space2d,
)

import baselines
from baselines.goal_gan import GoalGAN
from baselines.setter_solver import SetterSolver
from teacher_student_env import make_task_space
from teacher_student_env.serialization import from_json, to_json


def goal_gan(space, seed=None, **kw):
    # the contract's fake student returns 0.2 (+-0.01) off the lower-left quarter and a rising
    # value inside it: 0.5 separates them. The wide band makes every failure a GOID, so the
    # GAN trains (and its optimiser state matters) within the contract's short runs.
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("intermediate_band", (0.0, 0.75))
    kw.setdefault("update_size", 10)
    kw.setdefault("generator_layers", (16, 16))
    kw.setdefault("discriminator_layers", (8,))
    kw.setdefault("batch_size", 8)
    kw.setdefault("gan_iterations", 5)
    return GoalGAN(space, seed=seed, **kw)


def setter_solver(space, seed=None, **kw):
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("update_frequency", 10)
    kw.setdefault("setter_hidden", 8)
    kw.setdefault("setter_blocks", 1)
    kw.setdefault("setter_layers", 1)
    kw.setdefault("judge_layers", (8,))
    return SetterSolver(space, seed=seed, **kw)


TEACHERS = {"goal-gan": goal_gan, "setter-solver": setter_solver}
TRUNCATE = {
    "goal-gan": ("contexts", "labels", "success_buffer", "queue", "pending_tasks"),
    "setter-solver": ("goals", "feasibility", "success", "cache_tasks", "pending_tasks"),
}


@pytest.mark.parametrize("name", TEACHERS)
def test_contract(name):
    make = TEACHERS[name]
    other = setter_solver if name == "goal-gan" else goal_gan
    check_bounds(make, 150)
    check_reproducible(make, 120)
    check_round_trip(make, 137, 90)
    check_batched(make, 120, [1, 9, 10, 55, 3, 42])
    # weight lists with an array fewer, or an array with a value fewer, are rejected
    t = make(space2d(), seed=2)
    state = t.state_dict()
    fresh = make(space2d(), seed=0)
    before = to_json(fresh.state_dict())
    weights = "generator" if name == "goal-gan" else "setter"
    opt = f"{weights}_optimizer"
    for mutate in (
        lambda alg: alg[weights].pop(),
        lambda alg: alg[weights].__setitem__(0, alg[weights][0].reshape(-1)[:-1]),
        lambda alg: alg[weights].__setitem__(1, np.full_like(alg[weights][1], np.nan)),
        lambda alg: alg[opt].popitem(),
    ):
        broken = copy.deepcopy(state)
        mutate(broken["algorithm"])
        with pytest.raises(ValueError):
            fresh.load_state_dict(broken)
        assert to_json(fresh.state_dict()) == before
    check_bad_inputs(make, 60, other=other, truncate=_truncatable(make, TRUNCATE[name]))


def _truncatable(make, keys):
    """The array keys that hold more than one value after the bad-input run (the contract
    truncates them by one value)."""
    from _teacher_contract import FakeStudent, run

    t = make(space2d(), seed=2)
    run(t, FakeStudent(space2d()), 60)
    alg = t.state_dict()["algorithm"]
    out = []
    for k in keys:
        if not isinstance(alg[k], list) and np.asarray(alg[k]).size > 1:
            out.append(k)
    return tuple(out)


@pytest.mark.parametrize("name", TEACHERS)
def test_needs_success_threshold_and_registry(name):
    space = space2d()
    cls = baselines.teacher_class(name)
    with pytest.raises(ValueError, match="success_threshold"):
        baselines.make(name, space)
    t = baselines.make(name, space, seed=0, success_threshold=230.0, return_bounds=(-150, 350))
    assert isinstance(t, cls) and t.name == name
    assert t.success_threshold == 230.0
    with pytest.raises(TypeError, match="success_threshold"):
        baselines.make(name, space, success_threshold="high")


def test_defaults_follow_teachmyagent():
    space = make_task_space([0, 0], [1, 1])
    g = GoalGAN(space, success_threshold=0.5)
    assert (g.noise_level, g.success_distance_threshold, g.update_size, g.n_rollouts) == (0.01, 0.01, 100, 2)
    assert g.intermediate_band == (0.25, 0.75) and g.replay_ratio == 0.2
    assert g.generator_layers == (256, 256) and g.discriminator_layers == (128, 128)
    assert (g.batch_size, g.learning_rate, g.gan_iterations) == (64, 1e-3, 250)
    assert [tuple(p.shape) for p in g._gen] == [(2, 256), (256,), (256, 256), (256,), (256, 2), (2,)]
    s = SetterSolver(space, success_threshold=0.5)
    assert (s.update_frequency, s.goal_noise, s.setter_hidden, s.setter_blocks, s.setter_layers) == (
        100, 0.05, 128, 3, 3)
    assert s.judge_layers == (64, 64) and s.learning_rate == 3e-4
    assert len(s._setter.layers) == 9  # 3 blocks of 3 couplings
    assert s.sampling_horizon() == 100


def test_success_threshold_is_on_the_raw_return():
    """With return_bounds, the threshold still applies to the raw return."""
    space = make_task_space([0, 0], [1, 1])
    t = setter_solver(space, seed=0, success_threshold=230.0, return_bounds=(-150, 350))
    tasks = t.sample_tasks(4)
    t.update_many(tasks, np.array([231.0, 229.0, 230.0, 300.0]))
    np.testing.assert_array_equal(t._success, [1.0, 0.0, 0.0, 1.0])


# ------------------------------------------------------------------ GoalGAN mechanism
def _band_map(tasks):
    """Synthetic success probability rising along the first dimension: the intermediate
    band [0.25, 0.75] is the middle half, x0 in [0.25, 0.75]."""
    return np.clip(tasks[..., 0], 0.0, 1.0)


def test_goal_gan_concentrates_on_intermediate_tasks():
    space = make_task_space([0, 0], [1, 1])
    rng = np.random.default_rng(0)
    t = GoalGAN(space, seed=0, success_threshold=0.5, generator_layers=(32, 32),
                discriminator_layers=(32, 32), gan_iterations=100, update_size=50)
    for _ in range(1500):
        task = t.sample_task()
        t.update(task, float(rng.random() < _band_map(task)))
    assert t.snapshot()["n_trainings"] >= 5
    x = t._generate(rng.standard_normal((2000, t._nz)))  # the GAN's own proposals
    x = np.clip(x, space.low, space.high)
    in_band = np.mean((x[:, 0] >= 0.25) & (x[:, 0] <= 0.75))
    assert in_band > 0.8  # uniform proposals: 0.5
    # the proposals (replays and noise included) favour the band too
    tasks = t.sample_tasks(1000)
    assert np.mean((tasks[:, 0] >= 0.25) & (tasks[:, 0] <= 0.75)) > 0.65


def test_goal_gan_rollouts_labels_and_replay():
    space = make_task_space([0, 0], [1, 1])
    t = goal_gan(space, seed=1, update_size=3, replay_ratio=0.0, intermediate_band=(0.25, 0.75))
    a = t.sample_task()
    b = t.sample_task()
    np.testing.assert_array_equal(a, b)  # each generated task is played n_rollouts = 2 times
    assert t.sampling_horizon() == 2
    t.update(a, 1.0)
    assert t.sampling_horizon() == 1  # one more return completes the rate of `a`
    t.update(b, 0.0)  # success rate 1/2: a GOID
    assert t._labels == [True] and t._buffer.shape[0] == 0
    c, c2 = t.sample_tasks(2)
    np.testing.assert_array_equal(c, c2)
    t.update_many(np.array([c, c2]), np.array([1.0, 1.0]))  # rate 1: mastered, replayable
    assert t._labels == [True, False] and t._buffer.shape[0] == 1
    t.update(np.array([0.3, 0.3]), 1.0)  # not generated by the GAN: labels nothing
    assert len(t._labels) == 2
    e = t.sample_tasks(2)
    t.update_many(e, np.array([0.0, 0.0]))  # third label: training
    assert t.snapshot()["n_trainings"] == 1 and t._labels == []
    t.replay_ratio = 1.0  # replays: the mastered task plus noise of 1 % of the range
    r = t.sample_tasks(50)
    assert np.all(np.abs(r - c) < 0.06)


def test_goal_gan_no_training_without_goid():
    t = goal_gan(make_task_space([0, 0], [1, 1]), seed=0, update_size=5, intermediate_band=(0.25, 0.75))
    before = [p.detach().clone() for p in t._gen]
    for _ in range(20):
        task = t.sample_task()
        t.update(task, 0.0)  # never a success: no GOID
    assert t.snapshot()["n_trainings"] == 0
    assert all(np.array_equal(p.detach(), q) for p, q in zip(t._gen, before))


# ------------------------------------------------------------------ Setter-Solver mechanism
def _auc(scores, labels):
    pos, neg = scores[labels], scores[~labels]
    return float(np.mean(pos[:, None] > neg[None, :]) + 0.5 * np.mean(pos[:, None] == neg[None, :]))


def test_setter_solver_judge_tracks_success_map():
    space = make_task_space([0, 10], [1, 20])
    rng = np.random.default_rng(0)

    def p_success(tasks):  # easy at low x0, hard at high x0 (x1 irrelevant)
        return np.clip(1.2 - 1.4 * (tasks[..., 0] - space.low[0]) / 1.0, 0.0, 1.0)

    t = SetterSolver(space, seed=0, success_threshold=0.5, update_frequency=20, learning_rate=1e-2,
                     setter_hidden=16, setter_blocks=2, setter_layers=1)
    for _ in range(60):
        tasks = t.sample_tasks(t.sampling_horizon())
        t.update_many(tasks, (rng.random(len(tasks)) < p_success(tasks)).astype(float))
    probe = space.low + rng.random((1000, 2)) * (space.high - space.low)
    pred = t.judge(probe)
    assert pred.shape == (1000,) and np.all((pred > 0) & (pred < 1))
    truth = p_success(probe)
    assert np.corrcoef(pred, truth)[0, 1] > 0.7
    outcome = rng.random(1000) < truth
    assert _auc(pred, outcome) > 0.7  # chance: 0.5
    assert isinstance(t.judge(probe[0]), float)


def test_setter_solver_blocks_serve_sequential_and_batched_alike():
    space = space2d()
    a, b = setter_solver(space, seed=4), setter_solver(space, seed=4)
    seq = np.array([a.sample_task() for _ in range(7)])
    np.testing.assert_array_equal(seq, b.sample_tasks(7))
    assert a.sampling_horizon() == 10
    a.update_many(seq, np.ones(7))
    assert a.sampling_horizon() == 3
    # a restored teacher serves the rest of the block
    c = setter_solver(space, seed=0)
    c.load_state_dict(from_json(to_json(a.state_dict())))
    np.testing.assert_array_equal(a.sample_tasks(3), c.sample_tasks(3))


def test_setter_solver_losses_are_the_originals():
    """One training step: the four losses are finite and the feasibility loss uses logit(f)."""
    space = make_task_space([0, 0], [1, 1])
    t = setter_solver(space, seed=0, update_frequency=20)
    tasks = t.sample_tasks(20)
    t.update_many(tasks, np.r_[np.ones(10), np.zeros(10)])
    judge_loss, validity, feasibility, coverage = t.snapshot()["last_losses"]
    assert all(np.isfinite([judge_loss, validity, feasibility, coverage]))
    assert feasibility >= 0 and judge_loss > 0
    # all failures: no validity term (the original's mean over no goals), training still runs
    t.update_many(t.sample_tasks(20), np.zeros(20))
    assert t.snapshot()["n_trainings"] == 2 and t.snapshot()["last_losses"][1] == 0.0


def test_goal_gan_pretrains_on_the_initial_distribution():
    dists = pytest.importorskip("teacher_student_env.distributions")
    space = make_task_space([0, 0], [1, 1])
    easy = dists.GaussianMixture.gaussian(space, [0.1, 0.1], np.diag([0.05, 0.05]) ** 2)
    kw = {"generator_layers": (32, 32), "discriminator_layers": (32,), "pretrain_iterations": 300}
    t = GoalGAN(space, seed=0, success_threshold=0.5, initial_distribution=easy, **kw)
    assert t.initial_distribution == easy.to_dict()  # stored as plain data
    x = np.clip(t._generate(np.random.default_rng(1).standard_normal((1000, t._nz))), 0, 1)
    assert np.mean(np.all(x < 0.3, axis=1)) > 0.8  # untrained: about 0.1
    u = GoalGAN(space, seed=0, success_threshold=0.5, **kw)
    y = np.clip(u._generate(np.random.default_rng(1).standard_normal((1000, u._nz))), 0, 1)
    assert np.mean(np.all(y < 0.3, axis=1)) < 0.5
    # the dict form works too, and the state round-trips
    v = GoalGAN(space, seed=0, success_threshold=0.5, initial_distribution=easy.to_dict(), **kw)
    assert to_json(v.state_dict()) == to_json(t.state_dict())


def test_pending_tasks_are_the_shared_helper_and_old_states_load():
    """Issue 31: GoalGAN and Setter-Solver keep their tasks in flight in PendingTasks, as PLR
    and SFL do (one entry per proposal, in order; a task proposed twice is two entries). A
    state written before, which grouped equal tasks (several result lists, or several
    feasibilities, under one row), loads as one entry per proposal."""
    from baselines._pending import PendingTasks

    space = space2d()
    g, s = goal_gan(space, seed=0), setter_solver(space, seed=0)
    assert isinstance(g._pending, PendingTasks) and isinstance(s._pending, PendingTasks)
    task = g.sample_task()
    state = copy.deepcopy(g.state_dict())
    state["algorithm"]["pending_tasks"] = np.asarray([task])
    state["algorithm"]["pending_results"] = [[[1.0], []]]  # the old grouped form: two proposals
    h = goal_gan(space, seed=1)
    h.load_state_dict(state)
    assert len(h._pending) == 2 and h._pending.items[0][1] == [1.0] and h._pending.items[1][1] == []
    out = h.state_dict()["algorithm"]
    assert out["pending_results"] == [[[1.0]], [[]]] and out["pending_tasks"].shape == (2, 2)
    t2 = s.sample_task()
    st = copy.deepcopy(s.state_dict())
    st["algorithm"]["pending_tasks"] = np.asarray([t2])
    st["algorithm"]["pending_feasibility"] = [[0.5, 0.25]]
    u = setter_solver(space, seed=1)
    u.load_state_dict(st)
    assert [f for _, f in u._pending.items] == [[0.5], [0.25]]
    u.update(t2, 1.0)  # the first proposal comes back first
    assert [f for _, f in u._pending.items] == [[0.25]]
