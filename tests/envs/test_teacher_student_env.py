"""TeacherStudentEnv: the PettingZoo AEC view of the loop."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _views_helpers import PM_ID, UniformTeacher, controller, play_aec, short_point_mass
from pettingzoo.test import api_test, seed_test

from teacher_student_env import TeacherStudentEnv
from teacher_student_env.alp import NearestNeighbourALP
from teacher_student_env.envs.teacher_agent import TeacherPolicy
from teacher_student_env.spaces import normalise_task

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
warnings.filterwarnings("ignore", message=".*Box observation space.*")


def _env(**kw):
    kw.setdefault("max_episodes", 4)
    return TeacherStudentEnv(short_point_mass, **kw)


def test_pettingzoo_api_test():
    api_test(_env(seed=0), num_cycles=300, verbose_progress=False)
    api_test(TeacherStudentEnv(PM_ID, max_steps=150), num_cycles=200)


def test_pettingzoo_seed_test():
    seed_test(lambda: _env(max_episodes=6), num_cycles=200)


def test_turns_tasks_and_budget():
    env = _env(max_episodes=3, teacher_reward="return")
    trace = play_aec(env, lambda o, i: np.array([1.0, -1.0]), controller, seed=0)
    agents = [t[0] for t in trace]
    # teacher, 8 student steps, teacher, ..., then both truncated and stepped with None
    assert agents == (["teacher"] + ["student"] * 8) * 3 + ["teacher", "student"]
    assert trace[-1][4] and trace[-2][4]  # both truncated
    assert env.agents == []
    teacher_info = trace[9][5]
    np.testing.assert_array_equal(teacher_info["last_task"], env.task_space.high * [1, 0])
    with pytest.raises(gym.error.ResetNeeded):
        env.step(None)


def test_teacher_reward_and_observation_follow_the_loop():
    env = _env(max_episodes=5)  # alp
    tasks = iter(np.random.default_rng(1).uniform(-1, 1, (5, 2)))
    trace = play_aec(env, lambda o, i: next(tasks), controller, seed=3)
    teacher_turns = [t for t in trace if t[0] == "teacher"][1:]
    student_returns = []
    acc = sum(t[2] for t in trace if t[0] == "student")
    # recompute ALP from the infos' raw tasks and returns
    alp = NearestNeighbourALP(2)
    for agent, obs, reward, _, _, info in teacher_turns:
        expected = alp.add(normalise_task(info["last_task"], env.task_space), info["last_return"])
        assert reward == pytest.approx(expected)
        np.testing.assert_allclose(obs[:2], normalise_task(info["last_task"], env.task_space),
                                   rtol=1e-6)
        assert obs[2] == pytest.approx(info["last_return"], rel=1e-6)
        student_returns.append(info["last_return"])
    assert len(student_returns) == 5 and acc == pytest.approx(sum(student_returns))


def test_student_infos_mark_episode_boundaries():
    env = _env(max_episodes=2, teacher_reward="return")
    trace = play_aec(env, lambda o, i: np.zeros(2), controller, seed=0)
    student = [t for t in trace if t[0] == "student"]
    first_of_second = student[8]
    info = first_of_second[5]
    assert info["new_episode"] and info["episode_truncated"] and not info["episode_terminated"]
    assert info["episode_return"] == pytest.approx(sum(t[2] for t in student[1:8]) + first_of_second[2])
    assert info["final_observation"][5] == 1.0  # the elapsed-time entry: the episode's last obs
    assert first_of_second[1][5] == 0.0  # while the student now observes the new episode
    first = student[0][5]
    assert first["new_episode"] and first["episode_return"] == 0.0 and not first["episode_truncated"]
    np.testing.assert_allclose(info["task"], env.task_space.low + 0.5 * (env.task_space.high - env.task_space.low))


def test_step_budget_truncates_mid_episode_without_recording_it():
    env = _env(max_episodes=None, max_steps=12, teacher_reward="return")
    trace = play_aec(env, lambda o, i: np.zeros(2), controller, seed=0)
    assert sum(t[0] == "student" for t in trace) == 12 + 1  # 12 steps + the dead step
    assert env.loop.n_episodes == 1 and env.loop.n_steps == 12


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([np.nan, 0.0]), np.array([1.5, 0.0])])
def test_bad_teacher_action_raises_and_changes_nothing(bad):
    env = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="teacher action"):
        env.step(bad)
    assert env.agent_selection == "teacher" and env.loop.n_episodes == 0
    env.step(np.zeros(2))
    assert env.agent_selection == "student"


def test_clip_actions_option():
    env = _env(clip_actions=True)
    env.reset(seed=0)
    env.step(np.array([3.0, -7.0]))
    np.testing.assert_array_equal(env.infos["teacher"]["task"], [5.0, 0.0])
    with pytest.raises(ValueError):
        env.reset(seed=0)
        env.step(np.array([np.nan, 0.0]))


def test_render_shows_the_student_env():
    env = TeacherStudentEnv(short_point_mass, render_mode="rgb_array", max_episodes=1)
    env.reset(seed=0)
    env.step(np.zeros(2))
    img = env.render()
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8


def test_registered_id_with_render_mode_and_bad_env():
    env = TeacherStudentEnv(PM_ID, render_mode="rgb_array", max_episodes=1)
    env.reset(seed=0)
    assert env.render().shape[2] == 3
    with pytest.raises(TypeError, match="env must be"):
        TeacherStudentEnv(short_point_mass())
    with pytest.raises(ValueError, match="probe_policy"):
        TeacherStudentEnv(PM_ID, teacher_reward="competence")


def test_competence_reward_with_a_probe_policy():
    calls = []

    def probe(obs):
        calls.append(1)
        return controller(obs)

    env = _env(max_episodes=4, teacher_reward="competence", probe_policy=probe,
               probe_tasks=np.array([[0.5, 1.0], [1.0, 2.0]]), probe_every=2)
    trace = play_aec(env, lambda o, i: np.zeros(2), controller, seed=0)
    # 3 measurements (reset, after 2 and 4 episodes) x 2 probe tasks x 8 steps
    assert len(calls) == 3 * 2 * 8
    rewards = [t[2] for t in trace if t[0] == "teacher"]
    # the probe policy does not learn: competence never changes
    assert rewards == [0.0] * len(rewards)
    assert trace[-2][5]["competence"] == pytest.approx(env.loop.competence)


def test_teacher_policy_adapter_feeds_a_baseline_teacher():
    env = _env(max_episodes=5)
    teacher = UniformTeacher(env.task_space, seed=0)
    policy = TeacherPolicy(teacher)
    trace = play_aec(env, policy, controller, seed=0)
    policy.observe(trace[-2][5] if trace[-2][0] == "teacher" else trace[-1][5])
    played = [t[5]["task"] for t in trace if t[0] == "student" and t[5]["new_episode"]]
    assert teacher.n_updates == 5 and len(played) == 5
    # what the teacher learned is what the student played, with the returns it got
    returns = [t[5]["last_return"] for t in trace if t[0] == "teacher" and t[5]["n_episodes"]]
    assert [r for _, r in teacher.seen] == pytest.approx(returns)
    np.testing.assert_allclose([t for t, _ in teacher.seen], played)


def test_same_seed_same_episodes():
    def run():
        env = _env(max_episodes=3)
        policy = TeacherPolicy(UniformTeacher(env.task_space, seed=5))
        rng = np.random.default_rng(0)
        trace = play_aec(env, policy, lambda o: rng.uniform(-1, 1, 2), seed=11)
        return [(a, np.asarray(o).tolist(), r) for a, o, r, *_ in trace]

    assert run() == run()
