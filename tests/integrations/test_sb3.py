"""One teacher in the parent of stable-baselines3 vector envs (CurriculumVecEnv), and the
guard against teachers copied into worker processes."""

from __future__ import annotations

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="stable-baselines3 not installed")

from _views_helpers import PM_ID, UniformTeacher, controller
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

from teacher_student_env import CurriculumVectorEnv, CurriculumWrapper
from teacher_student_env.envs.point_mass import PointMassReachEnv
from teacher_student_env.integrations.sb3 import CurriculumVecEnv, curriculum_env_fn

warnings.filterwarnings("ignore", message=".*Box observation space.*")
SPACE = PointMassReachEnv().task_space


def _fns():
    return [lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k)) for k in (2, 3)]


def _run_sb3(vec):
    teacher = UniformTeacher(SPACE, seed=3)
    venv = CurriculumVecEnv(vec, teacher)
    venv.seed(0)
    obs = venv.reset()
    log = []
    for _ in range(12):
        obs, rew, dones, _ = venv.step(np.stack([controller(o) for o in obs]))
        log.append((obs.copy(), rew.copy()))
        for i in np.flatnonzero(dones):
            # the first observation of the new episode, on its new task (drag = obs[4])
            assert obs[i][4] == np.float32(venv.tasks[i][1])
    venv.close()
    return log, teacher.seen


def test_sb3_dummy_and_subproc_match_gymnasium_same_step_exactly():
    log_dummy, seen_dummy = _run_sb3(DummyVecEnv(_fns()))
    log_sub, seen_sub = _run_sb3(SubprocVecEnv(_fns(), start_method="fork"))
    teacher = UniformTeacher(SPACE, seed=3)
    vec = CurriculumVectorEnv(gym.vector.SyncVectorEnv(_fns(), autoreset_mode="SameStep"), teacher)
    obs, _ = vec.reset(seed=0)
    log_gym = []
    for _ in range(12):
        obs, rew, _t, _tr, _ = vec.step(np.stack([controller(o) for o in obs]))
        log_gym.append((obs.copy(), rew.copy()))
    # 12 steps, episodes of 2 and 3 steps (SB3 resets in the same step): 6 + 4 episodes
    assert len(seen_dummy) == 10 and seen_dummy == seen_sub == teacher.seen
    for (o1, r1), (o2, r2), (o3, r3) in zip(log_dummy, log_sub, log_gym):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_allclose(o1, o3, rtol=0, atol=1e-6)
        np.testing.assert_allclose(r1, r3, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=1e-6, atol=1e-6)


class _EpisodeLog(BaseCallback):
    """Per finished episode, in sub-env index order: (env index, task, Monitor return)."""

    def __init__(self):
        super().__init__()
        self.episodes: list[tuple[int, tuple, float]] = []

    def _on_step(self) -> bool:
        for i, (done, info) in enumerate(zip(self.locals["dones"], self.locals["infos"])):
            if done:
                self.episodes.append((i, tuple(info["curriculum_task"]), info["episode"]["r"]))
        return True


def _check_training(teacher, log, n_envs=2):
    assert len(log.episodes) >= 10
    assert teacher.n_updates == len(log.episodes)  # every finished episode, once
    seen_tasks = [tuple(t) for t, _ in teacher.seen]
    assert seen_tasks == [t for _, t, _ in log.episodes]  # same order
    np.testing.assert_allclose([r for _, r in teacher.seen], [r for _, _, r in log.episodes],
                               rtol=0, atol=1e-5)  # Monitor rounds to 6 decimals
    per_env = [{t for i, t, _ in log.episodes if i == k} for k in range(n_envs)]
    assert all(per_env) and not per_env[0] & per_env[1]  # different tasks across envs
    assert len(set(seen_tasks)) == len(seen_tasks)


def test_sac_over_two_subprocess_workers_feeds_the_parent_teacher():
    # default start method (forkserver): the factories travel pickled into the workers
    venv = CurriculumVecEnv(SubprocVecEnv([curriculum_env_fn(PM_ID, max_episode_steps=10)] * 2),
                            teacher := UniformTeacher(SPACE, seed=0))
    log = _EpisodeLog()
    model = SAC("MlpPolicy", venv, learning_starts=64, batch_size=32, train_freq=4,
                policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    model.learn(300, callback=log)
    venv.close()
    _check_training(teacher, log)
    assert model.num_timesteps >= 300 and len(model.ep_info_buffer) > 0


def test_ppo_over_two_subprocess_workers_feeds_the_parent_teacher():
    venv = CurriculumVecEnv(
        SubprocVecEnv([curriculum_env_fn(PM_ID, max_episode_steps=12)] * 2, start_method="fork"),
        teacher := UniformTeacher(SPACE, seed=1))
    log = _EpisodeLog()
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1,
                policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    model.learn(256, callback=log)
    venv.close()
    _check_training(teacher, log)


def test_adapter_refuses_wrong_setups_clearly():
    teacher = UniformTeacher(SPACE, seed=0)
    with pytest.raises(TypeError, match="directly"):
        CurriculumVecEnv(VecMonitor(DummyVecEnv(_fns())), teacher)
    with pytest.raises(TypeError, match="outermost"):
        CurriculumVecEnv(DummyVecEnv([lambda: Monitor(CurriculumWrapper(PointMassReachEnv()))]), teacher)
    with pytest.raises(TypeError, match="CurriculumWrapper"):
        CurriculumVecEnv(DummyVecEnv([PointMassReachEnv]), teacher)
    with pytest.raises(ValueError, match="teacher=None"):
        CurriculumVecEnv(DummyVecEnv([lambda: CurriculumWrapper(PointMassReachEnv(), teacher)]),
                         teacher)
    with pytest.raises(TypeError, match="Teacher"):
        CurriculumVecEnv(DummyVecEnv(_fns()), object())
    # a sub-env whose deferred reset never got its task refuses to step
    env = CurriculumWrapper(PointMassReachEnv(max_episode_steps=1))
    env.curriculum_configure(0, True)
    env.reset(options={"task": [1.0, 1.0]})
    env.step(np.zeros(2))
    env.reset()
    with pytest.raises(RuntimeError, match="never came"):
        env.step(np.zeros(2))


def _closure_factory(teacher):
    return lambda: CurriculumWrapper(PointMassReachEnv(max_episode_steps=3), teacher)


@pytest.mark.parametrize("context", ["fork", "forkserver"])
def test_teacher_copied_into_a_worker_refuses_to_learn_there(context):
    teacher = UniformTeacher(SPACE, seed=0)
    vec = gym.vector.AsyncVectorEnv([_closure_factory(teacher)] * 2, context=context)
    with pytest.raises(RuntimeError, match="copied into process"):
        vec.reset(seed=0)
    vec.close(terminate=True)
    assert teacher.n_updates == 0


def test_teacher_copies_in_the_same_process_keep_working():
    teacher = UniformTeacher(SPACE, seed=0)
    for twin in (copy.deepcopy(teacher), pickle.loads(pickle.dumps(teacher))):
        np.testing.assert_array_equal(twin.sample_task(), UniformTeacher(SPACE, seed=0).sample_task())
        twin.update([1.0, 1.0], 2.0)
        assert twin.n_updates == 1
    clone = pickle.loads(pickle.dumps(teacher))
    clone._owner_pid = -1  # as if it had been created in another process
    with pytest.raises(RuntimeError, match="claim_process"):
        clone.update([1.0, 1.0], 2.0)
    with pytest.raises(RuntimeError, match="copied"):
        clone.sample_tasks(2)
    assert clone.n_updates == 0
    clone.claim_process()
    clone.update_many([[1.0, 1.0]], [2.0])
    assert clone.n_updates == 1


def test_vec_normalize_on_top_and_batched_observations():
    from stable_baselines3.common.vec_env import VecNormalize

    from teacher_student_env.envs.curriculum import write_batch_item

    teacher = UniformTeacher(SPACE, seed=0)
    venv = VecNormalize(CurriculumVecEnv(DummyVecEnv(_fns()), teacher))
    obs = venv.reset()
    for _ in range(6):
        obs, _, _, _ = venv.step(np.stack([controller(o) for o in obs]))
    assert teacher.n_updates == 3 + 2 and venv.get_attr("curriculum_index") == [0, 1]
    batch = {"a": np.zeros((2, 3)), "b": (np.zeros(2), np.zeros((2, 1)))}
    write_batch_item(batch, 1, {"a": np.ones(3), "b": (5.0, [7.0])})
    assert batch["a"][1].tolist() == [1, 1, 1] and batch["a"][0].tolist() == [0, 0, 0]
    assert batch["b"][0].tolist() == [0, 5] and batch["b"][1].tolist() == [[0], [7]]


def test_sb3_vec_env_over_the_vector_toy_teacher_env():
    # SB3 refused VectorToyTeacherEnv ("not a Gymnasium environment"); SB3VecEnv adapts it
    from teacher_student_env.integrations.sb3 import SB3VecEnv
    from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

    raw = SB3VecEnv(VectorToyTeacherEnv(4, max_episodes=3, seed=0))
    raw.seed(5)
    obs = raw.reset()
    assert obs.shape == (4, raw.observation_space.shape[0])
    dones_seen = 0
    for t in range(7):
        raw.step_async(np.zeros((4, 2), dtype=np.float32))
        obs, rewards, dones, infos = raw.step_wait()
        assert rewards.shape == (4,) and len(infos) == 4
        if dones.any():
            dones_seen += 1
            for i in np.flatnonzero(dones):
                assert infos[i]["TimeLimit.truncated"] is True
                assert infos[i]["n_episodes"] == 3  # the finished episode's info, not the new one's
                assert infos[i]["terminal_observation"].shape == obs[i].shape
            assert not obs[dones].any()  # the restarted sub-envs' first observation
    assert dones_seen == 2  # steps 3 and 6 end the 3-episode budget
    with pytest.raises(NotImplementedError, match="venv"):
        raw.env_method("reset")
    with pytest.raises(ValueError, match="same_step"):
        SB3VecEnv(VectorToyTeacherEnv(2, max_episodes=3, autoreset_mode="disabled"))
    with pytest.raises(TypeError, match="VectorEnv"):
        SB3VecEnv(object())
    venv = VecMonitor(SB3VecEnv(VectorToyTeacherEnv(8, max_episodes=16, seed=0)))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256 and len(model.ep_info_buffer) == 16
