"""PointMassGate: reference dynamics, the parametric contract, and the vector form's identity."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import teacher_student_env  # noqa: F401  (registers the ids)
from teacher_student_env.distributions import distribution_from_dict
from teacher_student_env.envs.point_mass_gate import PointMassGateEnv
from teacher_student_env.envs.point_mass_gate_vector import PointMassGateVectorEnv


def test_check_env_and_registration():
    env = gym.make("teacher_student_env/PointMassGate-v0", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)
    obs, info = env.reset(seed=0, options={"task": [1.0, 2.0]})
    assert obs.shape == (6,) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs, np.array([0, 0, 3, 0, 1, 2], dtype=np.float32))
    np.testing.assert_array_equal(info["task"], [1.0, 2.0])
    img = env.render()
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    # the wall is drawn outside the gate, open inside it
    row = img[100]
    assert (row[10] == 0).all() and (row[125] == 255).all()  # x=-3.6 wall; x=1.0 gate


def test_task_validation_leaves_state():
    env = PointMassGateEnv()
    env.reset(seed=0, options={"task": [0.0, 4.0]})
    env.step(np.array([1.0, -1.0]))
    before = list(env._state)
    for bad in ([5.0, 1.0], [0.0, 0.1], [np.nan, 1.0], [0.0]):
        with pytest.raises(ValueError, match="task"):
            env.reset(options={"task": bad})
    assert env._state == before
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))


def test_free_flight_matches_the_reference_euler_update():
    env = PointMassGateEnv()
    env.reset(seed=3, options={"task": [0.0, 8.0]})
    rng = np.random.default_rng(0)
    rng.bit_generator.state = env.np_random.bit_generator.state
    a = np.array([20.0, -4.0])  # x clipped to 10
    state = np.array([0.0, 0.0, 3.0, 0.0])
    for _ in range(10):
        der = np.zeros(4)
        der[0::2] = state[1::2]
        der[1::2] = 1.5 * np.clip(a, -10, 10) + rng.normal(0, 0.05, (2,))
        state = np.clip(state + 0.01 * der, [-4, -np.inf, -4, -np.inf], [4, np.inf, 4, np.inf])
    obs, r, term, trunc, _ = env.step(a)
    np.testing.assert_allclose(obs[:4], state, rtol=0, atol=1e-6)
    assert not term and not trunc
    assert r == pytest.approx(np.exp(-0.6 * np.hypot(state[0], state[2] + 3.0)))


def test_crash_stops_the_mass_at_the_crossing_point():
    env = PointMassGateEnv()
    env.reset(seed=0, options={"task": [3.0, 0.5]})  # gate far to the right
    terminated = False
    steps = 0
    while not terminated:
        obs, _, terminated, truncated, info = env.step(np.array([0.0, -10.0]))
        steps += 1
        assert not truncated
    assert obs[2] == 0.0 and obs[1] == 0.0 and obs[3] == 0.0 and abs(obs[0]) < 0.1
    assert info["crashed"] and not env.episode_success
    assert steps < 100
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2))


def test_passing_the_gate_reaches_the_goal():
    env = PointMassGateEnv()
    env.reset(seed=0, options={"task": [0.0, 2.0]})
    # bang-bang along y: accelerate down for 3 steps, brake for 3, then hold
    rets, last = [], None
    for t in range(100):
        o = env._obs()
        ay = np.clip(-10.0 * (o[2] + 3.0) - 4.0 * o[3], -10, 10)
        ax = np.clip(-10.0 * o[0] - 4.0 * o[1], -10, 10)
        _, r, term, trunc, info = env.step(np.array([ax, ay]))
        rets.append(r)
        last = info
        assert not term
    assert trunc and last["success"] and env.episode_success
    assert sum(0.95**k * r for k, r in enumerate(rets)) > 5.0


def test_teacher_defaults_declare_target_and_initial():
    env = PointMassGateEnv()
    d = PointMassGateEnv.teacher_defaults(env.task_space)
    target = distribution_from_dict(d["*"]["target_distribution"], env.task_space)
    tasks = target.sample(2000, np.random.default_rng(0))
    assert np.all(tasks[:, 1] >= 0.5)
    near = np.minimum(np.abs(tasks[:, 0] - 3.0), np.abs(tasks[:, 0] + 3.0))
    assert near.max() < 0.06 and 0.4 < np.mean(tasks[:, 0] > 0) < 0.6
    init = distribution_from_dict(d["*"]["initial_distribution"], env.task_space)
    np.testing.assert_allclose(init.means[0], [0.0, 4.25])
    np.testing.assert_allclose(np.diag(init.covariances[0]), [4.0, 1.875**2])
    assert d["spdl"]["max_kl"] == 0.25 and d["spdl"]["update_interval"] == 20
    assert d["*"]["success_threshold"] == 4.0
    assert d["alp-gmm"]["random_task_ratio"] == 0.1 and d["alp-gmm"]["fit_rate"] == 100


def test_goal_gan_gets_currots_point_mass_settings():
    """Defect 7 of issue 26: GoalGAN on the point mass ran with TeachMyAgent's settings (noise
    0.01, fit rate 100, pretrained on SPDL's Gaussian); currot's point_mass_2d_experiment.py
    uses GG_NOISE_LEVEL 0.1, GG_FIT_RATE 200, GG_P_OLD 0.2 and 1,000 uniform pretraining tasks."""
    import baselines
    from teacher_student_env.run.builder import teacher_params_for

    env = PointMassGateEnv()
    space = env.task_space
    declared = PointMassGateEnv.teacher_defaults(space)
    params = teacher_params_for("goal-gan", baselines.teacher_class("goal-gan"), declared, {})
    assert (params["noise_level"], params["update_size"], params["replay_ratio"]) == (0.1, 200, 0.2)
    init = distribution_from_dict(params["initial_distribution"], space)
    assert init.kind == "sample_set" and len(init) == 1000 and params["pretrain_size"] == 1000
    # uniform over the whole space, not SPDL's Gaussian around (0, 4.25)
    np.testing.assert_allclose(init.mean(), (space.low + space.high) / 2, atol=0.25)
    np.testing.assert_allclose(np.sqrt(np.diag(init.covariance())),
                               (space.high - space.low) / np.sqrt(12), rtol=0.05)
    assert declared["*"]["success_threshold_unit"] == "discounted(gamma=0.95)"


def test_vector_env_is_identical_to_scalar_envs():
    n, seed = 24, 11
    rng = np.random.default_rng(5)
    vec = PointMassGateVectorEnv(n)
    scal = [PointMassGateEnv() for _ in range(n)]

    def new_tasks():
        # half narrow gates near the target (crashes), half wide
        return np.stack([rng.uniform(-4, 4, n), np.where(rng.random(n) < 0.5, 0.5, rng.uniform(0.5, 8, n))], 1)

    tasks = new_tasks()
    vo, _ = vec.reset(seed=seed, options={"task": tasks})
    so = np.stack([e.reset(seed=seed + i, options={"task": tasks[i]})[0] for i, e in enumerate(scal)])
    np.testing.assert_array_equal(vo, so)
    n_crash = n_trunc = 0
    for t in range(400):
        acts = (rng.uniform(-12, 12, (n, 2)) * rng.choice([0.3, 1.0], (n, 1))).astype(np.float32)
        vo, vr, vte, vtr, vinfo = vec.step(acts)
        outs = [e.step(acts[i]) for i, e in enumerate(scal)]
        np.testing.assert_array_equal(vo, np.stack([o[0] for o in outs]))
        np.testing.assert_array_equal(vr, np.array([o[1] for o in outs]))
        np.testing.assert_array_equal(vte, [o[2] for o in outs])
        np.testing.assert_array_equal(vtr, [o[3] for o in outs])
        np.testing.assert_array_equal(vinfo["success"], [o[4]["success"] for o in outs])
        done = vte | vtr
        n_crash += int(vte.sum())
        n_trunc += int(vtr.sum())
        if done.any():
            tasks = np.where(done[:, None], new_tasks(), tasks)
            seeds = [1000 * t + i if done[i] else None for i in range(n)]
            vo, _ = vec.reset(seed=seeds, options={"task": tasks, "reset_mask": done})
            for i in np.flatnonzero(done):
                o, _ = scal[i].reset(seed=seeds[i], options={"task": tasks[i]})
                np.testing.assert_array_equal(vo[i], o)
    assert n_crash > 10 and n_trunc > 10  # both endings were exercised


def test_vector_env_refuses_stepping_ended_envs():
    vec = PointMassGateVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 2)))
    vec.reset(seed=0, options={"task": [[0.0, 1.0], [0.0, 1.0]]})
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="task"):
        vec.reset(options={"task": [[9.0, 1.0], [0.0, 1.0]]})
    vm = gym.make_vec("teacher_student_env/PointMassGate-v0", num_envs=3,
                      vectorization_mode="vector_entry_point")
    assert vm.unwrapped.num_envs == 3
