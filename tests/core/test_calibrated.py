"""Calibrated students: the model's mechanics (practice, transfer, readiness, forgetting), the
vector = scalar = replay equivalence, state round trips, bad input refused, and a fit that
recovers the curves of streams the model itself produced."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gymnasium import spaces

from teacher_student_env.calibrated import (
    CalibratedParams,
    CalibratedStudent,
    VectorCalibratedStudent,
    make_calibrated_student,
    replay_streams,
)

SPACE = spaces.Box(np.array([-4.0, 0.5]), np.array([4.0, 8.0]), dtype=np.float64)
PARAMS = CalibratedParams(learning_rate=0.05, floor=0.02, transfer_width=0.1, offset=-2.0,
                          easiness=(0.0, 5.0), curvature=(4.0, 0.0), return_low=2.5, return_high=12.0,
                          episode_length=80, return_unit="discounted(gamma=0.95)")
HARD, EASY = np.array([3.0, 0.6]), np.array([0.0, 7.5])


def test_practice_raises_competence_where_practised_and_nearby_only():
    s = CalibratedStudent(SPACE, PARAMS, seed=0)
    far = np.array([-3.0, 0.6])
    before = s.value(np.stack([EASY, HARD, far]))
    for _ in range(300):
        s.run_episode(np.array([2.8, 1.2]))  # next to HARD, far from the other hard gate
    after = s.value(np.stack([EASY, HARD, far]))
    assert after[1] > before[1] + 3.0  # transferred to the nearby hard gate
    assert after[2] == pytest.approx(before[2], abs=0.05)  # not to the far one
    assert before[0] > before[1]  # the wide gate is easier before any training


def test_readiness_learning_is_fastest_at_half_competence():
    def one_episode_gain(offset):
        s = CalibratedStudent(SPACE, CalibratedParams(learning_rate=0.1, floor=0.0, offset=offset,
                                                      easiness=(0.0, 0.0)), seed=0)
        c0 = s.competence(HARD[None])[0]
        s.run_episode(HARD)
        return c0, s.competence(HARD[None])[0] - c0

    (c_low, g_low), (c_half, g_half), (c_high, g_high) = one_episode_gain(-8.0), one_episode_gain(0.0), one_episode_gain(6.0)
    assert c_low < 0.001 and abs(c_half - 0.5) < 1e-9 and c_high > 0.99
    assert g_half > 0.02 and g_low < 0.01 * g_half and g_high < 0.05 * g_half


def test_forgetting_pulls_back_to_the_initial_competence():
    p = CalibratedParams(learning_rate=0.1, floor=0.5, forgetting=0.05, offset=-3.0, easiness=(0.0, 0.0))
    s = CalibratedStudent(SPACE, p, seed=0)
    c0 = s.competence(HARD[None])[0]
    for _ in range(100):
        s.run_episode(HARD)
    trained = s.competence(HARD[None])[0]
    for _ in range(200):
        s.run_episode(np.array([-3.5, 7.5]))  # practise elsewhere
    assert trained > c0 + 0.3 and s.competence(HARD[None])[0] < c0 + 0.05


def test_vector_rows_scalar_students_and_the_replay_agree():
    rng = np.random.default_rng(0)
    tasks = rng.uniform(SPACE.low, SPACE.high, (200, 3, 2))
    vec = VectorCalibratedStudent(SPACE, PARAMS, num_students=3, seed=0)
    scalars = [CalibratedStudent(SPACE, PARAMS, seed=0) for _ in range(3)]
    for t in tasks:
        r = vec.run_episodes_batch(t)
        assert np.allclose(r, [s.run_episode(t[b]) for b, s in enumerate(scalars)])
    probes = np.stack([HARD, EASY])
    assert np.allclose(vec.expected_returns(probes), [s.value(probes) for s in scalars])
    train, evals = replay_streams(PARAMS, SPACE, [tasks[:, b] for b in range(3)], [np.ones(200, bool)] * 3,
                                  [probes] * 3, [np.array([0, 100, 200])] * 3, max_anchors=256)
    fresh = CalibratedStudent(SPACE, PARAMS, seed=0)
    assert evals[0][0] == pytest.approx(fresh.value(probes).mean())
    assert evals[1][2] == pytest.approx(scalars[1].value(probes).mean())
    assert train[2][0] == pytest.approx(fresh.value(tasks[0, 2][None])[0])


def test_noise_is_seeded_and_the_state_round_trips():
    p = CalibratedParams(noise=0.3, easiness=(1.0, 1.0))
    a, b = CalibratedStudent(SPACE, p, seed=4), CalibratedStudent(SPACE, p, seed=4)
    tasks = np.random.default_rng(1).uniform(SPACE.low, SPACE.high, (40, 2))
    for t in tasks[:20]:
        assert a.run_episode(t) == b.run_episode(t)
    state = a.state_dict()
    c = CalibratedStudent(SPACE, p, seed=99)
    c.load_state_dict(state)
    assert [a.run_episode(t) for t in tasks[20:]] == [c.run_episode(t) for t in tasks[20:]]
    with pytest.raises(ValueError, match="params differ"):
        CalibratedStudent(SPACE, CalibratedParams(noise=0.1), seed=0).load_state_dict(state)
    with pytest.raises(ValueError, match="lacks 'competence'"):
        c.load_state_dict({k: v for k, v in state.items() if k != "competence"})


def test_bad_parameters_and_tasks_are_refused_by_name():
    with pytest.raises(ValueError, match="learning_rate must be in"):
        CalibratedParams(learning_rate=2.0)
    with pytest.raises(ValueError, match="noise"):
        CalibratedParams(noise=float("nan"))
    with pytest.raises(ValueError, match="easiness has 3 values for a 2-dimensional"):
        CalibratedStudent(SPACE, CalibratedParams(easiness=(1.0, 2.0, 3.0)))
    with pytest.raises(ValueError, match="unknown calibrated-student parameters"):
        CalibratedParams.from_dict({"learning_rat": 0.1})
    s = CalibratedStudent(SPACE, PARAMS, seed=0)
    with pytest.raises(ValueError):
        s.run_episode(np.array([9.0, 1.0]))
    with pytest.raises(ValueError, match="shape"):
        VectorCalibratedStudent(SPACE, PARAMS, num_students=2).run_episodes_batch(np.zeros((3, 2)))


def test_the_factory_builds_from_an_env_and_a_params_dict():
    import gymnasium

    import teacher_student_env  # noqa: F401  (registers the envs)

    s = make_calibrated_student(lambda: gymnasium.make("teacher_student_env/PointMassGate-v0"), seed=0,
                                params=PARAMS.to_dict())
    assert s.task_space.shape == (2,) and s.params == PARAMS and s.last_episode_length == 80


def test_a_fit_recovers_the_curves_of_streams_the_model_made():
    from teacher_student_env.experiments.calibration import curve_errors, fit_calibrated
    from teacher_student_env.experiments.streams import LearningStream

    truth = CalibratedParams(learning_rate=0.03, floor=0.05, transfer_width=0.15, offset=-1.5,
                             easiness=(0.0, 4.0), curvature=(0.0, 0.0), return_low=1.0, return_high=10.0,
                             noise=0.5, episode_length=50, return_unit="undiscounted")
    rng = np.random.default_rng(0)
    probes = np.stack([HARD, [-3.0, 0.6], [0.0, 2.0]])
    streams = []
    for seed, centre in enumerate([(0.0, 6.0), (2.0, 3.0), (-2.0, 1.5)]):
        s = CalibratedStudent(SPACE, truth, seed=seed)
        tasks = np.clip(rng.normal(centre, (2.0, 1.5), (600, 2)), SPACE.low, SPACE.high)
        returns, evals = [], [s.value(probes)]
        for i, t in enumerate(tasks):
            returns.append(s.run_episode(t))
            if (i + 1) % 100 == 0:
                evals.append(s.value(probes))
        streams.append(LearningStream(
            experiment="synthetic", config_id="c", teacher="t", seed=seed, student="calibrated",
            task_names=("x", "w"), task_low=tuple(SPACE.low), task_high=tuple(SPACE.high),
            return_unit="undiscounted", tasks=tasks.astype(np.float32), returns=np.float32(returns),
            lengths=np.full(600, 50, np.int32), eval_only=np.zeros(600, bool),
            eval_steps=np.arange(0, 601, 100) * 50, probe_tasks=probes.astype(np.float32),
            eval_returns=np.float32(evals)))
    fit = fit_calibrated(streams, max_replays=250, max_anchors=64)
    untrained = curve_errors(CalibratedParams(episode_length=50), streams, max_anchors=64)
    fitted = curve_errors(fit.params, streams, max_anchors=64)
    assert fitted.max() < 0.8 and fitted.mean() < 0.25 * untrained.mean()
    assert fit.params.noise == pytest.approx(0.5, rel=0.4) and fit.params.episode_length == 50


def test_an_evaluation_only_episode_leaves_the_student_unchanged():
    s = CalibratedStudent(SPACE, PARAMS, seed=0)
    before = s.value(HARD[None])[0]
    s.run_episode(HARD, learn=False)
    assert s.value(HARD[None])[0] == before
    s.run_episode(HARD)
    assert s.value(HARD[None])[0] > before


def test_pass_fail_returns_are_bimodal_with_the_same_expectation_and_values_are_reported():
    disc = dataclasses.replace(PARAMS, return_model="pass_fail", noise=0.0,
                               return_unit="discounted(gamma=0.95)")
    s = CalibratedStudent(SPACE, disc, seed=3)
    with pytest.raises(ValueError, match="no episode played yet"):
        s.last_episode_values()
    expected = s.value(HARD[None])[0]
    ret = s.run_episode(HARD)
    assert ret in (disc.return_low, disc.return_high)
    ep = s.last_episode_values()
    assert ep.rewards.tolist() == [ret] and ep.values[0] == pytest.approx(expected, rel=1e-12)
    assert ep.gamma == 0.95
    # the expectation is the linear model's: the mean of many evaluations
    probe = np.tile(HARD, (4000, 1))
    evals = s.evaluate(probe)
    assert set(np.unique(evals)) <= {disc.return_low, disc.return_high}
    assert evals.mean() == pytest.approx(s.value(HARD[None])[0], abs=0.05 * (disc.return_high - disc.return_low))
    out = s.evaluate_episodes(probe[:50], gamma=0.95)
    assert np.array_equal(out["success"], out["returns"] == disc.return_high)
    with pytest.raises(ValueError, match="return_model must be one of"):
        dataclasses.replace(PARAMS, return_model="bimodal")
    with pytest.raises(ValueError, match="needs discounted returns"):
        undisc = CalibratedStudent(SPACE, dataclasses.replace(PARAMS, return_unit="undiscounted"), seed=0)
        undisc.run_episode(HARD)
        undisc.last_episode_values()
