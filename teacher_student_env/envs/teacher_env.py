"""``TeacherEnv``: the teacher-student loop as a gymnasium env whose agent is the teacher.

The student is embedded: any object implementing the
:class:`~teacher_student_env.student.Student` protocol (``ToyStudent``, the SAC student,
:class:`~teacher_student_env.envs.policy_student.PolicyStudent`, yours). One step = one task:
the action (normalised, in [-1, 1]^d) is mapped affinely onto the student's task space, the
student plays ``episodes_per_task`` episodes on it (the paper's m; their returns averaged,
learning as it plays), and the teacher gets its reward. The budget ``max_episodes`` (student
episodes) truncates. Observation, action and reward mean the same as the teacher's in
:class:`~teacher_student_env.envs.teacher_student.TeacherStudentEnv`
(:mod:`teacher_student_env.loop`).

Each :meth:`TeacherEnv.reset` starts from a fresh student: a student *factory*
``make_student(seed) -> Student`` is called with a seed drawn from the env's ``np_random``;
a student *instance* is restored to its state at construction (``reset_student=True``,
default) or left to continue learning (``reset_student=False``).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..checks import check_real, check_reals, check_seed
from ..loop import CTSLoop, LoopConfig, make_teacher_observation_space
from ..spaces import as_task_space
from ..student import Student
from ._common import check_no_reset_options, check_teacher_action

__all__ = ["TeacherEnv"]


def _is_student(obj: Any) -> bool:
    return all(hasattr(obj, name) for name in ("task_space", "run_episode", "evaluate"))


class TeacherEnv(gym.Env):
    """A gymnasium env: the teacher acts, an embedded student learns.

    Parameters
    ----------
    student:
        A :class:`Student`, or a callable ``make_student(seed: int) -> Student``.
    loop, **loop_options:
        The loop's settings (:class:`~teacher_student_env.loop.LoopConfig`), and/or its fields
        as keyword arguments over it: ``max_episodes`` (the budget in student episodes, a
        multiple of ``episodes_per_task``; ``None``: unlimited), ``teacher_reward`` (default
        ``"alp"``), ``history`` (``H = 10``), ``return_bounds``, and for
        ``teacher_reward="competence"`` ``probe_tasks``, ``probe_every``,
        ``competence_metric``, ``mastered_threshold`` (``student.evaluate(probe_tasks)`` every
        K episodes). ``max_steps`` is refused: this view counts episodes.
    episodes_per_task:
        m >= 1 episodes per task; the teacher sees their mean return.
    seed:
        Default seed of the first :meth:`reset` (student factories get seeds from it).
    clip_actions:
        Clip actions outside [-1, 1] instead of raising ValueError (NaN still raises).
    reset_student:
        For a student instance: restore its construction-time state at every reset.
    """

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        student: Student | Callable[[int], Student],
        loop: LoopConfig | None = None,
        *,
        episodes_per_task: int = 1,
        seed: int | None = None,
        clip_actions: bool = False,
        reset_student: bool = True,
        **loop_options: Any,
    ) -> None:
        cfg = LoopConfig.build(loop, loop_options, "TeacherEnv")
        if cfg.max_steps is not None:
            raise ValueError("TeacherEnv's budget is in student episodes (max_episodes); "
                             "max_steps is for TeacherStudentEnv, which sees the student's steps")
        max_episodes, teacher_reward = cfg.max_episodes, cfg.teacher_reward
        if _is_student(student):
            self._factory: Callable[[int], Student] | None = None
            self.student = student
        elif callable(student):
            self._factory = student
            self.student = student(0 if seed is None else int(seed))
            if not _is_student(self.student):
                raise ValueError("student factory must return a Student (task_space, run_episode, ...)")
        else:
            raise ValueError(
                f"student must be a Student or a callable make_student(seed); got {student!r}"
            )
        if not isinstance(episodes_per_task, (int, np.integer)) or episodes_per_task < 1:
            raise ValueError(f"episodes_per_task must be an int >= 1; got {episodes_per_task!r}")
        self.episodes_per_task = int(episodes_per_task)
        if max_episodes is not None:
            if not isinstance(max_episodes, (int, np.integer)) or max_episodes < 1:
                raise ValueError(f"max_episodes must be an int >= 1 or None; got {max_episodes!r}")
            if max_episodes % self.episodes_per_task:
                raise ValueError(
                    f"max_episodes ({max_episodes}) must be a multiple of episodes_per_task "
                    f"({self.episodes_per_task})"
                )
        seed = check_seed(seed)
        self.max_episodes = max_episodes
        self.seed = seed
        self.clip_actions = bool(clip_actions)
        self.reset_student = bool(reset_student)
        self.task_space = as_task_space(self.student.task_space)
        self.d = int(self.task_space.shape[0])
        self._initial_state = (
            copy.deepcopy(self.student.state_dict())
            if self._factory is None and self.reset_student
            else None
        )
        self.loop = CTSLoop(
            self.task_space,
            dataclasses.replace(
                cfg, max_episodes=None if max_episodes is None else max_episodes // self.episodes_per_task),
            evaluate=self._evaluate if teacher_reward == "competence" else None,
            seed=seed,
        )
        self.teacher_reward = teacher_reward
        self.history = self.loop.history
        self.observation_space = make_teacher_observation_space(self.d, self.history)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.d,), dtype=np.float32)
        self._done = True
        self._started = False
        self.next_task_eval_only = False

    def _evaluate(self, tasks: np.ndarray) -> np.ndarray:
        return check_reals(f"{type(self.student).__name__}.evaluate's returns",
                           self.student.evaluate(tasks), tasks.shape[0])

    def _info(self) -> dict[str, Any]:
        info = {k: v for k, v in self.loop.info().items() if v is not None}
        info["n_student_episodes"] = self.loop.n_episodes * self.episodes_per_task
        for metric in ("percent_mastered", "percent_unlocked"):
            fn = getattr(self.student, metric, None)
            if callable(fn):
                info[metric] = check_real(f"{type(self.student).__name__}.{metric}()", fn())
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start a teacher episode with a fresh student; returns ``(observation, info)``.

        ``options`` takes no key (``None`` or ``{}``; the tasks are the actions): any key is
        refused with ValueError, a non-dict with TypeError, before anything changes."""
        check_no_reset_options(options, "TeacherEnv",
                               "the task of each step is the action (a normalised task)")
        if seed is None and not self._started:
            seed = self.seed
        self._started = True
        super().reset(seed=seed)
        if self._factory is not None:
            self.student = self._factory(int(self.np_random.integers(2**31 - 1)))
        elif self._initial_state is not None:
            self.student.load_state_dict(copy.deepcopy(self._initial_state))
        self.loop.reset()
        self._done = False
        self.next_task_eval_only = False
        return self.loop.observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One task: ``episodes_per_task`` student episodes; returns the gymnasium 5-tuple.

        Raises ValueError for a bad action and ``gymnasium.error.ResetNeeded`` after the
        budget truncated the episode (or before any reset).
        """
        if self._done:
            raise gym.error.ResetNeeded("TeacherEnv: the budget is spent (or no reset yet); call reset()")
        task = check_teacher_action(action, self.task_space, self.clip_actions)
        eval_only, self.next_task_eval_only = bool(self.next_task_eval_only), False
        who = type(self.student).__name__
        if eval_only:  # played without learning (see mark_eval_only)
            returns = check_reals(
                f"{who}.evaluate's returns",
                self.student.evaluate(np.repeat(task[None, :], self.episodes_per_task, axis=0)),
                self.episodes_per_task).tolist()
        else:  # no coercion: "1.5", True, np.bool_ are refused, naming the student
            returns = [check_real(f"{who}.run_episode's return", self.student.run_episode(task))
                       for _ in range(self.episodes_per_task)]
        mean = float(np.mean(returns))
        reward = self.loop.record(task, mean)
        truncated = self.loop.exhausted
        self._done = truncated
        info = self._info()
        info["task"] = task.copy()
        info["returns"] = np.asarray(returns)
        info["eval_only"] = eval_only
        return self.loop.observation(), reward, False, truncated, info

    def mark_eval_only(self, flag: bool = True) -> None:
        """Play the next step's task for evaluation only: ``student.evaluate`` instead of
        ``student.run_episode`` (no learning; its return still reaches the loop and the
        teacher). For teachers that mark such tasks
        (:attr:`teacher_student_env.Teacher.last_task_eval_only`: Robust PLR, ACCEL, SFL);
        :class:`~teacher_student_env.envs.teacher_agent.TeacherPolicy` with ``env=`` calls it
        for you. The mark applies to one step; the step's info reports ``"eval_only"``."""
        self.next_task_eval_only = bool(flag)
