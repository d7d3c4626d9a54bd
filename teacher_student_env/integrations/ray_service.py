"""A curriculum service: one teacher for env workers in other processes or machines
(extra ``ray`` for the actor; :class:`CurriculumService` itself is plain Python).

The Syllabus pattern (Sullivan et al., 2023): the teacher lives in one place, the
service; every env worker, wherever it runs, asks it for its next task and reports each
finished episode's return to it::

    import ray
    from teacher_student_env.integrations.ray_service import (
        RemoteCurriculumWrapper, start_curriculum_service)

    ray.init()
    service = start_curriculum_service(functools.partial(baselines.make, "alp-gmm",
                                                         task_space, seed=0))

    @ray.remote
    def worker(service, env_id):            # or each SubprocVecEnv / torchrl worker's env
        env = RemoteCurriculumWrapper(gymnasium.make(ENV_ID), service, env_id)
        ...                                  # any RL loop: reset/step as usual
        env.close()                          # delivers the last report

    ray.get([worker.remote(service, i) for i in range(8)])
    state = ray.get(service.state_dict.remote())   # the teacher's state (plain data)

Exactly-once bookkeeping: every task handed out gets a unique ``task_id``; a report names
it, and a second report of the same id, or one of an id never handed out (or handed to
another env), is refused with ValueError, so a retried or duplicated message cannot update
the teacher twice. :meth:`CurriculumService.outstanding` lists tasks whose returns have not
arrived (e.g. from a worker that died). A report the teacher refuses (a NaN, an infinity, a
string, a return beyond the teacher's bound) raises, and its task leaves the outstanding list
for :meth:`CurriculumService.refused`: its one report came, so a retry of that id is refused. Tasks are handed out from per-env queues:
``queue_size=0`` (default) samples each task when the env asks, after every report that
arrived before; ``queue_size=k`` keeps ``k`` tasks sampled ahead per env.

Threads: every method of :class:`CurriculumService` holds one lock, so envs in threads of one
process may share a service object (the teacher itself is not thread-safe: only the
service's calls reach it).

Ordering: Ray runs one caller's calls to an actor in the order it submitted them, so a
worker's report of episode ``n`` reaches the teacher before its request for episode
``n + 1`` (:class:`RemoteCurriculumWrapper` submits the report when the episode ends and
waits for it, together with its next task, at the next reset). Reports of different
workers interleave in arrival order.

The teacher is built *inside* the service's process from ``teacher_factory`` (a teacher
object sent there instead would refuse to work: see
:meth:`teacher_student_env.teacher.Teacher.claim_process`).
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable, Hashable
from typing import Any

import gymnasium as gym
import numpy as np

from ..envs._common import check_reward
from ..spaces import check_return, check_task
from ..teacher import Teacher
from ..threads import single_threaded

__all__ = ["CurriculumService", "RemoteCurriculumWrapper", "start_curriculum_service"]


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:  # pragma: no cover - depends on the installation
        raise ImportError(
            "the curriculum service's Ray actor needs ray: pip install 'teacher-student-env[ray]'",
            name="ray",
        ) from None
    return ray


class CurriculumService:
    """One teacher serving tasks to many envs, with per-env task queues and exactly-once
    return bookkeeping (the body of the Ray actor; usable directly in one process).

    Parameters
    ----------
    teacher_factory:
        Zero-argument callable returning the :class:`~teacher_student_env.teacher.Teacher`
        (called once, in the service's process).
    queue_size:
        Tasks kept sampled ahead per env (int >= 0; default 0: sample on request).
    """

    def __init__(self, teacher_factory: Callable[[], Teacher], *, queue_size: int = 0) -> None:
        from ..checks import check_int

        if not callable(teacher_factory):
            raise TypeError(f"teacher_factory must be a zero-argument callable; got {teacher_factory!r}")
        self.queue_size = check_int("queue_size", queue_size, 0)
        teacher = teacher_factory()
        if not isinstance(teacher, Teacher):
            raise TypeError(f"teacher_factory must return a Teacher; got {type(teacher).__name__}")
        self.teacher = teacher
        self._queues: dict[Hashable, collections.deque[tuple[int, np.ndarray]]] = {}
        self._outstanding: dict[int, tuple[Hashable, np.ndarray]] = {}
        self._history: list[dict[str, Any]] = []
        self._refused: dict[int, dict[str, Any]] = {}
        self._next_id = 0
        # one lock around every public method: the teacher, the queues and the counters
        # change together (threads of one process; the Ray actor runs one call at a time)
        self._lock = threading.Lock()

    def _sample(self) -> tuple[int, np.ndarray]:
        with single_threaded():
            task = self.teacher.sample_task()
        task_id, self._next_id = self._next_id, self._next_id + 1
        return task_id, task

    def next_task(self, env_id: Hashable) -> tuple[int, list[float]]:
        """The next task for env ``env_id``: ``(task_id, task)`` (task as a list of floats)."""
        with self._lock:
            return self._next_task(env_id)

    def _next_task(self, env_id: Hashable) -> tuple[int, list[float]]:
        queue = self._queues.setdefault(env_id, collections.deque())
        task_id, task = queue.popleft() if queue else self._sample()
        while len(queue) < self.queue_size:
            queue.append(self._sample())
        self._outstanding[task_id] = (env_id, task)
        return task_id, task.tolist()

    def report(self, env_id: Hashable, task_id: int, episodic_return: float) -> int:
        """Give the teacher the return of task ``task_id`` played by ``env_id``; returns the
        teacher's update count. ValueError (nothing changed) for a duplicate or unknown id.

        A return the teacher refuses (TypeError for a string or a bool, ValueError for NaN,
        an infinity or a value beyond its bound) is raised, and the task is withdrawn from
        :meth:`outstanding` into :meth:`refused` (the teacher is unchanged)."""
        with self._lock:
            return self._report(env_id, task_id, episodic_return)

    def _report(self, env_id: Hashable, task_id: int, episodic_return: float) -> int:
        entry = self._outstanding.get(task_id)
        if entry is None:
            if isinstance(task_id, int) and task_id in self._refused:
                raise ValueError(
                    f"task_id {task_id} (env {env_id!r}) was refused earlier "
                    f"({self._refused[task_id]['error']}): each task gets one report")
            done = any(h["task_id"] == task_id for h in self._history[-10_000:])
            raise ValueError(
                f"task_id {task_id!r} was "
                + ("already reported" if done else "never handed out")
                + f" (env {env_id!r}): each return is accepted exactly once"
            )
        if entry[0] != env_id:
            raise ValueError(f"task_id {task_id} was handed to env {entry[0]!r}, not {env_id!r}")
        try:
            r = check_return(episodic_return, "episodic_return")
            with single_threaded():
                self.teacher.update(entry[1], r)
        except (TypeError, ValueError) as exc:  # refused: the teacher is unchanged
            del self._outstanding[task_id]
            self._refused[int(task_id)] = {"env_id": env_id, "task_id": int(task_id),
                                           "task": entry[1].tolist(),
                                           "error": f"{type(exc).__name__}: {exc}"}
            raise
        del self._outstanding[task_id]
        self._history.append(
            {"env_id": env_id, "task_id": int(task_id), "task": entry[1].tolist(), "return": float(r)}
        )
        return int(self.teacher.n_updates)

    def release(self, env_id: Hashable, task_id: int) -> bool:
        """Withdraw task ``task_id`` handed to ``env_id`` and never finished (the env closed
        before its episode ended): no return will come, and it leaves :meth:`outstanding`.
        Returns whether it was outstanding; ValueError if it was handed to another env."""
        with self._lock:
            return self._release(env_id, task_id)

    def _release(self, env_id: Hashable, task_id: int) -> bool:
        entry = self._outstanding.get(task_id)
        if entry is None:
            return False
        if entry[0] != env_id:
            raise ValueError(f"task_id {task_id} was handed to env {entry[0]!r}, not {env_id!r}")
        del self._outstanding[task_id]
        return True

    def outstanding(self) -> dict[int, Hashable]:
        """Handed-out tasks whose returns have not arrived: ``{task_id: env_id}``."""
        with self._lock:
            return {k: v[0] for k, v in self._outstanding.items()}

    def refused(self) -> list[dict[str, Any]]:
        """Reports the teacher refused, in arrival order: ``env_id``, ``task_id``, ``task``,
        ``error`` (their tasks are no longer outstanding)."""
        with self._lock:
            return [dict(v) for v in self._refused.values()]

    def history(self) -> list[dict[str, Any]]:
        """Every accepted report, in arrival order: ``env_id``, ``task_id``, ``task``, ``return``."""
        with self._lock:
            return [dict(h) for h in self._history]

    def n_updates(self) -> int:
        """The teacher's update count."""
        with self._lock:
            return int(self.teacher.n_updates)

    def state_dict(self) -> dict[str, Any]:
        """The teacher's ``state_dict()`` (plain data)."""
        with self._lock:
            return self.teacher.state_dict()


def start_curriculum_service(
    teacher_factory: Callable[[], Teacher],
    *,
    queue_size: int = 0,
    name: str | None = None,
    **actor_options: Any,
) -> Any:
    """Start a :class:`CurriculumService` as a Ray actor (Ray must be initialised) and
    return its handle (picklable: pass it to the env workers).

    ``name``: an optional actor name (``ray.get_actor(name)`` finds it). The actor takes no
    CPU slot (``num_cpus=0``) unless ``actor_options`` say otherwise; its BLAS/OpenMP pools
    are limited to one thread while the teacher samples or learns.
    """
    ray = _import_ray()
    if not ray.is_initialized():
        raise RuntimeError("start_curriculum_service needs Ray running: call ray.init() first")
    options: dict[str, Any] = {"num_cpus": 0, **actor_options}
    if name is not None:
        options["name"] = name
    return ray.remote(CurriculumService).options(**options).remote(teacher_factory, queue_size=queue_size)


class RemoteCurriculumWrapper(gym.Wrapper):
    """A parametric env whose tasks come from a curriculum service (a Ray actor handle, or a
    :class:`CurriculumService` in the same process) and whose returns go back to it.

    Parameters
    ----------
    env:
        A parametric env (has a ``task_space``; accepts ``reset(options={"task": p})``).
    service:
        The handle from :func:`start_curriculum_service` (or a ``CurriculumService``).
    env_id:
        This env's key in the service (its task queue); unique per env (e.g. worker rank).

    A reset with ``options={"task": p}`` plays ``p`` and reports nothing. Call
    :meth:`close` (or :meth:`flush`) at the end so that the last episode's report is
    delivered and confirmed.
    """

    def __init__(self, env: gym.Env, service: Any, env_id: Hashable) -> None:
        from ..envs.parametric import get_task_space

        super().__init__(env)
        self.task_space = get_task_space(env)
        self.service = service
        self.env_id = env_id
        self._remote = hasattr(getattr(service, "next_task", None), "remote")
        self.task: np.ndarray | None = None
        self.task_id: int | None = None
        self.episode_return = 0.0
        self._running = False
        self._report: Any = None

    def _call(self, method: str, *args: Any) -> Any:
        fn = getattr(self.service, method)
        return fn.remote(*args) if self._remote else fn(*args)

    def flush(self) -> None:
        """Wait for the last report to be accepted (raises its error if it was refused)."""
        if self._report is not None:
            report, self._report = self._report, None
            if self._remote:
                _import_ray().get(report)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        opts = dict(options) if options else {}
        if opts.get("task") is not None:
            self.flush()
            task, self.task_id = check_task(opts["task"], self.task_space, 'options["task"]'), None
        else:
            request = self._call("next_task", self.env_id)
            if self._remote:  # one wait for the pending report and the next task
                ray = _import_ray()
                pending = [self._report, request] if self._report is not None else [request]
                self._report = None
                request = ray.get(pending)[-1]
            else:
                self._report = None
            task_id, task = request
            task = check_task(task, self.task_space, "the service's task")
            self.task_id = int(task_id)
        opts["task"] = task
        obs, info = self.env.reset(seed=seed, options=opts)
        self.task = np.array(task, dtype=np.float64)
        self.episode_return = 0.0
        self._running = True
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_return += check_reward(reward, self.env)  # "1.5" or True: TypeError
        if (terminated or truncated) and self._running:
            self._running = False
            info = dict(info)
            info["curriculum_task"] = self.task.copy()  # type: ignore[union-attr]
            info["curriculum_return"] = self.episode_return
            info["curriculum_task_id"] = self.task_id
            if self.task_id is not None:
                self._report = self._call("report", self.env_id, self.task_id, self.episode_return)
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        """Wait for the last report, and release a task fetched by the last reset whose
        episode never ended, so the service's :meth:`CurriculumService.outstanding` lists only
        tasks of envs that are still playing (or died).

        The env is closed and the task released even when the last report was refused;
        that report's error is raised afterwards."""
        try:
            self.flush()
        finally:
            try:
                if self._running and self.task_id is not None:
                    self._running = False
                    released = self._call("release", self.env_id, self.task_id)
                    if self._remote:
                        _import_ray().get(released)
            finally:
                super().close()
