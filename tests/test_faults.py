"""The standing fault suite: one table of bad inputs per public entry point.

Each row gives a call, the error type it must raise, words its message must hold, and the
suite checks that the object's state is exactly what it was (``state_dict()`` before == after,
the generator included). The promises are written down in ``docs/errors.md``; the crash and
resume tests of ``tse bench`` are in ``tests/experiments/test_faults_bench.py``.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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
         "robust-plr": {"buffer_size": 20, "score": "learning_progress"},
         "accel": {"buffer_size": 20, "score": "learning_progress"},
         "plr": {"buffer_size": 20, "score": "learning_progress"},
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
    ("return-1e308", lambda t: t.update(GOOD, 1e308), ValueError, ["episodic_return", "return_bounds"]),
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
        (lambda: baselines.make(name, SPACE, return_bounds=(1.0, 0.0)), ValueError, ["return_bounds"]),
        (lambda: baselines.make(name, SPACE, return_bounds=(-1e308, 1e308)), ValueError,
         ["return_bounds", "hi - lo"]),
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
    t = baselines.make("alp-gmm", SPACE, seed=0, return_bounds=(0.0, 1e-310))
    expect(lambda: t.update(GOOD, 1e10), ValueError, ["return_bounds", "inf"], obj=t)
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

    env = TeacherStudentEnv(StumpTracksEnv, render_mode="rgb_array", max_episodes=2)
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
    aec = TeacherStudentEnv("teacher_student_env/PointMassReach-v0", max_episodes=3, seed=0)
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
    from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

    env = VectorToyTeacherEnv(4, max_episodes=10, seed=0)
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


# ------------------------------------------------------------------------------ run directories
# (issue 28: one writer, checked checkpoints, kills at any point, disk full, read-only, corrupt
# files; the kill tests fork `tse train` children from tests/_fork_server.py)
REPO = Path(__file__).resolve().parents[1]
TOY = ["train", "--env", "toy", "--student", "toy", "--teacher", "random", "--no-progress"]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _cli(capsys, *args) -> tuple[int, str]:
    from teacher_student_env.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out + cap.err


def _toy_run(tmp_path, capsys, steps: int = 40) -> tuple[Path, list[str]]:
    out = tmp_path / "r"
    args = [*TOY, "--eval-every", "10", "--checkpoint-every", "20", "--out", str(out)]
    rc, text = _cli(capsys, *args, "--steps", steps)
    assert rc == 0, text
    return out, args


def _strip(records):
    return [{k: v for k, v in r.items() if k not in ("time", "duration")} for r in records]


def _end_state(out: Path) -> tuple:
    """The logs (without clock times) and the last checkpoint's teacher and student states."""
    from teacher_student_env.run import latest_checkpoint, read_jsonl
    from teacher_student_env.run.driver import read_config
    from teacher_student_env.run.files import read_checkpoint

    state, tstate, sstate, _ = read_checkpoint(latest_checkpoint(out), read_config(out)["run_id"])
    return (_strip(read_jsonl(out / "episodes.jsonl")), _strip(read_jsonl(out / "evals.jsonl")),
            state["steps"], state["episodes"], to_json(tstate), to_json(sstate))


class ForkServer:
    """tests/_fork_server.py: forks `tse` children on demand (see its docstring)."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(REPO / "tests" / "_fork_server.py")], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"})
        assert self.proc.stdout.readline().strip() == "ready"

    def start(self, argv, die_at: int | None = None, trace: Path | None = None) -> int:
        cmd = {"argv": [str(a) for a in argv], "die_at": die_at,
               "trace": None if trace is None else str(trace)}
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        return int(self.proc.stdout.readline())

    def wait(self) -> int:
        return int(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture
def scratch(tmp_path):
    """A scratch directory in memory when the machine has one (/dev/shm): the kill tests
    check what lands in a run directory, not how fast a disk syncs."""
    import shutil
    import tempfile

    shm = Path("/dev/shm")
    if not (shm.is_dir() and os.access(shm, os.W_OK)):
        yield tmp_path
        return
    path = Path(tempfile.mkdtemp(prefix="tse-faults-", dir=shm))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def forks():
    server = ForkServer()
    yield server
    server.close()


def _wait_for(cond, what: str, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while not cond():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


def test_a_second_writer_is_refused_naming_the_holder_and_a_stale_lock_is_taken_over(
        tmp_path, capsys, forks):
    # issue 28, item 1: two `tse train --resume` on one directory corrupted its log for good
    from teacher_student_env.run import latest_checkpoint, read_jsonl
    from teacher_student_env.run.lock import lock_holder

    out = tmp_path / "r"
    args = [*TOY, "--eval-every", "1000", "--checkpoint-every", "100", "--out", out]
    pid = forks.start([*args, "--steps", 10**7])
    try:
        _wait_for(lambda: (out / "checkpoints" / "latest.json").exists(), "a first checkpoint")
        rc, text = _cli(capsys, *args, "--steps", 10**7)  # a fresh run: this is a run already
        assert rc == 2 and str(out) in text and "Traceback" not in text, text
        # a second writer (a budget it would reach at once: without the lock, it would finish)
        done = int(latest_checkpoint(out).name.split("-")[1])
        rc, text = _cli(capsys, *args, "--steps", done + 5, "--resume")
        assert rc == 2 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
        assert str(out) in text and f"locked by process {pid}" in text, text
    finally:
        os.kill(pid, signal.SIGKILL)
        assert forks.wait() == -signal.SIGKILL
    assert lock_holder(out / ".lock") == pid  # a stale lock: its holder is dead
    done = int(latest_checkpoint(out).name.split("-")[1])
    rc, text = _cli(capsys, *args, "--steps", done + 50, "--resume")
    assert rc == 0, text
    episodes = read_jsonl(out / "episodes.jsonl")
    assert [e["episode"] for e in episodes] == list(range(1, done + 51))  # no line twice
    assert not (out / ".lock").exists()


def _loop_edit(fn):
    def damage(out: Path, ckpt: Path) -> None:
        p = ckpt / "loop.json"
        data = json.loads(p.read_text())
        fn(data, out)
        p.write_text(json.dumps(data))
    return damage


def _logs(d):
    return d["state"]["callbacks"]["logs"]


def _line_end(path: Path, n: int) -> int:
    """The byte offset just after line n of a log."""
    return sum(len(line) + 1 for line in path.read_bytes().split(b"\n")[:n])


def _rename_ckpt(out: Path, ckpt: Path) -> None:
    new = ckpt.with_name("ckpt-000000000030")
    ckpt.rename(new)
    (out / "checkpoints" / "latest.json").write_text(json.dumps(
        {"checkpoint": new.name, "step": 30, "run_id": json.loads((new / "loop.json").read_text())
         ["run_id"]}))


CKPT_DAMAGE = [
    # issue 28, item 2: a loop.json without its log offsets truncated the whole log to 0
    ("no-log-offsets", _loop_edit(lambda d, o: d["state"]["callbacks"].pop("logs")),
     ["loop.json", "logs"]),
    ("no-episodes-offset", _loop_edit(lambda d, o: _logs(d).pop("episodes")),
     ["loop.json", "episodes"]),
    ("offset-str", _loop_edit(lambda d, o: _logs(d).__setitem__("episodes", "0")),
     ["loop.json", "episodes"]),
    ("offset-mid-line", _loop_edit(lambda d, o: _logs(d).__setitem__("episodes",
                                                                     _logs(d)["episodes"] - 3)),
     ["episodes.jsonl", "line"]),
    ("offset-earlier-line", _loop_edit(lambda d, o: _logs(d).__setitem__(
        "episodes", _line_end(o / "episodes.jsonl", 20))), ["episodes.jsonl", "40"]),
    ("evals-offset-earlier-line", _loop_edit(lambda d, o: _logs(d).__setitem__(
        "evals", _line_end(o / "evals.jsonl", 2))), ["evals.jsonl"]),
    # item 4: counters cross-checked against the header, the directory name and the logs
    ("negative-offset", _loop_edit(lambda d, o: _logs(d).__setitem__("episodes", -5)),
     ["loop.json", "episodes", "-5"]),
    ("steps-1e12", _loop_edit(lambda d, o: d["state"].__setitem__("steps", 10**12)),
     ["loop.json", "steps"]),
    ("episodes-off-by-one", _loop_edit(lambda d, o: d["state"].__setitem__("episodes", 39)),
     ["episodes"]),
    ("header-step", _loop_edit(lambda d, o: d.__setitem__("step", 30)), ["loop.json", "step"]),
    ("no-steps", _loop_edit(lambda d, o: d["state"].pop("steps")), ["loop.json", "steps"]),
    ("no-checkpointer-state", _loop_edit(lambda d, o: d["state"]["callbacks"].pop("checkpoints")),
     ["loop.json", "checkpoints"]),
    ("next-eval-str", _loop_edit(lambda d, o: d["state"]["callbacks"]["evaluation"].__setitem__(
        "next_eval", "x")), ["loop.json", "next_eval"]),
    ("directory-name", _rename_ckpt, ["ckpt-000000000030", "40"]),
    ("no-student-file", _loop_edit(lambda d, o: d.pop("student_file")),
     ["loop.json", "student_file"]),
    ("no-pointer", lambda o, c: (o / "checkpoints" / "latest.json").unlink(),
     ["latest.json", "missing", "2 checkpoints"]),
    ("pointer-outside", lambda o, c: (o / "checkpoints" / "latest.json").write_text(
        json.dumps({"checkpoint": "../../x", "step": 40})), ["latest.json", "../../x"]),
    ("pointer-step", lambda o, c: (o / "checkpoints" / "latest.json").write_text(
        json.dumps({"checkpoint": c.name, "step": 20})), ["latest.json", "step", "20"]),
    # item 5: a refused resume rewrote config.json (total_steps 4000)
    ("teacher-garbage", lambda o, c: (c / "teacher.json").write_text("{nope"), ["teacher.json"]),
]


@pytest.mark.parametrize("damage", CKPT_DAMAGE, ids=[d[0] for d in CKPT_DAMAGE])
def test_a_resume_from_a_damaged_checkpoint_is_refused_and_writes_nothing(tmp_path, capsys, damage):
    from teacher_student_env.run import latest_checkpoint

    _, fn, words = damage
    out, args = _toy_run(tmp_path, capsys)
    fn(out, latest_checkpoint(out))
    before = _files(out)
    rc, text = _cli(capsys, *args, "--steps", 4000, "--resume")
    assert rc == 2 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    for w in words:
        assert w in text, (w, text)
    assert _files(out) == before  # config.json and the logs byte-identical, nothing added


def test_a_kill_at_any_file_operation_leaves_a_usable_run_directory(scratch, capsys, forks):
    # issue 28, item 3 (a kill between test_set.json and config.json left a directory that
    # neither --resume nor a fresh run accepted) and item 9 (an interrupted pruning left a
    # half-deleted checkpoint directory for ever): a child dies at its k-th file operation,
    # for every k of its first moments and of a pruning, then --resume must finish it as an
    # uninterrupted run would and leave no leftovers
    args = [*TOY, "--eval-every", "10", "--checkpoint-every", "10", "--steps", "30"]
    rc, text = _cli(capsys, *args, "--out", scratch / "clean")
    assert rc == 0, text
    clean = _end_state(scratch / "clean")
    # the file operations of the whole run, traced by a child that is not killed
    forks.start([*args, "--out", scratch / "traced"], trace=scratch / "ops.txt")
    assert forks.wait() == 0
    ops = [line.split(" ", 2) for line in (scratch / "ops.txt").read_text().splitlines()]
    first = next(int(k) for k, name, path in ops if name == "replace" and "/.latest.json." in path)
    pruning = [int(k) for k, name, path in ops if ".deleting" in path or (
        name == "rename" and "/checkpoints/ckpt-" in path)]
    # every point of the first moments (up to the first checkpoint made current), then every
    # point of a pruning (rename, then the deletion) and the last operations of the run
    first_moments = list(range(1, first + 2))
    rest = sorted({*range(pruning[0], pruning[-1] + 2), *range(len(ops) - 3, len(ops) + 1)}
                  - set(first_moments)) if pruning else []
    for k in first_moments + [None] + rest:
        if k is None:
            assert pruning, "the run never pruned a checkpoint by renaming it first"
            continue
        out = scratch / f"k{k}"
        forks.start([*args, "--out", out], die_at=k)
        assert forks.wait() == 17, k
        rc, text = _cli(capsys, *args, "--out", out, "--resume")
        assert rc == 0, (k, text)
        assert _end_state(out) == clean, k
        root = out / "checkpoints"
        left = sorted(p.name for p in root.iterdir())
        assert left == ["ckpt-000000000020", "ckpt-000000000030", "latest.json"], (k, left)
        for ckpt in root.glob("ckpt-*"):
            assert {"loop.json", "teacher.json", "student.json"} <= {p.name for p in ckpt.iterdir()}
        assert sorted(p.name for p in out.iterdir()) == [
            "checkpoints", "config.json", "episodes.jsonl", "evals.jsonl", "test_set.json"], k


def test_tse_train_killed_at_random_times_resumes_to_the_uninterrupted_run(scratch, capsys, forks):
    # standing check: SIGKILL / SIGTERM / SIGINT at random moments, then --resume
    args = [*TOY, "--eval-every", "500", "--checkpoint-every", "100", "--steps", "3000"]
    rc, text = _cli(capsys, *args, "--out", scratch / "clean")
    assert rc == 0, text
    whole = (scratch / "clean" / "episodes.jsonl").stat().st_size
    out = scratch / "killed"
    log = out / "episodes.jsonl"
    rng = np.random.default_rng(28)
    sigs = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT)
    codes = []

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)  # (the fork server reaps its children at once)
        except ProcessLookupError:
            return False
        return True

    for i in range(12):
        start = log.stat().st_size if log.exists() else 0
        pid = forks.start([*args, "--out", out, "--resume"])
        # a random moment, measured in the run's progress (not in seconds: the machine is busy)
        target = start + float(rng.uniform(0.05, 0.4)) * whole
        deadline = time.time() + 60
        while alive(pid) and (not log.exists() or log.stat().st_size < target):
            assert time.time() < deadline, "the run made no progress"
            time.sleep(0.001)
        time.sleep(float(rng.uniform(0.0, 0.01)))
        try:
            os.kill(pid, sigs[i % 3])
        except ProcessLookupError:
            pass
        codes.append(forks.wait())
        if codes[-1] == 0:
            break
    assert sum(c != 0 for c in codes) >= 2, codes  # killed several times before it finished
    rc, text = _cli(capsys, *args, "--out", out, "--resume")
    assert rc == 0, text
    assert _end_state(out) == _end_state(scratch / "clean"), codes


def test_disk_full_during_a_checkpoint_is_one_line_and_leaves_no_temporary_files(
        tmp_path, capsys, monkeypatch):
    # issue 28, item 14: OSError(ENOSPC) was a traceback and left .ckpt-*.tmp behind
    import errno

    args = [*TOY, "--eval-every", "10", "--checkpoint-every", "10", "--steps", "40"]
    real_fsync = os.fsync
    calls = {"n": 0}

    def fsync(fd):
        if "/checkpoints/." in os.readlink(f"/proc/self/fd/{fd}"):
            calls["n"] += 1
            if calls["n"] > 4:  # the second checkpoint
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "r"
    rc, text = _cli(capsys, *args, "--out", out)
    assert rc == 1 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    assert "No space left on device" in text and "tse train" in text
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        "ckpt-000000000010", "latest.json"]
    monkeypatch.setattr(os, "fsync", real_fsync)
    rc, text = _cli(capsys, *args, "--out", out, "--resume")
    assert rc == 0, text
    rc, text = _cli(capsys, *args, "--out", tmp_path / "clean")
    assert _end_state(out) == _end_state(tmp_path / "clean")


def _read_only(monkeypatch, root: Path) -> None:
    """Writes under ``root`` fail as on a read-only file system (the tests run as root, for
    whom chmod does not stop writes)."""
    import errno

    real_open, real_mkdir = os.open, os.mkdir

    def guarded(path, *args, **kwargs):
        if str(path).startswith(str(root)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    def fake_open(path, flags, *args, **kwargs):
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            guarded(path)
        return real_open(path, flags, *args, **kwargs)

    def fake_mkdir(path, *args, **kwargs):
        guarded(path)
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake_open)
    monkeypatch.setattr(os, "mkdir", fake_mkdir)


def test_a_read_only_run_directory_is_one_line_and_evaluate_checks_before_it_evaluates(
        tmp_path, capsys, monkeypatch):
    # issue 28, item 14: `tse evaluate` ran the whole evaluation, then failed to write its file
    from teacher_student_env import evaluation

    out, args = _toy_run(tmp_path, capsys)
    before = _files(out)
    calls = []
    real = evaluation.evaluate
    monkeypatch.setattr(evaluation, "evaluate", lambda *a, **k: calls.append(1) or real(*a, **k))
    _read_only(monkeypatch, out)
    rc, text = _cli(capsys, "evaluate", out)
    assert rc == 1 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    assert str(out) in text and "Read-only file system" in text
    assert calls == []  # refused before evaluating
    rc, text = _cli(capsys, *args, "--steps", 60, "--resume")
    assert rc == 1 and "Traceback" not in text and "Read-only file system" in text, text
    assert _files(out) == before


def test_a_dangling_symlink_as_out_is_refused_in_one_line(tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere" / "run")
    rc, text = _cli(capsys, *TOY, "--steps", 20, "--out", link)
    assert rc == 2 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    assert "link" in text and "symbolic link" in text
    assert not (tmp_path / "nowhere").exists()


CONFIG_DAMAGE = [
    # issue 28, item 15: KeyError, AttributeError and OverflowError tracebacks
    ("no-checkpoint_every", lambda d: d.pop("checkpoint_every"), "checkpoint_every"),
    ("no-teacher", lambda d: d.pop("teacher"), "teacher"),
    ("no-run_id", lambda d: d.pop("run_id"), "run_id"),
    ("teacher-str", lambda d: d.__setitem__("teacher", "x"), "teacher"),
    ("student-no-class", lambda d: d.__setitem__("student", {}), "student"),
    ("every-inf", lambda d: d.__setitem__("checkpoint_every", float("inf")), "checkpoint_every"),
    ("every-str", lambda d: d.__setitem__("checkpoint_every", "20"), "checkpoint_every"),
    ("threshold-str", lambda d: d.__setitem__("threshold", "abc"), "threshold"),
    ("no-spec", lambda d: d.pop("spec"), "spec"),
    ("spec-total-str", lambda d: d["spec"].__setitem__("total_steps", "abc"), "total_steps"),
]


@pytest.mark.parametrize("damage", CONFIG_DAMAGE, ids=[d[0] for d in CONFIG_DAMAGE])
def test_a_corrupt_config_json_names_the_file_and_the_field_everywhere(tmp_path, capsys, damage):
    from teacher_student_env.run import load_run

    _, fn, field = damage
    out, args = _toy_run(tmp_path, capsys)
    data = json.loads((out / "config.json").read_text())
    fn(data)
    (out / "config.json").write_text(json.dumps(data))
    before = _files(out)
    for cmd in ([*args, "--steps", 60, "--resume"], ["evaluate", out]):
        rc, text = _cli(capsys, *cmd)
        assert rc == 2 and "Traceback" not in text and len(text.strip().splitlines()) == 1, text
        assert "config.json" in text and field in text, (cmd, text)
    with pytest.raises(ValueError, match=f"config.json.*{field}"):
        load_run(out)
    assert _files(out) == before


@pytest.mark.parametrize("bad, words", [
    ({"__ndarray__": [1000], "dtype": "int8", "shape": [1]}, ["int8", "bad"]),
    ({"__ndarray__": ["1.5"], "dtype": "float64", "shape": [1]}, ["float64", "bad"]),
    ({"__ndarray__": [True], "dtype": "int64", "shape": [1]}, ["int64", "bad"]),
    ({"__ndarray__": [1.0], "dtype": "float64", "shape": [1], "x": float("inf")}, ["bad"]),
    ({"y": float("nan")}, ["bad.y", "finite"]),
])
def test_a_corrupt_array_in_a_teacher_file_names_the_file_and_the_field(
        tmp_path, capsys, bad, words):
    # issue 28, item 15: an int8 overflow raised OverflowError with no file name
    from teacher_student_env.run import latest_checkpoint

    out, _ = _toy_run(tmp_path, capsys)
    path = latest_checkpoint(out) / "teacher.json"
    data = json.loads(path.read_text())
    data["state"]["bad"] = bad
    path.write_text(json.dumps(data))
    rc, text = _cli(capsys, "evaluate", out)
    assert rc == 2 and "Traceback" not in text, text
    for w in ["teacher.json", *words]:
        assert w in text, (w, text)


def test_a_config_toml_with_a_string_budget_names_the_field(tmp_path, capsys):
    # issue 28, item 16: "invalid literal for int()" without the field
    toml = tmp_path / "run.toml"
    toml.write_text('env = "toy"\nteacher = "random"\nstudent = "toy"\ntotal_steps = "abc"\n')
    rc, text = _cli(capsys, "train", "--config", toml, "--out", tmp_path / "r", "--no-progress")
    assert rc == 2 and "total_steps" in text and "Traceback" not in text, text
    assert not (tmp_path / "r").exists()


def test_load_run_and_evaluate_while_training_prunes_read_the_newer_checkpoint(
        tmp_path, capsys, monkeypatch):
    # issue 28, item 17: a just-pruned checkpoint was "not readable JSON (No such file)"
    import teacher_student_env.run.load as load_module
    from teacher_student_env.run import load_run, train

    out, _ = _toy_run(tmp_path, capsys)

    def train_on(total: int) -> None:  # another process's training goes on and prunes
        train(load_run(out).spec.replace(total_steps=total), out, resume=True, progress=False)

    loaded = load_run(out)
    assert loaded.checkpoint.name == "ckpt-000000000040"
    train_on(100)
    assert not (out / "checkpoints" / "ckpt-000000000040").exists()
    loaded.student  # noqa: B018 (loads the objects)
    assert loaded.checkpoint.name == "ckpt-000000000100"
    real_build = load_module.build_run
    done = []

    def build_then_prune(spec):
        if not done:
            done.append(1)
            train_on(160)
        return real_build(spec)

    monkeypatch.setattr(load_module, "build_run", build_then_prune)
    rc, text = _cli(capsys, "evaluate", out, "--json")
    assert rc == 0, text
    assert json.loads(text.strip().splitlines()[-1])["checkpoint"] == "ckpt-000000000160"
