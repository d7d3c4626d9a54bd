"""ParametricVectorEnv: several scalar parametric envs stepped in lockstep in one process.

The vector form of any parametric env (the walkers' vector entry points use it): env ``i`` is
a scalar env of its own, so it plays exactly what the scalar env plays when reset with the same
seed and task and given the same actions. The contract is
:class:`~teacher_student_env.envs.point_mass_gate_vector.PointMassGateVectorEnv`'s, which
:class:`~teacher_student_env.students.PPOStudent` drives:

* autoreset is disabled (``metadata["autoreset_mode"] = AutoresetMode.DISABLED``): reset the
  envs that ended with ``reset(seed=..., options={"reset_mask": mask, "task": tasks})``, where
  ``tasks`` has shape ``(num_envs, d)`` (rows outside the mask ignored) and ``seed`` is an int
  (env ``i`` gets ``seed + i``), a list of ints/None, or None;
* stepping while an env's episode is over raises RuntimeError (as the scalar walker env does);
* ``infos``: a dict of arrays ``(num_envs,)`` for every scalar info key whose values are
  numbers or bools (``"mastered"``, ``"episode_return"``, ...), filled where the key was
  reported this step (``False``/``0`` elsewhere); ``"success"`` is the scalar env's
  ``success`` if it reports one, else its ``mastered``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from ..checks import check_int, check_seed
from ..spaces import check_tasks
from .parametric import get_task_space

__all__ = ["ParametricVectorEnv", "hexagon_tracks_vector", "stump_tracks_vector"]


class ParametricVectorEnv(VectorEnv):
    """``len(env_fns)`` scalar parametric envs in lockstep (see the module docstring).

    Parameters
    ----------
    env_fns:
        Zero-argument callables, each making one scalar parametric env (same spaces).
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, env_fns: Sequence[Callable[[], gym.Env]]) -> None:
        fns = list(env_fns)
        if not fns or not all(callable(f) for f in fns):
            raise TypeError("env_fns must be a non-empty sequence of zero-argument callables")
        self.envs = [f() for f in fns]
        self.num_envs = len(self.envs)
        first = self.envs[0]
        self.task_space = get_task_space(first)
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        for e in self.envs[1:]:
            if e.observation_space != first.observation_space or e.action_space != first.action_space:
                raise ValueError("every env of a ParametricVectorEnv must have the same spaces")
        n = self.num_envs
        so, sa = self.single_observation_space, self.single_action_space
        self.observation_space = spaces.Box(np.tile(so.low, (n, 1)), np.tile(so.high, (n, 1)),
                                            dtype=so.dtype)
        self.action_space = spaces.Box(np.tile(sa.low, (n, 1)), np.tile(sa.high, (n, 1)), dtype=sa.dtype)
        self.done = np.ones(n, dtype=bool)
        self._obs = np.zeros((n, *so.shape), dtype=so.dtype)
        self._tasks = np.full((n, self.task_space.shape[0]), np.nan)

    def _seeds(self, seed: Any) -> list[int | None]:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if np.ndim(seed) == 0:
            base = check_seed(seed, allow_none=False)
            return [base + i for i in range(n)]
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"seed must be None, an int or {n} seeds; got {len(seeds)}")
        return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or those in ``options["reset_mask"]``) on ``options["task"]``
        (shape ``(num_envs, d)``; without it each env draws its own task). Returns
        ``(observations (num_envs, obs_dim), {"task": (num_envs, d)})``."""
        n = self.num_envs
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None; got {type(options).__name__}")
        options = options or {}
        mask = options.get("reset_mask")
        mask = np.ones(n, dtype=bool) if mask is None else np.asarray(mask)
        if mask.shape != (n,) or mask.dtype != bool:
            raise ValueError(f'options["reset_mask"] must be a bool array of shape ({n},)')
        tasks = options.get("task")
        d = self.task_space.shape[0]
        if tasks is not None:
            tasks = np.asarray(tasks, dtype=np.float64)
            if tasks.shape != (n, d):
                raise ValueError(f'options["task"] must have shape ({n}, {d}); got {tasks.shape}')
            check_tasks(tasks[mask], self.task_space, 'options["task"]')
        seeds = self._seeds(seed)
        for i in np.flatnonzero(mask):
            opts = None if tasks is None else {"task": tasks[i]}
            o, info = self.envs[i].reset(seed=seeds[i], options=opts)
            self._obs[i] = o
            self._tasks[i] = info.get("task", np.nan)
        self.done[mask] = False
        return self._obs.copy(), {"task": self._tasks.copy()}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env with its row of ``actions`` (shape ``(num_envs, act_dim)``)."""
        n = self.num_envs
        if np.any(self.done):
            raise RuntimeError(
                f"env(s) {np.flatnonzero(self.done).tolist()} have ended (or were never reset); "
                "reset them with options={'reset_mask': ...}")
        a = np.asarray(actions)
        if a.shape != (n, *self.single_action_space.shape):
            raise ValueError(f"actions must have shape {(n, *self.single_action_space.shape)}; got {a.shape}")
        rew = np.zeros(n)
        term = np.zeros(n, bool)
        trunc = np.zeros(n, bool)
        infos: dict[str, np.ndarray] = {}
        for i, env in enumerate(self.envs):
            o, r, te, tr, info = env.step(a[i])
            self._obs[i] = o
            rew[i], term[i], trunc[i] = r, te, tr
            for k, v in info.items():
                if isinstance(v, (bool, np.bool_, int, float, np.number)):
                    if k not in infos:
                        infos[k] = np.zeros(n, dtype=bool if isinstance(v, (bool, np.bool_)) else np.float64)
                    infos[k][i] = v
        if "success" not in infos and "mastered" in infos:
            infos["success"] = infos["mastered"].copy()
        self.done = term | trunc
        return self._obs.copy(), rew, term, trunc, infos

    def close_extras(self, **kwargs: Any) -> None:
        for e in self.envs:
            e.close()


def _walker_vector(cls_path: str, num_envs: int, kwargs: dict[str, Any]) -> ParametricVectorEnv:
    import importlib

    module, name = cls_path.split(":")
    cls = getattr(importlib.import_module(module), name)
    n = check_int("num_envs", num_envs, 1)
    steps = kwargs.pop("max_episode_steps", None)  # gymnasium.make_vec passes the id's limit
    if steps is not None and steps != 2000:
        raise ValueError(f"max_episode_steps: the walker envs truncate at 2000 steps; got {steps}")
    return ParametricVectorEnv([lambda: cls(**kwargs) for _ in range(n)])


def stump_tracks_vector(num_envs: int = 1, **kwargs: Any) -> ParametricVectorEnv:
    """``num_envs`` Stump Tracks envs (``StumpTracksEnv(**kwargs)``) in one vector env (the
    vector entry point of ``teacher_student_env/StumpTracks-v0``)."""
    return _walker_vector("teacher_student_env.envs.walkers.stump_tracks:StumpTracksEnv", num_envs, kwargs)


def hexagon_tracks_vector(num_envs: int = 1, **kwargs: Any) -> ParametricVectorEnv:
    """``num_envs`` Hexagon Tracks envs in one vector env (the vector entry point of
    ``teacher_student_env/HexagonTracks-v0``)."""
    return _walker_vector("teacher_student_env.envs.walkers.hexagon_tracks:HexagonTracksEnv", num_envs, kwargs)
