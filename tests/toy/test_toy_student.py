"""The n-D toy space (paper, Appendix A): rules, batching, metrics, state, vectorised form."""

from __future__ import annotations

import numpy as np
import pytest

from teacher_student_env import Student
from teacher_student_env.serialization import from_json, to_json
from teacher_student_env.toy import ToyStudent, VectorToyStudent


def cube_centre(idx, k, extra=()):
    return np.concatenate([(np.asarray(idx, dtype=float) + 0.5) / k, np.asarray(extra, float)])


def biased_tasks(rng, n, d, hi=0.35):
    """Tasks near the origin corner, so that cubes fill and unlock within a short run."""
    return rng.random((n, d)) * hi


# ---------------------------------------------------------------------- rules
def test_reward_counts_up_from_001_and_saturates_at_1():
    s = ToyStudent(n_dims=2, cubes_per_dim=10)
    origin = cube_centre((0, 0), 10)
    rewards = [s.run_episode(origin) for _ in range(105)]
    assert rewards[0] == 0.01
    assert rewards[9] == 0.10  # 9 tasks before it: reward (1 + 9) / 100
    assert rewards[74] == 0.75
    assert rewards[99] == 1.0
    assert rewards[100:] == [1.0] * 5
    assert s.counts(origin[None])[0] == 105


def test_locked_cube_gives_zero_and_is_not_counted_until_unlocked_at_75():
    s = ToyStudent(n_dims=2, cubes_per_dim=10)
    origin, right, diag, far = (cube_centre(c, 10) for c in [(0, 0), (1, 0), (1, 1), (2, 0)])
    for _ in range(74):
        s.run_episode(origin)
    for _ in range(5):
        assert s.run_episode(right) == 0.0  # still locked at 74 tasks in the origin
    assert s.counts(right[None])[0] == 0
    assert s.run_episode(origin) == 0.75  # the 75th task unlocks the upper neighbours
    assert s.run_episode(right) == 0.01  # the locked attempts were not counted
    assert s.run_episode(diag) == 0.01  # (1, 1) = (0, 0) + (1, 1) is a neighbour too
    assert s.run_episode(far) == 0.0  # (2, 0) needs 75 tasks in (1, 0)
    assert s.is_unlocked(np.stack([origin, right, diag, far])).tolist() == [True] * 3 + [False]
    assert s.percent_unlocked() == pytest.approx(4.0)  # (0,0), (1,0), (0,1), (1,1) of 100


def test_unlock_needs_a_lower_neighbour_on_every_dimension():
    # (0, 3) is unlocked by (0, 2) only when (0, 2) itself has 75 tasks; (1, 2) by (0, 2) too.
    s = ToyStudent(n_dims=2, cubes_per_dim=4)
    chain = [(0, 0), (0, 1), (0, 2)]
    for c in chain:
        for _ in range(75):
            assert s.run_episode(cube_centre(c, 4)) > 0
    tasks = np.stack([cube_centre(c, 4) for c in [(0, 3), (1, 3), (1, 2), (2, 0), (2, 2)]])
    assert s.is_unlocked(tasks).tolist() == [True, True, True, False, False]


def test_metrics_mastered_is_more_than_75_unlocked_includes_unvisited():
    s = ToyStudent(n_dims=2, cubes_per_dim=5)  # 25 cubes
    assert s.percent_unlocked() == pytest.approx(4.0) and s.percent_mastered() == 0.0
    origin = cube_centre((0, 0), 5)
    for _ in range(75):
        s.run_episode(origin)
    assert s.percent_mastered() == 0.0  # 75 is not "more than 75"
    assert s.percent_unlocked() == pytest.approx(16.0)  # 4 of 25 cubes
    s.run_episode(origin)
    assert s.percent_mastered() == pytest.approx(4.0)
    assert s.n_mastered == 1 and s.n_unlocked == 4


@pytest.mark.parametrize("k", [6, 9, 7, 10, 3])
def test_cube_index_for_any_cube_count(k):
    s = ToyStudent(n_dims=1, cubes_per_dim=k)
    rng = np.random.default_rng(k)
    p = np.concatenate([[0.0, 1.0, 0.5], np.arange(k + 1) / k, rng.random(200)])
    idx = s.cube_index(p[:, None])[:, 0]
    assert idx.min() == 0 and idx.max() == k - 1
    np.testing.assert_array_equal(idx, np.minimum(np.floor(p * k), k - 1).astype(int))
    assert s.cube_index(np.array([1.0]))[0] == k - 1  # the right edge is the last cube
    # every cube is reachable and gets a reward once its left neighbour has 75 tasks
    for j in range(k):
        centre = np.array([(j + 0.5) / k])
        assert s.cube_index(centre)[0] == j
        for _ in range(75):
            assert s.run_episode(centre) > 0
    assert s.percent_unlocked() == 100.0 and s.percent_mastered() == 0.0


def test_irrelevant_dimensions_change_nothing():
    rng = np.random.default_rng(1)
    tasks = biased_tasks(rng, 3000, 2)
    plain = ToyStudent(n_dims=2, cubes_per_dim=10)
    noisy = ToyStudent(n_dims=2, cubes_per_dim=10, irrelevant_dims=3)
    assert noisy.task_space.shape == (5,)
    extra = rng.random((3000, 3))  # anywhere in [0, 1]
    np.testing.assert_array_equal(
        plain.run_episodes(tasks), noisy.run_episodes(np.hstack([tasks, extra]))
    )
    assert plain.percent_unlocked() == noisy.percent_unlocked() > 4.0
    assert plain.percent_mastered() == noisy.percent_mastered() > 0.0


# ---------------------------------------------------------------------- batching
@pytest.mark.parametrize("cfg", [(2, 10, 0), (3, 7, 1), (10, 100, 2)])
def test_batch_equals_sequential_with_mid_batch_unlocks(cfg):
    n_dims, k, irr = cfg
    rng = np.random.default_rng(2)
    d = n_dims + irr
    if n_dims == 10:
        # half the tasks in the origin cube, half in the 2**10 cubes next to it
        tasks = np.where(rng.random((1500, 1)) < 0.5, rng.random((1500, d)) * 0.009,
                         rng.random((1500, d)) * 0.0199)
    else:
        tasks = biased_tasks(rng, 3000, d, hi=0.4)
    batch, seq = ToyStudent(n_dims, k, irr), ToyStudent(n_dims, k, irr)
    rb = np.concatenate([batch.run_episodes(tasks[:7]), batch.run_episodes(tasks[7:])])
    rs = np.array([seq.run_episode(t) for t in tasks])
    np.testing.assert_array_equal(rb, rs)
    assert batch.percent_unlocked() > 100.0 * 1 / batch.n_cubes  # unlocks happened
    assert batch.n_unlocked == seq.n_unlocked and batch.n_mastered == seq.n_mastered
    a, b = batch.state_dict(), seq.state_dict()
    for key in ("count_cubes", "counts", "unlocked_cubes"):
        np.testing.assert_array_equal(a[key], b[key])


def test_huge_space_is_sparse_and_exact():
    s = ToyStudent(n_dims=10, cubes_per_dim=100)
    assert s.n_cubes == 100**10  # beyond int64: flat keys are Python ints
    top = np.ones((1, 10))
    for _ in range(3):
        assert s.run_episodes(top)[0] == 0.0  # locked far corner
    corner = np.full(10, 0.005)
    for _ in range(75):
        s.run_episode(corner)
    assert s.n_unlocked == 2**10
    st = s.state_dict()
    assert st["unlocked_cubes"].max() == 1 and st["unlocked_cubes"].shape == (1024, 10)


def test_evaluate_does_not_learn():
    s = ToyStudent()
    tasks = np.stack([cube_centre((0, 0), 10)] * 3 + [cube_centre((5, 5), 10)])
    np.testing.assert_array_equal(s.evaluate(tasks), [0.01, 0.01, 0.01, 0.0])
    assert s.counts(tasks[:1])[0] == 0 and s.n_episodes == 0
    s.run_episode(tasks[0])
    np.testing.assert_array_equal(s.evaluate(tasks[:1]), [0.02])


def test_protocol_and_task_space():
    s = ToyStudent(n_dims=3, irrelevant_dims=2)
    assert isinstance(s, Student)
    space = s.task_space
    assert space.dtype == np.float64 and space.shape == (5,)
    np.testing.assert_array_equal(space.low, 0.0)
    np.testing.assert_array_equal(space.high, 1.0)
    assert space.dim_names == ("x0", "x1", "x2", "irrelevant0", "irrelevant1")


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "bad", [np.array([0.5, 1.2]), np.array([-0.1, 0.5]), np.array([np.nan, 0.5]),
            np.array([0.5]), np.array([0.5, 0.5, 0.5])]
)
def test_bad_tasks_rejected_without_changing_state(bad):
    s = ToyStudent()
    s.run_episodes(np.full((80, 2), 0.01))
    before = to_json(s.state_dict())
    with pytest.raises(ValueError, match="task"):
        s.run_episode(bad)
    if bad.shape == (2,):
        batch = np.vstack([np.full((5, 2), 0.01), bad])
        with pytest.raises(ValueError, match=r"tasks\[5\]|finite"):
            s.run_episodes(batch)
    with pytest.raises(ValueError, match="tasks"):
        s.evaluate(bad[None, :])
    assert to_json(s.state_dict()) == before


@pytest.mark.parametrize(
    "kwargs, name, error",
    [({"n_dims": 0}, "n_dims", ValueError), ({"n_dims": 2.0}, "n_dims", TypeError),
     ({"cubes_per_dim": 0}, "cubes_per_dim", ValueError),
     ({"irrelevant_dims": -1}, "irrelevant_dims", ValueError), ({"seed": -1}, "seed", ValueError),
     ({"seed": 1.5}, "seed", TypeError), ({"seed": True}, "seed", TypeError)],
)
def test_bad_constructor_arguments(kwargs, name, error):
    """gymnasium's convention: TypeError for a wrong type, ValueError for a wrong value."""
    with pytest.raises(error, match=name):
        ToyStudent(**kwargs)


def test_seed_zero_is_a_seed():
    a, b = ToyStudent(seed=0), ToyStudent(seed=0)
    assert a.seed == 0
    assert a.rng.random() == b.rng.random()


# ---------------------------------------------------------------------- state
def test_state_round_trip_continues_identically():
    rng = np.random.default_rng(3)
    tasks = biased_tasks(rng, 4000, 3)
    s = ToyStudent(n_dims=2, cubes_per_dim=9, irrelevant_dims=1)
    s.run_episodes(tasks[:2000])
    restored = ToyStudent(n_dims=2, cubes_per_dim=9, irrelevant_dims=1)
    restored.load_state_dict(from_json(to_json(s.state_dict())))
    assert restored.percent_unlocked() == s.percent_unlocked()
    assert restored.percent_mastered() == s.percent_mastered()
    np.testing.assert_array_equal(restored.run_episodes(tasks[2000:]), s.run_episodes(tasks[2000:]))


def test_state_from_another_configuration_is_rejected():
    s = ToyStudent(cubes_per_dim=9)
    s.run_episode(np.array([0.0, 0.0]))
    other = ToyStudent(cubes_per_dim=10)
    with pytest.raises(ValueError, match="configuration"):
        other.load_state_dict(s.state_dict())
    bad = s.state_dict()
    bad["counts"] = np.array([0])
    with pytest.raises(ValueError, match="counts"):
        s.load_state_dict(bad)
    assert s.counts(np.zeros((1, 2)))[0] == 1


# ---------------------------------------------------------------------- vectorised
def _play_both(vec, toys, rng, steps, cubes=2.5):
    """Each row plays tasks in its lowest ``cubes`` cubes per dimension."""
    d = vec.task_space.shape[0]
    for _ in range(steps):
        hi = np.minimum(cubes / vec.cubes_per_dim, 1.0)[:, None]
        tasks = rng.random((vec.num_students, d)) * hi
        r = vec.run_episodes_batch(tasks)
        expected = [t.run_episode(x) for t, x in zip(toys, tasks)]
        np.testing.assert_array_equal(r, expected)
    np.testing.assert_array_equal(vec.percent_unlocked(), [t.percent_unlocked() for t in toys])
    np.testing.assert_array_equal(vec.percent_mastered(), [t.percent_mastered() for t in toys])


def test_vector_rows_equal_toy_students_with_per_student_cube_counts_and_resets():
    rng = np.random.default_rng(4)
    ks = np.array([10, 6, 9, 7, 3])
    vec = VectorToyStudent(5, n_dims=2, cubes_per_dim=ks, irrelevant_dims=1)
    toys = [ToyStudent(2, int(k), 1) for k in ks]
    _play_both(vec, toys, rng, 700)
    assert (vec.percent_unlocked() > 100.0 / ks**2).all()
    # reset two rows, one with a new cube count (wider than the others: arrays grow)
    vec.reset_students(np.array([False, True, False, True, False]), cubes_per_dim=np.array([12, 4]))
    toys[1], toys[3] = ToyStudent(2, 12, 1), ToyStudent(2, 4, 1)
    np.testing.assert_array_equal(vec.cubes_per_dim, [10, 12, 9, 4, 3])
    _play_both(vec, toys, rng, 600)
    assert (vec.percent_unlocked()[[1, 3]] > 100.0 / np.array([12, 4]) ** 2).all()
    probe = biased_tasks(rng, 5, 3)
    np.testing.assert_array_equal(vec.evaluate(probe), [t.evaluate(p[None])[0] for t, p in zip(toys, probe)])
    many = biased_tasks(rng, 5 * 4, 3).reshape(5, 4, 3)
    np.testing.assert_array_equal(vec.evaluate(many), np.stack([t.evaluate(m) for t, m in zip(toys, many)]))
    st = vec.student(2).state_dict()
    np.testing.assert_array_equal(st["counts"], toys[2].state_dict()["counts"])


def test_vector_sparse_fallback_and_switch_equal_toy_students():
    rng = np.random.default_rng(5)
    vec = VectorToyStudent(3, n_dims=3, cubes_per_dim=5)
    assert vec.dense
    toys = [ToyStudent(3, 5) for _ in range(3)]
    _play_both(vec, toys, rng, 400, cubes=1.5)
    assert (vec.percent_unlocked() > 100.0 / 5**3).all()
    vec.reset_students([0], cubes_per_dim=300)  # 2.7e7 cubes: switches to one ToyStudent per row
    toys[0] = ToyStudent(3, 300)
    assert not vec.dense
    _play_both(vec, toys, rng, 350, cubes=1.5)
    assert vec.percent_unlocked()[0] > 100.0 / 300**3
    restored = VectorToyStudent(3, n_dims=3)
    restored.load_state_dict(from_json(to_json(vec.state_dict())))
    tasks = biased_tasks(rng, 3, 3)
    np.testing.assert_array_equal(restored.run_episodes_batch(tasks), vec.run_episodes_batch(tasks))


def test_vector_state_round_trip_and_bad_input():
    rng = np.random.default_rng(6)
    vec = VectorToyStudent(4, cubes_per_dim=np.array([10, 6, 9, 7]), seed=0)
    for _ in range(300):
        vec.run_episodes_batch(biased_tasks(rng, 4, 2))
    restored = VectorToyStudent(4)
    restored.load_state_dict(from_json(to_json(vec.state_dict())))
    np.testing.assert_array_equal(restored.cubes_per_dim, [10, 6, 9, 7])
    np.testing.assert_array_equal(restored.percent_unlocked(), vec.percent_unlocked())
    for _ in range(100):
        tasks = biased_tasks(rng, 4, 2)
        np.testing.assert_array_equal(restored.run_episodes_batch(tasks), vec.run_episodes_batch(tasks))
    before = to_json(vec.state_dict())
    with pytest.raises(ValueError, match="shape"):
        vec.run_episodes_batch(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="outside"):
        vec.run_episodes_batch(np.array([[0.1, 0.1]] * 3 + [[0.1, 1.5]]))
    with pytest.raises(ValueError, match="mask_or_indices"):
        vec.reset_students([7])
    with pytest.raises(ValueError, match="cubes_per_dim"):
        vec.reset_students([0], cubes_per_dim=0)
    with pytest.raises(ValueError, match="configuration"):
        VectorToyStudent(5).load_state_dict(vec.state_dict())
    assert to_json(vec.state_dict()) == before


# ---------------------------------------------------------------------- benchmark runner
class _Uniform:
    """A stand-in teacher: uniform draws, records the sizes of its batched calls."""

    def __init__(self, task_space, seed, fit_rate=250):
        self.space, self.rng, self.sizes, self.n = task_space, np.random.default_rng(seed), [], 0
        self.fit_rate = fit_rate

    def sampling_horizon(self):
        return self.fit_rate - self.n % self.fit_rate

    def sample_task(self):
        return self.rng.random(self.space.shape[0])

    def sample_tasks(self, n):
        self.sizes.append(n)
        return self.rng.random((n, self.space.shape[0]))

    def update(self, task, r):
        self.n += 1

    def update_many(self, tasks, rs):
        assert len(tasks) == len(rs)
        self.n += len(tasks)


def test_toy_benchmark_records_and_chunks_aligned_to_refits(tmp_path):
    from teacher_student_env.experiments import toy_runs

    made = []

    def factory(name, space, seed, **kw):
        made.append(_Uniform(space, seed, **kw))
        return made[-1]

    cfg = toy_runs.ToyConfig(n_dims=2, cubes_per_dim=6, episodes=1300)
    recs = toy_runs.run_one("x", 0, cfg, record_every=300, loop="chunked",
                            teacher_kwargs={"fit_rate": 250}, factory=factory)
    fixed = toy_runs.run_one("x", 2, cfg, record_every=1000, loop="chunked", chunk=400,
                             factory=factory)
    assert made[1].sizes == [400, 400, 200, 200, 100] and fixed[-1]["chunk"] == 400
    assert recs[-1]["chunk"] == "auto"
    assert [r["episode"] for r in recs] == [0, 300, 600, 900, 1200, 1300]
    assert made[0].n == 1300 and sum(made[0].sizes) == 1300
    bounds = set(np.cumsum(made[0].sizes).tolist())
    assert {250, 500, 750, 1000, 1250} <= bounds  # no chunk straddles a refit
    assert max(made[0].sizes) == 250
    assert set(recs[-1]) >= {"teacher", "seed", "config", "episode", "percent_unlocked",
                             "percent_mastered", "teacher_seconds", "total_seconds",
                             "cpu_seconds"}
    assert recs[-1]["config"]["cubes_per_dim"] == 6
    ep = toy_runs.run_one("x", 1, cfg, record_every=1000, loop="episode", factory=factory)
    assert made[2].n == 1300 and made[2].sizes == []
    from benchmarks import toy_space  # the benchmark script's table over the library's records

    table = toy_space.summary_table(recs + ep, ["x"], [cfg], [600])
    assert "%unl@600" in table and "x" in table
