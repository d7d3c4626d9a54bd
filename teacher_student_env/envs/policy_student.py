"""``PolicyStudent``: a :class:`~teacher_student_env.student.Student` from a parametric env and
a policy callable, for teachers that embed a student (``TeacherEnv``) and for tests.

The policy is any callable ``policy(observation) -> action`` (for the SAC student:
``lambda obs: student.act(obs)``). It does not learn unless an ``on_transition`` callback
does it: ``on_transition(obs, action, reward, next_obs, terminated, truncated, info)`` is
called at every step of :meth:`PolicyStudent.run_episode` (never during :meth:`evaluate`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from ..checks import check_seed
from ..serialization import rng_from_state, rng_state
from ..spaces import check_task, check_tasks
from ._common import check_reward, env_factory, run_policy_episode
from .parametric import get_task_space

__all__ = ["PolicyStudent"]


class PolicyStudent:
    """A student that plays ``policy`` in a parametric env, one episode per task.

    Parameters
    ----------
    env:
        A registered parametric env id, a callable returning one, or an env instance (then
        :meth:`evaluate` plays on that same instance).
    policy:
        ``policy(observation) -> action``.
    seed:
        Seeds the env's first episode (``env.reset(seed=seed)``); every :meth:`evaluate`
        call replays from ``seed + 1`` on the evaluation env. None: unseeded.
    on_transition:
        Optional learning hook (see the module docstring).
    """

    def __init__(
        self,
        env: str | Callable[..., gym.Env] | gym.Env,
        policy: Callable[[Any], Any],
        *,
        seed: int | None = None,
        on_transition: Callable[..., Any] | None = None,
    ) -> None:
        if not callable(policy):
            raise TypeError(
                f"policy must be a callable policy(observation) -> action; got {policy!r}"
            )
        seed = check_seed(seed)
        if isinstance(env, gym.Env):
            self.env = env
            self._make: Callable[..., gym.Env] | None = None
        else:
            self._make = env_factory(env)
            self.env = self._make(None)
        self.task_space = get_task_space(self.env)
        self.policy = policy
        self.seed = seed
        self.on_transition = on_transition
        self._eval_env: gym.Env | None = None
        self._seed_pending = seed is not None
        self.n_episodes = 0

    def _eval(self) -> gym.Env:
        if self._eval_env is None:
            self._eval_env = self.env if self._make is None else self._make(None)
        return self._eval_env

    def run_episode(self, task: Any) -> float:
        """Play one episode on ``task``; return its undiscounted return."""
        task_a = check_task(task, self.task_space)
        seed = self.seed if self._seed_pending else None
        self._seed_pending = False
        self.n_episodes += 1
        if self.on_transition is None:
            return run_policy_episode(self.env, self.policy, task_a, seed)[0]
        obs, _ = self.env.reset(seed=seed, options={"task": task_a})
        total, done = 0.0, False
        while not done:
            action = self.policy(obs)
            nxt, r, term, trunc, info = self.env.step(action)
            self.on_transition(obs, action, r, nxt, term, trunc, info)
            total += check_reward(r, self.env)
            obs, done = nxt, bool(term or trunc)
        return total

    def evaluate(self, tasks: Any) -> np.ndarray:
        """One episode per row of ``tasks`` (shape ``(n, d)``) on the evaluation env."""
        arr = check_tasks(tasks, self.task_space)
        env = self._eval()
        out = np.empty(arr.shape[0])
        for i, task in enumerate(arr):
            # Each call replays from seed + 1 (when seeded): evaluations are comparable.
            seed = self.seed + 1 if (i == 0 and self.seed is not None) else None
            out[i] = run_policy_episode(env, self.policy, task, seed)[0]
        return out

    def state_dict(self) -> dict[str, Any]:
        """Plain data: episode count, pending seeds and the envs' generator states."""
        state: dict[str, Any] = {
            "n_episodes": self.n_episodes,
            "seed_pending": self._seed_pending,
            "env_rng": rng_state(self.env.unwrapped.np_random),
        }
        if self._eval_env is not None and self._eval_env is not self.env:
            state["eval_rng"] = rng_state(self._eval_env.unwrapped.np_random)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` (the policy itself is not part of the state)."""
        try:
            env_rng = rng_from_state(state["env_rng"])
            eval_rng = rng_from_state(state["eval_rng"]) if "eval_rng" in state else None
            n, sp = int(state["n_episodes"]), bool(state["seed_pending"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"inconsistent PolicyStudent state: {exc}") from None
        self.env.unwrapped.np_random = env_rng
        if eval_rng is not None:
            self._eval().unwrapped.np_random = eval_rng
        self.n_episodes, self._seed_pending = n, sp
