"""The standing fault suite: one table of bad inputs per public entry point.

Each row gives a call, the error type it must raise, words its message must hold, and the
suite checks that the object's state is exactly what it was (``state_dict()`` before == after,
the generator included). The promises are written down in ``docs/errors.md``; the crash and
resume tests of ``tse bench`` are in ``tests/test_faults_bench.py``.
"""

from __future__ import annotations

import copy
import json
import os

import numpy as np
import pytest
from gymnasium import spaces

import baselines
from teacher_student_env.serialization import (
    BIT_GENERATORS,
    from_json,
    load_json,
    rng_from_state,
    rng_state,
    save_json,
    to_json,
)
from teacher_student_env.spaces import check_return, check_returns, make_task_space
from teacher_student_env.teacher import MAX_ABS_RETURN
from teacher_student_env.toy import ToyStudent, VectorToyStudent

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

SPACE = make_task_space([0.0, 0.0], [1.0, 1.0])
GOOD = np.array([0.5, 0.5])
# Small settings (and the knowledge a teacher needs) so each teacher works within these runs.
SMALL = {"alp-gmm": {"fit_rate": 20}, "covar-gmm": {"fit_rate": 20},
         "target": {"target_distribution": {"kind": "gaussian_mixture", "means": [[0.7, 0.3]],
                                            "covariances": [[[0.01, 0.0], [0.0, 0.01]]]}},
         "riac": {"max_region_size": 20, "min_region_size": 2},
         "goal-gan": {"success_threshold": 0.5, "intermediate_band": (0.0, 0.75),
                      "update_size": 10, "generator_layers": (16, 16),
                      "discriminator_layers": (8,), "batch_size": 8, "gan_iterations": 5},
         "setter-solver": {"success_threshold": 0.5, "update_frequency": 10, "setter_hidden": 8,
                           "setter_blocks": 1, "setter_layers": 1, "judge_layers": (8,)},
         "adr": {"success_threshold": 0.5, "failure_threshold": 0.1, "start": (0.2, 0.5),
                 "queue_len": 5},
         "spdl": {"initial_distribution": {"kind": "gaussian_mixture", "weights": [1.0],
                                           "means": [[0.25, 0.0]],
                                           "covariances": [[[0.01, 0.0], [0.0, 0.16]]]},
                  "target_distribution": "wide", "success_threshold": 0.5,
                  "update_interval": 20},
         "currot": {"initial_distribution": {"kind": "gaussian_mixture", "means": [[0.2, 0.2]],
                                             "stds": [[0.1, 0.1]]},
                    "target_distribution": {"kind": "gaussian_mixture", "means": [[0.8, 0.8]],
                                            "stds": [[0.1, 0.1]]},
                    "success_threshold": 0.5, "n_samples": 20, "update_interval": 10,
                    "wait_until_threshold": False},
         "robust-plr": {"buffer_size": 20}, "accel": {"buffer_size": 20},
         "sfl": {"success_threshold": 0.5, "n_candidates": 10, "n_rollouts": 2, "n_to_save": 4,
                 "update_interval": 15}}


SMALL["vds"] = {"hidden_sizes": (8, 8), "n_samples": 50}


class _Antagonist:
    """PAIRED's second student here: a deterministic return per task, one step an episode."""

    last_episode_length = 1

    def run_episode(self, task):
        return float(np.sum(task))


def make_small(name: str, seed: int = 0):
    """``baselines.make`` with :data:`SMALL`'s settings (PAIRED also gets its antagonist)."""
    t = baselines.make(name, SPACE, seed=seed, **SMALL.get(name, {}))
    if callable(getattr(t, "set_antagonist", None)):
        t.set_antagonist(_Antagonist())
    return t


def teacher_names() -> list[str]:
    return baselines.names()


def trained(name: str, n: int = 60, seed: int = 0):
    t = make_small(name, seed)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        task = t.sample_task()
        t.update(task, float(rng.random() * (task[0] > 0.3)))
    return t


def state_of(obj) -> str:
    return to_json(obj.state_dict())


def expect(call, exc, words, obj=None):
    """``call()`` raises ``exc`` with every one of ``words`` in its message; ``obj``'s state
    is unchanged."""
    before = None if obj is None else state_of(obj)
    with pytest.raises(exc) as info:
        call()
    assert type(info.value) is exc or issubclass(type(info.value), exc)
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"
    if obj is not None:
        assert state_of(obj) == before, "a rejected call changed the state"


# ------------------------------------------------------------------------------ teachers
TEACHER_CALLS = [
    # (id, call(t), error, words)
    ("return-str", lambda t: t.update(GOOD, "1.5"), TypeError, ["episodic_return", "number"]),
    ("return-bool", lambda t: t.update(GOOD, True), TypeError, ["episodic_return", "bool"]),
    ("return-none", lambda t: t.update(GOOD, None), TypeError, ["episodic_return"]),
    ("return-list", lambda t: t.update(GOOD, [1.0]), TypeError, ["episodic_return"]),
    ("return-nan", lambda t: t.update(GOOD, float("nan")), ValueError, ["episodic_return", "finite"]),
    ("return-inf", lambda t: t.update(GOOD, -np.inf), ValueError, ["episodic_return", "finite"]),
    ("return-1e308", lambda t: t.update(GOOD, 1e308), ValueError, ["episodic_return", "reward_bounds"]),
    ("return-too-big", lambda t: t.update(GOOD, 2 * MAX_ABS_RETURN), ValueError, ["episodic_return"]),
    ("task-bool", lambda t: t.update([True, False], 0.5), TypeError, ["task", "bools"]),
    ("task-str", lambda t: t.update(["0.5", "0.5"], 0.5), TypeError, ["task", "strings"]),
    ("task-str-scalar", lambda t: t.update("0.5", 0.5), TypeError, ["task"]),
    ("task-none", lambda t: t.update([None, 0.5], 0.5), TypeError, ["task"]),
    ("task-ragged", lambda t: t.update([[0.5], [0.5, 0.5]], 0.5), TypeError, ["task"]),
    ("task-shape", lambda t: t.update([0.5], 0.5), ValueError, ["task", "shape (2,)"]),
    ("task-outside", lambda t: t.update([1.5, 0.5], 0.5), ValueError, ["task", "outside", "[0, 1]"]),
    ("task-nan", lambda t: t.update([np.nan, 0.5], 0.5), ValueError, ["task", "finite"]),
    ("many-n", lambda t: t.update_many([GOOD, GOOD], [0.5]), ValueError, ["returns", "shape"]),
    ("many-str", lambda t: t.update_many([GOOD, GOOD], ["0.5", "0.5"]), TypeError, ["returns"]),
    ("many-bool", lambda t: t.update_many([GOOD, GOOD], [True, False]), TypeError, ["returns", "bools"]),
    ("many-big", lambda t: t.update_many([GOOD, GOOD], [0.5, -1e300]), ValueError, ["returns[1]"]),
    ("many-row", lambda t: t.update_many([GOOD, [2.0, 0.0]], [0.5, 0.5]), ValueError, ["tasks[1]"]),
    ("n-bool", lambda t: t.sample_tasks(True), TypeError, ["n", "int"]),
    ("n-float", lambda t: t.sample_tasks(2.0), TypeError, ["n", "int"]),
    ("n-str", lambda t: t.sample_tasks("3"), TypeError, ["n", "int"]),
    ("n-negative", lambda t: t.sample_tasks(-1), ValueError, ["n"]),
]


@pytest.mark.parametrize("name", teacher_names())
def test_teacher_bad_calls_raise_and_change_nothing(name):
    t = trained(name)
    for cid, call, exc, words in TEACHER_CALLS:
        try:
            expect(lambda call=call: call(t), exc, words, obj=t)
        except AssertionError as e:
            raise AssertionError(f"{name} / {cid}: {e}") from None


def _with(state: dict, path: tuple, value) -> dict:
    s = copy.deepcopy(state)
    d = s
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value
    return s


def _first_float_array(alg: dict) -> tuple | None:
    for k, v in alg.items():
        if isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size:
            return (k,)
        if isinstance(v, dict):
            sub = _first_float_array(v)
            if sub:
                return (k, *sub)
    return None


def _nan_in(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=np.float64, copy=True)
    out.reshape(-1)[0] = np.nan
    return out


@pytest.mark.parametrize("name", teacher_names())
def test_teacher_corrupt_states_are_refused_atomically(name):
    source = trained(name, seed=1)
    state = source.state_dict()
    bad = {
        "n_updates None": _with(state, ("n_updates",), None),
        "n_updates str": _with(state, ("n_updates",), "abc"),
        "n_updates -5": _with(state, ("n_updates",), -5),
        "n_updates 1.7": _with(state, ("n_updates",), 1.7),
        "n_updates True": _with(state, ("n_updates",), True),
        "seed evil": _with(state, ("seed",), "evil"),
        "seed -1": _with(state, ("seed",), -1),
        "seed 1.5": _with(state, ("seed",), 1.5),
        "rng seed": _with(state, ("rng", "bit_generator"), "seed"),
        "rng RandomState": _with(state, ("rng", "bit_generator"), "RandomState"),
        "rng default_rng": _with(state, ("rng", "bit_generator"), "default_rng"),
        "rng not a dict": _with(state, ("rng",), "PCG64"),
        "rng garbage state": _with(state, ("rng", "state"), {"state": "x", "inc": 1}),
        "algorithm not a dict": _with(state, ("algorithm",), [1, 2]),
    }
    where = _first_float_array(state["algorithm"])
    if where is not None:
        arr = state["algorithm"]
        for k in where:
            arr = arr[k]
        bad["algorithm NaN"] = _with(state, ("algorithm", *where), _nan_in(arr))
        inf = np.array(arr, dtype=np.float64, copy=True)
        inf.reshape(-1)[-1] = np.inf
        bad["algorithm inf"] = _with(state, ("algorithm", *where), inf)
    target = trained(name, seed=2)
    before = state_of(target)
    np.random.seed(12345)
    expected_global = np.random.random()
    np.random.seed(12345)
    for label, st in bad.items():
        with pytest.raises(ValueError) as info:
            target.load_state_dict(st)
        assert state_of(target) == before, f"{name} / {label}: state changed"
        assert "state" in str(info.value), f"{name} / {label}: {info.value}"
    assert np.random.random() == expected_global, "the global numpy generator was touched"
    # and the good state still loads
    target.load_state_dict(state)
    assert state_of(target) == state_of(source)


def test_rng_from_state_accepts_exactly_the_known_bit_generators():
    for cls in BIT_GENERATORS.values():
        g = np.random.Generator(cls(7))
        state = from_json(to_json(rng_state(g)))
        assert rng_from_state(state).random() == g.random()
    for name in ("seed", "RandomState", "default_rng", "Generator", "__class__", "", None, 3):
        with pytest.raises(ValueError, match="bit_generator must be one of"):
            rng_from_state({"bit_generator": name, "state": {}})


def _riac_state():
    t = trained("riac", n=300)
    st = t.state_dict()
    assert st["algorithm"]["n_splits"] >= 1
    return t, st


def _split_region(alg) -> int:
    return int(np.flatnonzero(np.asarray(alg["split_dim"]) >= 0)[0])


@pytest.mark.parametrize("damage", ["swap-bounds", "threshold-outside", "child-bounds",
                                    "task-outside-region", "negative-count", "outside-space"])
def test_riac_inconsistent_regions_are_refused(damage):
    _, st = _riac_state()
    alg = copy.deepcopy(st["algorithm"])
    i = _split_region(alg)
    k = int(alg["split_dim"][i])
    lows, highs = np.array(alg["lows"]), np.array(alg["highs"])
    if damage == "swap-bounds":
        lows[-1], highs[-1] = highs[-1].copy(), lows[-1].copy()
        alg["lows"], alg["highs"] = lows, highs
    elif damage == "threshold-outside":
        thr = np.array(alg["threshold"])
        thr[i] = highs[i, k] + 0.5
        alg["threshold"] = thr
    elif damage == "child-bounds":
        kid = int(np.flatnonzero(np.asarray(alg["parent"]) == i)[0])
        highs[kid, k] = highs[kid, k] * 0.5 + lows[kid, k] * 0.5
        alg["highs"] = highs
    elif damage == "task-outside-region":
        tasks = np.array(alg["tasks"])
        sizes = np.asarray(alg["sizes"])
        leaf = int(np.flatnonzero((np.asarray(alg["split_dim"]) < 0) & (sizes > 0))[0])
        row = int(sizes[:leaf].sum())
        tasks[row] = np.where(lows[leaf] > 0, 0.0, 1.0)  # a corner outside the leaf
        alg["tasks"] = tasks
    elif damage == "negative-count":
        alg["n_flushes"] = -1
    elif damage == "outside-space":
        lows[-1, 0] = -0.5
        alg["lows"] = lows
    fresh = baselines.make("riac", SPACE, seed=0, **SMALL["riac"])
    before = state_of(fresh)
    with pytest.raises(ValueError, match="inconsistent state dict for RIAC"):
        fresh.load_state_dict({**st, "algorithm": alg})
    assert state_of(fresh) == before


@pytest.mark.parametrize("name", ["alp-gmm", "covar-gmm"])
@pytest.mark.parametrize("damage", ["negative-weight", "weights-sum", "asymmetric", "fit-info"])
def test_gmm_inconsistent_mixtures_are_refused(name, damage):
    t = trained(name, n=100)
    st = t.state_dict()
    alg = copy.deepcopy(st["algorithm"])
    mix = alg["mixture"]
    assert mix is not None
    w = np.array(mix["weights"], dtype=np.float64)
    if damage == "negative-weight":
        w[0], w[1] = -0.1, w[1] + w[0] + 0.1
        mix["weights"] = w
    elif damage == "weights-sum":
        mix["weights"] = w * 2
    elif damage == "asymmetric":
        c = np.array(mix["covariances"], dtype=np.float64)
        c[0, 0, 1] += 0.01
        mix["covariances"] = c
    else:
        alg["fit_info"]["n_failed"] = alg["fit_info"]["n_fits"] + 1
    fresh = baselines.make(name, SPACE, seed=0, **SMALL[name])
    before = state_of(fresh)
    with pytest.raises(ValueError, match="inconsistent state dict"):
        fresh.load_state_dict({**st, "algorithm": alg})
    assert state_of(fresh) == before


def test_rl_teacher_history_outside_the_normalised_box_is_refused():
    pytest.importorskip("torch")
    t = trained("rl-teacher", n=5)
    st = t.state_dict()
    tasks = np.array(st["algorithm"]["tasks"])
    tasks[0, 0] = 3.0
    fresh = baselines.make("rl-teacher", SPACE, seed=0)
    before = state_of(fresh)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        fresh.load_state_dict(_with(st, ("algorithm", "tasks"), tasks))
    assert state_of(fresh) == before


EMPTY = spaces.Box(np.zeros(0), np.zeros(0), dtype=np.float64)


@pytest.mark.parametrize("name", teacher_names())
def test_teacher_constructor_table(name):
    rows = [
        (lambda: baselines.make(name, EMPTY), ValueError, ["task_space", "non-empty", "(0,)"]),
        (lambda: baselines.make(name, SPACE, seed="evil"), TypeError, ["seed"]),
        (lambda: baselines.make(name, SPACE, seed=-1), ValueError, ["seed"]),
        (lambda: baselines.make(name, SPACE, seed=True), TypeError, ["seed"]),
        (lambda: baselines.make(name, SPACE, reward_bounds=(1.0, 0.0)), ValueError, ["reward_bounds"]),
        (lambda: baselines.make(name, SPACE, reward_bounds=(-1e308, 1e308)), ValueError,
         ["reward_bounds", "hi - lo"]),
        (lambda: baselines.make(name, SPACE, not_a_param=1), ValueError, ["not_a_param", "allowed"]),
        (lambda: baselines.make(name, spaces.Discrete(3)), TypeError, ["task_space", "Box"]),
    ]
    for call, exc, words in rows:
        expect(call, exc, words)


@pytest.mark.parametrize("name", teacher_names())
def test_extreme_but_allowed_returns_keep_every_teacher_working(name):
    """Returns at the door's bound (±MAX_ABS_RETURN) are digested: no refit raises, tasks
    stay finite, the state still goes through JSON; up to ±1e4 no GMM fit even fails."""
    for bound, exact in ((1e4, True), (MAX_ABS_RETURN, False)):
        t = make_small(name, 0)
        rng = np.random.default_rng(0)
        for _ in range(100):
            t.update(t.sample_task(), float(rng.choice([-bound, bound, 0.0])))
        assert np.all(np.isfinite(t.sample_tasks(200)))
        from_json(to_json(t.state_dict()))
        info = getattr(t, "_fit_info", None)
        if info is not None:
            assert info["n_fits"] == 5 and (info["n_failed"] == 0 or not exact), info


def test_reward_bounds_scaling_that_overflows_is_refused_at_update():
    t = baselines.make("alp-gmm", SPACE, seed=0, reward_bounds=(0.0, 1e-310))
    expect(lambda: t.update(GOOD, 1e10), ValueError, ["reward_bounds", "inf"], obj=t)
    assert t.n_updates == 0


# ------------------------------------------------------------------------------ JSON round trips
@pytest.mark.parametrize("name", teacher_names())
def test_every_teacher_state_round_trips_through_json_and_continues_exactly(name, tmp_path):
    t = trained(name, n=80)
    path = tmp_path / "teacher.json"
    save_json(path, t.state_dict())
    loaded = load_json(path)
    u = make_small(name, 123)
    u.load_state_dict(loaded)
    assert state_of(u) == state_of(t)
    np.testing.assert_array_equal(u.sample_tasks(20), t.sample_tasks(20))
    for _ in range(30):
        a, b = t.sample_task(), u.sample_task()
        np.testing.assert_array_equal(a, b)
        t.update(a, 0.3)
        u.update(b, 0.3)
    assert state_of(u) == state_of(t)


def test_toy_student_states_round_trip_through_json(tmp_path):
    s = ToyStudent(n_dims=2, cubes_per_dim=10, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(500):
        s.run_episode(rng.random(2) * 0.3)
    save_json(tmp_path / "toy.json", s.state_dict())
    s2 = ToyStudent(n_dims=2, cubes_per_dim=10, seed=0)
    s2.load_state_dict(load_json(tmp_path / "toy.json"))
    assert state_of(s2) == state_of(s)
    v = VectorToyStudent(4, n_dims=2, cubes_per_dim=10, seed=0)
    v.run_episodes_batch(rng.random((4, 2)) * 0.2)
    save_json(tmp_path / "vtoy.json", v.state_dict())
    v2 = VectorToyStudent(4, n_dims=2, cubes_per_dim=10, seed=0)
    v2.load_state_dict(load_json(tmp_path / "vtoy.json"))
    assert state_of(v2) == state_of(v)


def test_load_json_names_the_file_for_garbage_bytes_and_bad_json(tmp_path):
    for content in (b"\xff\xfe\x00garbage\x80", b'{"a": ', b"\x00\x00", b"[1, 2"):
        p = tmp_path / "teacher.json"
        p.write_bytes(content)
        with pytest.raises(ValueError, match="teacher.json"):
            load_json(p)
    p.write_text('{"x": {"__ndarray__": [1, 2, 3], "dtype": "float64", "shape": [2]}}')
    with pytest.raises(ValueError, match="teacher.json.*shape"):
        load_json(p)


# ------------------------------------------------------------------------------ spaces
def test_check_return_and_returns_table():
    for value, exc in (("1.5", TypeError), (True, TypeError), (np.bool_(True), TypeError),
                       (None, TypeError), ([1.0], TypeError), (np.array([1.0]), TypeError),
                       (float("nan"), ValueError), (np.inf, ValueError)):
        with pytest.raises(exc, match="r_name"):
            check_return(value, "r_name")
    assert check_return(np.float32(1.5), "r") == 1.5
    assert check_return(np.array(2.0), "r") == 2.0
    assert check_return(3, "r") == 3.0
    for values, exc in ((["1", "2"], TypeError), ([True, False], TypeError),
                        ([1.0, np.nan], ValueError), ([1.0], ValueError)):
        with pytest.raises(exc, match="rs"):
            check_returns(values, 2, "rs")


# ------------------------------------------------------------------------------ toy students
def test_toy_student_bad_tasks_raise_and_change_nothing():
    s = ToyStudent(n_dims=2, cubes_per_dim=10, seed=0)
    for _ in range(50):
        s.run_episode([0.05, 0.05])
    rows = [
        (lambda: s.run_episode(["0.5", "0.5"]), TypeError, ["task", "strings"]),
        (lambda: s.run_episode([True, False]), TypeError, ["task", "bools"]),
        (lambda: s.run_episode(np.array([True, False])), TypeError, ["task", "bools"]),
        (lambda: s.run_episode([0.5]), ValueError, ["task", "shape"]),
        (lambda: s.run_episode([1.5, 0.5]), ValueError, ["task", "outside"]),
        (lambda: s.run_episode([np.nan, 0.5]), ValueError, ["task", "finite"]),
        (lambda: s.run_episodes([["0.1", "0.1"]]), TypeError, ["tasks"]),
        (lambda: s.run_episodes([[True, True]]), TypeError, ["tasks"]),
        (lambda: s.evaluate([["0.1", "0.1"]]), TypeError, ["tasks"]),
        (lambda: s.load_state_dict({**s.state_dict(), "n_episodes": "abc"}), ValueError, ["n_episodes"]),
        (lambda: s.load_state_dict({**s.state_dict(), "n_episodes": -3}), ValueError, ["n_episodes"]),
        (lambda: s.load_state_dict({**s.state_dict(), "rng": {"bit_generator": "seed"}}),
         ValueError, ["bit_generator"]),
    ]
    for call, exc, words in rows:
        expect(call, exc, words, obj=s)
    assert s.n_episodes == 50


def test_vector_toy_student_bad_tasks_raise_and_change_nothing():
    v = VectorToyStudent(3, n_dims=2, cubes_per_dim=10, seed=0)
    v.run_episodes_batch(np.full((3, 2), 0.05))
    rows = [
        (lambda: v.run_episodes_batch([["0.1", "0.1"]] * 3), TypeError, ["tasks"]),
        (lambda: v.run_episodes_batch(np.ones((3, 2), bool)), TypeError, ["tasks", "bools"]),
        (lambda: v.run_episodes_batch(np.full((2, 2), 0.1)), ValueError, ["tasks", "shape"]),
        (lambda: v.run_episodes_batch(np.full((3, 2), 1.5)), ValueError, ["outside"]),
        (lambda: v.run_episodes_batch(np.full((3, 2), np.nan)), ValueError, ["finite"]),
    ]
    for call, exc, words in rows:
        expect(call, exc, words, obj=v)


# ------------------------------------------------------------------------------ envs
def _env_state(env) -> tuple:
    u = env.unwrapped
    task = None if u.task is None else u.task.tolist()
    return task, json.dumps(u.np_random.bit_generator.state, default=int)


def _point_mass():
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    return PointMassReachEnv(max_episode_steps=5)


def _stump():
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    return StumpTracksEnv()


def _hexagon():
    from teacher_student_env.envs.walkers.hexagon_tracks import HexagonTracksEnv

    return HexagonTracksEnv()


ENVS = {"point_mass": _point_mass, "stump_tracks": _stump, "hexagon_tracks": _hexagon}


@pytest.mark.parametrize("env_name", list(ENVS))
def test_env_bad_tasks_and_actions(env_name):
    pytest.importorskip("Box2D")
    env = ENVS[env_name]()
    d = env.unwrapped.task_space.shape[0]
    n_act = env.action_space.shape[0]
    expect(lambda: env.step(np.zeros(n_act)), RuntimeError, ["reset"])
    low = env.unwrapped.task_space.low
    env.reset(seed=0, options={"task": low})
    before = _env_state(env)
    tasks = [
        (["1"] * d, TypeError, ["task", "strings"]),
        ([True] * d, TypeError, ["task", "bools"]),
        ([0.0] * (d + 1), ValueError, ["task", "shape"]),
        ([np.nan] * d, ValueError, ["task", "finite"]),
        (low - 1.0, ValueError, ["task", "outside"]),
    ]
    for task, exc, words in tasks:
        expect(lambda task=task: env.reset(options={"task": task}), exc, words)
        assert _env_state(env) == before, f"{env_name}: a rejected reset changed the env"
    expect(lambda: env.reset(options=[1, 2]), ValueError, ["options"])
    actions = [
        (np.array([np.inf] + [0.0] * (n_act - 1)), ValueError, ["action", "finite"]),
        (np.array([np.nan] + [0.0] * (n_act - 1)), ValueError, ["action"]),
        (np.zeros(n_act + 1), ValueError, ["action", "shape"]),
        (["0.1"] * n_act, TypeError, ["action"]),
        ([True] * n_act, TypeError, ["action"]),
    ]
    if n_act % 2 == 0:
        actions.append((np.zeros((2, n_act // 2)), ValueError, ["action", "shape"]))
    for action, exc, words in actions:
        expect(lambda action=action: env.step(action), exc, words)
    # after the episode ends every env refuses step() until reset()
    if env_name == "point_mass":
        for _ in range(5):
            _, _, term, trunc, _ = env.step(np.zeros(n_act))
        assert trunc
    else:
        env.unwrapped._world.hull_contact = lambda: True  # make the walker fall now
        _, r, term, trunc, _ = env.step(np.zeros(n_act))
        assert term and r == -100.0
    expect(lambda: env.step(np.zeros(n_act)), RuntimeError, ["episode is over", "reset"])
    env.reset(seed=1)
    env.step(np.zeros(n_act))  # reset() makes it steppable again
    env.close()


def test_point_mass_task_bounds_table():
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    for bounds, exc, words in (([[0, 1]], ValueError, ["task_bounds", "pair"]),
                               (([0, 0], [5]), ValueError, ["task_bounds high", "2 entries"]),
                               (([0, 0], [5, 6, 7]), ValueError, ["task_bounds high"]),
                               ((["a", 0], [5, 6]), TypeError, ["task_bounds low"]),
                               (([0, 0], [5, np.nan]), ValueError, ["task_bounds high", "finite"]),
                               (([3, 0], [1, 6]), ValueError, ["low[0]"]),
                               (([-1, 0], [1, 6]), ValueError, ["non-negative"]),
                               (5, ValueError, ["task_bounds"])):
        expect(lambda bounds=bounds: PointMassReachEnv(task_bounds=bounds), exc, words)


def test_parametric_env_refuses_an_empty_task_space():
    from teacher_student_env.envs.parametric import get_task_space

    class Empty:
        task_space = EMPTY

    expect(lambda: get_task_space(Empty()), ValueError, ["non-empty", "(0,)"])


# ------------------------------------------------------------------------------ views
def test_teacher_student_env_renders_right_after_reset():
    pytest.importorskip("Box2D")
    from teacher_student_env.envs.teacher_student import TeacherStudentEnv
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    env = TeacherStudentEnv(StumpTracksEnv, render_mode="rgb_array", max_student_episodes=2)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    env.step(np.zeros(2))  # the teacher's task
    frame2 = env.render()
    assert frame2.shape == frame.shape and not np.array_equal(frame, frame2)
    env.close()


def test_views_bad_teacher_actions():
    from teacher_student_env.envs.teacher_env import TeacherEnv
    from teacher_student_env.envs.teacher_student import TeacherStudentEnv

    tenv = TeacherEnv(ToyStudent(seed=0), max_episodes=10, seed=0)
    tenv.reset(seed=0)
    aec = TeacherStudentEnv("teacher_student_env/PointMassReach-v0", max_student_episodes=3, seed=0)
    aec.reset(seed=0)
    for action, exc, words in ((["0.1", "0.1"], TypeError, ["teacher action"]),
                               ([True, False], TypeError, ["teacher action"]),
                               ([0.1], ValueError, ["teacher action", "shape"]),
                               ([np.nan, 0.0], ValueError, ["teacher action", "finite"]),
                               ([2.0, 0.0], ValueError, ["teacher action", "clip_actions"])):
        before = to_json(tenv.student.state_dict())
        expect(lambda action=action: tenv.step(action), exc, words)
        assert to_json(tenv.student.state_dict()) == before
        expect(lambda action=action: aec.step(action), exc, words)
        assert aec.agent_selection == "teacher"


def test_vector_toy_teacher_env_bad_actions():
    from teacher_student_env.envs.vector_toy import VectorToyTeacherEnv

    env = VectorToyTeacherEnv(4, budget=10, seed=0)
    env.reset(seed=0)
    before = to_json(env.students.state_dict())
    for actions, exc, words in (([["0.1", "0.1"]] * 4, TypeError, ["actions"]),
                                (np.ones((4, 2), bool), TypeError, ["actions", "bools"]),
                                (np.zeros((3, 2)), ValueError, ["actions", "shape"]),
                                (np.full((4, 2), np.nan), ValueError, ["actions", "finite"]),
                                (np.full((4, 2), 2.0), ValueError, ["actions[0]", "clip_actions"])):
        expect(lambda actions=actions: env.step(actions), exc, words)
        assert to_json(env.students.state_dict()) == before


def test_curriculum_wrapper_bad_task_option():
    import gymnasium as gym

    from teacher_student_env.envs.curriculum import CurriculumWrapper

    teacher = baselines.make("random", make_task_space([0.0, 0.0], [5.0, 6.0]), seed=0)
    env = CurriculumWrapper(gym.make("teacher_student_env/PointMassReach-v0"), teacher)
    for task, exc in ((["1", "1"], TypeError), ([True, True], TypeError), ([np.nan, 0], ValueError)):
        expect(lambda task=task: env.reset(options={"task": task}), exc, ['options["task"]'],
               obj=teacher)


# ------------------------------------------------------------------------------ students
def test_sac_student_bad_tasks_change_nothing():
    pytest.importorskip("torchrl")
    from teacher_student_env.students import SACStudent

    s = SACStudent("teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(8, 8),
                   batch_size=8, random_steps=5, update_after=8, update_every=5)
    rng_before = json.dumps(s.rng.bit_generator.state, default=int)
    for task, exc in ((["1", "1"], TypeError), ([True, True], TypeError), ([1.0], ValueError),
                      ([np.nan, 0.0], ValueError)):
        with pytest.raises(exc, match="task"):
            s.run_episode(task)
    with pytest.raises(TypeError, match="tasks"):
        s.evaluate([["1", "1"]])
    assert json.dumps(s.rng.bit_generator.state, default=int) == rng_before


def test_saved_json_gets_the_umask_permissions_and_leaves_no_temp_file(tmp_path):
    # mkstemp made every checkpoint/config/result JSON 0600 while the logs beside them were
    # 0644: unreadable to a colleague or another node sharing the results directory
    old = os.umask(0o022)
    try:
        save_json(tmp_path / "a.json", {"x": 1})
        log = tmp_path / "log.jsonl"
        log.write_text("{}\n")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644 == log.stat().st_mode & 0o777
    save_json(tmp_path / "a.json", {"x": 2})  # overwrite in place
    assert json.loads((tmp_path / "a.json").read_text()) == {"x": 2}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "log.jsonl"]
