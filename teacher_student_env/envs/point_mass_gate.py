"""PointMassGate: the contextual point mass with a gate in a wall (Klink et al., SPDL/CURROT).

The curriculum literature's cheap deep-RL testbed (psclklnk/currot,
``deep_sprl/environments/contextual_point_mass.py`` with friction 0, the 2-D version of
``point_mass_2d_experiment.py``). A point mass starts at rest at ``(0, 3)`` and must reach
the goal ``(0, -3)``, on the other side of a wall at ``y = 0`` that it can only cross
through a gate. The task sets the gate:

==================  ============  ==================================================
task dimension      bounds        meaning
==================  ============  ==================================================
``gate_position``   [-4, 4]       x of the gate's centre (units)
``gate_width``      [0.5, 8]      width of the gate (units)
==================  ============  ==================================================

Dynamics (per action, 10 Euler substeps of ``dt = 0.01``; the reference's exact order):
``x <- clip(x + dt vx, -4, 4)``, ``vx <- vx + dt (1.5 a_x + n_x)`` (the same for ``y``),
``n ~ N(0, 0.05^2)`` drawn from the env's ``np_random``; the action is clipped to
``[-10, 10]^2``; velocities are not clipped. When a substep crosses ``y = 0`` (from ``y >= 0``
to ``y < 0`` or from ``y <= 0`` to ``y > 0``), the crossing point ``x_c`` is interpolated
linearly; if ``|x_c - gate_position| > gate_width / 2`` the mass crashed into the wall: it
stops there (state ``(x_c, 0, 0, 0)``), the remaining substeps are skipped and the episode
ends (``terminated``).

The noise of one action's 10 substeps is drawn at once (``normal(0, 0.05, (10, 2))``, the
same stream the reference draws substep by substep; after a crash the unused draws are
discarded), so that the vector form (:class:`PointMassGateVectorEnv`) can draw per env.

Observation (float32, shape ``(6,)``): ``(x, vx, y, vy, gate_position, gate_width)``: the
state of the reference followed by the task (currot's wrappers append the context,
``context_visible=True``).

Reward per step: ``exp(-0.6 * |p - goal|)`` after the action (also on the crash step).
Episodes last at most ``max_episode_steps`` (100) steps (truncation). ``info["success"]`` is
``|p - goal| < 0.25`` at that step; ``info["distance"]`` the distance. An *episode* counts as a
success (:attr:`PointMassGateEnv.episode_success`, and the vector env's ``info``) when its
last step's ``success`` is true (the mass ended within 0.25 of the goal; the reference
defines only the per-step flag).

Teachers see what currot's wrappers gave them: the discounted return (gamma 0.95) of each
episode (a student parameter, :class:`~teacher_student_env.students.PPOStudent`'s
``return_gamma``). The declared knowledge (:meth:`PointMassGateEnv.teacher_defaults`) is in
those units.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ..checks import check_int, check_vector
from ..knowledge import SFL_SMALL_BUDGET
from ..spaces import make_task_space
from ..units import discounted
from .parametric import ParametricEnv

__all__ = ["PointMassGateEnv", "render_gate"]

DT = 0.01
SUBSTEPS = 10
NOISE_STD = 0.05
ACTION_SCALE = 1.5
POS_LIMIT = 4.0
ACTION_LIMIT = 10.0
START = (0.0, 0.0, 3.0, 0.0)  # (x, vx, y, vy)
GOAL = (0.0, -3.0)  # (x, y)
REWARD_SCALE = 0.6
SUCCESS_DISTANCE = 0.25
#: The target distribution (currot's ``TARGET_MEANS`` / ``TARGET_VARIANCES``).
TARGET_MEANS = ((3.0, 0.5), (-3.0, 0.5))
TARGET_VARIANCE = 1e-4
#: SPDL's initial distribution and settings in currot's point-mass experiment.
INITIAL_MEAN = (0.0, 4.25)
INITIAL_STD = (2.0, 1.875)
SPDL_STD_LOWER_BOUND = (0.2, 0.1875)
SPDL_KL_THRESHOLD = 8000.0
SPDL_MAX_KL = 0.25
SPDL_DELTA = 4.0
SPDL_EPISODES_PER_UPDATE = 20


def _check_render_mode(render_mode: Any, modes: list[str]) -> None:
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode must be None or one of {modes}; got {render_mode!r}")


def gate_task_space(task_bounds: tuple[Any, Any] | None) -> spaces.Box:
    """The task space: default ``[-4, 4] x [0.5, 8]``, or ``task_bounds = (low, high)``
    (widths must stay > 0)."""
    if task_bounds is None:
        low, high = [-4.0, 0.5], [4.0, 8.0]
    else:
        try:
            low, high = task_bounds
        except (TypeError, ValueError):
            raise ValueError(
                "task_bounds must be a pair (low, high) of 2 numbers each (gate_position, "
                f"gate_width), e.g. ([-4, 0.5], [4, 8]); got {task_bounds!r}") from None
        low = check_vector("task_bounds low", low, 2)
        high = check_vector("task_bounds high", high, 2)
    space = make_task_space(low, high, PointMassGateEnv.dim_names)
    if space.low[1] <= 0:
        raise ValueError(f"task_bounds: the gate width must stay > 0; got low {list(low)}")
    return space


def observation_space_for(task_space: spaces.Box) -> spaces.Box:
    """The float32 observation box ``(x, vx, y, vy, gate_position, gate_width)``."""
    inf = np.inf
    low = np.array([-POS_LIMIT, -inf, -POS_LIMIT, -inf, *task_space.low], dtype=np.float32)
    high = np.array([POS_LIMIT, inf, POS_LIMIT, inf, *task_space.high], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def render_gate(state: np.ndarray, task: np.ndarray, size: int) -> np.ndarray:
    """An RGB image (``size`` square, uint8) of the arena ``[-4, 4]^2``: wall black with the
    gate open, goal red cross, mass blue disc."""
    n = size
    coords = (np.arange(n) + 0.5) / n * 2.0 * POS_LIMIT - POS_LIMIT
    x, y = np.meshgrid(coords, -coords)
    img = np.full((n, n, 3), 255, dtype=np.uint8)
    px = 2.0 * POS_LIMIT / n
    wall = (np.abs(y) < max(0.1, px)) & (np.abs(x - task[0]) > 0.5 * task[1])
    img[wall] = (0, 0, 0)
    gx, gy = GOAL
    cross = ((np.abs((x - gx) - (y - gy)) < max(0.05, px)) | (np.abs((x - gx) + (y - gy)) < max(0.05, px)))
    cross &= (np.abs(x - gx) < 0.15) & (np.abs(y - gy) < 0.15)
    img[cross] = (220, 30, 30)
    mass = (x - state[0]) ** 2 + (y - state[2]) ** 2 < max(0.1, px) ** 2
    img[mass] = (0, 90, 200)
    return img


class PointMassGateEnv(ParametricEnv):
    """Pass a point mass through a gate in a wall; the task is ``(gate_position, gate_width)``.

    Parameters
    ----------
    render_mode:
        ``None`` or ``"rgb_array"`` (a numpy drawing, shape ``(render_size, render_size, 3)``).
    max_episode_steps:
        Steps per episode (>= 1; default 100, the reference's time limit).
    task_bounds:
        Optional ``(low, high)`` replacing the default bounds ``([-4, 0.5], [4, 8])``.
    render_size:
        Side of the rendered image in pixels (>= 16; default 200).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}
    dim_names: ClassVar[tuple[str, ...]] = ("gate_position", "gate_width")
    #: discount of the return teachers and the evaluation use (currot's DISCOUNT_FACTOR)
    return_gamma: float = 0.95
    #: bounds of the discounted return (gamma 0.95, 100 steps, reward in (0, 1])
    teacher_reward_bounds: tuple[float, float] = (0.0, 20.0)
    #: discounted return above which an episode counts as a success for teachers (SPDL's delta)
    success_threshold: float = SPDL_DELTA

    @classmethod
    def target_distribution(cls, task_space: spaces.Box | None = None):
        """The target: 50/50 mixture of N((+-3, 0.5), 1e-4 I) restricted to the task space."""
        from ..distributions import GaussianMixture

        space = gate_task_space(None) if task_space is None else task_space
        cov = np.eye(2) * TARGET_VARIANCE
        return GaussianMixture(space, np.array(TARGET_MEANS), np.stack([cov, cov]))

    @classmethod
    def initial_distribution(cls, task_space: spaces.Box | None = None):
        """SPDL's initial distribution N((0, 4.25), diag(2^2, 1.875^2)) on the task space."""
        from ..distributions import GaussianMixture

        space = gate_task_space(None) if task_space is None else task_space
        return GaussianMixture.gaussian(space, np.array(INITIAL_MEAN), std=np.array(INITIAL_STD))

    @classmethod
    def teacher_defaults(cls, task_space: spaces.Box) -> dict[str, dict[str, Any]]:
        """Teacher knowledge from currot's point-mass experiment, read by the run builder.

        ``"*"``: returns scaled by :attr:`teacher_reward_bounds` (discounted returns),
        ``success_threshold`` 4.0, the initial and target distributions. SPDL: KL bound 0.25,
        20 episodes per update, the std lower bound (0.2, 0.1875) and KL threshold 8000 of the
        reference, and the episodes' discounted returns as values (``use_value_fn=False``:
        currot's ``SelfPacedWrapper``, not the critic). ALP-GMM: currot's PPO settings, 10%
        random tasks and a fit every 100 tasks on the last 100 (currot fits on the last
        ``fit_rate`` pairs; its ``max_size=500`` bounds the nearest-neighbour history, which
        this library's ALP-GMM keeps whole). ADR: narrows at a discounted return of 0.5 (the
        mass stays far from the goal: 0.5 is about the return of a policy that never moves). CURROT:
        currot's 100 uniform initial samples, epsilon 0.5, 20 episodes per update. SFL: its
        probing scaled to the budget (100 candidates x 4 rollouts, 10 saved, 520 training
        episodes per round; its defaults would spend the whole run probing). GoalGAN: currot's
        noise 0.1, fit rate 200, replay 0.2 and 1,000 uniform pretraining tasks. The threshold's
        unit is declared (``success_threshold_unit``, discounted with gamma 0.95), so SPDL and
        CURROT compare it only with returns of that unit.
        """
        entries: dict[str, dict[str, Any]] = {
            "*": {
                "return_bounds": tuple(cls.teacher_reward_bounds),
                "success_threshold": float(cls.success_threshold),
                # delta is a discounted return, as the returns teachers see (return_gamma)
                "success_threshold_unit": discounted(cls.return_gamma),
                "initial_distribution": cls.initial_distribution(task_space).to_dict(),
                "target_distribution": cls.target_distribution(task_space).to_dict(),
            },
            "spdl": {"max_kl": SPDL_MAX_KL, "update_interval": SPDL_EPISODES_PER_UPDATE,
                     "std_lower_bound": list(SPDL_STD_LOWER_BOUND),
                     "kl_threshold": SPDL_KL_THRESHOLD,
                     # currot's SelfPacedWrapper passes each episode's discounted return,
                     # not a critic's estimate
                     "use_value_fn": False},
            "alp-gmm": {"random_task_ratio": 0.1, "fit_rate": 100, "window": 100},
            # SFL: its probing fitted to this budget (about 9,000 episodes; its defaults
            # probe 50,000): rounds of 920 episodes, about 10 in a run
            "sfl": dict(SFL_SMALL_BUDGET),
            "adr": {"failure_threshold": 0.5},
            # CURROT (currot's experiment): 100 uniform initial samples, metric epsilon 0.5,
            # 20 episodes per update, wait until the threshold is reached
            "currot": {"initial_distribution": cls._uniform_samples(task_space, 100).to_dict(),
                       "epsilon": 0.5, "update_interval": SPDL_EPISODES_PER_UPDATE,
                       "wait_until_threshold": True},
            # GoalGAN (currot's experiment, PPO): GG_NOISE_LEVEL 0.1, GG_FIT_RATE 200,
            # GG_P_OLD 0.2, pretrained on 1,000 uniform tasks (not SPDL's Gaussian)
            "goal-gan": {"noise_level": 0.1, "update_size": 200, "replay_ratio": 0.2,
                         "initial_distribution": cls._uniform_samples(task_space, 1000).to_dict(),
                         "pretrain_size": 1000},
        }
        return entries

    @staticmethod
    def _uniform_samples(task_space: spaces.Box, n: int):
        """``n`` tasks uniform in the space from a fixed generator (seed 0), a sample set."""
        from ..distributions import SampleSet

        rng = np.random.default_rng(0)
        return SampleSet(task_space, rng.uniform(task_space.low, task_space.high, (n, task_space.shape[0])))

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        max_episode_steps: int = 100,
        task_bounds: tuple[Any, Any] | None = None,
        render_size: int = 200,
    ) -> None:
        _check_render_mode(render_mode, self.metadata["render_modes"])
        self.max_episode_steps = check_int("max_episode_steps", max_episode_steps, 1)
        self.render_size = check_int("render_size", render_size, 16)
        self.task_space = gate_task_space(task_bounds)
        self.render_mode = render_mode
        self.observation_space = observation_space_for(self.task_space)
        self.action_space = spaces.Box(-ACTION_LIMIT, ACTION_LIMIT, shape=(2,), dtype=np.float32)
        self._state = list(START)
        self._t = 0
        self._done = True
        self.episode_success = False

    def _obs(self) -> np.ndarray:
        assert self.task is not None
        return np.array([*self._state, self.task[0], self.task[1]], dtype=np.float32)

    def _reset_task(self, task: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        self._state = list(START)
        self._t = 0
        self._done = False
        self.episode_success = False
        return self._obs(), {"distance": _distance(self._state), "success": False}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` (shape ``(2,)``, clipped to [-10, 10]) for 10 substeps."""
        if self.task is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode is over; call reset() before step()")
        a = np.asarray(action)
        if a.dtype.kind not in "iuf":
            raise TypeError(f"action must be 2 numbers; got {action!r}")
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,); got shape {a.shape}")
        a = np.clip(a.astype(np.float64), -ACTION_LIMIT, ACTION_LIMIT)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite; got {np.asarray(action).tolist()}")
        noise = self.np_random.normal(0.0, NOISE_STD, size=(SUBSTEPS, 2)).tolist()
        self._state, crashed = _substeps(self._state, float(a[0]), float(a[1]), noise,
                                         float(self.task[0]), float(self.task[1]))
        dist = _distance(self._state)
        reward = float(np.exp(-REWARD_SCALE * dist))
        success = dist < SUCCESS_DISTANCE
        self._t += 1
        truncated = (not crashed) and self._t >= self.max_episode_steps
        self._done = crashed or truncated
        if self._done:
            self.episode_success = bool(success)
        info = {"distance": dist, "success": bool(success), "crashed": bool(crashed)}
        return self._obs(), reward, bool(crashed), bool(truncated), info

    def render(self) -> np.ndarray | None:
        """An RGB image of the arena (see :func:`render_gate`); None without a render mode."""
        if self.render_mode is None:
            return None
        task = self.task if self.task is not None else (self.task_space.low + self.task_space.high) / 2
        return render_gate(np.asarray(self._state), np.asarray(task), self.render_size)


def _distance(state: list[float]) -> float:
    dx = state[0] - GOAL[0]
    dy = state[2] - GOAL[1]
    return math.sqrt(dx * dx + dy * dy)


def _substeps(state: list[float], ax: float, ay: float, noise: list[list[float]],
              gate_pos: float, gate_width: float) -> tuple[list[float], bool]:
    """One action's Euler substeps on plain floats; returns (new state, crashed)."""
    x, vx, y, vy = state
    ux, uy = ACTION_SCALE * ax, ACTION_SCALE * ay
    half = 0.5 * gate_width
    for k in range(SUBSTEPS):
        nx = min(max(x + DT * vx, -POS_LIMIT), POS_LIMIT)
        nvx = vx + DT * (ux + noise[k][0])
        ny = min(max(y + DT * vy, -POS_LIMIT), POS_LIMIT)
        nvy = vy + DT * (uy + noise[k][1])
        if (y >= 0.0 > ny) or (y <= 0.0 < ny):
            alpha = (0.0 - y) / (ny - y)
            x_crit = alpha * nx + (1.0 - alpha) * x
            if abs(x_crit - gate_pos) > half:
                return [x_crit, 0.0, 0.0, 0.0], True
        x, vx, y, vy = nx, nvx, ny, nvy
    return [x, vx, y, vy], False
