"""PPOStudent on vectorised envs (issue 25): the lockstep vector of scalar envs, running
normalisation, the num_envs stream (each env its own teacher task, exact resume), the
builder's ``num_envs``, and the CUDA path where CUDA exists."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("Box2D")

import teacher_student_env  # noqa: F401  (registers the ids)
from teacher_student_env.envs.parametric_vector import ParametricVectorEnv, stump_tracks_vector
from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv
from teacher_student_env.students import PPOStudent

STUMP = "teacher_student_env/StumpTracks-v0"
HEX = "teacher_student_env/HexagonTracks-v0"
TINY = {"n_steps": 128, "batch_size": 64, "n_epochs": 2, "hidden_sizes": (16, 16), "gamma": 0.99}
NORM = {"normalize_obs": True, "normalize_reward": True}


def _roundtrip(state):
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def _restored(student, env, rng):
    """A student of ``env`` restored from ``student``'s state (through JSON) and a generator
    that continues ``rng``'s stream: the pair that must replay exactly what the originals do."""
    b = PPOStudent(env, seed=student.seed + 5, num_envs=student.num_envs, **TINY, **NORM)
    b.load_state_dict(_roundtrip(student.state_dict()))
    rb = np.random.default_rng()
    rb.bit_generator.state = rng.bit_generator.state
    return b, rb


def _tasks(seed, low, high):
    rng = np.random.default_rng(seed)

    def next_task():
        return rng.uniform(low, high), True

    return rng, next_task


def test_the_vector_env_plays_what_each_scalar_env_plays():
    venv = stump_tracks_vector(2)
    tasks = np.array([[0.5, 5.0], [2.5, 1.0]])
    obs, info = venv.reset(seed=[7, 8], options={"task": tasks})
    np.testing.assert_array_equal(info["task"], tasks)
    scalars = [StumpTracksEnv() for _ in range(2)]
    ref = [e.reset(seed=s, options={"task": t})[0] for e, s, t in zip(scalars, (7, 8), tasks)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
        o, r, te, tr, infos = venv.step(a)
        for i, e in enumerate(scalars):
            o1, r1, te1, tr1, i1 = e.step(a[i])
            np.testing.assert_array_equal(o[i], o1)
            assert r[i] == r1 and te[i] == te1 and tr[i] == tr1 and infos["mastered"][i] == i1["mastered"]
        if (te | tr).any():
            break
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.ones(3, bool)})
    with pytest.raises(ValueError, match="max_episode_steps"):
        stump_tracks_vector(1, max_episode_steps=10)
    with pytest.raises(TypeError, match="env_fns"):
        ParametricVectorEnv([])


def test_normalisation_statistics_follow_learning_and_freeze_for_evaluation():
    s = PPOStudent(STUMP, seed=0, **TINY, **NORM)
    seen = []
    real_obs = s.norm.obs

    def spy(raw, update):
        if update:
            seen.append(np.asarray(raw, np.float64).copy())
        return real_obs(raw, update)

    s.norm.obs = spy
    s.run_episode(np.array([0.5, 5.0]))
    allobs = np.concatenate(seen)
    # SB3's RunningMeanStd: count starts at 1e-4 with mean 0, var 1
    np.testing.assert_allclose(s.norm.obs_rms.mean, allobs.mean(0) * len(allobs) / (len(allobs) + 1e-4),
                               rtol=1e-6, atol=1e-9)
    assert s.norm.obs_rms.count == pytest.approx(len(allobs) + 1e-4)
    assert s.norm.ret_rms.count == pytest.approx(len(allobs) - 1 + 1e-4)  # one per step
    before = s.norm.state()
    s.evaluate(np.array([[1.0, 3.0]]))
    s.value(np.array([[1.0, 3.0]]))
    assert s.norm.state() == before
    # the stored observations are normalised and clipped
    assert np.abs(s._buf["obs"][: s._n]).max() <= s.clip_obs
    with pytest.raises(TypeError, match="normalize_obs"):
        PPOStudent(STUMP, normalize_obs=1)
    with pytest.raises(ValueError, match="clip_reward"):
        PPOStudent(STUMP, clip_reward=0.0)


@pytest.mark.parametrize("env_id,walker,backend", [
    (STUMP, "default", "box2d"), (STUMP, "short", "pymunk"), (HEX, "quadruped", "box2d"),
    (HEX, "default", "pymunk"), (STUMP, "quadruped", "pymunk"), (HEX, "short", "box2d")])
def test_the_stream_plays_every_walker_on_both_backends(env_id, walker, backend):
    pytest.importorskip("pymunk")
    import gymnasium as gym

    s = PPOStudent(lambda: gym.make(env_id, walker=walker, backend=backend), seed=1, num_envs=2,
                   **TINY, **NORM)
    space = s.task_space
    _, nxt = _tasks(0, space.low, space.high)
    out = [s.run_next_episode(nxt) for _ in range(3)]
    for task, ret, length, learned in out:
        assert space.contains(task.astype(space.dtype)) and np.isfinite(ret) and length >= 1 and learned
    assert s.total_steps >= sum(o[2] for o in out) and s.n_episodes == 3


def test_the_stream_hands_back_each_task_with_its_own_return_and_resumes_exactly():
    s = PPOStudent(STUMP, seed=0, num_envs=3, **TINY, **NORM)
    issued = []
    rng = np.random.default_rng(1)

    def nxt():
        t = rng.uniform([0, 0], [3, 6])
        issued.append(t)
        return t, True

    first = [s.run_next_episode(nxt) for _ in range(4)]
    # every finished episode is one the teacher issued, handed back once
    keys = [tuple(t) for t in issued]
    assert all(tuple(o[0]) in keys for o in first)
    assert len({tuple(o[0]) for o in first}) == 4 and len(issued) == 3 + 3
    assert s.n_updates >= 1  # rollouts were trained on with episodes in flight
    b, rb = _restored(s, STUMP, rng)
    ra = [s.run_next_episode(nxt)[1:] for _ in range(4)]
    rbb = [b.run_next_episode(lambda: (rb.uniform([0, 0], [3, 6]), True))[1:] for _ in range(4)]
    assert ra == rbb
    for pa, pb in zip(s._parameters(), b._parameters()):
        assert torch.equal(pa, pb)
    assert s.norm.state() == b.norm.state()
    # a tampered saved episode cannot be replayed: refused, never continued silently
    bad = _roundtrip(s.state_dict())
    k = int(np.flatnonzero(bad["stream"]["active"])[0])
    bad["stream"]["raw_obs"][k][0] += 1.0
    c = PPOStudent(STUMP, seed=5, num_envs=3, **TINY, **NORM)
    c.load_state_dict(bad)
    with pytest.raises(ValueError, match="cannot resume exactly"):
        c.run_next_episode(lambda: (np.array([0.0, 6.0]), True))


def test_a_state_without_the_new_fields_still_loads():
    s = PPOStudent(STUMP, seed=0, **TINY)
    st = s.state_dict()
    for k in ("normalize_obs", "normalize_reward", "clip_obs", "clip_reward", "num_envs"):
        del st["hyperparameters"][k]
    del st["normalization"], st["stream"]
    PPOStudent(STUMP, seed=1, **TINY).load_state_dict(st)


def test_the_driver_streams_with_num_envs_and_resumes_exactly(tmp_path):
    from teacher_student_env.run import RunSpec, train

    sp = {"env": "point-mass-gate", "student": "ppo", "teacher": "alp-gmm", "num_envs": 3,
          "total_steps": 900, "eval_every": 300, "test_set": "target:2",
          "student_params": {**TINY, "return_gamma": 0.95, "vector_envs": 2, **NORM}}
    train(RunSpec(**sp), tmp_path / "a", progress=False)
    train(RunSpec(**{**sp, "total_steps": 300}), tmp_path / "b", progress=False)
    train(RunSpec(**sp), tmp_path / "b", progress=False, resume=True)

    def lines(p):
        return [json.loads(x) for x in (p / "episodes.jsonl").read_text().splitlines()]

    a, b = lines(tmp_path / "a"), lines(tmp_path / "b")
    assert len(a) >= 9
    assert [(x["task"], x["return"], x["length"]) for x in a] == [(x["task"], x["return"], x["length"]) for x in b]


def test_the_spec_validates_num_envs():
    from teacher_student_env.run import RunSpec

    with pytest.raises(ValueError, match="num_envs"):
        RunSpec(env="stump-tracks", student="ppo", total_steps=10, num_envs=0)
    with pytest.raises(ValueError, match="num_envs"):
        RunSpec(env="stump-tracks", student="sac", total_steps=10, num_envs=4)
    with pytest.raises(ValueError, match="num_envs"):
        PPOStudent(StumpTracksEnv(), num_envs=2)
    with pytest.raises(ValueError, match="num_envs"):
        PPOStudent(STUMP).run_next_episode(lambda: (np.zeros(2), True))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
def test_both_students_run_on_cuda():
    from teacher_student_env.students import SACStudent

    p = PPOStudent(STUMP, seed=0, num_envs=2, device="cuda", **TINY, **NORM)
    assert next(p.pi_net.parameters()).is_cuda
    _, nxt = _tasks(0, [0, 0], [3, 6])
    while p.n_updates < 1:
        p.run_next_episode(nxt)
    assert np.isfinite(p.evaluate(np.array([[0.5, 5.0]]))).all()
    s = SACStudent(STUMP, seed=0, device="cuda", random_steps=50, update_after=50, batch_size=32,
                   hidden_sizes=(32, 32), update_every=10)
    s.run_episode(np.array([0.5, 5.0]))
    assert np.isfinite(s.evaluate(np.array([[0.5, 5.0]]))).all()


@pytest.mark.parametrize("hidden,activation", [((32, 32), "tanh"), ((16,), "relu"), ((8, 12, 10), "tanh")])
def test_the_fused_update_computes_the_autograd_gradients(hidden, activation):
    """The hand-written fused step (the default) against the autograd loss it replaces, on a
    minibatch where the ratio clip binds for some samples."""
    s = PPOStudent(STUMP, seed=0, hidden_sizes=hidden, activation=activation, ent_coef=0.01,
                   clip_range=0.05)
    g = torch.Generator().manual_seed(0)
    obs, act = torch.randn(64, 24, generator=g), torch.randn(64, 4, generator=g)
    adv, ret = torch.randn(64, generator=g), torch.randn(64, generator=g)
    with torch.no_grad():
        old = s._log_prob(obs, act) + 0.1 * torch.randn(64, generator=g)
    pg, vloss, ent, ratio = s._fused.step(obs, act, adv, old, ret)
    torch.testing.assert_close(ent, (0.5 + 0.5 * np.log(2 * np.pi) + s.log_std).sum().detach().float())
    fused = [p.grad.clone() for p in s._parameters()]
    assert ((ratio - 1).abs() > 0.05).any() and ((ratio - 1).abs() < 0.05).any()
    for p in s._parameters():
        p.grad = None
    ratio_a = torch.exp(s._log_prob(obs, act) - old)
    pg_a = -torch.min(adv * ratio_a, adv * ratio_a.clamp(0.95, 1.05)).mean()
    v = s.vf_net(obs).reshape(-1)
    vloss_a = torch.nn.functional.mse_loss(ret, v)
    ent_a = (0.5 + 0.5 * np.log(2 * np.pi) + s.log_std).sum()
    (pg_a - 0.01 * ent_a + 0.5 * vloss_a).backward()
    for f, p in zip(fused, s._parameters()):
        torch.testing.assert_close(f, p.grad, rtol=1e-5, atol=1e-7)
    torch.testing.assert_close(pg, pg_a.detach())
    torch.testing.assert_close(vloss, vloss_a.detach())


def test_fused_and_autograd_updates_train_alike():
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    kw = {"n_steps": 256, "batch_size": 64, "n_epochs": 3, "hidden_sizes": (32, 32)}
    a = PPOStudent(PointMassGateEnv, seed=0, **kw)
    b = PPOStudent(PointMassGateEnv, seed=0, fused_update=False, **kw)
    assert a.fused_update and "fused_update" not in a.hyperparameters()
    task = np.array([0.0, 8.0])
    while a.n_updates < 2:
        a.run_episode(task)
        b.run_episode(task)
    for pa, pb in zip(a._parameters(), b._parameters()):
        torch.testing.assert_close(pa, pb, rtol=1e-5, atol=1e-6)
    b.load_state_dict(a.state_dict())  # the states are interchangeable


def test_bench_and_train_pass_device_and_num_envs_through(tmp_path):
    import argparse
    import dataclasses

    from teacher_student_env.commands import bench as bench_cmd
    from teacher_student_env.commands import train as train_cmd
    from teacher_student_env.experiments import load_experiment, run_experiment
    from teacher_student_env.experiments.spec import BenchRun
    from teacher_student_env.experiments.student_runs import train_spec

    p = argparse.ArgumentParser()
    train_cmd.add_arguments(p)
    args = p.parse_args(["--out", str(tmp_path / "r"), "--student", "ppo", "--num-envs", "8",
                         "--device", "cuda", "--steps", "1000"])
    spec = train_cmd.spec_from_args(args)
    assert spec.num_envs == 8 and spec.device == "cuda"
    p = argparse.ArgumentParser()
    bench_cmd.add_arguments(p)
    assert p.parse_args(["x", "--device", "cuda"]).device == "cuda"
    run = load_experiment("stump_tracks_walkers").expand(0.001)[0]
    on_gpu = dataclasses.replace(run, device="cuda")
    assert on_gpu.fingerprint() == run.fingerprint()  # a run may resume on another device
    assert BenchRun.from_dict(on_gpu.to_dict()).device == "cuda" and "device" not in run.to_dict()
    assert train_spec(on_gpu).device == "cuda" and train_spec(run).device == "cpu"
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA"):
            run_experiment("stump_tracks_walkers", tmp_path / "b", scale=0.001, device="cuda")
        assert not (tmp_path / "b").exists()


def test_values_with_reward_scaling_are_in_the_env_reward_units():
    s = PPOStudent(STUMP, seed=0, **TINY, **NORM)
    s.run_episode(np.array([0.5, 5.0]))
    tasks = np.array([[0.5, 5.0], [2.0, 1.0]])
    scale = float(np.sqrt(s.norm.ret_rms.var + 1e-8))
    assert scale != pytest.approx(1.0)
    raw_obs = np.stack([s._get_eval_env().reset(seed=s.eval_seed + i, options={"task": t})[0]
                        for i, t in enumerate(tasks)])
    np.testing.assert_allclose(s.value(tasks), s._values(s.norm.obs(raw_obs, False)) * scale, rtol=1e-6)


def test_evaluation_only_tasks_in_the_stream_are_played_without_learning():
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    s = PPOStudent(PointMassGateEnv, seed=0, num_envs=3, **TINY, **NORM)
    rng = np.random.default_rng(0)
    issued = {}

    def nxt():
        t = rng.uniform([-4, 0.5], [4, 8])
        issued[tuple(t)] = len(issued) % 2 == 0  # every other task evaluation-only
        return t, issued[tuple(t)]

    before = s.norm.state()
    out = [s.run_next_episode(nxt) for _ in range(6)]
    assert all(learned == issued[tuple(task)] for task, _, _, learned in out)
    assert s.n_episodes == sum(o[3] for o in out)
    stream = s._stream
    in_flight_learning = sum(len(stream.rewards[k]) for k in range(3) if stream.active[k] and stream.learn[k])
    learned_steps = sum(o[2] for o in out if o[3])
    assert s.total_steps == learned_steps + in_flight_learning  # nothing stored from the others
    assert s.norm.state() != before


def test_each_streamed_episode_reports_its_own_per_step_values_and_resumes_exactly():
    """After run_next_episode, last_episode_values() is the episode just handed back (its task,
    its raw rewards summing to its return, the critic's values at its observations normalised
    with the statistics now), also for episodes in flight or finished at a checkpoint: a
    restored student reports the same values as the original (the teacher's PLR scores match)."""
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    s = PPOStudent(PointMassGateEnv, seed=0, num_envs=3, **TINY, **NORM)
    rng = np.random.default_rng(2)

    def nxt():
        return rng.uniform([-4, 0.5], [4, 8]), True

    for _ in range(5):
        task, ret, length, _ = s.run_next_episode(nxt)
        ep = s.last_episode_values()
        np.testing.assert_array_equal(ep.task, task)
        assert ep.rewards.shape == (length,) and ep.values.shape == (length,)
        assert ep.rewards.sum() == pytest.approx(ret)
    raw = s._stream.last_trace[1]
    np.testing.assert_allclose(ep.values, s._values(s.norm.obs(raw, False))[:-1], rtol=1e-6)
    b, rb = _restored(s, PointMassGateEnv, rng)
    for _ in range(6):
        ta = s.run_next_episode(nxt)
        tb = b.run_next_episode(lambda: (rb.uniform([-4, 0.5], [4, 8]), True))
        assert ta[1:] == tb[1:]
        ea, eb = s.last_episode_values(), b.last_episode_values()
        np.testing.assert_array_equal(ea.rewards, eb.rewards)
        np.testing.assert_array_equal(ea.values, eb.values)
        assert ea.bootstrap == eb.bootstrap


def test_robust_plr_scores_streamed_episodes_with_their_values(tmp_path):
    """Robust PLR (per-step positive value loss) on a num_envs stream: every score comes from
    the episode's own per-step values (it failed loudly before they were kept)."""
    from teacher_student_env.run import RunSpec, train

    sp = {"env": "point-mass-gate", "student": "ppo", "teacher": "robust-plr", "num_envs": 3,
          "total_steps": 1500, "eval_every": 750, "test_set": "target:2",
          "teacher_params": {"buffer_size": 4},  # replays (trained episodes) start early
          "student_params": {**TINY, "return_gamma": 0.95, **NORM}}
    train(RunSpec(**sp), tmp_path / "a", progress=False)
    eps = [json.loads(x) for x in (tmp_path / "a" / "episodes.jsonl").read_text().splitlines()]
    assert len(eps) >= 15 and any(e["eval_only"] for e in eps) and not all(e["eval_only"] for e in eps)
