"""One loop, three views: the same seeded teacher and a fixed student policy give the same
tasks and returns through TeacherStudentEnv, TeacherEnv and CurriculumWrapper; and the same
seeds give identical episodes in each view."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _views_helpers import UniformTeacher, controller, play_aec, short_point_mass

from teacher_student_env import (
    CurriculumWrapper,
    PolicyStudent,
    TeacherEnv,
    TeacherPolicy,
    TeacherStudentEnv,
)
from teacher_student_env.loop import CTSLoop

warnings.filterwarnings("ignore", message=".*Box observation space.*")
N_EPISODES, SEED = 30, 7
SPACE = short_point_mass().task_space


def _teachers():
    """ALP-GMM refitting every 10 episodes (its updates change its tasks), else uniform."""
    try:
        import baselines

        def make():
            return baselines.make("alp-gmm", SPACE, seed=0, fit_rate=10)
    except ImportError:  # pragma: no cover - baselines ships with the project
        def make():
            return UniformTeacher(SPACE, seed=0)
    return make


def via_aec(make_teacher):
    env = TeacherStudentEnv(short_point_mass, max_episodes=N_EPISODES, seed=SEED)
    policy = TeacherPolicy(make_teacher())
    trace = play_aec(env, policy, controller)
    infos = [t[5] for t in trace if t[0] == "teacher" and t[5]["n_episodes"]]
    policy.observe(infos[-1])  # the last, truncated teacher turn takes no action: feed it here
    rewards = [t[2] for t in trace if t[0] == "teacher"][1:]
    return ([i["last_task"] for i in infos], [i["last_return"] for i in infos], rewards,
            policy.teacher)


def via_teacher_env(make_teacher):
    env = TeacherEnv(PolicyStudent(short_point_mass, controller, seed=SEED),
                     max_episodes=N_EPISODES, seed=0)
    policy = TeacherPolicy(make_teacher())
    obs, info = env.reset()
    tasks, returns, rewards, trunc = [], [], [], False
    while not trunc:
        obs, r, _, trunc, info = env.step(policy(obs, info))
        tasks.append(info["task"])
        returns.append(info["last_return"])
        rewards.append(r)
    policy.observe(info)  # feed the last episode too
    return tasks, returns, rewards, policy.teacher


def via_curriculum_wrapper(make_teacher):
    teacher = make_teacher()
    env = CurriculumWrapper(short_point_mass(), teacher)
    obs, info = env.reset(seed=SEED)
    tasks, returns = [], []
    loop = CTSLoop(SPACE)  # the teacher reward the other views compute, from the same loop code
    rewards = []
    for _ in range(N_EPISODES):
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(controller(obs))
            done = term or trunc
        tasks.append(info["curriculum_task"])
        returns.append(info["curriculum_return"])
        rewards.append(loop.record(tasks[-1], returns[-1]))
        obs, info = env.reset()
    return tasks, returns, rewards, teacher


def test_the_three_views_agree():
    make = _teachers()
    aec, genv, wrap = via_aec(make), via_teacher_env(make), via_curriculum_wrapper(make)
    for other in (genv, wrap):
        np.testing.assert_allclose(aec[0], other[0], rtol=0, atol=1e-12)  # tasks
        np.testing.assert_allclose(aec[1], other[1], rtol=1e-9, atol=1e-9)  # returns
        np.testing.assert_allclose(aec[2], other[2], rtol=1e-9, atol=1e-9)  # teacher rewards
        assert aec[3].n_updates == other[3].n_updates == N_EPISODES
    assert len(aec[0]) == N_EPISODES
    # the returns reached the teacher and changed its tasks (so agreement is not trivial)
    blind = make()
    blind_tasks = [blind.sample_task() for _ in range(N_EPISODES)]
    if not isinstance(blind, UniformTeacher):
        assert not np.allclose(aec[0][12:], blind_tasks[12:])
    assert np.ptp(aec[1]) > 1.0


@pytest.mark.parametrize("view", [via_aec, via_teacher_env, via_curriculum_wrapper])
def test_same_seeds_identical_episodes(view):
    make = _teachers()
    a, b = view(make), view(make)
    for x, y in zip(a[:3], b[:3]):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert a[3].state_dict()["rng"] == b[3].state_dict()["rng"]
