"""PointMassReach: a small, fast parametric continuous-control env (numpy only).

A point mass of unit mass starts at rest at the origin of a plane and must reach a goal disc
and stay in it. The task sets how far the goal is and how much the medium brakes the mass:

==================  ============  ==================================================
task dimension      bounds        meaning
==================  ============  ==================================================
``goal_distance``   [0, 5]        distance of the goal centre from the start (units)
``drag``            [0, 6]        linear drag coefficient (1/s): ``dv/dt = F - drag v``
==================  ============  ==================================================

The goal's direction is drawn from the env's ``np_random`` at each reset (or fixed with the
``goal_angle`` argument). Near goals in a draggy medium are easy (a random policy barely
moves and may already sit in the goal); far goals with no drag need accelerating and then
braking; far goals with strong drag are unfeasible (the terminal speed ``max_force / drag``
is too low to arrive in time), so a curriculum matters.

Dynamics (``dt = 0.1`` s, semi-implicit, stable for any drag):
``v <- (v + max_force * a * dt) / (1 + drag * dt)``, ``x <- x + v dt``; ``a`` in ``[-1, 1]^2``.

Observation (float32, shape ``(6,)``): goal minus position (2, units), velocity (2, units/s),
drag (1/s), fraction of the episode elapsed in [0, 1].

Reward per step (dense, shaped): ``10 * (d_prev - d) / max(d_0, 1)`` (progress towards the
goal; sums to about 10 on arrival), ``+ 1`` while inside the goal disc (radius
``goal_radius``), ``- 0.05 * |a|^2`` (effort). Episodes last ``max_episode_steps`` (100)
steps and end by truncation only. A task counts as mastered when the episodic return is
above :attr:`PointMassReachEnv.mastered_threshold` (50: in the goal for about half of the
episode); the last step's ``info["mastered"]`` says so.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ..checks import check_float, check_vector
from ..spaces import make_task_space
from .parametric import ParametricEnv

__all__ = ["PointMassReachEnv"]


class PointMassReachEnv(ParametricEnv):
    """Reach and hold a goal with a point mass; the task is ``(goal_distance, drag)``.

    Parameters
    ----------
    render_mode:
        ``None`` or ``"rgb_array"`` (a numpy drawing, shape ``(size, size, 3)`` uint8).
    max_episode_steps:
        Steps per episode (>= 1; default 100, i.e. 10 s).
    max_force:
        Acceleration at full action, units/s^2 (> 0; default 2).
    goal_radius:
        Radius of the goal disc, units (> 0; default 0.25).
    goal_angle:
        Direction of the goal in radians; ``None`` (default): uniform in [0, 2 pi) per reset.
    task_bounds:
        Optional ``(low, high)`` pair of length-2 sequences replacing the default bounds
        ``([0, 0], [5, 6])`` (must stay non-negative).
    render_size:
        Side of the rendered image in pixels (>= 16; default 200).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}
    #: names of the task dimensions (also on ``task_space.dim_names``)
    dim_names: ClassVar[tuple[str, ...]] = ("goal_distance", "drag")
    mastered_threshold: float = 50.0
    dt: float = 0.1
    #: return scaling for teachers: -10 (full effort, no progress) to 110 (arrived at once,
    #: then in the goal every step)
    teacher_reward_bounds: tuple[float, float] = (-10.0, 110.0)

    @classmethod
    def teacher_defaults(cls, task_space: spaces.Box) -> dict[str, dict[str, Any]]:
        """Teacher knowledge, read by the run builder: every teacher scales returns by
        :attr:`teacher_reward_bounds`; the Oracle compares raw returns with
        :attr:`mastered_threshold` and moves from near goals in a draggy medium towards far
        goals with little drag (direction ``(+1, -1)``); and the expert knowledge of
        TeachMyAgent's *high* level (:func:`teacher_student_env.knowledge.point_mass_knowledge`:
        ``success_threshold`` 50, the near-goal draggy corner as ``initial_distribution``,
        the uniform ``target_distribution``, ADR's ``failure_threshold`` 0)."""
        d = int(task_space.shape[0])
        from ..knowledge import merge_declared, point_mass_knowledge

        return merge_declared(
            {"*": {"return_bounds": tuple(cls.teacher_reward_bounds)},
             "oracle": {"return_bounds": None, "success_threshold": float(cls.mastered_threshold),
                        "direction": [1.0, -1.0] if d == 2 else [1.0] * d}},
            point_mass_knowledge(task_space, float(cls.mastered_threshold)))

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        max_episode_steps: int = 100,
        max_force: float = 2.0,
        goal_radius: float = 0.25,
        goal_angle: float | None = None,
        task_bounds: tuple[Any, Any] | None = None,
        render_size: int = 200,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}; "
                f"got {render_mode!r}"
            )
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1; got {max_episode_steps!r}")
        # numbers only: TypeError for "1.5" or True (never parsed), ValueError for the range
        max_force = check_float("max_force", max_force, 0.0, lo_open=True)
        goal_radius = check_float("goal_radius", goal_radius, 0.0, lo_open=True)
        if goal_angle is not None:
            goal_angle = check_float("goal_angle", goal_angle)
        if not isinstance(render_size, (int, np.integer)) or render_size < 16:
            raise ValueError(f"render_size must be an int >= 16; got {render_size!r}")
        if task_bounds is None:
            low, high = [0.0, 0.0], [5.0, 6.0]
        else:
            try:
                low, high = task_bounds
            except (TypeError, ValueError):
                raise ValueError(
                    "task_bounds must be a pair (low, high) of 2 numbers each (goal_distance, "
                    f"drag), e.g. ([0, 0], [5, 6]); got {task_bounds!r}") from None
            low = check_vector("task_bounds low", low, 2)
            high = check_vector("task_bounds high", high, 2)
        self.task_space = make_task_space(low, high, self.dim_names)
        if np.any(self.task_space.low < 0):
            raise ValueError(
                f"task_bounds must be non-negative (distance and drag); got low {list(low)}"
            )
        self.render_mode = render_mode
        self.max_episode_steps = int(max_episode_steps)
        self.max_force = float(max_force)
        self.goal_radius = float(goal_radius)
        self.goal_angle = None if goal_angle is None else float(goal_angle)
        self.render_size = int(render_size)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._pos = np.zeros(2)
        self._vel = np.zeros(2)
        self._goal = np.zeros(2)
        self._drag = 0.0
        self._d0 = 0.0
        self._dist = 0.0
        self._t = 0
        self._return = 0.0

    # ------------------------------------------------------------------ helpers
    def _obs(self) -> np.ndarray:
        return np.array(
            [
                self._goal[0] - self._pos[0],
                self._goal[1] - self._pos[1],
                self._vel[0],
                self._vel[1],
                self._drag,
                self._t / self.max_episode_steps,
            ],
            dtype=np.float32,
        )

    def _reset_task(self, task: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        angle = (
            self.np_random.uniform(0.0, 2.0 * np.pi) if self.goal_angle is None else self.goal_angle
        )
        distance, drag = float(task[0]), float(task[1])
        self._goal = distance * np.array([np.cos(angle), np.sin(angle)])
        self._pos = np.zeros(2)
        self._vel = np.zeros(2)
        self._drag = drag
        self._d0 = distance
        self._dist = distance
        self._t = 0
        self._return = 0.0
        return self._obs(), {"distance": self._dist, "in_goal": self._dist < self.goal_radius}

    # ------------------------------------------------------------------ gymnasium API
    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (shape ``(2,)``, clipped to [-1, 1]) for ``dt`` seconds."""
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        if self._t >= self.max_episode_steps:
            raise RuntimeError("the episode is over (truncated); call reset() before step()")
        a = np.asarray(action)
        if a.dtype.kind not in "iuf":
            raise TypeError(f"action must be 2 numbers in [-1, 1]; got {action!r}")
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,); got shape {a.shape}")
        a = a.astype(np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite; got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        self._vel = (self._vel + self.max_force * a * self.dt) / (1.0 + self._drag * self.dt)
        self._pos = self._pos + self._vel * self.dt
        prev = self._dist
        self._dist = float(np.hypot(*(self._goal - self._pos)))
        in_goal = self._dist < self.goal_radius
        reward = (
            10.0 * (prev - self._dist) / max(self._d0, 1.0)
            + (1.0 if in_goal else 0.0)
            - 0.05 * float(a @ a)
        )
        self._t += 1
        self._return += reward
        truncated = self._t >= self.max_episode_steps
        info: dict[str, Any] = {"distance": self._dist, "in_goal": in_goal}
        if truncated:
            info["episode_return"] = self._return
            info["mastered"] = bool(self._return > self.mastered_threshold)
        return self._obs(), float(reward), False, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB image (``render_size`` square, uint8) of the plane around the start.

        The view spans [-6, 6] units on both axes: goal disc green, start grey, mass blue.
        """
        if self.render_mode is None:
            return None
        n = self.render_size
        half = 6.0
        coords = (np.arange(n) + 0.5) / n * 2.0 * half - half
        x, y = np.meshgrid(coords, -coords)
        img = np.full((n, n, 3), 245, dtype=np.uint8)
        scale = max(self.goal_radius, 2.0 * half / n)
        goal = (x - self._goal[0]) ** 2 + (y - self._goal[1]) ** 2 < scale**2
        img[goal] = (60, 180, 75)
        start = x**2 + y**2 < (0.08) ** 2 + (2.0 * half / n) ** 2
        img[start] = (150, 150, 150)
        mass = (x - self._pos[0]) ** 2 + (y - self._pos[1]) ** 2 < 0.15**2
        img[mass] = (0, 90, 200)
        return img
