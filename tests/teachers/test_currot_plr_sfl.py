"""CURROT, Robust PLR / ACCEL and SFL: the shared teacher contract, their knowledge arguments
and their mechanisms on constructed cases."""

from __future__ import annotations

import warnings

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

import baselines
from baselines import CURROT, SFL, RandomTeacher, RobustPLR
from teacher_student_env import make_task_space
from teacher_student_env.distributions import GaussianMixture
from teacher_student_env.serialization import from_json, to_json
from teacher_student_env.toy import ToyStudent


def currot(space, seed=None, **kw):
    kw.setdefault("initial_distribution", GaussianMixture.gaussian(space, [0.2, 0.0], std=[0.1, 0.4]))
    kw.setdefault("target_distribution", GaussianMixture.gaussian(space, [0.8, 2.0], std=[0.1, 0.4]))
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("n_samples", 30)
    kw.setdefault("update_interval", 10)
    kw.setdefault("wait_until_threshold", False)
    return CURROT(space, seed=seed, **kw)


def plr(space, seed=None, **kw):
    kw.setdefault("buffer_size", 40)
    kw.setdefault("score", "learning_progress")  # the fake student has no critic
    return RobustPLR(space, seed=seed, **kw)


def make_accel(space, seed=None, **kw):
    return baselines.make("accel", space, seed=seed, **kw)


def accel(space, seed=None, **kw):
    kw.setdefault("buffer_size", 40)
    kw.setdefault("score", "learning_progress")
    return make_accel(space, seed=seed, **kw)


def vanilla_plr(space, seed=None, **kw):
    kw.setdefault("buffer_size", 40)
    kw.setdefault("score", "learning_progress")
    return baselines.make("plr", space, seed=seed, **kw)


def sfl(space, seed=None, **kw):
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("n_candidates", 10)
    kw.setdefault("n_rollouts", 2)
    kw.setdefault("n_to_save", 4)
    kw.setdefault("update_interval", 15)
    return SFL(space, seed=seed, **kw)


TEACHERS = {
    "currot": (currot, ("particles", "buffer_y")),
    "robust-plr": (plr, ("scores", "tasks")),
    "accel": (accel, ("scores", "staleness")),
    "plr": (vanilla_plr, ("scores", "tasks")),
    "sfl": (sfl, ("buffer", "learnability")),
}


@pytest.mark.parametrize("name", TEACHERS)
def test_contract(name):
    make, truncate = TEACHERS[name]
    check_bounds(make, 300)
    check_reproducible(make, 200)
    check_round_trip(make, 137, 120)
    check_batched(make, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(make, 55, other=RandomTeacher, truncate=truncate)


def test_registered_and_knowledge_is_required():
    space = space2d()
    assert {"currot", "robust-plr", "accel", "sfl"} <= set(baselines.names())
    accel_t = baselines.make("accel", space)
    assert type(accel_t) is RobustPLR and accel_t.name == "accel" and accel_t.mutation
    assert not baselines.make("robust-plr", space).mutation
    g = GaussianMixture.gaussian(space, [0.5, 1.0], std=[0.1, 0.1])
    for kw, word in [({}, "initial_distribution"),
                     ({"initial_distribution": g}, "target_distribution"),
                     ({"initial_distribution": g, "target_distribution": g}, "success_threshold")]:
        with pytest.raises(ValueError, match=word):
            baselines.make("currot", space, **kw)
    with pytest.raises(ValueError, match="success_threshold"):
        baselines.make("sfl", space)
    for make, kw, word in [(plr, {"replay_prob": 1.5}, "replay_prob"),
                           (plr, {"temperature": 0.0}, "temperature"),
                           (plr, {"score": "regret"}, "score"), (plr, {"buffer_size": 0}, "buffer_size"),
                           (accel, {"mutation_std": -1.0}, "mutation_std"),
                           (sfl, {"n_to_save": 11}, "n_to_save"), (sfl, {"buffer_ratio": 2.0}, "buffer_ratio"),
                           (currot, {"update_interval": 30}, "update_interval"),
                           (currot, {"epsilon": 0.0}, "epsilon")]:
        with pytest.raises(ValueError, match=word):
            make(space, **kw)


# ------------------------------------------------------------------------------------ CURROT
def _corridor(task: np.ndarray) -> float:
    """Success (1) in an L-shaped corridor of the unit square, the bottom strip y < 0.3 and the
    right strip x > 0.7; failure (0) in the rest."""
    return 1.0 if task[1] < 0.3 or task[0] > 0.7 else 0.0


def test_currot_moves_to_the_target_only_through_the_successful_corridor():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = CURROT(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.1, 0.1], std=[0.03, 0.03]),
               target_distribution=GaussianMixture.gaussian(space, [0.9, 0.9], std=[0.03, 0.03]),
               success_threshold=0.5, epsilon=0.05**2)  # steps of at most 0.05
    corner, estimated_ok, means = [], [], []
    for _ in range(150):  # updates of 20 episodes
        for _ in range(t.update_interval):
            task = t.sample_task()
            t.update(task, _corridor(task))
        p = t.particles()
        means.append(p.mean(axis=0))
        corner.append(np.mean((p[:, 0] < 0.6) & (p[:, 1] > 0.4)))  # deep in the failing region
        # the model the particles were moved with (the buffers change only at updates)
        estimated_ok.append(np.mean(t.estimated_performance(p) >= 0.5))
    means = np.array(means)
    assert np.linalg.norm(means[-1] - [0.9, 0.9]) < 0.05  # it got to the target ...
    assert max(corner) == 0.0  # ... never cutting the corner through the failing region
    # ... but along the bottom of the corridor: halfway across, it was still at the bottom
    half = np.flatnonzero(means[:, 0] > 0.5)[0]
    assert means[half, 1] < 0.35
    # the particles sit where the estimate is at least delta (when no candidate of a particle
    # reaches it, the best estimated one: the fallback of the reference)
    assert np.median(estimated_ok) >= 0.95 and np.mean(estimated_ok) >= 0.9
    assert t.snapshot()["threshold_reached"]


def test_currot_waits_until_the_threshold_is_reached():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = CURROT(space, seed=1, initial_distribution=GaussianMixture.gaussian(space, [0.1, 0.1], std=[0.03, 0.03]),
               target_distribution=GaussianMixture.gaussian(space, [0.9, 0.9], std=[0.03, 0.03]),
               success_threshold=0.5)
    before = t.particles()
    for _ in range(100):
        task = t.sample_task()
        t.update(task, 0.0)  # never a success
    np.testing.assert_array_equal(t.particles(), before)
    assert not t.snapshot()["threshold_reached"]


# ------------------------------------------------------------------------------------ PLR
def _scores_by_x(task: np.ndarray) -> float:
    return float(task[0])  # a "return" that grows with x


def test_plr_replays_the_highest_scoring_tasks_at_the_documented_rate():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    value = lambda tasks: np.zeros(len(tasks))  # positive value loss = the return
    t = RobustPLR(space, seed=0, buffer_size=100, staleness_coef=0.0)
    t.set_value_fn(value, unit="undiscounted")
    flags, replayed_best = [], []
    for _ in range(3000):
        tasks, scores = t.buffer()
        task = t.sample_task()
        flags.append(t.last_task_eval_only)
        if not t.last_task_eval_only:
            replayed_best.append(np.array_equal(task, tasks[np.argmax(scores)]))
        t.update(task, _scores_by_x(task))
    assert t.score_source == "value_fn"
    flags = np.array(flags)
    # no replay before the buffer is rho = 50% full; then min(fill, replay_prob) = 0.5
    assert flags[:50].all()
    rate = 1.0 - flags[1000:].mean()
    assert abs(rate - 0.5) < 0.04
    # rank prioritisation with temperature 0.1: rank 1 gets 1 / sum(k^-10) = 99.9% of replays
    assert np.mean(replayed_best) > 0.98
    tasks, scores = t.buffer()
    assert scores.max() > 0.98  # the buffer kept the highest-scoring new tasks
    assert np.min(scores) > 0.5
    w = t.replay_weights()
    assert w[np.argmax(scores)] == pytest.approx(1.0 / np.sum(np.arange(1, 101) ** -10.0))


def test_plr_staleness_brings_old_tasks_back():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = RobustPLR(space, seed=0, buffer_size=20, rho=1.0, replay_prob=1.0)  # default staleness 0.5
    t.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="undiscounted")
    for _ in range(20):  # fill the buffer with scored new tasks
        task = t.sample_task()
        t.update(task, _scores_by_x(task))
    tasks, scores = t.buffer()
    worst = tasks[np.argmin(scores)]
    seen_at = []
    for i in range(400):
        task = t.sample_task()
        assert not t.last_task_eval_only
        if np.array_equal(task, worst):
            seen_at.append(i)
        t.update(task, float(worst[0]) if np.array_equal(task, worst) else _scores_by_x(task))
    # the lowest-scoring task has rank-weight ~0, yet it comes back again and again
    assert len(seen_at) >= 5
    without = RobustPLR(space, seed=0, buffer_size=20, rho=1.0, replay_prob=1.0, staleness_coef=0.0)
    without.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="undiscounted")
    for _ in range(20):
        task = without.sample_task()
        without.update(task, _scores_by_x(task))
    n = 0
    for _ in range(400):
        task = without.sample_task()
        n += int(np.array_equal(task, without.buffer()[0][np.argmin(without.buffer()[1])]))
        without.update(task, _scores_by_x(task))
    assert n == 0


def test_plr_without_values_refuses_a_value_score_and_names_the_return_score():
    """Defect 5 of issue 26: without a critic the old code fell back to |R - R_prev| under the
    name "positive_value_loss" (a warning only); now that score is its own option, and a
    value score without values fails loudly."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = RobustPLR(space, seed=0, buffer_size=10)
    task = t.sample_task()
    with pytest.raises(ValueError, match="learning_progress"):
        t.update(task, 0.3)
    lp = RobustPLR(space, seed=0, buffer_size=10, score="learning_progress")
    assert lp.get_params()["score"] == "learning_progress"
    returns = [0.3, 0.5, 0.2]
    for r in returns:
        task = lp.sample_task()
        lp.update(task, r)
    assert lp.score_source == "returns"
    # a new task is scored against the nearest buffer entry's return: |0.5 - 0.3|, |0.2 - ...|
    _, scores = lp.buffer()
    assert scores[0] == 0.0 and scores[1] == pytest.approx(0.2)
    for name in ("robust-plr", "accel", "plr"):  # the toy (no critic) declares it for the family
        declared = ToyStudent.teacher_defaults(space)
        assert declared[name]["score"] == "learning_progress"


def test_plr_scores_the_mean_clipped_gae_of_the_students_episode():
    """Defect 2 of issue 26: dcd's positive value loss is the mean over the episode's steps of
    max(0, GAE), in the student's own (discounted) units; the old score was max(0, R - V(s_0))
    with R undiscounted."""
    from teacher_student_env.student import EpisodeValues

    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = RobustPLR(space, seed=0, buffer_size=10, gae_lambda=0.9)
    rewards = np.array([1.0, 0.0, 2.0])
    values = np.array([0.5, 1.5, 1.0])
    episode = {}
    t.set_episode_values_fn(lambda: EpisodeValues(episode["task"], rewards, values, 0.0, 0.9),
                            unit="discounted(gamma=0.9)")
    task = t.sample_task()
    episode["task"] = task
    t.update(task, 3.0)  # the undiscounted return is not what is scored
    # deltas: 1 + 0.9*1.5 - 0.5 = 1.85, 0 + 0.9*1 - 1.5 = -0.6, 2 - 1 = 1 (terminated)
    a2 = 1.0
    a1 = -0.6 + 0.81 * a2
    a0 = 1.85 + 0.81 * a1
    want = np.mean(np.maximum([a0, a1, a2], 0.0))
    assert t.score_source == "episode_values"
    assert t.buffer()[1][0] == pytest.approx(want)
    # an episode of another task is refused, not silently scored
    task = t.sample_task()
    with pytest.raises(ValueError, match="last episode was played on"):
        t.update(task, 1.0)
    # R - V(s_0) with R undiscounted and V discounted: refused, naming both units
    u = RobustPLR(space, seed=0, buffer_size=10)
    with pytest.raises(ValueError, match=r"undiscounted.*discounted\(gamma=0.99\)"):
        u.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="discounted(gamma=0.99)")


def test_plr_new_tasks_are_uniform_under_the_toys_declared_knowledge():
    """Defect 4 of issue 26: the run builder gave Robust PLR (and ACCEL) the toy's
    origin-corner initial_distribution for new tasks; dcd draws them uniformly."""
    from teacher_student_env.run.builder import teacher_params_for

    toy = ToyStudent(2, 10, seed=0)
    declared = ToyStudent.teacher_defaults(toy.task_space)
    for name in ("robust-plr", "accel", "plr"):
        params = teacher_params_for(name, baselines.teacher_class(name), declared, {})
        t = baselines.make(name, toy.task_space, seed=0, **params)
        new = []
        for _ in range(300):
            task = t.sample_task()
            if t.n_updates < 100:
                new.append(task)
            t.update(task, toy.run_episode(task))
        new = np.array(new)
        assert t.new_level_distribution is None
        assert abs(new.mean() - 0.5) < 0.06
        assert np.all(new.min(axis=0) < 0.05) and np.all(new.max(axis=0) > 0.95)


def test_accel_new_tasks_come_from_stump_tracks_easy_levels():
    """Defect 4: ACCEL's new levels on Stump Tracks are dcd's easy ones (stump heights in
    [0, 0.4]), Hexagon Tracks (no dcd counterpart) uniform."""
    from teacher_student_env.envs.walkers.hexagon_tracks import HexagonTracksEnv
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv
    from teacher_student_env.run.builder import teacher_params_for

    space = make_task_space([0.0, 0.0], [3.0, 6.0])
    declared = StumpTracksEnv.teacher_defaults(space)
    params = teacher_params_for("accel", RobustPLR, declared, {"score": "learning_progress"})
    t = make_accel(space, seed=0, **params)
    new = np.array([t.sample_task() for _ in range(1)] + [t._new_task() for _ in range(500)])
    assert new[:, 0].max() <= 0.4 and new[:, 1].max() > 5.0 and new[:, 1].min() < 1.0
    plr_params = teacher_params_for("robust-plr", RobustPLR, declared, {})
    assert "new_level_distribution" not in plr_params and "initial_distribution" not in plr_params
    hexa = make_task_space(np.zeros(12), np.ones(12))
    assert "accel" not in HexagonTracksEnv.teacher_defaults(hexa)


def test_accel_dcd_edits_are_signed_fixed_steps():
    """Defect 6 of issue 26: dcd edits by a direction in {-1, 0, +1} times a fixed step per
    dimension (4% of its range), not by Gaussian steps."""
    space = make_task_space([0.0, 0.0], [1.0, 10.0])
    t = make_accel(space, seed=0, buffer_size=30, score="learning_progress", edit_batch_size=1,
              n_edit_levels=1, num_edits=3)
    last_replay, steps = None, []
    for _ in range(2000):
        task = t.sample_task()
        if t.last_task_eval_only and last_replay is not None:
            steps.append((task - last_replay) / [1.0, 10.0])
        last_replay = None if t.last_task_eval_only else task
        t.update(task, _scores_by_x(task))
    steps = np.array(steps)
    assert len(steps) > 500 and t.snapshot()["n_mutants"] == len(steps)
    inside = np.all((steps > -0.5) & (steps < 0.5), axis=1)
    k = steps / 0.04
    ok = np.abs(k - np.round(k)) < 1e-6
    assert np.mean(ok) > 0.9  # the rest were clipped at a bound
    assert set(np.round(k[ok]).astype(int).tolist()) <= {-3, -2, -1, 0, 1, 2, 3}
    assert inside.all()
    g = make_accel(space, seed=0, buffer_size=30, score="learning_progress", edit_mode="gaussian",
              edit_batch_size=1, n_edit_levels=1)
    for _ in range(300):
        task = g.sample_task()
        g.update(task, _scores_by_x(task))
    assert g.snapshot()["n_mutants"] > 50


def test_accel_mutates_the_top_scoring_quarter_of_each_replay_batch():
    """Defect 6: dcd mutates only part of each replayed batch (``base_levels="easy"``: the 4
    of 16 replayed levels of highest score); the old code mutated every replayed task."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = make_accel(space, seed=0, buffer_size=30, score="learning_progress")
    assert (t.edit_batch_size, t.n_edit_levels, t.edit_mode) == (16, 4, "dcd")
    parents: list[np.ndarray] = []
    batches: list[np.ndarray] = []
    mutate, edit = t._mutate, t._edit_parents
    t._mutate = lambda task: (parents.append(task.copy()), mutate(task))[1]
    t._edit_parents = lambda: (batches.append(np.array(t._edit_batch)), edit())[1]
    rng = np.random.default_rng(1)
    n_replays = 0
    for _ in range(3000):
        task = t.sample_task()
        n_replays += not t.last_task_eval_only
        t.update(task, float(rng.random()))
    assert len(batches) == n_replays // 16 > 20
    assert len(parents) == 4 * len(batches) == t.snapshot()["n_mutants"]
    for k, batch in enumerate(batches):
        assert batch.shape == (16, 3)
        top = batch[np.argsort(-batch[:, -1], kind="stable")[:4], :-1]
        np.testing.assert_array_equal(np.array(parents[4 * k: 4 * k + 4]), top)


def test_vanilla_plr_trains_on_new_tasks_and_replays_at_a_fixed_rate():
    """The registry's "plr" (Jiang et al. 2021, currot's point-mass settings): a spec over
    RobustPLR; every task is trained on, a replay with probability 0.85 from the first."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = baselines.make("plr", space, seed=0, score="learning_progress")
    assert type(t) is RobustPLR and t.name == "plr" and t.snapshot()["kind"] == "plr"
    p = t.get_params()
    assert (p["replay_prob"], p["buffer_size"], p["temperature"], p["staleness_coef"]) == (
        0.85, 100, 0.45, 0.15)
    assert p["train_on_new"] and p["replay_schedule"] == "fixed"
    flags = []
    for _ in range(2000):
        task = t.sample_task()
        flags.append(t.last_task_eval_only)
        t.update(task, _scores_by_x(task))
    assert not any(flags)
    snap = t.snapshot()
    assert abs(snap["n_replays"] / 2000 - 0.85) < 0.03 and t.buffer()[0].shape[0] == 100
    robust = baselines.make("robust-plr", space, seed=0, score="learning_progress")
    assert robust.name == "robust-plr" and not robust.train_on_new


# ------------------------------------------------------------------------------------ SFL
def test_sfl_samples_where_success_is_half_likely():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    rng = np.random.default_rng(0)

    def success_p(task):  # a synthetic success map: p = x
        return float(task[0])

    t = SFL(space, seed=0, success_threshold=0.5, n_candidates=200, n_rollouts=20, n_to_save=20,
            update_interval=2000)
    flags, train = [], []
    for _ in range(200 * 20 + 2000):
        task = t.sample_task()
        flags.append(t.last_task_eval_only)
        if not t.last_task_eval_only:
            train.append(task)
        t.update(task, float(rng.random() < success_p(task)))
    flags = np.array(flags)
    assert flags[:4000].all() and not flags[4000:].any()
    buf, learn = t.learnability()
    assert buf.shape == (20, 2) and np.all(learn > 0.2)
    assert np.all(np.abs(buf[:, 0] - 0.5) < 0.3)
    train = np.array(train)
    from_buffer = np.isin(train[:, 0], buf[:, 0])
    assert abs(from_buffer.mean() - 0.5) < 0.05  # buffer_ratio
    assert abs(np.median(train[from_buffer, 0]) - 0.5) < 0.15


def test_state_is_plain_json():
    space = space2d()
    for make, _ in TEACHERS.values():
        t = make(space, seed=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            for _ in range(77):
                task = t.sample_task()
                t.update(task, float(task[0]))
        s = from_json(to_json(t.state_dict()))
        u = make(space, seed=1)
        u.load_state_dict(s)
        assert to_json(u.state_dict()) == to_json(t.state_dict())


def test_plr_matches_a_replayed_task_given_back_rounded():
    """A view that passes tasks through a normalised action (the AEC env) gives them back
    equal up to rounding: the replay still updates its own buffer entry."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = RobustPLR(space, seed=0, buffer_size=10, rho=1.0, replay_prob=1.0)
    t.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="undiscounted")
    for _ in range(10):
        task = t.sample_task()
        t.update(task, 0.1)
    inserted = t._n_inserted
    for _ in range(50):
        task = t.sample_task()
        assert not t.last_task_eval_only
        t.update(task * (1 + 1e-15) + 1e-16, 0.9)
    _, scores = t.buffer()
    assert t._n_inserted == inserted and scores.max() == pytest.approx(0.9)


def test_accel_is_a_spec_and_the_old_class_is_deprecated():
    """Issue 31: ``accel`` is Robust PLR with ACCEL's two defaults (a spec, not a subclass);
    ``baselines.ACCEL`` still builds the same teacher for one release, with a warning, and a
    state it wrote loads into the spec's teacher."""
    from baselines.plr import ACCEL_DEFAULTS

    space = space2d()
    spec = baselines.spec("accel")
    assert spec.entry_point == "baselines.plr:RobustPLR" and spec.is_variant
    assert baselines.default_registry.defaults("accel") == ACCEL_DEFAULTS
    new = baselines.make("accel", space, seed=3, buffer_size=30, score="learning_progress")
    with pytest.warns(DeprecationWarning, match="make\\('accel'"):
        old = baselines.ACCEL(space, seed=3, buffer_size=30, score="learning_progress")
    assert old.get_params() == new.get_params()
    for _ in range(120):
        a, b = old.sample_task(), new.sample_task()
        np.testing.assert_array_equal(a, b)
        old.update(a, _scores_by_x(a))
        new.update(b, _scores_by_x(b))
    fresh = baselines.make("accel", space, seed=3, buffer_size=30, score="learning_progress")
    fresh.load_state_dict(old.state_dict())
    np.testing.assert_array_equal(fresh.sample_task(), new.sample_task())
