"""The curriculum service: one teacher, tasks from per-env queues, every return exactly once
(the bookkeeping in one process, then 2 env workers on a private local Ray)."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from baselines import make as make_teacher
from teacher_student_env.envs.point_mass import PointMassReachEnv
from teacher_student_env.integrations.ray_service import (
    CurriculumService,
    RemoteCurriculumWrapper,
    start_curriculum_service,
)

SPACE = PointMassReachEnv().task_space
FACTORY = partial(make_teacher, "alp-gmm", SPACE, seed=0)


def _play(env, n_episodes):
    """Episodes with a fixed push towards the goal; (task_id, task, return) each."""
    out = []
    for _ in range(n_episodes):
        obs, _ = env.reset()
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(np.clip(obs[:2], -1, 1).astype(np.float32))
            done = term or trunc
        out.append((info["curriculum_task_id"], tuple(info["curriculum_task"]), info["curriculum_return"]))
    env.close()
    return out


def test_service_bookkeeping_in_one_process():
    service = CurriculumService(FACTORY, queue_size=2)
    envs = [RemoteCurriculumWrapper(PointMassReachEnv(max_episode_steps=4), service, k) for k in "ab"]
    played = {k: _play(env, 5) for k, env in zip("ab", envs)}
    assert service.n_updates() == 10 and service.outstanding() == {}
    history = service.history()
    assert sorted(h["task_id"] for h in history) == sorted(i for k in "ab" for i, _, _ in played[k])
    for k in "ab":
        mine = [(h["task_id"], tuple(h["task"]), h["return"]) for h in history if h["env_id"] == k]
        assert mine == played[k]
    twin = FACTORY()
    # queue_size=2: env "a" got the first task sampled, then two were queued for it
    np.testing.assert_array_equal(history[0]["task"], twin.sample_task())
    tid, _ = service.next_task("a")
    with pytest.raises(ValueError, match="handed to env"):
        service.report("b", tid, 1.0)
    service.report("a", tid, 1.0)
    with pytest.raises(ValueError, match="already reported"):
        service.report("a", tid, 1.0)
    with pytest.raises(ValueError, match="never handed out"):
        service.report("a", 10_000, 1.0)
    with pytest.raises(ValueError, match="episodic_return"):
        service.report("a", service.next_task("a")[0], float("nan"))
    assert service.n_updates() == 11 and service.outstanding() == {}  # the refused one left it
    with pytest.raises(ValueError, match="queue_size"):
        CurriculumService(FACTORY, queue_size=-1)
    with pytest.raises(TypeError, match="Teacher"):
        CurriculumService(lambda: object())


def test_service_without_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if ray were not installed
    with pytest.raises(ImportError, match=r"teacher-student-env\[ray\]"):
        start_curriculum_service(FACTORY)


def _worker(service, env_id, n_episodes):
    env = RemoteCurriculumWrapper(PointMassReachEnv(max_episode_steps=5), service, env_id)
    return os.getpid(), _play(env, n_episodes)


def test_two_ray_workers_share_one_teacher(monkeypatch):
    ray = pytest.importorskip("ray")
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")  # no ~/.ray/auth_token
    token = Path.home() / ".ray" / "auth_token"
    had_token = token.exists()
    ray_tmp = Path(tempfile.mkdtemp(prefix="tse-ray-", dir="/tmp"))
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers need no tests/
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
                 _temp_dir=str(ray_tmp), runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
        service = start_curriculum_service(FACTORY, queue_size=1)
        collect = ray.remote(num_cpus=1)(_worker)
        pids, played = zip(*ray.get([collect.remote(service, rank, 12) for rank in range(2)]))
        history = ray.get(service.history.remote())
        n_updates = ray.get(service.n_updates.remote())
        outstanding = ray.get(service.outstanding.remote())
        # a return refused at report time (NaN) leaves the outstanding list (issue 28, item 11)
        tid, _ = ray.get(service.next_task.remote("late"))
        with pytest.raises(ValueError, match="episodic_return"):
            ray.get(service.report.remote("late", tid, float("nan")))
        assert ray.get(service.outstanding.remote()) == {}
        assert [r["task_id"] for r in ray.get(service.refused.remote())] == [tid]
    finally:
        ray.shutdown()
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert os.getpid() not in pids  # the episodes ran in Ray's worker processes
    # one teacher: every return arrived exactly once, from the worker that played it
    assert n_updates == 24 == len(history) and outstanding == {}
    ids = [h["task_id"] for h in history]
    assert len(set(ids)) == 24
    for rank in range(2):
        mine = [(h["task_id"], tuple(h["task"]), h["return"]) for h in history if h["env_id"] == rank]
        assert mine == played[rank]
    tasks = [{t for _, t, _ in played[rank]} for rank in range(2)]
    assert len(tasks[0]) == len(tasks[1]) == 12 and not tasks[0] & tasks[1]
    deadline = time.time() + 20
    while _ray_processes(ray_tmp) and time.time() < deadline:
        time.sleep(0.2)
    assert _ray_processes(ray_tmp) == []
    assert token.exists() == had_token
    shutil.rmtree(ray_tmp, ignore_errors=True)


def _ray_processes(ray_tmp: Path) -> list[int]:
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if str(ray_tmp) in cmd:
                pids.append(int(entry.name))
    return pids


def test_close_releases_a_task_whose_episode_never_ended():
    """An env closed mid-episode (or right after a reset) withdraws its task, so outstanding()
    lists only tasks of envs still playing (before: the task stayed listed for ever)."""
    service = CurriculumService(FACTORY)
    env = RemoteCurriculumWrapper(PointMassReachEnv(max_episode_steps=50), service, "a")
    _play(RemoteCurriculumWrapper(PointMassReachEnv(max_episode_steps=4), service, "b"), 2)
    env.reset()
    env.step(np.zeros(2, dtype=np.float32))
    assert list(service.outstanding().values()) == ["a"]
    tid = next(iter(service.outstanding()))
    with pytest.raises(ValueError, match="handed to env"):
        service.release("b", tid)
    env.close()
    assert service.outstanding() == {} and service.n_updates() == 2
    assert service.release("a", tid) is False  # already released: nothing to do
