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

Vector envs in sub-processes (teacher in the parent process)
------------------------------------------------------------
Sub-processes cannot share a Python teacher object (a teacher pickled into a worker refuses
to work there: :meth:`~teacher_student_env.teacher.Teacher.claim_process`), so the teacher
stays in the parent and an adapter routes tasks and returns:
:class:`CurriculumVectorEnv` for gymnasium's ``AsyncVectorEnv``/``SyncVectorEnv`` and
:class:`teacher_student_env.integrations.sb3.CurriculumVecEnv` for stable-baselines3's
``SubprocVecEnv``/``DummyVecEnv``. The protocol, shared by both:

* each sub-env is ``CurriculumWrapper(env, teacher=None)``; at the end of each episode it
  reports ``info["curriculum_task"]`` and ``info["curriculum_return"]``;
* after every step the adapter updates the teacher with each finished sub-env's
  ``(task, return)`` in sub-env index order, then samples each finished sub-env's next task
  (in the same order) and hands it over before that sub-env's next episode starts:

  - gymnasium ``NEXT_STEP`` autoreset (the default): the sub-env resets at the step after
    its episode ended, so the task is set in time with ``set_attr("pending_task", ...)``;
  - gymnasium ``SAME_STEP`` autoreset and stable-baselines3 (which always resets in the
    same step): the sub-env's autoreset is *deferred* (``defer_reset``): it returns the
    final observation as a placeholder and waits; the adapter then calls
    ``curriculum_reset({index: task})`` on it, which resets it on that task, and puts the
    real first observation (and reset info) into the step's result. This needs the
    ``CurriculumWrapper`` to be the outermost wrapper of each sub-env (put ``Monitor`` and
    other wrappers inside it); the adapters check it. Stepping a sub-env whose task never
    came raises RuntimeError;
  - ``DISABLED``: the caller resets finished sub-envs with ``options={"reset_mask": m}``;
    tasks are sampled then.

Evaluation-only tasks (:attr:`teacher_student_env.Teacher.last_task_eval_only`: Robust PLR's
and ACCEL's new tasks, SFL's rollouts): the wrapper reports ``info["eval_only"]`` in the reset
info and in every step's info of such an episode (False otherwise); a learner must not train
on those transitions (the episode's return still goes to the teacher). The adapters hand the
flag over with each task; a caller passing ``options={"task": p}`` may add
``"eval_only": True``.

So the teacher sees exactly the calls a sequential loop would make in that order (update
of every finished episode, then a sample per new episode), whatever the vector env, and
``SyncVectorEnv``/``AsyncVectorEnv``/``DummyVecEnv``/``SubprocVecEnv`` give identical results.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from ..spaces import check_task
from ..teacher import Teacher
from ._common import check_reward
from .parametric import get_task_space

__all__ = ["CurriculumVectorEnv", "CurriculumWrapper"]

#: attribute the adapters set on the outermost env of each sub-env to find out whether that
#: is the ``CurriculumWrapper`` (never defined by the wrapper itself; see ``check_outermost``)
_PROBE = "_curriculum_outer_probe"


class CurriculumWrapper(gym.Wrapper):
    """Wrap a parametric env so that a teacher picks the task of every episode.

    Parameters
    ----------
    env:
        A parametric env (possibly wrapped): it has a ``task_space`` and accepts
        ``reset(options={"task": p})``.
    teacher:
        A :class:`~teacher_student_env.teacher.Teacher` over the same task space, or None
        when tasks come from the caller or from a vector adapter (:class:`CurriculumVectorEnv`,
        :class:`teacher_student_env.integrations.sb3.CurriculumVecEnv`).
    update_teacher:
        Update the teacher at the end of each episode (default True). A caller can skip one
        episode's update with ``reset(options={"task": p, "update_teacher": False})``.

    Attributes
    ----------
    task:
        The current episode's task (float64, shape ``(d,)``).
    pending_task:
        A task for the next reset that has none in its options (set by the adapters);
        used once.
    pending_eval_only:
        Whether ``pending_task`` is for evaluation only (set with it; used once).
    eval_only:
        Whether the current episode is for evaluation only (``info["eval_only"]``).
    curriculum_index:
        This sub-env's index in its vector env (set by the adapters), or None.
    defer_reset:
        When True (set by the adapters for same-step autoresets), a reset without a task
        right after an episode waits for :meth:`curriculum_reset` instead of failing.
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
        self.pending_eval_only = False
        self.eval_only = False
        self.curriculum_index: int | None = None
        self.defer_reset = False
        self.episode_return = 0.0
        self._update_this = True
        self._running = False
        self._last_obs: Any = None
        self._awaiting: tuple[int | None, dict[str, Any]] | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset on ``options["task"]``, else the pending task, else a task from the teacher."""
        opts = dict(options) if options else {}
        update_this = opts.pop("update_teacher", True)
        eval_only = bool(opts.pop("eval_only", False))
        if opts.get("task") is not None:
            task = check_task(opts["task"], self.task_space, 'options["task"]')
        elif self.pending_task is not None:
            task = check_task(self.pending_task, self.task_space, "pending_task")
            eval_only = bool(self.pending_eval_only)
        elif self.teacher is not None:
            task = self.teacher.sample_task()
            eval_only = bool(getattr(self.teacher, "last_task_eval_only", False))
        elif self.defer_reset and self._last_obs is not None:
            # A vector env's same-step autoreset: the task comes from the parent's teacher
            # once it has seen this episode's return (curriculum_reset).
            opts["update_teacher"] = update_this
            opts["eval_only"] = eval_only
            self._awaiting = (seed, opts)
            self._running = False
            return self._last_obs, {}
        else:
            raise ValueError(
                "CurriculumWrapper has no teacher: pass options={'task': p}, or drive it with "
                "CurriculumVectorEnv (gymnasium) or integrations.sb3.CurriculumVecEnv "
                "(stable-baselines3), which hand over the tasks"
            )
        self.pending_task = None
        self.pending_eval_only = False
        self._awaiting = None
        opts["task"] = task
        obs, info = self.env.reset(seed=seed, options=opts)
        info = dict(info)
        info["eval_only"] = eval_only
        self.eval_only = eval_only
        self.task = np.array(task, dtype=np.float64)
        self.episode_return = 0.0
        self._update_this = bool(update_this)
        self._running = True
        self._last_obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._awaiting is not None:
            raise RuntimeError(
                f"CurriculumWrapper (sub-env {self.curriculum_index}) deferred its reset and "
                "its next task never came: drive the vector env with CurriculumVectorEnv "
                "(gymnasium) or integrations.sb3.CurriculumVecEnv (stable-baselines3)"
            )
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.episode_return += check_reward(reward, self.env)  # "1.5" or True: TypeError
        self._last_obs = obs
        info = dict(info)
        info["eval_only"] = self.eval_only
        if (terminated or truncated) and self._running:
            self._running = False
            info["curriculum_task"] = self.task.copy()  # type: ignore[union-attr]
            info["curriculum_return"] = self.episode_return
            if self.teacher is not None and self.update_teacher and self._update_this:
                self.teacher.update(self.task, self.episode_return)
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ adapter protocol
    def curriculum_configure(self, index: int, defer_reset: bool) -> None:
        """Called by the vector adapters once per sub-env: its index and reset mode."""
        if self.teacher is not None:
            raise ValueError(
                "a sub-env driven by a vector adapter must be CurriculumWrapper(env, "
                "teacher=None): the adapter's teacher in the parent proposes every task"
            )
        self.curriculum_index = int(index)
        self.defer_reset = bool(defer_reset)

    def curriculum_set_pending(self, tasks: dict[int, Any],
                               eval_only: dict[int, bool] | None = None) -> None:
        """Set ``pending_task`` to ``tasks[curriculum_index]`` (if present), and
        ``pending_eval_only`` to ``eval_only[curriculum_index]`` (False when absent)."""
        if self.curriculum_index in tasks:
            self.pending_task = check_task(tasks[self.curriculum_index], self.task_space, "task")
            self.pending_eval_only = bool((eval_only or {}).get(self.curriculum_index, False))

    def curriculum_reset(self, tasks: dict[int, Any],
                         eval_only: dict[int, bool] | None = None) -> tuple[Any, dict[str, Any]] | None:
        """Complete a deferred reset on ``tasks[curriculum_index]``; None if not listed."""
        if self.curriculum_index not in tasks:
            return None
        if self._awaiting is None:
            raise RuntimeError(
                f"curriculum_reset: sub-env {self.curriculum_index} has no deferred reset "
                "(its episode did not end at this step)"
            )
        seed, opts = self._awaiting
        opts["task"] = tasks[self.curriculum_index]
        opts["eval_only"] = bool((eval_only or {}).get(self.curriculum_index, False))
        return self.reset(seed=seed, options=opts)

    def curriculum_is_outermost(self, token: str) -> bool:
        """Whether the adapter's probe attribute (``token``) landed on this wrapper."""
        return self.__dict__.get(_PROBE) == token


def check_outermost(set_attr: Callable[[str, Any], Any], call: Callable[..., Sequence[Any]]) -> None:
    """Raise TypeError unless every sub-env's outermost env is a ``CurriculumWrapper``.

    ``set_attr(name, value)`` sets an attribute that no env defines, which lands on each
    sub-env's outermost env; ``call("curriculum_is_outermost", token)`` asks each
    ``CurriculumWrapper`` whether it got it.
    """
    token = f"{os.getpid()}-{id(set_attr)}"
    set_attr(_PROBE, token)
    try:
        answers = list(call("curriculum_is_outermost", token))
    except AttributeError:
        raise TypeError(
            "every sub-env must be CurriculumWrapper(env, teacher=None); one has no "
            "CurriculumWrapper"
        ) from None
    bad = [i for i, a in enumerate(answers) if not a]
    if bad:
        raise TypeError(
            f"sub-env(s) {bad}: CurriculumWrapper must be the outermost wrapper of each sub-env "
            "when resets happen in the same step (SAME_STEP, stable-baselines3); put Monitor and "
            "other wrappers inside it: CurriculumWrapper(Monitor(env))"
        )


def sample_for(teacher: Teacher, indices: Sequence[int]) -> tuple[dict[int, np.ndarray], dict[int, bool]]:
    """One ``sample_task`` per sub-env index, in order: ``({index: task}, {index: eval_only})``."""
    tasks, flags = {}, {}
    for i in indices:
        tasks[int(i)] = teacher.sample_task()
        flags[int(i)] = bool(getattr(teacher, "last_task_eval_only", False))
    return tasks, flags


def update_then_sample(
    teacher: Teacher, finished: Sequence[int], tasks: Sequence[Any], returns: Sequence[float]
) -> tuple[dict[int, np.ndarray], dict[int, bool]]:
    """The adapters' teacher calls for one step: ``update`` for every finished sub-env in
    index order, then one ``sample_task`` per finished sub-env; returns ``({index: task},
    {index: eval_only})``."""
    for task, ret in zip(tasks, returns):
        teacher.update(task, float(ret))
    return sample_for(teacher, finished)


def write_batch_item(batch: Any, i: int, value: Any) -> None:
    """``batch[i] = value`` for a batched observation (array, dict or tuple of arrays)."""
    if isinstance(batch, dict):
        for key in batch:
            write_batch_item(batch[key], i, value[key])
    elif isinstance(batch, tuple):
        for sub, v in zip(batch, value):
            write_batch_item(sub, i, v)
    else:
        batch[i] = value


class CurriculumVectorEnv(VectorWrapper):
    """Drive a vector env of ``CurriculumWrapper(env, teacher=None)`` sub-envs from a teacher
    living in this (the parent) process (see the module docstring for the mechanism).

    Parameters
    ----------
    env:
        A ``gymnasium.vector.VectorEnv`` (``AsyncVectorEnv`` or ``SyncVectorEnv``) whose
        sub-envs are ``CurriculumWrapper``\\ s without a teacher, with any autoreset mode
        (``NEXT_STEP``, ``SAME_STEP``: the wrapper must be outermost, or ``DISABLED``).
    teacher:
        The teacher; it proposes every task and learns from every finished episode.

    Attributes
    ----------
    tasks:
        ``(num_envs, d)``: the task each sub-env is playing (or will play at its autoreset).
    """

    def __init__(self, env: VectorEnv, teacher: Teacher) -> None:
        if not isinstance(env, VectorEnv):
            raise TypeError(
                f"env must be a gymnasium.vector.VectorEnv; got {type(env).__name__} (for "
                "stable-baselines3 VecEnvs use teacher_student_env.integrations.sb3.CurriculumVecEnv)"
            )
        if not isinstance(teacher, Teacher):
            raise TypeError(f"teacher must be a Teacher; got {type(teacher).__name__}")
        super().__init__(env)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        mode = mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
        self.autoreset_mode = mode
        try:
            teachers = env.get_attr("teacher")
        except AttributeError:
            raise TypeError("every sub-env must be CurriculumWrapper(env, teacher=None)") from None
        if mode == AutoresetMode.SAME_STEP:
            check_outermost(env.set_attr, env.call)
        env.set_attr("curriculum_index", list(range(self.num_envs)))
        env.set_attr("defer_reset", mode == AutoresetMode.SAME_STEP)
        with_teacher = [i for i, t in enumerate(teachers) if t is not None]
        if with_teacher:
            raise ValueError(
                f"sub-env(s) {with_teacher} have their own teacher: build them as "
                "CurriculumWrapper(env, teacher=None); this adapter's teacher proposes every task"
            )
        self.teacher = teacher
        d = teacher.task_space.shape[0]
        self.tasks = np.zeros((self.num_envs, d))

    def _hand_over(self, which: np.ndarray) -> None:
        values: list[Any] = [None] * self.num_envs
        flags = [False] * self.num_envs
        for i in np.flatnonzero(which):
            task = self.teacher.sample_task()
            self.tasks[i] = task
            values[i] = task
            flags[i] = bool(getattr(self.teacher, "last_task_eval_only", False))
        self.env.set_attr("pending_task", values)
        self.env.set_attr("pending_eval_only", flags)

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        mask = None if options is None else options.get("reset_mask")
        which = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self._hand_over(which)
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        ended = np.logical_or(terminations, truncations)
        source = infos.get("final_info", {}) if self.autoreset_mode == AutoresetMode.SAME_STEP else infos
        if "curriculum_return" in source:
            done = np.asarray(source["_curriculum_return"], dtype=bool)
        else:
            done = np.zeros(self.num_envs, dtype=bool)
        if not np.array_equal(done, ended):
            raise RuntimeError(
                f"sub-env(s) {np.flatnonzero(done != ended).tolist()} ended an episode without "
                "reporting its return (or reported one without ending): is every sub-env a "
                "CurriculumWrapper stepped only through this adapter?"
            )
        finished = np.flatnonzero(done)
        if finished.size == 0:
            return obs, rewards, terminations, truncations, infos
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            for i in finished:
                self.teacher.update(source["curriculum_task"][i], float(source["curriculum_return"][i]))
            self._hand_over(done)
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            new, flags = update_then_sample(
                self.teacher, finished, source["curriculum_task"][finished],
                source["curriculum_return"][finished],
            )
            results = self.env.call("curriculum_reset", new, flags)
            base = self.env.unwrapped
            for i in finished:
                first_obs, reset_info = results[i]
                write_batch_item(obs, int(i), first_obs)
                infos = base._add_info(infos, reset_info, int(i))
                self.tasks[i] = new[int(i)]
        else:  # DISABLED: the next task is sampled when the caller resets the sub-env
            for i in finished:
                self.teacher.update(source["curriculum_task"][i], float(source["curriculum_return"][i]))
        return obs, rewards, terminations, truncations, infos
