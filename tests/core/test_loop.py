"""The shared CTS bookkeeping: history, budget, teacher rewards, observation layout."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teacher_student_env.loop import CTSLoop, VectorCTSLoop, make_teacher_observation_space
from teacher_student_env.spaces import make_task_space

SPACE = make_task_space([0.0, -1.0], [4.0, 1.0])


def test_observation_layout_and_window():
    loop = CTSLoop(SPACE, history=3, max_episodes=4, teacher_reward="return")
    obs = loop.observation()
    assert obs.shape == (2 + 2 + 3 * 4,) and obs.dtype == np.float32
    assert not obs.any()
    assert make_teacher_observation_space(2, 3).contains(obs)
    loop.record([0.0, -1.0], 5.0)
    loop.record([4.0, 1.0], -2.0)
    obs = loop.observation()
    np.testing.assert_allclose(obs[:2], [1.0, 1.0])  # last task normalised
    assert obs[2] == -2.0 and obs[3] == pytest.approx(0.5)  # last return, budget used
    rows = obs[4:].reshape(3, 4)
    np.testing.assert_allclose(rows[0], 0.0)  # no pair yet: all zeros, valid 0
    np.testing.assert_allclose(rows[1], [-1, -1, 5.0, 1.0])
    np.testing.assert_allclose(rows[2], [1, 1, -2.0, 1.0])
    info = loop.info()
    np.testing.assert_array_equal(info["last_task"], [4.0, 1.0])
    assert info["last_return"] == -2.0 and info["n_episodes"] == 2


def test_alp_reward_is_distance_to_nearest_earlier_task():
    loop = CTSLoop(SPACE, teacher_reward="alp")
    assert loop.record([1.0, 0.0], 10.0) == 0.0  # first task: no neighbour
    assert loop.record([3.0, 0.0], 4.0) == 6.0
    # nearest earlier task of [2.9, 0] is [3, 0] (return 4), not [1, 0]
    assert loop.record([2.9, 0.0], 5.5) == pytest.approx(1.5)
    loop.reset()
    assert loop.record([2.9, 0.0], 5.5) == 0.0  # a new teacher episode forgets


def test_return_bounds_scale_observation_and_reward():
    loop = CTSLoop(SPACE, teacher_reward="return", return_bounds=(-100, 300))
    assert loop.record([1.0, 0.0], 100.0) == pytest.approx(0.5)
    assert loop.observation()[2] == pytest.approx(0.5)
    assert loop.info()["last_return"] == 100.0


def test_budget_in_episodes_and_steps():
    loop = CTSLoop(SPACE, max_episodes=3, max_steps=10)
    loop.record([1.0, 0.0], 0.0, n_steps=4)
    assert not loop.exhausted and loop.budget_fraction == pytest.approx(0.4)
    loop.count_steps(6)
    assert loop.exhausted and loop.budget_fraction == 1.0
    assert CTSLoop(SPACE).budget_fraction == 0.0 and not CTSLoop(SPACE).exhausted


def test_competence_reward_measures_change_every_k_episodes():
    level = {"v": 0.0}

    def evaluate(tasks):
        return np.full(len(tasks), level["v"])

    loop = CTSLoop(SPACE, teacher_reward="competence", evaluate=evaluate, probe_tasks=5,
                   probe_every=2, seed=0)
    assert loop.competence is None  # measured at reset, not at construction
    loop.reset()
    assert loop.probe_tasks.shape == (5, 2) and loop.competence == 0.0
    level["v"] = 3.0
    assert loop.record([1.0, 0.0], 0.0) == 0.0  # not a probe episode
    assert loop.record([1.0, 0.0], 0.0) == 3.0  # probe: 0 -> 3
    level["v"] = 2.0
    loop.record([1.0, 0.0], 0.0)
    assert loop.record([1.0, 0.0], 0.0) == -1.0
    mastered = CTSLoop(SPACE, teacher_reward="competence", evaluate=lambda t: np.arange(len(t)),
                       probe_tasks=np.ones((4, 2)), probe_every=1,
                       competence_metric="percent_mastered", mastered_threshold=2)
    mastered.reset()
    assert mastered.competence == 25.0  # returns 0, 1, 2, 3: only 3 is above 2


def test_custom_reward_callable_sees_recorded_pair():
    seen = []

    def fn(task, r, loop):
        seen.append((task.tolist(), r, len(loop.returns)))
        return 2 * r

    loop = CTSLoop(SPACE, teacher_reward=fn)
    assert loop.record([2.0, 0.5], 1.5) == 3.0
    assert seen == [([2.0, 0.5], 1.5, 1)]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"teacher_reward": "progress"}, "teacher_reward"),
        ({"history": -1}, "history"),
        ({"max_episodes": 0}, "max_episodes"),
        ({"max_steps": 1.5}, "max_steps"),
        ({"return_bounds": (1, 0)}, "return_bounds"),
        ({"teacher_reward": "competence"}, "competence"),
        ({"competence_metric": "median"}, "competence_metric"),
        ({"teacher_reward": "competence", "evaluate": len,
          "competence_metric": "percent_mastered"}, "mastered_threshold"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CTSLoop(SPACE, **kwargs)


def test_bad_pair_is_rejected_without_changing_state():
    loop = CTSLoop(SPACE)
    loop.record([1.0, 0.0], 1.0)
    for task, r in (([5.0, 0.0], 1.0), ([1.0, np.nan], 1.0), ([1.0, 0.0], np.inf)):
        with pytest.raises(ValueError):
            loop.record(task, r)
    assert loop.n_episodes == 1 and len(loop.returns) == 1


@pytest.mark.parametrize("reward", ["alp", "return"])
def test_vector_loop_agrees_with_scalar_loops(reward):
    rng = np.random.default_rng(0)
    B, budgets = 4, [3, 7, 5, 7]
    vec = VectorCTSLoop(B, SPACE, capacity=7, history=3, teacher_reward=reward,
                        return_bounds=(0, 10))
    vec.reset(max_episodes=budgets)
    scalars = [CTSLoop(SPACE, history=3, teacher_reward=reward, max_episodes=b,
                       return_bounds=(0, 10)) for b in budgets]
    for _ in range(20):
        tasks = rng.uniform(SPACE.low, SPACE.high, (B, 2))
        tasks[:, 0] = np.round(tasks[:, 0])  # make exact ties happen
        returns = rng.uniform(0, 10, B)
        r_vec = vec.record(tasks, returns)
        r_sca = [s.record(t, r) for s, t, r in zip(scalars, tasks, returns)]
        np.testing.assert_allclose(r_vec, r_sca, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vec.observation(), np.stack([s.observation() for s in scalars]),
                                   rtol=0, atol=1e-6)
        done = vec.exhausted
        assert done.tolist() == [s.exhausted for s in scalars]
        vec.reset(done)
        for i in np.flatnonzero(done):
            scalars[i].reset()


def test_vector_alp_exact_ties_and_near_ties_match_the_scalar_loop():
    # Tasks from a tiny set (exact duplicates everywhere) plus near-duplicates 1e-9 apart:
    # the earliest of equally near tasks must win, as in NearestNeighbourALP.
    rng = np.random.default_rng(1)
    B, n = 3, 700  # past NearestNeighbourALP's first KD-tree rebuild (256 pairs)
    grid = np.array([[0.0, -1.0], [4.0, 1.0], [2.0, 0.0], [2.0 + 1e-9, 0.0], [1.0, 0.5]])
    vec = VectorCTSLoop(B, SPACE, capacity=n, history=2)
    scalars = [CTSLoop(SPACE, history=2) for _ in range(B)]
    for _ in range(n):
        tasks = grid[rng.integers(0, len(grid), B)]
        returns = rng.uniform(0, 10, B)
        r_vec = vec.record(tasks, returns)
        r_sca = [s.record(t, r) for s, t, r in zip(scalars, tasks, returns)]
        np.testing.assert_array_equal(r_vec, r_sca)


def _alp_streams(kind, rng, B, n, d):
    """(n, B, d) normalised task streams: uniform, on a coarse lattice (equidistant ties),
    repeated corners (clipped Gaussians) or clustered within 1e-9 of a point."""
    if kind == "uniform":
        return rng.uniform(-1, 1, (n, B, d))
    if kind == "lattice":
        return rng.integers(-4, 5, (n, B, d)) / 4.0
    if kind == "corners":
        return np.clip(rng.normal(0, 2, (n, B, d)), -1, 1)
    return 0.3 + 1e-9 * rng.integers(0, 3, (n, B, d))


@pytest.mark.parametrize("method,d", [("grid", 1), ("grid", 2), ("grid", 3), ("numba", 1),
                                      ("numba", 2), ("numba", 3), ("numba", 5)])
@pytest.mark.parametrize("kind", ["uniform", "lattice", "corners", "cluster"])
def test_grid_alp_rewards_equal_nearest_neighbour_alp(kind, d, method):
    # The grid nearest neighbour (numpy: with its rebuilds, buffer and exhaustive fallbacks;
    # compiled: cell lists, exhaustive fallbacks, and for d > 3 exhaustive search) gives
    # exactly the rewards of CTSLoop (NearestNeighbourALP), ties included, and resets rows
    # cleanly.
    from teacher_student_env.alp.vector import VectorNearestALP
    from teacher_student_env.spaces import make_task_space as mts

    if method == "numba":
        pytest.importorskip("numba")
    rng = np.random.default_rng([d, len(kind)])
    B, n = 5, 330
    space = mts(-np.ones(d), np.ones(d))
    vec = VectorCTSLoop(B, space, capacity=n, alp_method=method)
    assert isinstance(vec._nn, VectorNearestALP) and vec._nn.method == method
    refs = [CTSLoop(space) for _ in range(B)]
    tasks = _alp_streams(kind, rng, B, n, d)
    returns = rng.integers(0, 4, (n, B)) / 4.0  # few values: a wrong neighbour shows
    for t in range(n):
        if t == 200:  # a reset mid-way: rows 1 and 3 start again
            vec.reset(np.isin(np.arange(B), [1, 3]))
            refs[1].reset()
            refs[3].reset()
        r_vec = vec.record(tasks[t], returns[t])
        r_ref = [loop.record(tasks[t, b], returns[t, b]) for b, loop in enumerate(refs)]
        np.testing.assert_array_equal(r_vec, r_ref)


@pytest.mark.parametrize("method", ["grid", "numba"])
def test_grid_and_brute_nearest_indices_agree_on_a_full_budget(method):
    from teacher_student_env.alp.vector import VectorNearestALP

    if method == "numba":
        pytest.importorskip("numba")
    rng = np.random.default_rng(3)
    B, n = 16, 1000
    grid = VectorNearestALP(B, 2, n, method=method)
    brute = VectorNearestALP(B, 2, n, method="brute")
    tasks = np.concatenate([rng.uniform(-1, 1, (n // 2, B, 2)),
                            np.round(rng.uniform(-1, 1, (n // 2, B, 2)), 1)])
    for t in range(n):
        if t in (300, 777):  # rows at different counts: the rebuilds' unused tails, last row
            idx = np.array([2, 15]) if t == 300 else np.array([0, 7, 15])  # included
            grid.reset(idx)
            brute.reset(idx)
        np.testing.assert_array_equal(grid.add(tasks[t]), brute.add(tasks[t]))


def test_auto_alp_method_is_compiled_when_numba_imports_and_numpy_otherwise(monkeypatch):
    # "auto" takes the compiled search when numba is installed (the `fast` extra, in `all`);
    # without it the numpy methods, which give the same indices, are used and nothing fails.
    from teacher_student_env.alp import vector as vector_alp
    from teacher_student_env.alp.vector import VectorNearestALP

    pytest.importorskip("numba")
    assert VectorNearestALP(4, 2, 1000).method == "numba"
    assert VectorNearestALP(4, 7, 1000).method == "numba"  # compiled exhaustive for d > 3
    monkeypatch.setattr(vector_alp, "numba_available", lambda: False)
    assert VectorNearestALP(4, 2, 1000).method == "grid"
    assert VectorNearestALP(4, 2, 100).method == "brute"
    assert VectorNearestALP(4, 7, 1000).method == "brute"
    with pytest.raises(ValueError, match="method must be"):
        VectorNearestALP(4, 2, 100, method="kdtree")


def test_compiled_nearest_without_insertion_leaves_the_histories_unchanged():
    from teacher_student_env.alp.vector import VectorNearestALP

    pytest.importorskip("numba")
    rng = np.random.default_rng(5)
    a = VectorNearestALP(8, 2, 600, method="numba")
    b = VectorNearestALP(8, 2, 600, method="brute")
    for t in range(600):
        q = rng.uniform(-1, 1, (8, 2))
        if t % 7 == 0:  # a query alone neither stores the task nor changes later answers
            np.testing.assert_array_equal(a.nearest(q), b.nearest(q))
            np.testing.assert_array_equal(a.n, b.n)
        np.testing.assert_array_equal(a.add(q), b.add(q))


def test_vector_alp_env_runs_without_numba_and_gives_the_same_rewards():
    # The toy space needs numpy, scipy and scikit-learn only: with numba unimportable the
    # vectorised ALP env falls back to the numpy grid, with rewards identical to the compiled
    # search's.
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('numba', 'torch'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv\n"
        "env = VectorToyTeacherEnv(16, max_episodes=600, teacher_reward='alp', seed=0)\n"
        "env.reset(seed=0)\n"
        "rng = np.random.default_rng(0)\n"
        "rs = [env.step(rng.uniform(-1, 1, (16, 2)).astype(np.float32))[1] for _ in range(600)]\n"
        "print(env.loop._nn.method, 'numba' in sys.modules)\n"
        "np.save(sys.argv[1], np.array(rs))\n"
    )
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, f"{tmp}/r.npy"], capture_output=True,
                             text=True, check=True)
        assert out.stdout.split() == ["grid", "False"]
        without = np.load(f"{tmp}/r.npy")
    pytest.importorskip("numba")
    from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

    env = VectorToyTeacherEnv(16, max_episodes=600, teacher_reward="alp", seed=0)
    assert env.loop._nn.method == "numba"
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    with_numba = [env.step(rng.uniform(-1, 1, (16, 2)).astype(np.float32))[1] for _ in range(600)]
    np.testing.assert_array_equal(np.array(with_numba), without)


def test_loop_config_is_the_loop_settings_of_every_view():
    """Issue 31: the nine loop settings are one typed object, validated once, which
    CTSLoop, TeacherEnv and TeacherStudentEnv take as ``loop=`` or as keyword arguments (the
    keywords over the config); it round-trips through plain data."""
    from teacher_student_env import LoopConfig, TeacherEnv, TeacherStudentEnv
    from teacher_student_env.serialization import from_json, to_json
    from teacher_student_env.toy import ToyStudent

    cfg = LoopConfig(teacher_reward="return", history=3, max_episodes=6, return_bounds=(0, 10))
    assert cfg.return_bounds == (0.0, 10.0)
    assert LoopConfig.from_dict(from_json(to_json(cfg.to_dict()))) == cfg
    loop = CTSLoop(SPACE, cfg, history=5)
    assert (loop.history, loop.max_episodes, loop.teacher_reward) == (5, 6, "return")
    assert loop.config == dataclasses.replace(cfg, history=5)
    env = TeacherEnv(ToyStudent(2, 4), cfg)
    assert env.loop.config == cfg and env.observation_space.shape == CTSLoop(SPACE, cfg).observation().shape
    aec = TeacherStudentEnv("teacher_student_env/PointMassReach-v0", loop=cfg, max_steps=40)
    assert (aec.loop.max_episodes, aec.loop.max_steps, aec.history) == (6, 40, 3)
    # the same words for bad values everywhere, and unknown settings named
    for bad, err, word in [({"history": -1}, ValueError, "history"),
                           ({"max_episodes": 0}, ValueError, "max_episodes"),
                           ({"teacher_reward": "bogus"}, ValueError, "teacher_reward"),
                           ({"teacher_reward": 3}, TypeError, "teacher_reward"),
                           ({"return_bounds": (1, 0)}, ValueError, "return_bounds"),
                           ({"probe_every": 0}, ValueError, "probe_every")]:
        with pytest.raises(err, match=word):
            LoopConfig(**bad)
        with pytest.raises(err, match=word):
            TeacherEnv(ToyStudent(2, 4), **bad)
    with pytest.raises(TypeError, match="histroy"):
        CTSLoop(SPACE, histroy=3)
    with pytest.raises(TypeError, match="LoopConfig"):
        TeacherEnv(ToyStudent(2, 4), {"history": 3})
    with pytest.raises(ValueError, match="max_steps"):
        TeacherEnv(ToyStudent(2, 4), max_steps=10)
    with pytest.raises(TypeError, match="plain data"):
        LoopConfig(teacher_reward=lambda task, r, loop: 0.0).to_dict()
