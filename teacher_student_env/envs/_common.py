"""Helpers shared by the three views of the loop: building parametric envs, checking teacher actions."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..checks import check_real, numeric_array
from ..spaces import denormalise_task

__all__ = ["check_no_reset_options", "check_reward", "check_teacher_action", "env_factory",
           "run_policy_episode"]


def check_reward(reward: Any, env: Any) -> float:
    """An env's step reward as a finite float: TypeError for a string (``"1.5"``), a bool or
    an array, ValueError for NaN or an infinity, naming the env's class (never coerced)."""
    if type(reward) is float and reward - reward == 0.0:  # the hot path (finite floats)
        return reward
    name = type(env).__name__
    inner = type(getattr(env, "unwrapped", env)).__name__
    if inner != name:
        name = f"{name}({inner})"
    return check_real(f"the reward of {name}.step", reward)


def check_no_reset_options(options: Any, view: str, why: str, *, refuse: tuple[str, ...] | None = None
                           ) -> None:
    """A view's ``reset(options=...)`` when the view takes no option.

    ``None`` and ``{}`` pass; TypeError for a non-dict. The keys in ``refuse`` (every key when
    ``refuse`` is None) are a ValueError (``why`` says how to do what the key would); any other
    key is a ``UserWarning`` naming it (ignored, but never silently).
    """
    if options is None:
        return
    if not isinstance(options, dict):
        raise TypeError(f"{view}.reset: options must be a dict or None; got {type(options).__name__}")
    if not options:
        return
    keys = sorted(map(str, options))
    bad = keys if refuse is None else [k for k in keys if k in refuse]
    if bad:
        raise ValueError(f"{view}.reset takes no options; got {bad}: {why}")
    warnings.warn(f"{view}.reset takes no options; ignored: {keys}", UserWarning, stacklevel=3)


def env_factory(env: str | Callable[..., gym.Env], **make_kwargs: Any) -> Callable[..., gym.Env]:
    """A function ``make(render_mode=None) -> parametric env`` from an id or a callable.

    ``env`` is a registered gymnasium id (``gymnasium.make(env, render_mode=..., **make_kwargs)``)
    or a callable returning a parametric env (called with ``render_mode=...`` only when a
    render mode is asked for). Raises ValueError for anything else.
    """
    if isinstance(env, str):
        def make(render_mode: str | None = None) -> gym.Env:
            kwargs = dict(make_kwargs)
            if render_mode is not None:
                kwargs["render_mode"] = render_mode
            return gym.make(env, **kwargs)
        return make
    if isinstance(env, gym.Env) or not callable(env):
        raise TypeError(
            "env must be a registered parametric env id (str) or a callable returning a "
            f"parametric env (a factory, so that probe episodes get their own env); got {env!r}"
        )

    def make_from_callable(render_mode: str | None = None) -> gym.Env:
        out = env(render_mode=render_mode) if render_mode is not None else env()
        if not isinstance(out, gym.Env):
            raise TypeError(f"env() must return a gymnasium.Env; got {type(out).__name__}")
        return out

    return make_from_callable


def check_teacher_action(
    action: Any, task_space: spaces.Box, clip_actions: bool, name: str = "teacher action"
) -> np.ndarray:
    """Map a normalised teacher action (shape ``(d,)``, in [-1, 1]) onto the task space.

    Raises TypeError when ``action`` is not numbers (strings, bools), ValueError for a wrong
    shape, NaN/inf, or (unless ``clip_actions``) a value outside
    [-1, 1]; with ``clip_actions`` out-of-range values are clipped (NaN still raises).
    Returns the raw task (float64, shape ``(d,)``).
    """
    d = task_space.shape[0]
    a = numeric_array(action, name)  # TypeError for strings, bools, objects
    if a.shape != (d,):
        raise ValueError(f"{name} must have shape ({d},); got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no NaN or inf); got {a.tolist()}")
    if np.any(np.abs(a) > 1.0):
        if not clip_actions:
            raise ValueError(
                f"{name} {a.tolist()} is outside the normalised box [-1, 1]^{d} "
                "(pass clip_actions=True to clip instead)"
            )
        a = np.clip(a, -1.0, 1.0)
    return denormalise_task(a, task_space)


def run_policy_episode(
    env: gym.Env,
    policy: Callable[[Any], Any],
    task: np.ndarray,
    seed: int | None = None,
) -> tuple[float, int, bool | None]:
    """Play one episode of ``env`` on ``task`` with ``policy(observation) -> action``.

    Returns ``(episodic_return, steps, mastered)`` (``mastered`` from the last info, or None).
    """
    obs, _ = env.reset(seed=seed, options={"task": task})
    total, steps, done, info = 0.0, 0, False, {}
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += check_reward(r, env)
        steps += 1
        done = bool(term or trunc)
    return total, steps, info.get("mastered")

