"""SACStudent and TorchRLStudent: learning, the Student protocol, state and validation."""

from __future__ import annotations

import copy
import io
import runpy
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

import teacher_student_env  # noqa: F401  (registers the env ids)
from teacher_student_env import Student
from teacher_student_env.students import SACStudent, TorchRLStudent

PM = "teacher_student_env/PointMassReach-v0"
ROOT = Path(__file__).resolve().parents[2]
SMALL = {"hidden_sizes": (32, 32), "batch_size": 32, "random_steps": 50, "update_after": 32,
         "update_every": 5}


def small_student(seed: int = 0, **kw) -> SACStudent:
    params = {**SMALL, **kw}
    return SACStudent(PM, seed=seed, **params)


def easy_tasks(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.5, 2.5, n), rng.uniform(0.0, 2.0, n)])


def random_policy_returns(tasks: np.ndarray) -> np.ndarray:
    env = gym.make(PM)
    env.action_space.seed(0)
    out = []
    for i, task in enumerate(tasks):
        env.reset(seed=i, options={"task": task})
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.action_space.sample())
            total += r
            done = term or trunc
        out.append(total)
    return np.asarray(out)


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_sac_learns_point_mass_reach(precision):
    """A real learning check: 1500 steps raise the return far above a random policy's."""
    student = SACStudent(
        PM, seed=0, hidden_sizes=(64, 64), batch_size=128, lr=3e-3,
        random_steps=500, update_after=256, update_every=1, precision=precision,
    )
    train_tasks = easy_tasks(20, 0)
    rng = np.random.default_rng(1)
    while student.total_steps < 1500:
        student.run_episode(train_tasks[rng.integers(len(train_tasks))])
    test_tasks = easy_tasks(20, 2)
    learned = student.evaluate(test_tasks).mean()
    random_mean = random_policy_returns(test_tasks).mean()
    assert learned > random_mean + 40.0, (learned, random_mean)


def test_is_a_student_and_counts_steps():
    s = small_student()
    assert isinstance(s, Student)
    assert s.task_space.shape == (2,)
    r = s.run_episode(np.array([1.0, 1.0]))
    assert np.isfinite(r)
    assert s.last_episode_length == 100 == s.total_steps
    assert s.n_episodes == 1
    # updates: every 5 steps once 32 transitions are stored -> steps 35, 40, ..., 100
    assert s.n_updates == len(range(35, 101, 5))


def test_paper_defaults():
    d = SACStudent.default_hyperparameters()
    assert d["hidden_sizes"] == [400, 300]
    assert d["alpha"] == 0.005 and d["lr"] == 1e-3 and d["gamma"] == 0.99
    assert d["polyak"] == 0.995 and d["batch_size"] == 1000
    assert d["buffer_size"] == 2_000_000 and d["random_steps"] == 10_000
    assert d["update_every"] == 10 and d["gradient_steps"] == 1


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"batch_size": 0}, "batch_size"),
        ({"gamma": 1.5}, "gamma"),
        ({"polyak": 1.0}, "polyak"),
        ({"alpha": -1.0}, "alpha"),
        ({"lr": 0}, "lr"),
        ({"hidden_sizes": ()}, "hidden_sizes"),
        ({"update_every": 0}, "update_every"),
        ({"loss_function": "huber"}, "loss_function"),
        ({"batch_sise": 10}, "batch_sise"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_hyperparameters_are_refused(kw, name):
    params = {**SMALL, **kw}
    seed = params.pop("seed", 0)
    with pytest.raises(ValueError, match=name):
        SACStudent(PM, seed=seed, **params)


def test_env_forms_and_action_scaling():
    """Ids, callables and instances are accepted; actions are mapped onto the env's bounds."""
    s1 = SACStudent("Pendulum-v1", seed=0, **SMALL)
    s2 = SACStudent(lambda: gym.make("Pendulum-v1"), seed=0, **SMALL)
    s3 = SACStudent(gym.make("Pendulum-v1"), seed=0, **SMALL)
    assert s1.task_space is None
    obs = np.array([1.0, 0.0, 0.0], dtype=np.float32)
    for s in (s1, s2, s3):
        acts = np.array([s.act(obs) for _ in range(200)])  # random phase: uniform in [-2, 2]
        assert acts.min() >= -2.0 and acts.max() <= 2.0 and acts.max() - acts.min() > 3.0
    # the same seed gives the same networks whatever the env's form
    a1, a3 = s1.act(obs, deterministic=True), s3.act(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a3)
    with pytest.raises(ValueError, match="not parametric"):
        s1.run_episode(np.array([0.5]))
    assert s1.evaluate(2).shape == (2,)


def test_fast_policy_matches_torchrl_actor():
    """The lean acting path equals the ProbabilisticActor's (deterministic) and is a tanh-normal
    sample of the same distribution (stochastic)."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    s = small_student(random_steps=0)
    obs = torch.randn(6)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        ref = s.policy(TensorDict({"observation": obs}, []))["action"]
    fast = s._fast_act(obs[None], True, s._gen)[0]
    torch.testing.assert_close(fast, ref)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = s.policy(TensorDict({"observation": obs.expand(4000, 6)}, [4000]))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        fast_samples = s._fast_act(obs.expand(4000, 6), False, g)
    torch.testing.assert_close(fast_samples.mean(0), td["action"].mean(0), atol=0.05, rtol=0)
    torch.testing.assert_close(fast_samples.std(0), td["action"].std(0), atol=0.05, rtol=0)


def _snapshot(s: TorchRLStudent):
    st = s.state_dict()
    return st, s.rng.bit_generator.state, s._gen.get_state().clone(), s.n_stored()


def _assert_same_state(a, b):
    def eq(x, y):
        if isinstance(x, torch.Tensor):
            return isinstance(y, torch.Tensor) and torch.equal(x, y)
        if isinstance(x, dict):
            return isinstance(y, dict) and x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
        if isinstance(x, (list, tuple)):
            return len(x) == len(y) and all(eq(u, v) for u, v in zip(x, y))
        return x == y

    assert eq(a, b)


def test_evaluate_changes_nothing():
    s = small_student()
    for _ in range(2):
        s.run_episode(np.array([1.5, 0.5]))
    before = _snapshot(s)
    r1 = s.evaluate(easy_tasks(3, 0))
    r2 = s.evaluate(easy_tasks(3, 0))
    np.testing.assert_array_equal(r1, r2)  # deterministic
    after = _snapshot(s)
    _assert_same_state(before[0], after[0])  # networks, targets, optimizer, buffer, counters
    assert before[1] == after[1]  # numpy generator
    assert torch.equal(before[2], after[2])  # torch generator
    assert before[3] == after[3]  # buffer size


def test_state_dict_round_trip_continues_exactly():
    a = small_student(seed=3)
    for _ in range(2):
        a.run_episode(np.array([2.0, 1.0]))
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)
    b = small_student(seed=99)
    b.load_state_dict(state)
    assert b.n_stored() == a.n_stored() == 200
    ra = [a.run_episode(np.array([1.0, 2.0])) for _ in range(2)]
    rb = [b.run_episode(np.array([1.0, 2.0])) for _ in range(2)]
    assert ra == rb
    _assert_same_state(a.state_dict(), b.state_dict())


def test_state_without_buffer_and_refusals():
    a = small_student()
    a.run_episode(np.array([1.0, 1.0]))
    light = a.state_dict(include_buffer=False)
    assert light["buffer"] is None
    other = small_student(hidden_sizes=(16, 16))
    with pytest.raises(ValueError, match="hyperparameters"):
        other.load_state_dict(light)
    with pytest.raises(ValueError, match="student state"):
        other.load_state_dict({"weights": 1})
    # tensors that do not fit are refused and leave the student unchanged
    c = small_student()
    before = copy.deepcopy(c.state_dict())
    bad = copy.deepcopy(light)
    key = next(iter(bad["modules"]["loss_module"]))
    bad["modules"]["loss_module"][key] = torch.zeros(3, 3)
    with pytest.raises(ValueError, match="does not fit"):
        c.load_state_dict(bad)
    _assert_same_state(before, c.state_dict())


def test_transition_api_schedule():
    s = small_student(update_every=4, update_after=8, random_steps=0)
    env = gym.make(PM)
    obs, _ = env.reset(seed=0, options={"task": np.array([1.0, 1.0])})
    results = []
    for _ in range(16):
        a = s.act(obs)
        assert env.action_space.contains(a.astype(np.float32))
        nobs, r, term, trunc, _ = env.step(a)
        results.append(s.observe(obs, a, r, nobs, term, trunc))
        obs = nobs
    # rounds fall due at steps 4, 8, 12, 16; the first has only 4 < 8 transitions stored
    assert [i + 1 for i, x in enumerate(results) if x is not None] == [8, 12, 16]
    assert s.n_updates == 3 and s.total_steps == 16
    assert set(results[-1]) >= {"loss_actor", "loss_qvalue"}


def test_learn_plays_env_chosen_tasks():
    s = small_student()
    returns = s.learn(150)
    assert len(returns) == 2 and s.total_steps == 200


def test_td3_example_runs():
    """docs/examples/td3_student.py builds a TD3 TorchRLStudent; run it for a few steps."""
    ns = runpy.run_path(str(ROOT / "docs" / "examples" / "td3_student.py"), run_name="not_main")
    student = ns["make_td3_student"](PM, seed=0, hidden_sizes=(32, 32), batch_size=32,
                                     random_steps=20, update_after=32)
    assert isinstance(student, TorchRLStudent)
    student.run_episode(np.array([1.0, 1.0]))
    assert student.n_updates > 0 and np.all(np.isfinite(student.evaluate(easy_tasks(2, 0))))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_student():
    s = small_student(device="cuda")
    assert all(p.device.type == "cuda" for p in s.loss_module.parameters())
    s.run_episode(np.array([1.0, 1.0]))
    assert s.n_updates > 0
    assert s.replay_buffer.storage[0]["observation"].device.type == "cuda"
    st = s.state_dict()
    b = small_student(device="cuda", seed=5)
    b.load_state_dict(st)
    np.testing.assert_allclose(b.evaluate(easy_tasks(2, 0)), s.evaluate(easy_tasks(2, 0)))


def test_docs_students_examples(monkeypatch):
    """Every python block of docs/students.md runs, in order, in one namespace."""
    import re

    pytest.importorskip("baselines")
    monkeypatch.chdir(ROOT)
    text = (ROOT / "docs" / "students.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    assert len(blocks) >= 5
    ns: dict = {}
    for block in blocks:
        exec(compile(block, "docs/students.md", "exec"), ns)  # noqa: S102 (our own docs)


def test_bfloat16_precision_updates():
    s = small_student(precision="bfloat16", random_steps=0)
    s.run_episode(np.array([1.0, 1.0]))
    assert s.n_updates > 0 and all(np.isfinite(v) for v in s.last_losses.values())
    assert all(p.dtype == torch.float32 for p in s.loss_module.parameters())
    # the heads stay float32 under autocast: Q values and the policy's loc/scale need more
    # than bfloat16's 8 bits (a bfloat16 loc drifted to 1e10 on Stump Tracks)
    batch = s.replay_buffer.sample(16)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loc, scale = s._actor_net(batch["observation"])
        q = s.loss_module.qvalue_network(batch.clone())["state_action_value"]
    assert loc.dtype == scale.dtype == q.dtype == torch.float32
    with pytest.raises(ValueError, match="precision"):
        small_student(precision="float16")


def test_value_is_min_q_at_the_initial_observation_and_changes_nothing():
    from teacher_student_env.student import value_function

    s = small_student()
    for _ in range(3):
        s.run_episode(np.array([1.5, 0.5]))
    assert s.has_value and value_function(s) is not None
    tasks = easy_tasks(4, 1)
    before = _snapshot(s)
    v = s.value(tasks)
    assert v.shape == (4,) and v.dtype == np.float64
    np.testing.assert_array_equal(v, s.value(tasks))
    after = _snapshot(s)
    _assert_same_state(before[0], after[0])
    assert before[1] == after[1] and torch.equal(before[2], after[2])
    # by hand: reset the env with the task (seed eval_seed + i), Q1 and Q2 at tanh(loc)
    env = gym.make(PM)
    loss = s.loss_module
    for i, task in enumerate(tasks):
        obs, _ = env.reset(seed=s.eval_seed + i, options={"task": task})
        o = torch.as_tensor(np.asarray(obs, np.float32))[None]
        with torch.no_grad():
            a = torch.tanh(s._actor_net(o)[0])
            qs = []
            for j in range(2):
                with loss.qvalue_network_params[j].to_module(loss.qvalue_network):
                    qs.append(float(loss.qvalue_network.module(o, a).reshape(())))
        assert v[i] == pytest.approx(min(qs), rel=1e-5, abs=1e-6)
    # a value_fn replaces the critic; a student's value feeds SPDL
    s.value_fn = lambda obs: obs[:, 4] * 10.0  # the drag coordinate of the observation
    np.testing.assert_allclose(s.value(tasks), tasks[:, 1] * 10.0, rtol=1e-6)
    assert value_function(object()) is None


def test_students_report_their_units_and_the_last_episodes_values():
    """Issue 26: the optional per-step values (``last_episode_values``) and units
    (``return_unit``, ``value_unit``) of the Student protocol, on SACStudent (a
    TorchRLStudent that passes its gamma)."""
    from teacher_student_env.student import episode_values_function

    s = small_student()
    assert s.last_episode_values() is None  # no episode yet
    assert s.return_unit == "undiscounted" and s.value_unit == f"discounted(gamma={s.gamma:g})"
    task = np.array([1.5, 0.5])
    r = s.run_episode(task)
    ep = episode_values_function(s)()
    assert ep.gamma == s.gamma and ep.rewards.shape == ep.values.shape == (s.last_episode_length,)
    assert ep.rewards.sum() == pytest.approx(r) and np.array_equal(ep.task, task)
    # the critic (as value() computes it) at the episode's own first observation
    first = s._trace[1][:1]
    assert ep.values[0] == pytest.approx(float(s._values_of(first)[0]), rel=1e-6)
    assert ep.bootstrap == (0.0 if s._trace[3] else pytest.approx(float(s._values_of(s._trace[1][-1:])[0])))
    s.value_fn = lambda obs: obs[:, 4] * 10.0
    ep = s.last_episode_values()
    np.testing.assert_allclose(ep.values, 10.0 * 0.5, rtol=1e-6)  # the drag coordinate
    s.gamma = None  # a TorchRLStudent whose values' unit is unknown reports none
    assert s.value_unit is None and not s.has_episode_values
    assert episode_values_function(s) is None
    with pytest.raises(NotImplementedError, match="gamma"):
        s.last_episode_values()


def test_td3_student_has_a_value():
    ns = runpy.run_path(str(ROOT / "docs" / "examples" / "td3_student.py"), run_name="not_main")
    student = ns["make_td3_student"](PM, seed=0, hidden_sizes=(32, 32), batch_size=32,
                                     random_steps=20, update_after=32)
    assert student.has_value
    assert np.all(np.isfinite(student.value(easy_tasks(3, 0))))


def test_sac_config_is_the_students_hyperparameters():
    """Issue 31: SACStudent's hyperparameters are one typed config (the paper's values as
    defaults, validated once, plain data); the run builder checks student_params against it;
    the update schedule has one check, shared with TorchRLStudent."""
    import dataclasses

    from teacher_student_env.run import RunSpec, build_run
    from teacher_student_env.student_configs import SACConfig

    assert SACConfig().to_dict() == SACStudent.default_hyperparameters()
    assert (SACConfig().hidden_sizes, SACConfig().alpha, SACConfig().batch_size) == ((400, 300), 0.005, 1000)
    cfg = SACConfig(hidden_sizes=[32, 32], batch_size=16, random_steps=10, update_after=16)
    s = SACStudent("teacher_student_env/PointMassReach-v0", seed=0, config=cfg, gamma=0.9)
    assert s.config == dataclasses.replace(cfg, gamma=0.9) and s.gamma == 0.9 and s.batch_size == 16
    for bad, err in [({"alpha": 0}, ValueError), ({"polyak": 1.0}, ValueError), ({"alpha": "0.1"}, TypeError),
                     ({"batch_size": 0}, ValueError), ({"precision": "fp16"}, ValueError),
                     ({"loss_function": "huber"}, ValueError)]:
        with pytest.raises(err, match=next(iter(bad))):
            SACConfig(**bad)
    with pytest.raises(ValueError, match="unknown hyperparameter.*alhpa"):
        SACStudent("teacher_student_env/PointMassReach-v0", alhpa=0.1)
    with pytest.raises(ValueError, match="alhpa"):
        build_run(RunSpec(env="point-mass", teacher="random", student="sac", total_steps=10,
                          student_params={"alhpa": 0.1}))


def test_the_update_schedule_is_one_config():
    """Issue 31: TorchRLStudent's schedule (batch size, random steps, update cadence, clip,
    precision, evaluation seed) is one typed object, UpdateSchedule, given as ``schedule=``
    and/or keywords; SACConfig validates the same fields with the same check."""
    from teacher_student_env.student_configs import SACConfig, UpdateSchedule

    sched = UpdateSchedule(batch_size=32, update_every=2)
    assert UpdateSchedule.from_dict(sched.to_dict()) == sched
    with pytest.raises(ValueError, match="update_every"):
        UpdateSchedule(update_every=0)
    with pytest.raises(ValueError, match="update_every"):
        SACConfig(update_every=0)
    assert set(UpdateSchedule.fields()) <= set(SACConfig.fields())
    s = small_student(seed=0)
    assert s.schedule.batch_size == s.batch_size and s.hyperparameters()["batch_size"] == s.batch_size
