"""The walker env over a physics backend: observation, reward, termination and info.

:class:`WalkerTrackEnv` is the shared base of Stump Tracks and Hexagon Tracks (subclasses
provide the task space and the track generator). It follows the parametric-env contract
(:mod:`teacher_student_env.envs.parametric`): ``task_space``, ``reset(options={"task": p})``,
``info["task"]``, ``mastered_threshold``.

Observation (float32, 24 values for the bipeds, 34 for the quadruped):

====================  ===============================================================
index                 value
====================  ===============================================================
0                     hull angle, rad
1                     hull angular velocity x 2 / FPS
2, 3                  hull velocity x 0.3 x (600 / 30) / FPS, x 0.3 x (400 / 30) / FPS
4 + 5k .. 8 + 5k      leg k: hip angle, hip speed / 4, knee angle + 1, knee speed / 6,
                      ground contact (1.0 or 0.0)
4 + 5 n_legs + i      lidar ray i: fraction of 160/30 units before the first hit
====================  ===============================================================

Action: one value in ``[-1, 1]`` per joint (hip, knee of leg 0, then leg 1, ...): the motor
turns at its maximum speed (hip 4, knee 6 rad/s) in the direction of the value's sign with a
torque of ``|a| x max torque`` (values outside ``[-1, 1]`` are clipped).

Reward per step: ``130 / 30 x`` (forward progress of the hull, world units) ``- 5 x`` (change of
``|hull angle|``) ``- torque_penalty x sum |a|``. An episode terminates with reward -100 when the
hull touches the ground or an obstacle, or when the hull falls back off the start of the track
(``x < 0``); it terminates (no bonus) when the hull passes the finish line, and is truncated
after :data:`MAX_EPISODE_STEPS` steps.

Fidelity (``fidelity=``): ``"default"`` keeps this project's corrections of the original
(closest-hit lidar, ground to the end of the track, every leg's contact sensed, a spawn pose
consistent with the joints, positive hexagon offsets); ``"paper"`` reproduces the original
(flowersteam/teachDeepRL) in each of these, for numbers to set beside the paper's. Both modes
share the physics constants, the hip reference angles (-0.05 and +0.05, as the original and
gymnasium), the reward and the observation layout. ``docs/walkers.md`` lists every difference.

An explicit track: ``reset(options={"track": track})`` with a
:class:`~teacher_student_env.envs.walkers.tracks.Track` or a dict ``{"ground": (n, 2),
"obstacles": [(k, 2), ...], "task": ...}`` (checked by
:func:`~teacher_student_env.envs.walkers.tracks.make_track`); ``info["task"]`` is
``options["task"]`` if given, else the track's own task (which must then fit the task space).

Info (at reset and at every step): ``task`` (float64 copy), ``distance`` (hull x minus its spawn
x, world units), ``episode_return`` (sum of rewards so far), ``mastered`` (``episode_return >
230``, the paper's threshold: read it at the episode's last step), ``reached_end``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ...checks import check_choice, check_float
from ...spaces import check_task, make_task_space
from ..parametric import ParametricEnv
from .backend import BACKENDS, PhysicsWorld, WorldDescription, get_backend
from .bodies import FIDELITIES, INITIAL_RANDOM, WALKERS, Morphology, make_morphology
from .tracks import FPS, SCALE, Track, as_track

__all__ = ["HULL_CONTACT_REWARD", "MASTERED_THRESHOLD", "MAX_EPISODE_STEPS", "WalkerTrackEnv"]

#: episodes are truncated after this many steps
MAX_EPISODE_STEPS: int = 2000
#: an episode whose return exceeds this counts as mastered (the paper's r_t > 230)
MASTERED_THRESHOLD: float = 230.0
#: reward of the step that ends an episode by a hull contact or a fall off the start
HULL_CONTACT_REWARD: float = -100.0

_VIEWPORT_W, _VIEWPORT_H = 600, 400
_VX_SCALE = 0.3 * (_VIEWPORT_W / SCALE) / FPS
_VY_SCALE = 0.3 * (_VIEWPORT_H / SCALE) / FPS
_OMEGA_SCALE = 2.0 / FPS
_PROGRESS_SCALE = 130.0 / SCALE


class WalkerTrackEnv(ParametricEnv):
    """A walker on a procedurally generated track, over a pluggable physics backend.

    Args:
        walker: ``"default"``, ``"short"`` or ``"quadruped"``.
        backend: a name in :data:`~teacher_student_env.envs.walkers.backend.BACKENDS`.
        task_bounds: ``None`` (the paper's bounds) or a ``(d, 2)`` sequence of ``[low, high]``
            per task dimension, e.g. ``[[0, 4], [0, 6]]`` for Stump Tracks.
        render_mode: ``None``, ``"rgb_array"`` (``(400, 600, 3)`` uint8 frames following the
            walker) or ``"human"`` (a pygame window).
        fidelity: ``"default"`` (this project's corrections) or ``"paper"`` (the original's
            spawn pose, lidar, ground end, contact sensors and hexagon offsets; the paper's
            experiment files use it). See the module docstring and ``docs/walkers.md``.
        initial_push: the hull gets a horizontal force drawn uniformly in ``[-initial_push,
            initial_push]`` during the first step (the original's ``INITIAL_RANDOM``, 5); 0
            for none (the reference rollouts). Must be finite and ``>= 0``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": FPS}
    mastered_threshold = MASTERED_THRESHOLD
    max_episode_steps = MAX_EPISODE_STEPS

    #: subclasses: default ``(d, 2)`` bounds, dimension names, and the lowest allowed bound
    default_bounds: tuple[tuple[float, float], ...] = ()
    dim_names: tuple[str, ...] = ()
    min_bound: float = 0.0
    #: return scaling for teachers (the original implementation's ``np.interp`` onto [0, 1])
    teacher_reward_bounds: tuple[float, float] = (-150.0, 350.0)
    #: the Oracle's expert direction per task dimension (+1 towards high, -1 towards low)
    oracle_direction: tuple[float, ...] = ()
    #: std of the declared initial distribution, as a fraction of each dimension's range
    #: (TeachMyAgent's ``environment_args_handler.py``: 10% for Stump Tracks)
    knowledge_std_fraction: float = 0.1

    @classmethod
    def teacher_defaults(cls, task_space: spaces.Box) -> dict[str, dict[str, Any]]:
        """Teacher knowledge of this env, read by the run builder (see
        :mod:`teacher_student_env.run.builder`): every teacher scales returns by
        :attr:`teacher_reward_bounds`; the Oracle (paper, Appendix B) compares raw returns with
        the mastery threshold 230 and slides its window in :attr:`oracle_direction`; and the
        expert knowledge of TeachMyAgent's *high* level
        (:func:`teacher_student_env.knowledge.walker_knowledge`): ``success_threshold`` 230,
        an ``initial_distribution`` at the easy corner (where the Oracle starts) with std
        :attr:`knowledge_std_fraction` of each range, the uniform ``target_distribution``, and
        ADR's thresholds 180 / 0 (TeachMyAgent's); SPDL the observed returns (delta is
        undiscounted); ACCEL's new levels from :meth:`easy_distribution` where it is not None."""
        d = int(task_space.shape[0])
        direction = list(cls.oracle_direction) if len(cls.oracle_direction) == d else [1.0] * d
        from ...knowledge import merge_declared, walker_knowledge

        # the easy corner is where the Oracle's expert curriculum starts: low on dimensions it
        # moves up, high on those it moves down (Stump Tracks: no stumps, widest spacing)
        corner = [lo if s >= 0 else hi
                  for lo, hi, s in zip(task_space.low, task_space.high, direction)]
        return merge_declared(
            {"*": {"return_bounds": tuple(cls.teacher_reward_bounds)},
             "oracle": {"return_bounds": None, "success_threshold": float(cls.mastered_threshold),
                        "direction": direction}},
            walker_knowledge(task_space, corner, cls.knowledge_std_fraction,
                             float(cls.mastered_threshold),
                             easy_distribution=cls.easy_distribution(task_space)))

    @classmethod
    def easy_distribution(cls, task_space: spaces.Box) -> Any:
        """ACCEL's new levels: dcd's easy generator mapped to this env's task space, or None
        (uniform) where dcd has no counterpart (Hexagon Tracks)."""
        return None

    def __init__(
        self,
        walker: str = "default",
        backend: str = "box2d",
        task_bounds: Any = None,
        render_mode: str | None = None,
        fidelity: str = "default",
        initial_push: float = INITIAL_RANDOM,
    ) -> None:
        self.fidelity = check_choice("fidelity", fidelity, FIDELITIES)
        self.initial_push = check_float("initial_push", initial_push, 0.0)
        if walker not in WALKERS:
            raise ValueError(f"walker must be one of {list(WALKERS)}; got {walker!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}; got {backend!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}; "
                f"got {render_mode!r}"
            )
        self.walker = walker
        self.backend = backend
        self.render_mode = render_mode
        self.task_bounds = self._check_bounds(task_bounds)
        self.task_space = make_task_space(
            [lo for lo, _ in self.task_bounds], [hi for _, hi in self.task_bounds], self.dim_names
        )
        self._world_cls: type[PhysicsWorld] = get_backend(backend)
        self.morphology: Morphology = make_morphology(walker, self.fidelity)
        m = self.morphology
        self.action_space = spaces.Box(-1.0, 1.0, (m.n_actions,), dtype=np.float32)
        self.observation_space = self._observation_space(m)

        self._max_speeds = [j.max_speed for j in m.joints]
        self._max_torques = [j.max_torque for j in m.joints]
        self._leg_joints = [(leg.hip, leg.knee) for leg in m.legs]
        #: legs whose contact the observation reports (paper: the original's first two)
        self._sensed = [leg.sensed for leg in m.legs]
        self._pending_track: Track | None = None
        self._ray_offsets = m.lidar.offsets
        self._zero_action = [0.0] * m.n_actions
        self._world: PhysicsWorld | None = None
        self.track: Track | None = None
        self._renderer = None
        self._last_lidar: list[float] = [1.0] * m.lidar.n_rays
        self._reset_counters()

    # -- configuration --------------------------------------------------------------------
    def _check_bounds(self, task_bounds: Any) -> tuple[tuple[float, float], ...]:
        d = len(self.default_bounds)
        if task_bounds is None:
            return tuple(self.default_bounds)
        try:
            arr = np.asarray(task_bounds, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"task_bounds must be a ({d}, 2) array of numbers; got {task_bounds!r}") from None
        if arr.shape != (d, 2) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f"task_bounds must be {d} finite [low, high] pairs (shape ({d}, 2)); got {task_bounds!r}"
            )
        if np.any(arr[:, 0] > arr[:, 1]) or np.any(arr < self.min_bound):
            raise ValueError(
                f"task_bounds must have low <= high and every bound >= {self.min_bound}; "
                f"got {arr.tolist()}"
            )
        return tuple((float(lo), float(hi)) for lo, hi in arr)

    @staticmethod
    def _observation_space(m: Morphology) -> spaces.Box:
        """Bounds as gymnasium's BipedalWalker: angles in [-pi, pi], scaled speeds in [-5, 5],
        contacts and lidar fractions in [0, 1]."""
        low = [-np.pi, -5.0, -5.0, -5.0] + [-np.pi, -5.0, -np.pi, -5.0, 0.0] * len(m.legs)
        high = [np.pi, 5.0, 5.0, 5.0] + [np.pi, 5.0, np.pi, 5.0, 1.0] * len(m.legs)
        low += [0.0] * m.lidar.n_rays
        high += [1.0] * m.lidar.n_rays
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)

    def _make_track(self, task: np.ndarray, rng: np.random.Generator) -> Track:
        """Subclasses: the track of ``task`` drawn from ``rng`` (in ``self.fidelity``'s layout)."""
        raise NotImplementedError

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: on ``options["task"]`` (a generated track), on ``options["track"]``
        (an explicit track, see the module docstring), or on a task drawn from ``np_random``."""
        if isinstance(options, dict) and options.get("track") is not None:
            track = as_track(options["track"])
            if options.get("task") is None:
                if track.task.shape != self.task_space.shape:
                    raise ValueError(
                        f'options["track"] has no task of shape {self.task_space.shape} to report '
                        'in info["task"]: pass options["task"] too'
                    )
                check_task(track.task, self.task_space, 'options["track"].task')
                options = {**options, "task": np.array(track.task)}
            else:
                check_task(options["task"], self.task_space, 'options["task"]')
            self._pending_track = track
            try:
                return super().reset(seed=seed, options=options)
            finally:
                self._pending_track = None
        return super().reset(seed=seed, options=options)

    def _reset_counters(self) -> None:
        self._over: str | None = None  # "terminated" / "truncated" once the episode ended
        self._steps = 0
        self._return = 0.0
        self._prev_shaping: float | None = None
        self._x = 0.0
        self._reached_end = False

    # -- episode --------------------------------------------------------------------------
    def _reset_task(self, task: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        m = self.morphology
        track = self._pending_track
        if track is None:
            track = self._make_track(task, self.np_random)
        r = self.initial_push
        force = (float(self.np_random.uniform(-r, r)), 0.0)
        desc = WorldDescription(
            track=track,
            morphology=m,
            spawn=(track.start_x, track.ground_y + m.spawn_height),
            initial_force=force,
            fidelity=self.fidelity,
        )
        if self._world is not None:
            self._world.close()
        self.track = track
        self._world = self._world_cls(desc)
        self._task_info = np.array(task, dtype=np.float64)
        self._reset_counters()
        obs, _, _ = self._advance(self._zero_action, 0.0)
        self._return = 0.0
        self._reached_end = False
        if self.render_mode == "human":
            self.render()
        return obs, self._info()

    def _advance(self, action: list[float], cost: float) -> tuple[np.ndarray, float, bool]:
        """One physics step with the clipped action list; returns (obs, reward, terminated)."""
        world = self._world
        speeds = []
        torques = []
        for a, s, t in zip(action, self._max_speeds, self._max_torques):
            speeds.append(s if a > 0.0 else (-s if a < 0.0 else 0.0))
            torques.append(t * (a if a >= 0.0 else -a))
        world.step(speeds, torques)

        x, y, angle, vx, vy, omega = world.hull_state()
        state = [angle, _OMEGA_SCALE * omega, _VX_SCALE * vx, _VY_SCALE * vy]
        joints = world.joint_states()
        contacts = world.leg_contacts()
        for k, (hip, knee) in enumerate(self._leg_joints):
            state.append(joints[2 * hip])
            state.append(joints[2 * hip + 1] / self._max_speeds[hip])
            state.append(joints[2 * knee] + 1.0)
            state.append(joints[2 * knee + 1] / self._max_speeds[knee])
            state.append(1.0 if contacts[k] and self._sensed[k] else 0.0)
        lidar = world.cast_rays((x, y), self._ray_offsets)
        self._last_lidar = lidar
        state.extend(lidar)
        self._x = x

        shaping = _PROGRESS_SCALE * x - 5.0 * abs(angle)
        reward = 0.0 if self._prev_shaping is None else shaping - self._prev_shaping
        self._prev_shaping = shaping
        reward -= cost
        terminated = False
        if world.hull_contact() or x < 0.0:
            reward = HULL_CONTACT_REWARD
            terminated = True
        elif x > self.track.finish_x:
            terminated = True
            self._reached_end = True
        return np.array(state, dtype=np.float32), reward, terminated

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (shape ``(n_joints,)``, clipped to ``[-1, 1]``) for one 1/50 s step.

        Raises RuntimeError before the first reset and once the episode has ended (terminated
        or truncated) until the next ``reset()`` (as ``PointMassReach``); TypeError for an
        action that is not numbers, ValueError for another shape than ``(n_joints,)`` or a
        NaN / infinite entry.
        """
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        if self._over is not None:
            raise RuntimeError(f"the episode is over ({self._over}); call reset() before step()")
        n = len(self._max_speeds)
        arr = np.asarray(action)
        if arr.dtype.kind not in "iuf":
            raise TypeError(f"action must be {n} numbers in [-1, 1]; got {action!r}")
        if arr.shape != (n,):
            raise ValueError(f"action must have shape ({n},) ({n} values in [-1, 1]); got shape "
                             f"{arr.shape}")
        vals = arr.astype(np.float64).tolist()
        total = 0.0
        for v in vals:
            total += v
        if not math.isfinite(total):  # NaN or inf somewhere
            raise ValueError(f"action must be finite (no NaN or inf); got {vals}")
        clipped = [1.0 if v > 1.0 else (max(v, -1.0)) for v in vals]
        total = 0.0
        for v in clipped:
            total += v if v >= 0.0 else -v
        obs, reward, terminated = self._advance(clipped, self.morphology.torque_penalty * total)
        self._steps += 1
        self._return += reward
        truncated = not terminated and self._steps >= MAX_EPISODE_STEPS
        if terminated or truncated:
            self._over = "terminated" if terminated else "truncated"
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        return {
            "task": self._task_info.copy(),
            "distance": self._x - self.track.start_x,
            "episode_return": self._return,
            "mastered": self._return > MASTERED_THRESHOLD,
            "reached_end": self._reached_end,
        }

    # -- test hook ---------------------------------------------------------------------------
    @property
    def world(self) -> PhysicsWorld | None:
        """The current episode's physics world (for tests and debugging: e.g.
        ``env.unwrapped.world.set_body_state(...)``); ``None`` before the first reset."""
        return self._world

    # -- rendering ----------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """``rgb_array``: a ``(400, 600, 3)`` uint8 frame; ``human``: draw to the window.

        Before the first ``reset()`` there is no track yet: ``rgb_array`` gives a blank (white)
        frame of the same shape and ``human`` draws nothing, so that a view (e.g.
        ``TeacherStudentEnv``) can render before its teacher has chosen a task.
        """
        if self.render_mode is None:
            return None
        if self._world is None:
            if self.render_mode == "rgb_array":
                return np.full((_VIEWPORT_H, _VIEWPORT_W, 3), 255, dtype=np.uint8)
            return None
        if self._renderer is None:
            from .rendering import WalkerRenderer

            self._renderer = WalkerRenderer(
                width=_VIEWPORT_W, height=_VIEWPORT_H, human=self.render_mode == "human",
                fps=self.metadata["render_fps"],
            )
        hull = self._world.hull_state()
        return self._renderer.draw(
            self.track,
            self.morphology,
            self._world.body_poses(),
            lidar_origin=(hull[0], hull[1]),
            lidar_offsets=self._ray_offsets,
            lidar_fractions=self._last_lidar,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._world is not None:
            self._world.close()
            self._world = None
        super().close()
