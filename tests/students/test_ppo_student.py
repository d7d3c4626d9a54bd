"""PPOStudent: learns an easy gate, resumes exactly, value estimates, vector collection."""

from __future__ import annotations

import io

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from teacher_student_env.envs.point_mass_gate import PointMassGateEnv
from teacher_student_env.envs.point_mass_gate_vector import PointMassGateVectorEnv
from teacher_student_env.students import PPOStudent

WIDE = np.array([0.0, 8.0])
SMALL = {"n_steps": 512, "batch_size": 64, "n_epochs": 4, "hidden_sizes": (32, 32)}


def _roundtrip(state):
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)


def test_reference_defaults():
    d = PPOStudent.default_hyperparameters()
    assert d["n_steps"] == 4096 and d["batch_size"] == 128 and d["n_epochs"] == 10
    assert d["gamma"] == 0.95 and d["gae_lambda"] == 0.99 and d["lr"] == 3e-4
    assert d["clip_range"] == 0.2 and d["vf_coef"] == 0.5 and d["max_grad_norm"] == 0.5
    assert d["ent_coef"] == 0.0 and d["hidden_sizes"] == [128, 128, 128] and d["activation"] == "tanh"
    assert d["log_std_init"] == 0.0 and d["normalize_advantage"] is True


def test_bad_hyperparameters_are_refused():
    with pytest.raises(ValueError, match="n_steps"):
        PPOStudent(PointMassGateEnv, n_steps=0)
    with pytest.raises(ValueError, match="unknown"):
        PPOStudent(PointMassGateEnv, learning_rate=1e-3)
    with pytest.raises(ValueError, match="gamma"):
        PPOStudent(PointMassGateEnv, gamma=1.5)


def test_a_few_iterations_improve_the_return_on_a_wide_gate():
    s = PPOStudent(PointMassGateEnv, seed=0, n_steps=1024, n_epochs=10, batch_size=64,
                   vector_env=PointMassGateVectorEnv(10), return_gamma=0.95)
    tasks = np.tile(WIDE, (20, 1))
    before = s.evaluate_episodes(tasks)["discounted_returns"].mean()
    while s.n_updates < 6:
        s.run_episode(WIDE)
    after = s.evaluate_episodes(tasks)["discounted_returns"].mean()
    assert after > before + 1.0, (before, after)


def test_save_load_continues_exactly_mid_rollout():
    a = PPOStudent(PointMassGateEnv, seed=3, **SMALL)
    rng = np.random.default_rng(0)
    tasks = np.stack([rng.uniform(-4, 4, 30), rng.uniform(0.5, 8, 30)], 1)
    for t in tasks[:13]:
        a.run_episode(t)
    assert a.n_updates >= 1 and a._n > 0  # a partial rollout is saved
    state = _roundtrip(a.state_dict())
    b = PPOStudent(PointMassGateEnv, seed=99, **SMALL)
    b.load_state_dict(state)
    ra = [a.run_episode(t) for t in tasks[13:]]
    rb = [b.run_episode(t) for t in tasks[13:]]
    assert ra == rb
    assert a.n_updates == b.n_updates and a.total_steps == b.total_steps
    for pa, pb in zip(a._parameters(), b._parameters()):
        assert torch.equal(pa, pb)


def test_load_refuses_other_hyperparameters_and_leaves_state():
    a = PPOStudent(PointMassGateEnv, seed=0, **SMALL)
    b = PPOStudent(PointMassGateEnv, seed=1, **{**SMALL, "n_epochs": 2})
    before = [p.detach().clone() for p in b._parameters()]
    with pytest.raises(ValueError, match="hyperparameters"):
        b.load_state_dict(a.state_dict())
    bad = a.state_dict()
    b2 = PPOStudent(PointMassGateEnv, seed=1, **SMALL)
    before = [p.detach().clone() for p in b2._parameters()]
    bad["modules"]["pi"] = {k: v[:1] for k, v in bad["modules"]["pi"].items()}
    with pytest.raises(ValueError, match="does not fit"):
        b2.load_state_dict(bad)
    assert all(torch.equal(x, p) for x, p in zip(before, b2._parameters()))


def test_value_shape_and_evaluate_leaves_state():
    s = PPOStudent(PointMassGateEnv, seed=0, **SMALL)
    v = s.value(np.array([[0.0, 8.0], [3.0, 0.5], [-3.0, 0.5]]))
    assert v.shape == (3,) and v.dtype == np.float64 and np.all(np.isfinite(v))
    rng_before = s.rng.bit_generator.state
    out = s.evaluate_episodes(np.array([[0.0, 8.0], [3.0, 0.5]]))
    assert set(out) >= {"returns", "discounted_returns", "success"}
    assert out["returns"].shape == (2,) and s.rng.bit_generator.state == rng_before
    assert s.total_steps == 0


def test_vector_collection_and_evaluation():
    s = PPOStudent(PointMassGateEnv, vector_env=PointMassGateVectorEnv(4), seed=0, **SMALL)
    scalar = PPOStudent(PointMassGateEnv, seed=0, **SMALL)
    tasks = np.array([[0.0, 8.0], [3.0, 0.5], [-3.0, 0.5], [1.0, 2.0], [0.0, 4.0], [2.0, 6.0]])
    # same weights, same evaluation seeds: the vector evaluation plays the scalar episodes
    # (up to float32 rounding of batched matrix products)
    ev, es = s.evaluate_episodes(tasks), scalar.evaluate_episodes(tasks)
    np.testing.assert_allclose(ev["returns"], es["returns"], rtol=1e-6)
    np.testing.assert_array_equal(ev["lengths"], es["lengths"])
    # fewer tasks than envs, after envs ended in the previous call
    np.testing.assert_allclose(s.evaluate_episodes(tasks[:2])["returns"], es["returns"][:2], rtol=1e-6)
    out = s.run_episodes(np.tile(tasks, (20, 1)))
    assert out.shape == (120,) and np.all(np.isfinite(out))
    assert s.n_episodes == 120 and s.n_updates >= 1
    assert s.total_steps == int(s.last_episode_lengths.sum())


def test_target_evaluation_through_the_run_builder():
    from teacher_student_env.evaluation import evaluate
    from teacher_student_env.run import RunSpec, build_run

    spec = RunSpec(env="point-mass-gate", teacher="alp-gmm", student="ppo", seed=0,
                   total_steps=4096, eval_every=2048, test_set="target:100",
                   student_params={"return_gamma": 0.95, "vector_envs": 20, **SMALL})
    run = build_run(spec)
    assert run.teacher_params["fit_rate"] == 100 and run.teacher_params["random_task_ratio"] == 0.1
    tasks = run.test_set.tasks
    assert tasks.shape == (100, 2) and run.test_set.params["gamma"] == 0.95
    assert np.all(np.abs(np.abs(tasks[:, 0]) - 3.0) < 0.05) and np.all(tasks[:, 1] >= 0.5)
    ev = evaluate(run.student, run.test_set, threshold=run.threshold, gamma=0.95)
    d = ev.to_dict()
    assert len(d["discounted_returns"]) == 100 and 0.0 <= d["success_rate"] <= 1.0
    assert d["mean_discounted_return"] == pytest.approx(np.mean(ev.discounted_returns))
    # discounted returns are below the undiscounted ones (rewards are positive)
    assert np.all(ev.discounted_returns <= ev.returns + 1e-12)

    class NoEpisodes:
        task_space = run.student.task_space

        def evaluate(self, t):
            return np.zeros(len(t))

    with pytest.raises(ValueError, match="evaluate_episodes"):
        evaluate(NoEpisodes(), run.test_set, threshold=0.0, gamma=0.95)
    assert evaluate(NoEpisodes(), run.test_set, threshold=0.0).discounted_returns is None


def test_an_evaluation_only_episode_stores_and_learns_nothing_but_reports_its_length():
    """Robust PLR and SFL mark tasks evaluation-only; the driver plays them with learn=False.
    Before, PPOStudent had no ``learn`` and the driver fell back to one evaluation counted as one
    step, so such runs under-counted their budget."""
    s = PPOStudent(PointMassGateEnv, seed=0, **SMALL)
    s.run_episode(WIDE)
    stored, episodes = s._n, s.n_episodes
    before = {k: v.clone() for k, v in _flat_tensors(s.state_dict()["modules"]).items()}
    s.run_episode(WIDE, learn=False)
    assert s._n == stored and s.n_episodes == episodes
    assert s.last_episode_length >= 1
    after = _flat_tensors(s.state_dict()["modules"])
    assert before.keys() == after.keys() and all(torch.equal(before[k], after[k]) for k in before)
    with pytest.raises(TypeError, match="learn"):
        s.run_episode(WIDE, learn="no")


def _flat_tensors(tree, prefix=""):
    if isinstance(tree, torch.Tensor):
        return {prefix: tree}
    out = {}
    for k, v in (tree.items() if isinstance(tree, dict) else enumerate(tree)):
        out.update(_flat_tensors(v, f"{prefix}/{k}"))
    return out


def test_ppo_config_is_the_students_hyperparameters():
    """Issue 31: PPOStudent's hyperparameters are one typed config (a docstring per field,
    validated once, plain data); the student takes it and/or its fields as keywords, and the
    run builder checks a spec's student_params against it before building anything."""
    import dataclasses

    from teacher_student_env.run import RunSpec, build_run
    from teacher_student_env.serialization import from_json, to_json
    from teacher_student_env.student_configs import PPOConfig

    cfg = PPOConfig(n_steps=64, batch_size=32, hidden_sizes=[16, 16], gamma=0.9)
    assert cfg.hidden_sizes == (16, 16) and PPOConfig.from_dict(from_json(to_json(cfg.to_dict()))) == cfg
    student = PPOStudent("teacher_student_env/PointMassGate-v0", seed=0, config=cfg, n_epochs=2)
    assert student.config == dataclasses.replace(cfg, n_epochs=2)
    assert (student.gamma, student.n_epochs, student.hidden_sizes) == (0.9, 2, (16, 16))
    assert "fused_update" not in student.default_hyperparameters()
    assert set(student.default_hyperparameters()) == set(PPOConfig.fields()) - {"fused_update"}
    for bad, err in [({"gamma": 1.5}, ValueError), ({"lr": 0}, ValueError),
                     ({"normalize_obs": 1}, TypeError), ({"activation": "gelu"}, ValueError),
                     ({"hidden_sizes": []}, ValueError)]:
        with pytest.raises(err, match=next(iter(bad))):
            PPOConfig(**bad)
    with pytest.raises(ValueError, match="unknown hyperparameter.*gama"):
        PPOStudent("teacher_student_env/PointMassGate-v0", gama=0.9)
    spec = RunSpec(env="point-mass-gate", teacher="random", student="ppo", total_steps=10,
                   student_params={"gama": 0.9})
    with pytest.raises(ValueError, match="gama"):
        build_run(spec)
