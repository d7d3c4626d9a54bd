"""``TeacherStudentEnv``: the teacher-student loop as a PettingZoo AEC env (two agents).

Agents ``"teacher"`` and ``"student"`` take turns:

1. after :meth:`~TeacherStudentEnv.reset` the teacher is selected; its action is a task in
   the normalised box [-1, 1]^d, mapped affinely onto the parametric env's task space
   (:func:`teacher_student_env.spaces.denormalise_task`; the raw task is in both agents'
   infos under ``"task"``);
2. the parametric env is reset with ``options={"task": task}`` and the student acts, step by
   step, until that student episode ends (terminated or truncated);
3. the teacher is selected again, with the episode's outcome in its observation and infos
   and its reward (:mod:`teacher_student_env.loop`).

Both agents live until the budget (``max_episodes`` and/or ``max_steps``)
ends; then both are truncated (and must be stepped with ``None``, as in any AEC env). A
student episode is **not** an AEC termination of the student: its end is reported in the
student's infos at its next turn, so that a learner can cut its transitions there. When
``max_steps`` ends a student episode midway, that unfinished episode is not given
to the teacher.

Infos have a fixed set of keys with fixed shapes (so that torchrl's ``PettingZooWrapper``
can make specs of them):

* teacher: ``"task"`` (d,) the task of its latest action (zeros before any),
  ``"last_task"`` (d,) and ``"last_return"`` () of the last finished student episode
  (zeros before any), ``"n_episodes"``, ``"n_steps"``, ``"budget_fraction"``,
  ``"teacher_reward"`` (the last one), plus ``"competence"`` with that reward;
* student: ``"task"`` (d,) the task being played, ``"new_episode"`` (True at the first turn
  of each student episode), ``"eval_only"`` (True while the episode is for evaluation only:
  the teacher side marked it with :meth:`TeacherStudentEnv.mark_eval_only` before its step;
  a learner must not train on its transitions), and about the previous episode (zeros/False before any):
  ``"final_observation"``, ``"episode_terminated"``, ``"episode_truncated"``,
  ``"episode_return"``, ``"mastered"`` (the env's ``info["mastered"]``, False if absent).

The parametric env's own info dict of the latest reset or step is
:attr:`TeacherStudentEnv.student_env_info`.

The teacher observation and rewards are those of :class:`teacher_student_env.loop.CTSLoop`.
The student's observation, action and reward are the parametric env's.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv

from ..checks import check_seed, renamed_argument
from ..loop import CTSLoop, LoopConfig, make_teacher_observation_space
from ._common import (
    check_no_reset_options,
    check_reward,
    check_teacher_action,
    env_factory,
    run_policy_episode,
)
from .parametric import get_task_space

__all__ = ["TeacherStudentEnv"]

TEACHER, STUDENT = "teacher", "student"


def _initial_observation(space: spaces.Space) -> Any:
    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape), space.low, space.high).astype(space.dtype)
    return space.sample()  # only reached for non-Box student spaces


class TeacherStudentEnv(AECEnv):
    """The CTS loop with the teacher and the student as the two agents of an AEC env.

    Parameters
    ----------
    env:
        A registered parametric env id (``"teacher_student_env/PointMassReach-v0"``) or a
        callable returning a parametric env (called with ``render_mode=`` when one is set).
    loop, **loop_options:
        The loop's settings (:class:`~teacher_student_env.loop.LoopConfig`), and/or its fields
        as keyword arguments over it: ``max_episodes`` and ``max_steps`` (the budget in student
        episodes and student steps; ``None``: unlimited; both may be given, the first reached
        ends it; ``max_student_episodes`` and ``max_student_steps`` are their deprecated names),
        ``teacher_reward`` (``"alp"`` default, ``"return"``, ``"competence"`` or a callable
        ``fn(task, episodic_return, loop) -> float``), ``history`` (``H``, default 10),
        ``return_bounds`` (scaling of returns in the teacher observation and built-in rewards),
        and for ``"competence"`` ``probe_tasks``, ``probe_every``, ``competence_metric``,
        ``mastered_threshold`` (default: the env's ``mastered_threshold``).
    seed:
        Default seed of :meth:`reset` when it is called without one.
    render_mode:
        Passed to the parametric env; :meth:`render` shows the student's env.
    clip_actions:
        Clip teacher actions outside [-1, 1] instead of raising ValueError.
    probe_policy:
        ``policy(observation) -> action`` of the student (without learning) used by
        ``teacher_reward="competence"`` to play the probe tasks on a separate env instance,
        e.g. ``lambda obs: sac_student.act(obs, deterministic=True)``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "teacher_student_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": False,
    }

    @property
    def max_student_episodes(self) -> int | None:
        """Deprecated: :attr:`max_episodes`."""
        warnings.warn("TeacherStudentEnv.max_student_episodes is deprecated; read max_episodes",
                      DeprecationWarning, stacklevel=2)
        return self.max_episodes

    @property
    def max_student_steps(self) -> int | None:
        """Deprecated: :attr:`max_steps`."""
        warnings.warn("TeacherStudentEnv.max_student_steps is deprecated; read max_steps",
                      DeprecationWarning, stacklevel=2)
        return self.max_steps

    def __init__(
        self,
        env: str | Callable[..., gym.Env],
        loop: LoopConfig | None = None,
        *,
        seed: int | None = None,
        render_mode: str | None = None,
        clip_actions: bool = False,
        probe_policy: Callable[[Any], Any] | None = None,
        max_student_episodes: int | None = None,
        max_student_steps: int | None = None,
        **loop_options: Any,
    ) -> None:
        super().__init__()
        for old, value, new in (("max_student_episodes", max_student_episodes, "max_episodes"),
                                ("max_student_steps", max_student_steps, "max_steps")):
            if value is not None:  # the names before issue 31
                loop_options[new] = renamed_argument("TeacherStudentEnv", old, value, new,
                                                     loop_options.get(new))
        cfg = LoopConfig.build(loop, loop_options, "TeacherStudentEnv")
        teacher_reward = cfg.teacher_reward
        seed = check_seed(seed)
        self._make = env_factory(env)
        self.render_mode = render_mode
        self.student_env = self._make(render_mode)
        self.task_space = get_task_space(self.student_env)
        self.d = int(self.task_space.shape[0])
        self.seed = seed
        self.clip_actions = bool(clip_actions)
        self.probe_policy = probe_policy
        if cfg.mastered_threshold is None:
            env_threshold = getattr(self.student_env.unwrapped, "mastered_threshold", None)
            if env_threshold is not None:
                cfg = dataclasses.replace(cfg, mastered_threshold=env_threshold)
        if teacher_reward == "competence" and probe_policy is None:
            raise ValueError(
                'teacher_reward="competence" needs probe_policy, the student\'s '
                "policy(observation) -> action used to play the probe tasks"
            )
        self._probe_env: gym.Env | None = None
        self._probe_seed = 0
        self.loop = CTSLoop(
            self.task_space,
            cfg,
            evaluate=self._evaluate_probe if teacher_reward == "competence" else None,
            seed=seed,
        )
        self.max_episodes = self.loop.max_episodes
        self.max_steps = self.loop.max_steps
        self.teacher_reward = teacher_reward
        self.history = self.loop.history

        self.possible_agents = [TEACHER, STUDENT]
        self.observation_spaces = {
            TEACHER: make_teacher_observation_space(self.d, self.history),
            STUDENT: self.student_env.observation_space,
        }
        self.action_spaces = {
            TEACHER: spaces.Box(-1.0, 1.0, shape=(self.d,), dtype=np.float32),
            STUDENT: self.student_env.action_space,
        }
        self.agents: list[str] = []
        self.task: np.ndarray | None = None
        self._started = False
        self.eval_only = False
        self._next_eval_only = False

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ probes
    def _evaluate_probe(self, tasks: np.ndarray) -> np.ndarray:
        assert self.probe_policy is not None
        if self._probe_env is None:
            self._probe_env = self._make(None)
        # Every measurement replays the probe set from the same seed, so that a change of
        # competence is the student's, not the noise of the env.
        out = np.empty(tasks.shape[0])
        for i, task in enumerate(tasks):
            seed = self._probe_seed if i == 0 else None
            out[i] = run_policy_episode(self._probe_env, self.probe_policy, task, seed)[0]
        return out

    # ------------------------------------------------------------------ AEC API
    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        """Start a teacher episode: empty history, budget unused, the teacher selected.

        ``seed`` (or the constructor's ``seed`` on the first reset) seeds the student env's
        first episode of this teacher episode (``student_env.reset(seed=seed, ...)``); later
        student episodes continue its generator. Competence probes replay their tasks from
        the seed ``seed + 1`` at every measurement.

        ``options`` takes no key (``None`` or ``{}``): the task of each student episode is
        the teacher agent's action, so ``{"task": p}`` is refused (ValueError, before anything
        changes); TypeError for a non-dict. Any other key is ignored with a ``UserWarning``
        naming it (not refused: PettingZoo's ``api_test`` calls
        ``reset(options={"options": 1})`` to check that ``options`` is accepted).
        """
        check_no_reset_options(
            options, "TeacherStudentEnv",
            "the task of each student episode is the teacher agent's action (a normalised "
            "task in [-1, 1]^d: step the teacher with normalise_task(p) to play p)",
            refuse=("task",))
        if seed is not None:
            check_seed(seed)
        if seed is None and not self._started:
            seed = self.seed
        self._started = True
        self._env_seed = seed
        self._probe_seed = (
            int(np.random.default_rng(seed).integers(2**31 - 1)) if seed is None else int(seed) + 1
        )
        self.agents = list(self.possible_agents)
        self.rewards = {a: 0.0 for a in self.agents}
        self._cumulative_rewards = {a: 0.0 for a in self.agents}
        self.terminations = {a: False for a in self.agents}
        self.truncations = {a: False for a in self.agents}
        self.loop.reset()
        self.task = None
        self.eval_only = False
        self._next_eval_only = False
        self._student_obs = _initial_observation(self.observation_spaces[STUDENT])
        self._episode_return = 0.0
        self._episode_steps = 0
        self.student_env_info: dict[str, Any] = {}
        self._last_end = {
            "final_observation": self._student_obs,
            "episode_terminated": False,
            "episode_truncated": False,
            "episode_return": 0.0,
            "mastered": False,
        }
        self.infos = {TEACHER: self._teacher_info(), STUDENT: self._student_info(False)}
        self.agent_selection = TEACHER
        self._skip_agent_selection = None

    def _teacher_info(self) -> dict[str, Any]:
        info = self.loop.info()
        if info["last_task"] is None:
            info["last_task"] = np.zeros(self.d)
            info["last_return"] = 0.0
            info["teacher_reward"] = 0.0
        info["task"] = np.zeros(self.d) if self.task is None else self.task.copy()
        return info

    def _student_info(self, new_episode: bool) -> dict[str, Any]:
        return {
            "task": np.zeros(self.d) if self.task is None else self.task.copy(),
            "new_episode": bool(new_episode),
            "eval_only": bool(getattr(self, "eval_only", False)),
            **self._last_end,
        }

    def observe(self, agent: str) -> Any:
        if agent == TEACHER:
            return self.loop.observation()
        if agent == STUDENT:
            return self._student_obs
        raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    def step(self, action: Any) -> None:
        """Act for the selected agent (the teacher: a normalised task; the student: an action
        of the parametric env). Raises ``gymnasium.error.ResetNeeded`` once every agent is
        done or before :meth:`reset`."""
        if not self.agents:
            raise gym.error.ResetNeeded(
                "TeacherStudentEnv: the teacher episode is over (or reset() was never "
                "called); call reset()"
            )
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        if agent == TEACHER:
            self._teacher_step(action)
        else:
            self._student_step(action)

    def _teacher_step(self, action: Any) -> None:
        task = check_teacher_action(action, self.task_space, self.clip_actions)
        seed, self._env_seed = self._env_seed, None
        obs, info = self.student_env.reset(seed=seed, options={"task": task})
        self._cumulative_rewards[TEACHER] = 0.0
        self.task = task
        self.eval_only, self._next_eval_only = self._next_eval_only, False
        self._student_obs = obs
        self.student_env_info = info
        self._episode_return = 0.0
        self._episode_steps = 0
        self.infos[STUDENT] = self._student_info(True)
        self.infos[TEACHER] = self._teacher_info()
        self.rewards = {TEACHER: 0.0, STUDENT: 0.0}
        self._accumulate_rewards()
        self.agent_selection = STUDENT

    def mark_eval_only(self, flag: bool = True) -> None:
        """Mark the student episode the teacher's next step starts as evaluation only (the
        teacher's :attr:`~teacher_student_env.Teacher.last_task_eval_only`: Robust PLR's new
        tasks, ...). The student's infos then carry ``"eval_only": True`` for that episode, and
        a learner must skip its transitions; the episode's return still reaches the teacher.
        Call it before the teacher's step (``TeacherPolicy(teacher, env=env)`` does)."""
        self._next_eval_only = bool(flag)

    def _student_step(self, action: Any) -> None:
        obs, reward, terminated, truncated, info = self.student_env.step(action)
        self._cumulative_rewards[STUDENT] = 0.0
        self._student_obs = obs
        self.student_env_info = info
        reward = check_reward(reward, self.student_env)
        self._episode_return += reward
        self._episode_steps += 1
        self.loop.count_steps(1)
        teacher_reward = 0.0
        episode_over = bool(terminated or truncated)
        if episode_over:
            teacher_reward = self.loop.record(self.task, self._episode_return)
        budget_over = self.loop.exhausted
        if episode_over or budget_over:
            self._last_end = {
                "final_observation": obs,
                "episode_terminated": bool(terminated),
                "episode_truncated": bool(truncated or not episode_over),
                "episode_return": self._episode_return,
                "mastered": bool(info.get("mastered", False)),
            }
            self.infos[TEACHER] = self._teacher_info()
            self.agent_selection = TEACHER
        self.infos[STUDENT] = self._student_info(False)
        self.rewards = {TEACHER: float(teacher_reward), STUDENT: float(reward)}
        if budget_over:
            self.truncations = {a: True for a in self.agents}
        self._accumulate_rewards()

    def render(self) -> Any:
        """The student env's ``render()`` (an RGB array with ``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("TeacherStudentEnv.render() called without a render_mode")
            return None
        if self.task is None and not self.loop.n_episodes:
            # No student episode yet: wrappers' order checks would refuse; draw the raw env.
            return self.student_env.unwrapped.render()
        return self.student_env.render()

    def close(self) -> None:
        self.student_env.close()
        if self._probe_env is not None:
            self._probe_env.close()
            self._probe_env = None

    @property
    def num_student_episodes(self) -> int:
        """Student episodes finished in this teacher episode."""
        return self.loop.n_episodes
