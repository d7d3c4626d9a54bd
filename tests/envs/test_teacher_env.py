"""TeacherEnv (gymnasium, the student embedded) and its vectorised toy twin."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from _views_helpers import controller, short_point_mass
from gymnasium.utils.env_checker import check_env

from teacher_student_env import PolicyStudent, TeacherEnv, VectorToyTeacherEnv
from teacher_student_env.toy import ToyStudent

warnings.filterwarnings("ignore", message=".*Box observation space.*")


def test_check_env_with_toy_point_mass_and_factory_students():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(TeacherEnv(ToyStudent(seed=0), max_episodes=30))
        check_env(TeacherEnv(PolicyStudent(short_point_mass, controller, seed=0), max_episodes=4,
                             teacher_reward="return"))
        check_env(TeacherEnv(lambda seed: ToyStudent(cubes_per_dim=4, seed=seed), max_episodes=10))


def test_one_step_is_one_task_and_budget_truncates():
    env = TeacherEnv(ToyStudent(seed=0), max_episodes=6, episodes_per_task=2,
                     teacher_reward="return", history=2)
    obs, info = env.reset(seed=0)
    assert obs.shape == (2 + 2 + 2 * 4,) and info["n_episodes"] == 0
    assert info["percent_unlocked"] == pytest.approx(1.0)  # 1 of 100 cubes
    for k in range(3):
        obs, r, term, trunc, info = env.step(np.array([-1.0, -1.0]))
        np.testing.assert_array_equal(info["task"], [0.0, 0.0])
        # the origin cube: rewards 0.01, 0.02, ... averaged over the two episodes
        assert r == pytest.approx(np.mean([(2 * k + 1) / 100, (2 * k + 2) / 100]))
        assert info["returns"].shape == (2,) and info["n_student_episodes"] == 2 * (k + 1)
        assert not term and trunc == (k == 2)
    assert obs[3] == 1.0  # budget used
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="multiple"):
        TeacherEnv(ToyStudent(), max_episodes=5, episodes_per_task=2)


def test_reset_restores_the_student():
    env = TeacherEnv(ToyStudent(seed=0), max_episodes=50, teacher_reward="return")
    actions = np.random.default_rng(0).uniform(-1, -0.85, (20, 2))

    def run():
        env.reset(seed=1)
        return [env.step(a)[1] for a in actions]

    first = run()
    assert first[-1] > first[0]  # the student learned inside the teacher episode
    assert run() == first
    keep = TeacherEnv(ToyStudent(seed=0), teacher_reward="return", reset_student=False)
    keep.reset(seed=0)
    a = [keep.step(x)[1] for x in actions]
    keep.reset(seed=0)
    b = [keep.step(x)[1] for x in actions]
    assert b[0] > a[0]  # kept learning across resets


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([np.nan, 0.0]), np.array([0.0, -1.01])])
def test_bad_action_raises_and_clip_option(bad):
    env = TeacherEnv(ToyStudent(seed=0), max_episodes=5)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="teacher action"):
        env.step(bad)
    assert env.loop.n_episodes == 0
    clip = TeacherEnv(ToyStudent(seed=0), max_episodes=5, clip_actions=True)
    clip.reset(seed=0)
    np.testing.assert_array_equal(clip.step(np.array([2.0, -3.0]))[4]["task"], [1.0, 0.0])


def test_competence_reward_uses_student_evaluate():
    env = TeacherEnv(ToyStudent(cubes_per_dim=2, seed=0), max_episodes=200, teacher_reward="competence",
                     probe_tasks=np.array([[0.1, 0.1]]), probe_every=50)
    env.reset(seed=0)
    rewards = [env.step(np.array([-0.9, -0.9]))[1] for _ in range(100)]
    # probe reward min(1 + count, 100) / 100: 0.01 -> 0.51 -> 1.0 (saturated)
    assert rewards[49] == pytest.approx(0.5) and rewards[99] == pytest.approx(0.49)
    assert sum(r != 0 for r in rewards) == 2


@pytest.mark.parametrize("reward", ["alp", "return"])
def test_vector_toy_env_agrees_with_teacher_env(reward):
    B = 3
    vec = VectorToyTeacherEnv(B, cubes_per_dim=(2, 6), max_episodes=(5, 12), teacher_reward=reward,
                              history=4, autoreset_mode="same_step", seed=0)
    obs, info = vec.reset(seed=0)
    rng = np.random.default_rng(0)

    def scalar(b):
        env = TeacherEnv(ToyStudent(cubes_per_dim=int(info["cubes_per_dim"][b])),
                         max_episodes=int(info["budget"][b]), teacher_reward=reward, history=4)
        o, _ = env.reset(seed=0)
        np.testing.assert_allclose(obs[b], o)
        return env

    envs = [scalar(b) for b in range(B)]
    assert len({int(k) for k in info["cubes_per_dim"]}) > 1 or len(set(info["max_episodes"])) > 1
    restarts = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, (B, 2)).astype(np.float32)
        actions[:, 0] = np.round(actions[:, 0])  # repeated tasks: exact ALP ties
        obs, rew, term, trunc, info = vec.step(actions)
        for b in range(B):
            o, r, _, tr, i = envs[b].step(actions[b])
            assert rew[b] == pytest.approx(r, abs=1e-12)
            assert tr == trunc[b] and not term[b]
            final = info["final_info"] if tr else info
            assert final["percent_mastered"][b] == i["percent_mastered"]
            assert final["percent_unlocked"][b] == i["percent_unlocked"]
            if tr:
                np.testing.assert_allclose(info["final_obs"][b], o)
                restarts += 1
                envs[b] = TeacherEnv(ToyStudent(cubes_per_dim=int(info["cubes_per_dim"][b])),
                                     max_episodes=int(info["budget"][b]), teacher_reward=reward,
                                     history=4)
                o, _ = envs[b].reset()
            np.testing.assert_allclose(obs[b], o)
    assert restarts >= 3


def test_vector_toy_autoreset_modes_and_bad_actions():
    vec = VectorToyTeacherEnv(4, max_episodes=(2, 3), seed=0, autoreset_mode="disabled")
    vec.reset(seed=1)
    a = np.zeros((4, 2))
    trunc = np.zeros(4, dtype=bool)
    while not trunc.any():
        _, _, _, trunc, _ = vec.step(a)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(a)
    n_before = vec.loop.n.copy()
    obs, _ = vec.reset(options={"reset_mask": trunc})
    assert (vec.loop.n[trunc] == 0).all() and (vec.loop.n[~trunc] == n_before[~trunc]).all()
    assert not obs[trunc].any()
    for bad in (np.zeros((4, 3)), np.full((4, 2), np.nan), np.full((4, 2), 1.5)):
        with pytest.raises(ValueError, match="actions"):
            vec.step(bad)

    nxt = VectorToyTeacherEnv(2, max_episodes=2, autoreset_mode="next_step", teacher_reward="return")
    nxt.reset(seed=0)
    nxt.step(np.full((2, 2), -1.0))
    _, r, _, trunc, _ = nxt.step(np.full((2, 2), -1.0))
    assert trunc.all() and r == pytest.approx([0.02, 0.02])
    obs, r, _, trunc, info = nxt.step(np.full((2, 2), -1.0))  # the restart step
    assert not trunc.any() and (r == 0).all() and not obs.any() and not info["_task"].any()
    _, r, _, _, _ = nxt.step(np.full((2, 2), -1.0))
    assert r == pytest.approx([0.01, 0.01])  # a fresh student


def test_vector_toy_steps_by_hand_past_the_budget_by_default():
    # the default used to be "disabled": a plain loop of step() raised ResetNeeded after one
    # budget unless autoreset_mode="same_step" was given
    vec = VectorToyTeacherEnv(3, max_episodes=4, seed=0)
    vec.reset()
    ends = 0
    for _ in range(10):
        _, _, _, trunc, info = vec.step(np.zeros((3, 2)))
        if trunc.any():
            ends += 1
            assert "final_obs" in info and (info["final_info"]["n_episodes"][trunc] == 4).all()
    assert ends == 2 and (vec.loop.n == 2).all()


def test_vector_toy_random_configs_per_reset_and_options():
    vec = VectorToyTeacherEnv(64, cubes_per_dim=(2, 10), max_episodes=(10, 100), seed=0)
    _, info = vec.reset(seed=0)
    assert len(set(info["cubes_per_dim"].tolist())) > 3 and len(set(info["max_episodes"].tolist())) > 3
    _, info2 = vec.reset(seed=0)
    np.testing.assert_array_equal(info["cubes_per_dim"], info2["cubes_per_dim"])
    _, info3 = vec.reset(options={"cubes_per_dim": 3, "max_episodes": 7})
    assert (info3["cubes_per_dim"] == 3).all() and (info3["max_episodes"] == 7).all()
    with pytest.raises(ValueError, match="max_episodes"):
        vec.reset(options={"max_episodes": 101})
    with pytest.warns(DeprecationWarning, match="max_episodes"):  # the name before issue 31
        _, info4 = vec.reset(options={"budget": 5})
    assert (info4["max_episodes"] == 5).all() and (info4["budget"] == 5).all()
    with pytest.warns(DeprecationWarning, match="max_episodes"):
        assert VectorToyTeacherEnv(2, budget=(3, 4)).budget_range == (3, 4)
    with pytest.raises(ValueError, match="autoreset_mode"):
        VectorToyTeacherEnv(2, autoreset_mode="sometimes")


def test_toy_teacher_id_scalar_and_vector_entry_points():
    from teacher_student_env.toy.teacher_env import ToyTeacherEnv

    env = gym.make("teacher_student_env/ToyTeacher-v0", cubes_per_dim=(2, 8), max_episodes=(3, 9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)
    _, info = env.reset(seed=0)
    configs = {(env.reset()[1]["cubes_per_dim"], env.reset()[1]["max_episodes"]) for _ in range(10)}
    assert len(configs) > 1 and all(2 <= k <= 8 and 3 <= b <= 9 for k, b in configs)
    _, info = env.reset(options={"cubes_per_dim": 4, "max_episodes": 3})
    steps = 0
    trunc = False
    while not trunc:
        _, _, _, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    assert steps == 3 and info["percent_unlocked"] == pytest.approx(100 / 16)
    vec = gym.make_vec("teacher_student_env/ToyTeacher-v0", num_envs=5,
                       vectorization_mode="vector_entry_point", budget=4)
    assert isinstance(vec, VectorToyTeacherEnv) and vec.num_envs == 5
    assert isinstance(env.unwrapped, ToyTeacherEnv)
