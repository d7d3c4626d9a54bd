"""CurriculumWrapper (the teacher embedded) with single, sync, async and SB3 vector envs."""

from __future__ import annotations

import importlib.util
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _views_helpers import PM_ID, UniformTeacher, controller

from teacher_student_env import CurriculumVectorEnv, CurriculumWrapper
from teacher_student_env.envs.point_mass import PointMassReachEnv

warnings.filterwarnings("ignore", message=".*Box observation space.*")
SPACE = PointMassReachEnv().task_space


def _make(steps=5):
    return lambda: PointMassReachEnv(max_episode_steps=steps)


def _play(env, n_episodes, seed=0):
    out = []
    obs, info = env.reset(seed=seed)
    for _ in range(n_episodes):
        task, total, done = info["task"], 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(controller(obs))
            total += r
            done = term or trunc
        out.append((task.tolist(), total, info["curriculum_return"]))
        obs, info = env.reset()
    return out


def test_teacher_asked_at_reset_and_updated_at_episode_end():
    teacher = UniformTeacher(SPACE, seed=0)
    env = CurriculumWrapper(gym.make(PM_ID, max_episode_steps=None), teacher)
    episodes = _play(env, 3)
    assert teacher.n_updates == 3
    for (task, total, reported), (seen_task, seen_ret) in zip(episodes, teacher.seen):
        assert task == seen_task and total == pytest.approx(seen_ret) == reported
    twin = UniformTeacher(SPACE, seed=0)
    np.testing.assert_array_equal(episodes[0][0], twin.sample_task())


def test_caller_task_wins_and_can_skip_the_update():
    teacher = UniformTeacher(SPACE, seed=0)
    env = CurriculumWrapper(_make()(), teacher)
    _, info = env.reset(seed=0, options={"task": [1.0, 2.0]})
    np.testing.assert_array_equal(info["task"], [1.0, 2.0])
    for _ in range(5):
        env.step(np.zeros(2))
    assert teacher.seen[-1][0] == [1.0, 2.0]
    env.reset(options={"task": [1.0, 1.0], "update_teacher": False})
    for _ in range(5):
        env.step(np.zeros(2))
    assert teacher.n_updates == 1
    with pytest.raises(ValueError, match="task"):
        env.reset(options={"task": [9.0, 0.0]})
    with pytest.raises(ValueError, match="no teacher"):
        CurriculumWrapper(_make()()).reset()
    with pytest.raises(ValueError, match="task_space"):
        CurriculumWrapper(_make()(), UniformTeacher(gym.spaces.Box(0.0, 1.0, (2,)), seed=0))


def test_sync_vector_env_shares_one_teacher_and_resets_each_sub_env_alone():
    teacher = UniformTeacher(SPACE, seed=0)
    fns = [lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k), teacher)
           for k in (2, 3, 5)]
    vec = gym.vector.SyncVectorEnv(fns)
    _, info = vec.reset(seed=0)
    tasks = [np.array(info["task"][i]) for i in range(3)]
    assert len({tuple(t) for t in tasks}) == 3  # its own task each
    for step in range(1, 31):
        _, _, _term, _trunc, info = vec.step(np.zeros((3, 2)))
        # NEXT_STEP autoreset: sub-env i (episodes of k steps) restarts at steps m (k + 1),
        # alone, with a new task from the shared teacher.
        expected = [step % (k + 1) == 0 for k in (2, 3, 5)]
        assert info.get("_task", np.zeros(3, bool)).tolist() == expected
        for i in np.flatnonzero(expected):
            assert not np.array_equal(info["task"][i], tasks[i])
            tasks[i] = np.array(info["task"][i])
    current = [np.asarray(t) for t in vec.get_attr("task")]
    assert teacher.n_updates == sum(31 // (k + 1) for k in (2, 3, 5))  # ends at m (k+1) - 1
    assert len({tuple(t) for t in current}) == 3


def _vector_run(vec_cls, **kw):
    teacher = UniformTeacher(SPACE, seed=3)
    vec = CurriculumVectorEnv(
        vec_cls([lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k))
                 for k in (2, 3)], **kw), teacher)
    obs, _ = vec.reset(seed=0)
    log = []
    for _ in range(12):
        obs, r, _term, _trunc, _info = vec.step(np.stack([controller(o) for o in obs]))
        log.append((obs.tolist(), r.tolist()))
    vec.close()
    return log, teacher.seen


def test_async_vector_env_with_the_teacher_in_the_parent():
    log_async, seen_async = _vector_run(gym.vector.AsyncVectorEnv)
    log_sync, seen_sync = _vector_run(gym.vector.SyncVectorEnv)
    assert len(seen_async) == 12 // 3 + 12 // 4 == len(seen_sync)
    assert log_async == log_sync and seen_async == seen_sync


def test_curriculum_vector_env_with_disabled_autoreset():
    teacher = UniformTeacher(SPACE, seed=0)
    vec = CurriculumVectorEnv(gym.vector.SyncVectorEnv(
        [lambda: CurriculumWrapper(PointMassReachEnv(max_episode_steps=2))] * 2,
        autoreset_mode="Disabled"), teacher)
    vec.reset(seed=0)
    before = vec.tasks.copy()
    vec.step(np.zeros((2, 2)))
    _, _, _, trunc, _ = vec.step(np.zeros((2, 2)))
    assert trunc.all() and teacher.n_updates == 2
    vec.reset(options={"reset_mask": np.array([True, False])})
    assert not np.array_equal(vec.tasks[0], before[0])
    np.testing.assert_array_equal(vec.tasks[1], before[1])


def _async_run(mode, context="fork"):
    """12 steps of AsyncVectorEnv (episodes of 2 and 3 steps) with the teacher in the parent;
    checks at every step that each new episode's first observation is on its new task."""
    teacher = UniformTeacher(SPACE, seed=3)
    fns = [lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k)) for k in (2, 3)]
    vec = CurriculumVectorEnv(gym.vector.AsyncVectorEnv(fns, autoreset_mode=mode, context=context),
                              teacher)
    obs, _ = vec.reset(seed=0)
    played = [[tuple(vec.tasks[0])], [tuple(vec.tasks[1])]]
    ended = np.zeros(2, bool)
    returns = [[0.0], [0.0]]
    for _ in range(12):
        obs, r, term, trunc, _ = vec.step(np.stack([controller(o) for o in obs]))
        starts = (term | trunc) if mode == "SameStep" else ended  # a new episode's first obs
        for i in range(2):
            if not (mode == "NextStep" and ended[i]):
                returns[i][-1] += r[i]
            if starts[i]:
                np.testing.assert_array_equal(obs[i][4], np.float32(vec.tasks[i][1]))  # its drag
                played[i].append(tuple(vec.tasks[i]))
                returns[i].append(0.0)
        ended = term | trunc
    vec.close()
    return teacher, played, returns


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_async_vector_env_both_autoreset_modes_feed_one_parent_teacher(mode):
    teacher, played, returns = _async_run(mode)
    n_finished = {"NextStep": 12 // 3 + 12 // 4, "SameStep": 12 // 2 + 12 // 3}[mode]
    assert teacher.n_updates == n_finished == len(teacher.seen)
    assert not set(played[0]) & set(played[1])  # each sub-env its own tasks
    # the teacher got exactly the episodes played, each with its own return
    finished = {(t, round(r, 9)) for i in range(2) for t, r in zip(played[i][:-1], returns[i][:-1])}
    assert finished == {(tuple(t), round(r, 9)) for t, r in teacher.seen}
    if mode == "SameStep":  # the same teacher calls as stable-baselines3 (same-step resets)
        sync = CurriculumVectorEnv(gym.vector.SyncVectorEnv(
            [lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k)) for k in (2, 3)],
            autoreset_mode=mode), twin := UniformTeacher(SPACE, seed=3))
        obs, _ = sync.reset(seed=0)
        for _ in range(12):
            obs, *_ = sync.step(np.stack([controller(o) for o in obs]))
        assert twin.seen == teacher.seen


def test_same_step_needs_the_curriculum_wrapper_outermost():
    teacher = UniformTeacher(SPACE, seed=0)
    outer = gym.wrappers.RecordEpisodeStatistics
    with pytest.raises(TypeError, match="outermost"):
        CurriculumVectorEnv(gym.vector.SyncVectorEnv(
            [lambda: outer(CurriculumWrapper(PointMassReachEnv()))], autoreset_mode="SameStep"),
            teacher)
    # NEXT_STEP hands tasks over through the whole wrapper chain: any order works
    vec = CurriculumVectorEnv(gym.vector.SyncVectorEnv(
        [lambda: outer(CurriculumWrapper(PointMassReachEnv(max_episode_steps=2)))] * 2), teacher)
    vec.reset(seed=0)
    for _ in range(6):
        vec.step(np.zeros((2, 2)))
    assert teacher.n_updates == 4
    with pytest.raises(ValueError, match="teacher=None"):
        CurriculumVectorEnv(gym.vector.SyncVectorEnv(
            [lambda: CurriculumWrapper(PointMassReachEnv(), teacher)]), teacher)
    with pytest.raises(TypeError, match="VectorEnv"):
        CurriculumVectorEnv(PointMassReachEnv(), teacher)
    for mode in ("NextStep", "SameStep"):
        with pytest.raises(TypeError, match="CurriculumWrapper"):
            CurriculumVectorEnv(gym.vector.SyncVectorEnv([PointMassReachEnv], autoreset_mode=mode),
                                teacher)


@pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                    reason="stable-baselines3 not installed")
def test_stable_baselines3_dummy_vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv

    teacher = UniformTeacher(SPACE, seed=0)
    vec = DummyVecEnv([lambda: CurriculumWrapper(PointMassReachEnv(max_episode_steps=3), teacher)] * 2)
    vec.seed(0)
    vec.reset()
    for _ in range(9):
        vec.step(np.zeros((2, 2), dtype=np.float32))
    assert teacher.n_updates == 6
    tasks = [tuple(t) for t, _ in teacher.seen]
    assert len(set(tasks)) == 6  # a fresh task at each sub-env's own reset
