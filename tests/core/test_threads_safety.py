"""Issue 28 (items 10, 11): ``CurriculumService`` used from several threads at once keeps its
bookkeeping exact, and a return refused at report time does not stay outstanding."""

from __future__ import annotations

import math
import sys
import threading
from functools import partial

import numpy as np
import pytest

from baselines import make as make_teacher
from teacher_student_env import make_task_space
from teacher_student_env.integrations.ray_service import CurriculumService, RemoteCurriculumWrapper

SPACE = make_task_space([0.0, 0.0], [1.0, 1.0])


@pytest.fixture
def tiny_switch_interval():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # a thread switch between almost any two bytecodes
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def test_service_from_four_threads(tiny_switch_interval):
    # ALP-GMM with a small fit window: refits (and their state) happen while threads race
    service = CurriculumService(partial(make_teacher, "alp-gmm", SPACE, seed=0, fit_rate=20),
                                queue_size=1)
    # before the lock: IndexError inside ALP-GMM's update within about 100 episodes per thread
    n_threads, n_episodes = 4, 100
    errors: list[BaseException] = []
    played: dict[int, list[int]] = {k: [] for k in range(n_threads)}
    start = threading.Barrier(n_threads)

    def worker(k: int) -> None:
        try:
            start.wait()
            for _ in range(n_episodes):
                task_id, task = service.next_task(k)
                service.report(k, task_id, float(np.sum(task)))
                played[k].append(task_id)
        except BaseException as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    total = n_threads * n_episodes
    history = service.history()
    assert service.n_updates() == total == len(history)
    ids = [h["task_id"] for h in history]
    assert len(set(ids)) == total  # unique ids, each reported once
    assert sorted(i for k in played for i in played[k]) == sorted(ids)
    for h in history:
        assert math.isfinite(h["return"]) and h["return"] == pytest.approx(sum(h["task"]))
    assert service.outstanding() == {}  # queued tasks are not handed out yet
    state = service.state_dict()
    twin = make_teacher("alp-gmm", SPACE, seed=0, fit_rate=20)
    twin.load_state_dict(state)  # a consistent state (it loads)
    assert twin.n_updates == total


def test_a_refused_report_is_not_left_outstanding():
    service = CurriculumService(partial(make_teacher, "random", SPACE, seed=0))
    for bad, err in ((float("nan"), ValueError), (float("inf"), ValueError), ("1.5", TypeError),
                     (True, TypeError), (np.bool_(True), TypeError), (1e300, ValueError)):
        task_id, _ = service.next_task("a")
        with pytest.raises(err, match="episodic_return"):
            service.report("a", task_id, bad)
        assert service.outstanding() == {}
        with pytest.raises(ValueError, match="refused"):
            service.report("a", task_id, 1.0)  # its one report came: no second chance
    assert service.n_updates() == 0 and service.history() == []
    assert [r["task_id"] for r in service.refused()] == list(range(6))


def test_close_is_clean_after_a_refused_report():
    """The in-process wrapper raises at the step that ends the episode; its close() then
    closes the env and leaves nothing outstanding."""
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    service = CurriculumService(partial(make_teacher, "random", PointMassReachEnv().task_space,
                                        seed=0, return_bounds=(0.0, 1e-300)))
    env = RemoteCurriculumWrapper(PointMassReachEnv(max_episode_steps=2), service, "a")
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match="return_bounds"):
        env.step(np.zeros(2, dtype=np.float32))  # the return overflows the teacher's bound
    env.close()
    assert service.outstanding() == {} and len(service.refused()) == 1


class _Future:
    def __init__(self, fn, args):
        try:
            self.value, self.error = fn(*args), None
        except Exception as exc:  # noqa: BLE001 - delivered at get, as Ray does
            self.value, self.error = None, exc


class _FakeRay:
    """What the wrapper uses of Ray: ``ray.get`` of one future or a list of them."""

    @staticmethod
    def get(x):
        if isinstance(x, list):
            return [_FakeRay.get(f) for f in x]
        if x.error is not None:
            raise x.error
        return x.value


class _Handle:
    """An actor handle over a CurriculumService in this process (``handle.method.remote``)."""

    def __init__(self, service):
        self._service = service

    def __getattr__(self, name):
        fn = getattr(self._service, name)
        return type("M", (), {"remote": staticmethod(lambda *a: _Future(fn, a))})()


def test_remote_close_is_clean_after_a_refused_report(monkeypatch):
    """Over Ray the refused report surfaces at close(): the env is still closed, the last
    task released, and nothing stays outstanding."""
    from teacher_student_env.envs.point_mass import PointMassReachEnv
    from teacher_student_env.integrations import ray_service

    monkeypatch.setattr(ray_service, "_import_ray", lambda: _FakeRay)
    service = CurriculumService(partial(make_teacher, "random", PointMassReachEnv().task_space,
                                        seed=0, return_bounds=(0.0, 1e-300)))
    inner = PointMassReachEnv(max_episode_steps=2)
    closed = []
    inner.close = lambda: closed.append(True)
    env = RemoteCurriculumWrapper(inner, _Handle(service), "a")
    assert env._remote
    env.reset(seed=0)
    env.step(np.zeros(2, dtype=np.float32))
    env.step(np.zeros(2, dtype=np.float32))  # ends the episode: its report is refused remotely
    with pytest.raises(ValueError, match="return_bounds"):
        env.close()
    assert closed == [True]
    assert service.outstanding() == {} and len(service.refused()) == 1
