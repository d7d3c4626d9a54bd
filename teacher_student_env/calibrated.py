"""Calibrated simulated students: competence over the task space that grows with practice.

A model of how a deep-RL student learns under a curriculum, with few interpretable parameters,
meant to be fitted to recorded learning streams of real students
(:mod:`teacher_student_env.experiments.streams`) and then used where a real student is too slow:
training RL teachers, screening teachers.

The model
---------
Tasks are normalised to ``z in [0, 1]^d`` (the task space's bounds). The student's competence
``c(z) in [0, 1]`` is held at ``M`` anchor points ``a_m`` (a regular grid; random points above
4 dimensions) and read at a task as the kernel-weighted mean of the anchors,
``c(z) = sum_m k(z, a_m) c_m / sum_m k(z, a_m)``, ``k(z, a) = exp(-|z - a|^2 / (2 w^2))``
with ``w = transfer_width``.

* **Before training**, ``c_m = sigmoid(offset + easiness . a_m + curvature . (a_m - 1/2)^2)``:
  which tasks the untrained student already does.
* **Practice**: an episode on task ``z`` with competence ``c = c(z)`` raises every anchor by
  ``learning_rate * (floor + 4 c (1 - c)) * k(z, a_m) * (1 - c_m)``: learning is fastest where
  the student succeeds half the time (its zone of proximal development), at rate ``floor``
  where it never or always succeeds, and transfers to tasks within about ``w``.
* **Forgetting**: after each episode every anchor moves back towards its initial value by the
  fraction ``forgetting``.
* **Returns**: an episode's return is ``return_low + (return_high - return_low) c(z)`` plus
  Gaussian noise of std ``noise`` (in the return unit the model is fitted in), with
  ``return_model="linear"`` (default); with ``"pass_fail"`` the episode passes with
  probability ``c(z)`` and returns ``return_high`` (else ``return_low``), plus the same noise:
  the same expectation, the bimodal returns of a goal-reaching task. Evaluations use the same
  returns, without learning.
* **Values**: :meth:`CalibratedStudent.last_episode_values` reports the episode as one step
  whose value is the expected return before it (the model's own critic), so that teachers that
  score tasks by a critic's errors (PLR's positive value loss) can run on the model.

Units: ``learning_rate`` and ``floor`` are competence per episode (``learning_rate`` at full
readiness), ``forgetting`` a fraction per episode, ``transfer_width`` normalised task units,
``return_low``/``return_high``/``noise`` return units (``return_unit``), ``episode_length``
environment steps per episode (the budget's step count).

:class:`VectorCalibratedStudent` steps ``B`` independent students in numpy;
:class:`CalibratedStudent` is one of them behind the :class:`~teacher_student_env.Student`
protocol (with ``value``: the expected return, in ``return_unit``), and
:func:`make_calibrated_student` is its factory for ``tse train``/``tse bench --student``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from .checks import check_float, check_int, check_seed
from .spaces import as_task_space, check_task, check_tasks

__all__ = [
    "POINT_MASS_GATE_FIT",
    "CalibratedParams",
    "CalibratedStudent",
    "VectorCalibratedStudent",
    "make_calibrated_student",
]

#: the most anchors a student holds (a grid of up to this many points)
MAX_ANCHORS = 1024


#: How an episode's return follows from the competence at its task (see the module docstring).
RETURN_MODELS = ("linear", "pass_fail")


@dataclass(frozen=True)
class CalibratedParams:
    """The model's parameters (units in the module docstring); validated at construction."""

    learning_rate: float = 0.02
    floor: float = 0.05
    transfer_width: float = 0.1
    forgetting: float = 0.0
    return_low: float = 0.0
    return_high: float = 1.0
    noise: float = 0.0
    offset: float = -3.0
    easiness: tuple[float, ...] = ()
    curvature: tuple[float, ...] = ()
    episode_length: int = 1
    return_unit: str = "undiscounted"
    return_model: str = "linear"

    def __post_init__(self) -> None:
        bounds = {"learning_rate": (0.0, 1.0), "floor": (0.0, 1.0), "transfer_width": (1e-3, 10.0),
                  "forgetting": (0.0, 1.0), "return_low": (-math.inf, math.inf),
                  "return_high": (-math.inf, math.inf), "noise": (0.0, math.inf), "offset": (-50.0, 50.0)}
        for name, (lo, hi) in bounds.items():
            object.__setattr__(self, name, check_float(name, getattr(self, name), lo, hi))
        for name in ("easiness", "curvature"):
            raw = getattr(self, name)
            if isinstance(raw, (str, bytes)) or not isinstance(raw, (tuple, list, np.ndarray)):
                raise TypeError(f"{name} must be a sequence of numbers; got {raw!r}")
            vals = tuple(check_float(f"{name}[{i}]", v, -100.0, 100.0) for i, v in enumerate(raw))
            object.__setattr__(self, name, vals)
        object.__setattr__(self, "episode_length", check_int("episode_length", self.episode_length, 1))
        if not isinstance(self.return_unit, str) or not self.return_unit:
            raise ValueError(f"return_unit must be a unit string; got {self.return_unit!r}")
        if self.return_model not in RETURN_MODELS:
            raise ValueError(f"return_model must be one of {RETURN_MODELS}; got {self.return_model!r}")

    def for_dims(self, d: int) -> CalibratedParams:
        """These parameters with ``easiness``/``curvature`` of length ``d`` (empty -> zeros);
        ValueError when they have another length."""
        out = {}
        for name in ("easiness", "curvature"):
            vals = getattr(self, name)
            if not vals:
                vals = (0.0,) * d
            if len(vals) != d:
                raise ValueError(f"{name} has {len(vals)} values for a {d}-dimensional task space")
            out[name] = vals
        return dataclasses.replace(self, **out)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["easiness"], d["curvature"] = list(self.easiness), list(self.curvature)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CalibratedParams:
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"unknown calibrated-student parameters {unknown}")
        data = dict(data)
        for name in ("easiness", "curvature"):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data)



#: The model fitted to the point-mass gate's PPO streams (seeds 0-2 of the 9 teachers of
#: ``benchmarks/data/point_mass_gate_ppo_streams.npz``, ``python -m benchmarks.calibrated_students``,
#: 2026-12-23; values rounded to 3 significant digits as ``benchmarks/RESULTS.md`` gives them).
#: Tasks: (gate position, gate width) normalised to [0, 1]^2; returns: discounted (gamma
#: 0.95); 86 environment steps per episode on average.
POINT_MASS_GATE_FIT = CalibratedParams(
    learning_rate=0.00095, floor=0.43, transfer_width=0.115, forgetting=0.00056,
    return_low=0.52, return_high=15.3, noise=3.6, offset=-1.84, easiness=(0.02, 3.31),
    curvature=(-6.35, -1.52), episode_length=86, return_unit="discounted(gamma=0.95)")

def _anchors(d: int, max_anchors: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """``(anchors (M, d), grid axis (G,) or None)``: a regular grid of ``G`` points per
    dimension when ``G = floor(max_anchors ** (1/d)) >= 3``, else ``max_anchors`` random points."""
    per_dim = math.floor(max_anchors ** (1.0 / d) + 1e-9)
    if per_dim >= 3:
        axis = np.linspace(0.0, 1.0, per_dim)
        return np.stack(np.meshgrid(*([axis] * d), indexing="ij"), axis=-1).reshape(-1, d), axis
    return rng.random((max_anchors, d)), None


@dataclass
class _Model:
    """The arrays every student of a vector shares (anchors, initial competence)."""

    params: CalibratedParams
    anchors: np.ndarray  # (M, d)
    axis: np.ndarray | None  # (G,): the anchors are the grid axis^d (a separable kernel)
    initial: np.ndarray  # (M,)
    inv_two_w2: float = field(init=False)

    def __post_init__(self) -> None:
        self.inv_two_w2 = 1.0 / (2.0 * self.params.transfer_width ** 2)

    @classmethod
    def build(cls, params: CalibratedParams, d: int, max_anchors: int, seed: int | None) -> _Model:
        p = params.for_dims(d)
        anchors, axis = _anchors(d, max_anchors, np.random.default_rng(seed))
        logit = p.offset + anchors @ np.asarray(p.easiness) + ((anchors - 0.5) ** 2) @ np.asarray(p.curvature)
        return cls(p, anchors, axis, 1.0 / (1.0 + np.exp(-logit)))

    def kernel(self, z: np.ndarray) -> np.ndarray:
        """``(n, M)`` kernel weights of normalised tasks ``z`` (n, d), unnormalised."""
        if self.axis is None:
            d2 = ((z[:, None, :] - self.anchors) ** 2).sum(-1)
            return np.exp(-d2 * self.inv_two_w2)
        # on a grid the Gaussian kernel is a product over dimensions: d x n x G exponentials
        f = np.exp(-((z[:, :, None] - self.axis) ** 2) * self.inv_two_w2)  # (n, d, G)
        k = f[:, 0]
        for i in range(1, z.shape[1]):
            k = (k[:, :, None] * f[:, i, None, :]).reshape(z.shape[0], -1)
        return k

    def competence(self, comp: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Competence read through kernel weights ``k`` (B, M) from anchors ``comp`` (B, M)."""
        return (comp * k).sum(-1) / np.maximum(k.sum(-1), 1e-300)

    def learn(self, comp: np.ndarray, k: np.ndarray, c: np.ndarray, mask: np.ndarray | None = None) -> None:
        p = self.params
        gain = p.learning_rate * (p.floor + 4.0 * c * (1.0 - c))
        if mask is not None:
            gain = gain * mask
        comp += gain[:, None] * k * (1.0 - comp)
        if p.forgetting:
            comp -= p.forgetting * (comp - self.initial)

    def expected_return(self, c: np.ndarray) -> np.ndarray:
        p = self.params
        return p.return_low + (p.return_high - p.return_low) * c


class VectorCalibratedStudent:
    """``num_students`` independent calibrated students stepped together in numpy.

    Parameters
    ----------
    task_space:
        The bounded Box of tasks (shared).
    params:
        A :class:`CalibratedParams` (or its dict): one set for every row.
    num_students:
        ``B`` in [1, 2**16].
    seed:
        Non-negative int or None: the return noise's generator (and random anchors above 4-D).
    max_anchors:
        At most this many anchors (default 256; a grid of ``floor(max_anchors ** (1/d))``
        points per dimension when that is at least 3).
    """

    def __init__(self, task_space: Any, params: CalibratedParams | dict[str, Any] | None = None, *,
                 num_students: int = 1, seed: int | None = None, max_anchors: int = 256) -> None:
        self.task_space: spaces.Box = as_task_space(task_space)
        if params is None:
            params = CalibratedParams()
        elif isinstance(params, dict):
            params = CalibratedParams.from_dict(params)
        elif not isinstance(params, CalibratedParams):
            raise TypeError(f"params must be CalibratedParams or a dict; got {type(params).__name__}")
        self.num_students = check_int("num_students", num_students, 1, 1 << 16)
        self.seed = check_seed(seed)
        check_int("max_anchors", max_anchors, 1, MAX_ANCHORS)
        self.rng = np.random.default_rng(self.seed)
        self._low = self.task_space.low.astype(np.float64)
        self._span = (self.task_space.high - self.task_space.low).astype(np.float64)
        d = int(self.task_space.shape[0])
        self.model = _Model.build(params, d, max_anchors, self.seed)
        self.params = self.model.params
        self.return_unit = self.params.return_unit
        self.reset()

    def reset(self) -> None:
        """Every row back to the untrained student (the noise generator keeps its state)."""
        self.competence_grid = np.tile(self.model.initial, (self.num_students, 1))
        self.episodes = 0
        self.last_expected = np.zeros(self.num_students)
        self.last_passed: np.ndarray | None = None

    def _normalise(self, tasks: np.ndarray) -> np.ndarray:
        return np.clip((tasks - self._low) / self._span, 0.0, 1.0)

    def _check_batch(self, tasks: Any) -> np.ndarray:
        t = np.asarray(tasks, dtype=np.float64)
        if t.shape != (self.num_students, self.task_space.shape[0]):
            raise ValueError(f"tasks must have shape ({self.num_students}, {self.task_space.shape[0]}); "
                             f"got {t.shape}")
        check_tasks(t, self.task_space)
        return t

    def run_episodes_batch(self, tasks: Any, *, learn: Any = True) -> np.ndarray:
        """Row ``b`` plays ``tasks[b]`` (``(B, d)``) and learns (``learn``: a bool or a ``(B,)``
        mask); returns the ``(B,)`` episodic returns (float64)."""
        t = self._check_batch(tasks)
        k = self.model.kernel(self._normalise(t))
        c = self.model.competence(self.competence_grid, k)
        self.last_expected = self.model.expected_return(c)
        returns = self._draw_returns(c)
        mask = None if learn is True else np.asarray(learn, dtype=np.float64).reshape(self.num_students)
        if learn is not False:
            self.model.learn(self.competence_grid, k, c, mask)
        self.episodes += 1
        return returns

    def _draw_returns(self, c: np.ndarray) -> np.ndarray:
        """Returns at competences ``c`` (any shape): the expectation (linear) or a pass/fail
        draw, plus the Gaussian noise. Sets :attr:`last_passed` (pass/fail draws; else None)."""
        p = self.params
        if p.return_model == "pass_fail":
            self.last_passed = self.rng.random(c.shape) < c
            returns = np.where(self.last_passed, p.return_high, p.return_low).astype(np.float64)
        else:
            self.last_passed = None
            returns = self.model.expected_return(c)
        if p.noise:
            returns = returns + p.noise * self.rng.standard_normal(c.shape)
        return returns

    def expected_returns(self, tasks: Any) -> np.ndarray:
        """``(B, n)`` expected returns of every row on ``tasks`` (``(n, d)``), no noise, no learning."""
        t = check_tasks(np.asarray(tasks, dtype=np.float64).reshape(-1, self.task_space.shape[0]), self.task_space)
        k = self.model.kernel(self._normalise(t))  # (n, M)
        c = (self.competence_grid @ k.T) / np.maximum(k.sum(-1), 1e-300)
        return self.model.expected_return(c)

    def state_dict(self) -> dict[str, Any]:
        return {"params": self.params.to_dict(), "competence": self.competence_grid.copy(),
                "episodes": self.episodes, "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key in ("params", "competence", "episodes", "rng"):
            if key not in state:
                raise ValueError(f"calibrated student state lacks {key!r}")
        if CalibratedParams.from_dict(state["params"]).for_dims(self.task_space.shape[0]) != self.params:
            raise ValueError("calibrated student state: its params differ from this student's")
        comp = np.asarray(state["competence"], dtype=np.float64)
        if comp.shape != self.competence_grid.shape or not np.all((comp >= 0) & (comp <= 1)):
            raise ValueError(f"calibrated student state: competence must be {self.competence_grid.shape} "
                             "in [0, 1]")
        self.competence_grid = comp.copy()
        self.episodes = check_int("episodes", state["episodes"], 0)
        self.rng.bit_generator.state = state["rng"]


class CalibratedStudent:
    """One calibrated student behind the :class:`~teacher_student_env.Student` protocol.

    ``run_episode`` learns and returns a noisy return; ``evaluate`` returns noisy returns
    without learning; ``value`` the expected returns (in ``return_unit``, no noise): a
    critic that knows the model. ``last_episode_length`` is ``params.episode_length``.
    """

    def __init__(self, task_space: Any, params: CalibratedParams | dict[str, Any] | None = None, *,
                 seed: int | None = None, max_anchors: int = 256) -> None:
        self._vec = VectorCalibratedStudent(task_space, params, num_students=1, seed=seed,
                                            max_anchors=max_anchors)
        self.task_space = self._vec.task_space
        self.params = self._vec.params
        self.return_unit = self.params.return_unit
        self.value_unit = self.params.return_unit
        self.last_episode_length = self.params.episode_length
        self._last: tuple[np.ndarray, float, float] | None = None

    def run_episode(self, task: Any, *, learn: bool = True) -> float:
        """One episode on ``task``: a noisy return; the student learns from it unless
        ``learn=False`` (an evaluation-only episode, counted as ``episode_length`` steps)."""
        t = check_task(task, self.task_space)
        ret = float(self._vec.run_episodes_batch(t[None, :], learn=bool(learn))[0])
        self._last = (t.copy(), ret, float(self._vec.last_expected[0]))
        return ret

    def evaluate(self, tasks: Any) -> np.ndarray:
        """``(n,)`` returns at ``tasks`` as episodes would give them (noise, pass/fail), no learning."""
        if self.params.return_model == "linear":  # (the draws of the first version, kept)
            exp = self._vec.expected_returns(tasks)[0]
            if self.params.noise:
                exp = exp + self.params.noise * self._vec.rng.standard_normal(exp.shape[0])
            return exp
        return self._vec._draw_returns(self.competence(tasks))

    def value(self, tasks: Any) -> np.ndarray:
        return self._vec.expected_returns(tasks)[0]

    def evaluate_episodes(self, tasks: Any, *, gamma: float) -> dict[str, np.ndarray]:
        """The discounted evaluation protocol (:func:`teacher_student_env.evaluation.evaluate`
        with ``gamma``): the model's returns are already in its ``return_unit``, so ``gamma``
        must be that unit's (ValueError naming both otherwise); ``returns`` and
        ``discounted_returns`` are then the same noisy evaluation returns, and ``success`` is
        drawn with probability the competence at each task."""
        from .units import discounted, gamma_of

        if gamma_of(self.return_unit) is None or discounted(gamma) != self.return_unit:
            raise ValueError(f"evaluate_episodes(gamma={gamma}) asks for {discounted(gamma)} returns; this "
                             f"calibrated student's returns are {self.return_unit}")
        returns = self.evaluate(tasks)
        if self._vec.last_passed is not None and self.params.return_model == "pass_fail":
            success = self._vec.last_passed.copy()  # the same draw as the returns
        else:
            success = self._vec.rng.random(returns.shape[0]) < self.competence(tasks)
        return {"returns": returns, "discounted_returns": returns.copy(), "success": success}

    def last_episode_values(self) -> Any:
        """The last episode as one step: its return as the reward and the expected return
        before it as the value (:class:`~teacher_student_env.student.EpisodeValues`, in the
        discounted unit of ``return_unit``); ValueError before any episode or when the
        returns are not discounted (a value must have the discount it is compared in)."""
        from .student import EpisodeValues
        from .units import gamma_of

        gamma = gamma_of(self.return_unit)
        if gamma is None:
            raise ValueError(f"last_episode_values needs discounted returns; this model's are {self.return_unit}")
        if self._last is None:
            raise ValueError("last_episode_values: no episode played yet")
        task, ret, value = self._last
        return EpisodeValues(task=task, rewards=np.array([ret]), values=np.array([value]),
                             bootstrap=0.0, gamma=float(gamma))

    def competence(self, tasks: Any) -> np.ndarray:
        """``(n,)`` competence in [0, 1] at ``tasks`` (``(n, d)``)."""
        p = self.params
        span = p.return_high - p.return_low
        return (self.value(tasks) - p.return_low) / (span if span else 1.0)

    def state_dict(self) -> dict[str, Any]:
        return self._vec.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._vec.load_state_dict(state)


def make_calibrated_student(env_factory: Callable[[], Any] | None = None, *, seed: int | None = None,
                            task_space: Any = None, params: dict[str, Any] | None = None,
                            max_anchors: int = 256) -> CalibratedStudent:
    """The factory ``tse train``/``tse bench --student teacher_student_env.calibrated:make_calibrated_student``
    call: the task space from ``task_space`` or the env's (``env_factory().task_space``), the
    model from ``params`` (a :class:`CalibratedParams` dict)."""
    if task_space is None:
        if env_factory is None:
            raise ValueError("make_calibrated_student needs task_space or an env_factory")
        env = env_factory()
        task_space = getattr(env, "task_space", None) or getattr(env.unwrapped, "task_space", None)
        env.close()
    return CalibratedStudent(task_space, params, seed=seed, max_anchors=max_anchors)


def replay_streams(params: CalibratedParams, task_space: Any, tasks: Sequence[np.ndarray],
                   learn: Sequence[np.ndarray], probe_tasks: Sequence[np.ndarray],
                   eval_episodes: Sequence[np.ndarray], *, max_anchors: int = 256
                   ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Replay recorded task streams through the noise-free model, all streams at once.

    Stream ``s`` plays ``tasks[s]`` ((n_s, d), in order; ``learn[s]`` (n_s,) bool: whether the
    student learned from the episode); returns ``(train_pred, eval_pred)``: per stream the
    expected return of each episode before its update ((n_s,)), and the mean expected return
    on ``probe_tasks[s]`` ((k_s, d)) after ``eval_episodes[s][j]`` episodes ((m_s,)).
    """
    space = as_task_space(task_space)
    d = int(space.shape[0])
    S = len(tasks)
    model = _Model.build(params, d, max_anchors, 0)
    low, span = space.low.astype(np.float64), (space.high - space.low).astype(np.float64)
    lengths = np.array([len(t) for t in tasks])
    n = int(lengths.max())
    z = np.zeros((S, n, d))
    mask = np.zeros((S, n))
    for s in range(S):
        z[s, : lengths[s]] = np.clip((np.asarray(tasks[s], dtype=np.float64) - low) / span, 0, 1)
        mask[s, : lengths[s]] = np.asarray(learn[s], dtype=np.float64)
    probe_k = []
    for s in range(S):
        kp = model.kernel(np.clip((np.asarray(probe_tasks[s], dtype=np.float64) - low) / span, 0, 1))
        probe_k.append(kp / np.maximum(kp.sum(-1, keepdims=True), 1e-300))  # (k, M)
    # every eval point (episode count) per stream, visited in order
    evals_at: dict[int, list[tuple[int, int]]] = {}
    for s in range(S):
        for j, e in enumerate(np.asarray(eval_episodes[s], dtype=np.int64)):
            evals_at.setdefault(int(e), []).append((s, j))
    eval_pred = [np.zeros(len(e)) for e in eval_episodes]
    train_pred = np.zeros((S, n))
    comp = np.tile(model.initial, (S, 1))

    def record(e: int) -> None:
        for s, j in evals_at.get(e, ()):
            eval_pred[s][j] = float(model.expected_return(probe_k[s] @ comp[s]).mean())

    record(0)
    for i in range(n):
        k = model.kernel(z[:, i])
        c = model.competence(comp, k)
        train_pred[:, i] = model.expected_return(c)
        model.learn(comp, k, c, mask[:, i])
        record(i + 1)
    return [train_pred[s, : lengths[s]] for s in range(S)], eval_pred
