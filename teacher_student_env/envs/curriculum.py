"""``CurriculumWrapper``: the teacher-student loop as a gymnasium wrapper whose agent is the
student; the teacher is embedded.

Single env, or ``SyncVectorEnv`` with one teacher shared by all sub-envs::

    teacher = baselines.make("alp-gmm", task_space, seed=0)
    env = CurriculumWrapper(gymnasium.make("teacher_student_env/PointMassReach-v0"), teacher)
    vec = gymnasium.vector.SyncVectorEnv([lambda: CurriculumWrapper(make(), teacher)] * 4)

Each ``reset`` asks the teacher for a task (unless the caller passes
``options={"task": p}``), and each finished episode (terminated or truncated) updates the
teacher with ``(task, episodic_return)``. Every sub-env gets its own task at its own reset;
a vector env never resets all sub-envs when one finishes.

``AsyncVectorEnv`` (teacher in the parent process)
---------------------------------------------------
Sub-processes cannot share a Python teacher object, so the teacher stays in the parent and
:class:`CurriculumVectorEnv` routes tasks and returns:

* each sub-env is ``CurriculumWrapper(env, teacher=None)``; at the end of each episode it
  reports ``info["curriculum_task"]`` and ``info["curriculum_return"]``, which the vector env
  stacks into the step's infos (with their ``"_curriculum_task"`` masks);
* :class:`CurriculumVectorEnv` (a ``gymnasium.vector.VectorWrapper`` in the parent) reads
  them after every step, calls ``teacher.update`` for each finished sub-env (in index order),
  then samples that sub-env's next task and hands it over with
  ``set_attr("pending_task", ...)`` before the sub-env's autoreset; the sub-env's reset uses
  its pending task. At ``reset`` it samples one task per (reset) sub-env the same way.

This works with the default ``autoreset_mode=NEXT_STEP`` (the sub-env resets at the step
after its episode ended, so the task arrives in time) and with ``DISABLED`` (the caller
resets finished sub-envs with ``options={"reset_mask": mask}``; tasks are sampled then).
``SAME_STEP`` resets before the parent sees the return, so it is refused. The same
wrapper works over ``SyncVectorEnv``, so both vector kinds give identical results.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from ..spaces import check_task
from ..teacher import Teacher
from .parametric import get_task_space

__all__ = ["CurriculumVectorEnv", "CurriculumWrapper"]


class CurriculumWrapper(gym.Wrapper):
    """Wrap a parametric env so that a teacher picks the task of every episode.

    Parameters
    ----------
    env:
        A parametric env (possibly wrapped): it has a ``task_space`` and accepts
        ``reset(options={"task": p})``.
    teacher:
        A :class:`~teacher_student_env.teacher.Teacher` over the same task space, or None
        when tasks come from the caller or from :class:`CurriculumVectorEnv`.
    update_teacher:
        Update the teacher at the end of each episode (default True). A caller can skip one
        episode's update with ``reset(options={"task": p, "update_teacher": False})``.

    Attributes
    ----------
    task:
        The current episode's task (float64, shape ``(d,)``).
    pending_task:
        A task for the next reset that has none in its options (set by
        :class:`CurriculumVectorEnv`); used once.
    """

    def __init__(self, env: gym.Env, teacher: Teacher | None = None, *, update_teacher: bool = True) -> None:
        super().__init__(env)
        self.task_space = get_task_space(env)
        if teacher is not None:
            tspace = getattr(teacher, "task_space", None)
            if tspace is None or not (
                np.array_equal(tspace.low, self.task_space.low)
                and np.array_equal(tspace.high, self.task_space.high)
            ):
                raise ValueError(
                    "teacher's task_space must equal the env's "
                    f"([{self.task_space.low.tolist()}, {self.task_space.high.tolist()}])"
                )
        self.teacher = teacher
        self.update_teacher = bool(update_teacher)
        self.task: np.ndarray | None = None
        self.pending_task: np.ndarray | None = None
        self.episode_return = 0.0
        self._update_this = True
        self._running = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset on ``options["task"]``, else the pending task, else a task from the teacher."""
        opts = dict(options) if options else {}
        update_this = opts.pop("update_teacher", True)
        if opts.get("task") is not None:
            task = check_task(opts["task"], self.task_space, 'options["task"]')
        elif self.pending_task is not None:
            task = check_task(self.pending_task, self.task_space, "pending_task")
        elif self.teacher is not None:
            task = self.teacher.sample_task()
        else:
            raise ValueError(
                "CurriculumWrapper has no teacher: pass options={'task': p}, or drive it with "
                "CurriculumVectorEnv (which sets pending_task)"
            )
        self.pending_task = None
        opts["task"] = task
        obs, info = self.env.reset(seed=seed, options=opts)
        self.task = np.array(task, dtype=np.float64)
        self.episode_return = 0.0
        self._update_this = bool(update_this)
        self._running = True
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_return += float(reward)
        if (terminated or truncated) and self._running:
            self._running = False
            info = dict(info)
            info["curriculum_task"] = self.task.copy()  # type: ignore[union-attr]
            info["curriculum_return"] = self.episode_return
            if self.teacher is not None and self.update_teacher and self._update_this:
                self.teacher.update(self.task, self.episode_return)
        return obs, reward, terminated, truncated, info


class CurriculumVectorEnv(VectorWrapper):
    """Drive a vector env of ``CurriculumWrapper(env, teacher=None)`` sub-envs from a teacher
    living in this (the parent) process (see the module docstring for the mechanism).

    Parameters
    ----------
    env:
        A ``gymnasium.vector.VectorEnv`` (``AsyncVectorEnv`` or ``SyncVectorEnv``) whose
        sub-envs are ``CurriculumWrapper``\\ s without a teacher, with autoreset mode
        ``NEXT_STEP`` (default) or ``DISABLED``.
    teacher:
        The teacher; it proposes every task and learns from every finished episode.

    Attributes
    ----------
    tasks:
        ``(num_envs, d)``: the task each sub-env is playing (or will play at its autoreset).
    """

    def __init__(self, env: VectorEnv, teacher: Teacher) -> None:
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        mode = mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
        if mode == AutoresetMode.SAME_STEP:
            raise ValueError(
                "CurriculumVectorEnv needs autoreset_mode NEXT_STEP or DISABLED: with SAME_STEP "
                "a sub-env resets before its episode's return reaches the teacher"
            )
        self.autoreset_mode = mode
        self.teacher = teacher
        d = teacher.task_space.shape[0]
        self.tasks = np.zeros((self.num_envs, d))

    def _hand_over(self, which: np.ndarray) -> None:
        values: list[Any] = [None] * self.num_envs
        for i in np.flatnonzero(which):
            task = self.teacher.sample_task()
            self.tasks[i] = task
            values[i] = task
        self.env.set_attr("pending_task", values)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        mask = None if options is None else options.get("reset_mask")
        which = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self._hand_over(which)
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        if "curriculum_return" in infos:
            done = np.asarray(infos["_curriculum_return"], dtype=bool)
            for i in np.flatnonzero(done):
                self.teacher.update(infos["curriculum_task"][i], float(infos["curriculum_return"][i]))
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                self._hand_over(done)
        return obs, rewards, terminations, truncations, infos
