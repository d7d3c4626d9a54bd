"""The bookkeeping of the Continuous Teacher-Student loop, written once for all three views.

One *teacher episode* is a sequence of student episodes under a budget. Each student episode
is one ``(task, episodic_return)`` pair; the loop keeps their history, counts the budget
(student episodes and/or student steps), computes the teacher's reward and builds the
teacher's observation. :class:`CTSLoop` serves one loop (``TeacherStudentEnv``,
``TeacherEnv``, ``CurriculumWrapper``); :class:`VectorCTSLoop` is its vectorised twin over
``B`` independent loops (the vectorised toy teacher env), tested to give the same numbers.

Teacher observation
-------------------
A float32 vector of size ``obs_size(d, H) = d + 2 + H * (d + 2)``:

==========================  ========  ===================================================
slice                       size      content
==========================  ========  ===================================================
``[0, d)``                  d         last task, normalised to [-1, 1]^d (0 before any)
``d``                       1         last episodic return, scaled (0 before any)
``d + 1``                   1         fraction of the budget used, in [0, 1] (0: no budget)
``d + 2 + i (d + 2) + ...`` H x (d+2) window of the last H pairs, oldest first, each
                                      ``(task normalised (d), return scaled, valid)``;
                                      ``valid`` is 1 for a real pair, rows before the first
                                      episodes are all zeros
==========================  ========  ===================================================

"Scaled" returns are ``(r - lo) / (hi - lo)`` with ``return_bounds=(lo, hi)``, or raw when
``return_bounds`` is None. The raw values are in :meth:`CTSLoop.info`.

Teacher rewards
---------------
``"alp"`` (default)
    ``|r - r_nn|``, ``r_nn`` the scaled return of the nearest earlier task of this teacher
    episode (Euclidean distance in the normalised task space; ties go to the earliest task);
    0 for the first episode (:class:`teacher_student_env.alp.NearestNeighbourALP`).
``"return"``
    the scaled episodic return.
``"competence"``
    every ``probe_every`` episodes the loop measures the student on a fixed probe set of
    tasks (through the ``evaluate`` callable the view supplies: ``evaluate(tasks (n, d)) ->
    returns (n,)``, no learning) and the reward is the change of the metric since the last
    measurement (the first one is taken at :meth:`CTSLoop.reset`); other episodes get 0.
    ``competence_metric="mean_return"`` (scaled mean return) or ``"percent_mastered"``
    (percent of probe returns ``> mastered_threshold``, raw returns).
a callable ``fn(task, episodic_return, loop) -> float``
    called after the pair is recorded (it is ``loop.tasks[-1]``, ``loop.returns[-1]``; raw
    task, raw return).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from .alp import NearestNeighbourALP, VectorNearestALP
from .checks import check_budget, check_history, check_real, check_reals, check_return_bounds
from .spaces import as_task_space, check_return, check_task, check_tasks, normalise_task

__all__ = [
    "BUILTIN_TEACHER_REWARDS",
    "CTSLoop",
    "LoopConfig",
    "VectorCTSLoop",
    "make_teacher_observation_space",
    "obs_size",
]

BUILTIN_TEACHER_REWARDS = ("alp", "return", "competence")
COMPETENCE_METRICS = ("mean_return", "percent_mastered")


def obs_size(d: int, history: int) -> int:
    """Size of the teacher observation for task dimension ``d`` and window ``history``."""
    return d + 2 + history * (d + 2)


def make_teacher_observation_space(d: int, history: int) -> spaces.Box:
    """The teacher's observation Box: float32, shape ``(obs_size(d, history),)``, unbounded."""
    return spaces.Box(-np.inf, np.inf, shape=(obs_size(d, history),), dtype=np.float32)


@dataclass(frozen=True)
class LoopConfig:
    """The settings of one CTS loop, shared by :class:`CTSLoop` and the three views
    (:class:`~teacher_student_env.TeacherEnv`, :class:`~teacher_student_env.TeacherStudentEnv`;
    they take it as ``loop=`` or its fields as keyword arguments). Validated at construction:
    TypeError for a wrong type, ValueError for a wrong value, the field named. Plain data but
    for a callable ``teacher_reward`` (:meth:`to_dict` / :meth:`from_dict`)."""

    teacher_reward: str | Callable[..., float] = "alp"
    """``"alp"``, ``"return"``, ``"competence"``, or a callable ``fn(task, return, loop)``."""
    history: int = 10
    """``H``, the number of past (task, return) pairs in the observation window (>= 0)."""
    max_episodes: int | None = None
    """Budget in student episodes (>= 1; ``None``: unlimited)."""
    max_steps: int | None = None
    """Budget in student steps (>= 1; ``None``: unlimited); the first budget reached ends it."""
    return_bounds: tuple[float, float] | None = None
    """``(lo, hi)`` scaling of raw returns in the observation and the built-in rewards."""
    probe_tasks: Any = 20
    """The competence probe set: an ``(n, d)`` array of tasks, or an int ``n`` (tasks drawn
    uniformly with the loop's seed once, at construction)."""
    probe_every: int = 10
    """``K``: measure competence every K episodes (>= 1)."""
    competence_metric: str = "mean_return"
    """``"mean_return"`` or ``"percent_mastered"``."""
    mastered_threshold: float | None = None
    """Raw return above which a probe task counts as mastered (for ``"percent_mastered"``)."""

    def __post_init__(self) -> None:
        tr = self.teacher_reward
        if isinstance(tr, str):
            if tr not in BUILTIN_TEACHER_REWARDS:
                raise ValueError(
                    f"teacher_reward must be one of {list(BUILTIN_TEACHER_REWARDS)} or a callable "
                    f"fn(task, episodic_return, loop); got {tr!r}"
                )
        elif not callable(tr):
            raise TypeError(f"teacher_reward must be a string or a callable; got {tr!r}")
        object.__setattr__(self, "history", check_history(self.history))
        object.__setattr__(self, "max_episodes", check_budget(self.max_episodes, "max_episodes"))
        object.__setattr__(self, "max_steps", check_budget(self.max_steps, "max_steps"))
        object.__setattr__(self, "return_bounds", check_return_bounds(self.return_bounds))
        if self.competence_metric not in COMPETENCE_METRICS:
            raise ValueError(
                f"competence_metric must be one of {list(COMPETENCE_METRICS)}; "
                f"got {self.competence_metric!r}"
            )
        pe = self.probe_every
        if not isinstance(pe, (int, np.integer)) or isinstance(pe, bool) or pe < 1:
            raise ValueError(f"probe_every must be an int >= 1; got {pe!r}")
        object.__setattr__(self, "probe_every", int(pe))
        if self.mastered_threshold is not None:
            object.__setattr__(self, "mastered_threshold",
                               check_real("mastered_threshold", self.mastered_threshold))

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """The field names (the keyword arguments the views accept for the loop)."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def build(cls, config: LoopConfig | None, options: dict[str, Any], where: str) -> LoopConfig:
        """``config`` (default: the defaults) with the keyword ``options`` over it; TypeError
        naming an unknown option and the allowed ones (``where``: the constructor's name)."""
        unknown = sorted(set(options) - set(cls.fields()))
        if unknown:
            raise TypeError(f"{where} got unknown keyword argument(s) {unknown}; the loop's are "
                            f"{list(cls.fields())}")
        if config is not None and not isinstance(config, LoopConfig):
            raise TypeError(f"loop must be a LoopConfig or None; got {type(config).__name__}")
        base = config if config is not None else cls()
        return dataclasses.replace(base, **options) if options else base

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain data (TypeError for a callable ``teacher_reward``)."""
        if callable(self.teacher_reward):
            raise TypeError("a LoopConfig with a callable teacher_reward is not plain data")
        out = dataclasses.asdict(self)
        if isinstance(out["probe_tasks"], np.ndarray):
            out["probe_tasks"] = out["probe_tasks"].tolist()
        if out["return_bounds"] is not None:
            out["return_bounds"] = list(out["return_bounds"])
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LoopConfig:
        """Inverse of :meth:`to_dict` (unknown keys: TypeError naming them)."""
        return cls.build(None, dict(data), "LoopConfig.from_dict")


class CTSLoop:
    """Bookkeeping of one teacher-student loop (see the module docstring).

    Parameters
    ----------
    task_space:
        The bounded task Box (shape ``(d,)``).
    config, **options:
        The loop's settings: a :class:`LoopConfig`, and/or its fields as keyword arguments
        (over the config's): ``teacher_reward``, ``history``, ``max_episodes``, ``max_steps``
        (the loop is exhausted when either budget is reached), ``return_bounds``,
        ``probe_tasks``, ``probe_every``, ``competence_metric``, ``mastered_threshold``.
    evaluate:
        ``evaluate(tasks) -> returns`` without learning; required for ``"competence"``.
    seed:
        Seed for drawing the probe tasks.
    """

    def __init__(
        self,
        task_space: spaces.Box,
        config: LoopConfig | None = None,
        *,
        evaluate: Callable[[np.ndarray], Any] | None = None,
        seed: int | None = None,
        **options: Any,
    ) -> None:
        self._config = cfg = LoopConfig.build(config, options, "CTSLoop")
        self.task_space = as_task_space(task_space)
        self.d = int(self.task_space.shape[0])
        teacher_reward = self.teacher_reward = cfg.teacher_reward
        self.history = cfg.history
        self.max_episodes = cfg.max_episodes
        self.max_steps = cfg.max_steps
        self.return_bounds = cfg.return_bounds
        competence_metric = self.competence_metric = cfg.competence_metric
        self.probe_every = cfg.probe_every
        self.mastered_threshold = cfg.mastered_threshold
        probe_tasks = cfg.probe_tasks
        self.evaluate = evaluate
        self.probe_tasks: np.ndarray | None = None
        if teacher_reward == "competence":
            if evaluate is None:
                raise ValueError(
                    'teacher_reward="competence" needs a way to evaluate the student on probe '
                    "tasks (a probe policy for TeacherStudentEnv, a Student for TeacherEnv)"
                )
            if competence_metric == "percent_mastered" and self.mastered_threshold is None:
                raise ValueError(
                    'competence_metric="percent_mastered" needs mastered_threshold '
                    "(the env's mastered_threshold, or pass one)"
                )
            if isinstance(probe_tasks, (int, np.integer)) and not isinstance(probe_tasks, bool):
                if probe_tasks < 1:
                    raise ValueError(f"probe_tasks must be >= 1 tasks; got {probe_tasks}")
                rng = np.random.default_rng(seed)
                self.probe_tasks = rng.uniform(
                    self.task_space.low, self.task_space.high, (int(probe_tasks), self.d)
                )
            else:
                self.probe_tasks = check_tasks(probe_tasks, self.task_space, "probe_tasks")
                if self.probe_tasks.shape[0] == 0:
                    raise ValueError("probe_tasks must hold at least one task")
        self._clear()

    @property
    def config(self) -> LoopConfig:
        """The loop's settings now (its budget may have been changed since construction, as
        the toy teacher envs do at each reset)."""
        return dataclasses.replace(self._config, max_episodes=self.max_episodes, max_steps=self.max_steps)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start a new teacher episode: empty history, zero budget used; measure competence
        (``"competence"`` only: the first probe measurement)."""
        self._clear()
        if self.teacher_reward == "competence":
            self.competence = self._measure()

    def _clear(self) -> None:
        self.tasks: list[np.ndarray] = []
        self.returns: list[float] = []
        self.rewards: list[float] = []
        self._norm_tasks: list[np.ndarray] = []
        self._scaled: list[float] = []
        self.n_episodes = 0
        self.n_steps = 0
        self._alp = NearestNeighbourALP(self.d) if self.teacher_reward == "alp" else None
        self.competence: float | None = None

    def scale(self, episodic_return: float) -> float:
        """A raw return mapped through ``return_bounds`` (identity when unset)."""
        if self.return_bounds is None:
            return float(episodic_return)
        lo, hi = self.return_bounds
        return (float(episodic_return) - lo) / (hi - lo)

    def _measure(self) -> float:
        assert self.evaluate is not None and self.probe_tasks is not None
        returns = check_reals("the probe evaluation's returns", self.evaluate(self.probe_tasks),
                              self.probe_tasks.shape[0])
        if returns.shape[0] != self.probe_tasks.shape[0]:
            raise ValueError(
                f"evaluate must return one return per probe task ({self.probe_tasks.shape[0]}); "
                f"got shape {returns.shape}"
            )
        if self.competence_metric == "percent_mastered":
            return float(100.0 * np.mean(returns > self.mastered_threshold))
        return float(np.mean([self.scale(r) for r in returns]))

    # ------------------------------------------------------------------ budget
    @property
    def budget_fraction(self) -> float:
        """Fraction of the budget used, in [0, 1] (0 when there is no budget)."""
        f = 0.0
        if self.max_episodes is not None:
            f = max(f, self.n_episodes / self.max_episodes)
        if self.max_steps is not None:
            f = max(f, self.n_steps / self.max_steps)
        return min(f, 1.0)

    @property
    def exhausted(self) -> bool:
        """Whether the budget (episodes or steps) is used up."""
        return (self.max_episodes is not None and self.n_episodes >= self.max_episodes) or (
            self.max_steps is not None and self.n_steps >= self.max_steps
        )

    def count_steps(self, n: int = 1) -> None:
        """Count ``n`` student steps against ``max_steps``."""
        self.n_steps += int(n)

    # ------------------------------------------------------------------ recording
    def record(self, task: Any, episodic_return: Any, n_steps: int = 0) -> float:
        """Record one finished student episode; return the teacher's reward for it.

        ``task`` is raw (inside the task space), ``episodic_return`` raw. ``n_steps`` student
        steps are added to the step count (pass 0 when they were counted with
        :meth:`count_steps`). Raises ValueError for a bad task or a non-finite return.
        """
        task_a = check_task(task, self.task_space, "task")
        r = check_return(episodic_return, "episodic_return")
        norm = normalise_task(task_a, self.task_space)
        scaled = self.scale(r)
        self.tasks.append(task_a)
        self.returns.append(r)
        self._norm_tasks.append(norm)
        self._scaled.append(scaled)
        self.n_episodes += 1
        self.n_steps += int(n_steps)
        if self.teacher_reward == "alp":
            assert self._alp is not None
            reward = self._alp.add(norm, scaled)
        elif self.teacher_reward == "return":
            reward = scaled
        elif self.teacher_reward == "competence":
            reward = 0.0
            if self.n_episodes % self.probe_every == 0:
                new = self._measure()
                reward = new - float(self.competence)  # type: ignore[arg-type]
                self.competence = new
        else:
            reward = check_return(
                self.teacher_reward(task_a.copy(), r, self), "teacher_reward(...)"
            )
        reward = float(reward)
        self.rewards.append(reward)
        return reward

    # ------------------------------------------------------------------ observation
    @property
    def obs_size(self) -> int:
        return obs_size(self.d, self.history)

    def observation(self) -> np.ndarray:
        """The teacher observation (float32, shape ``(obs_size,)``; layout in module docs)."""
        d, h = self.d, self.history
        out = np.zeros(self.obs_size, dtype=np.float64)
        if self.n_episodes:
            out[:d] = self._norm_tasks[-1]
            out[d] = self._scaled[-1]
        out[d + 1] = self.budget_fraction
        k = min(h, self.n_episodes)
        if k:
            rows = out[d + 2 :].reshape(h, d + 2)
            rows[h - k :, :d] = np.asarray(self._norm_tasks[-k:])
            rows[h - k :, d] = self._scaled[-k:]
            rows[h - k :, d + 1] = 1.0
        return out.astype(np.float32)

    def info(self) -> dict[str, Any]:
        """Raw values behind the observation: last task and return, counts, budget, reward."""
        return {
            "last_task": self.tasks[-1].copy() if self.tasks else None,
            "last_return": self.returns[-1] if self.returns else None,
            "n_episodes": self.n_episodes,
            "n_steps": self.n_steps,
            "budget_fraction": self.budget_fraction,
            "teacher_reward": self.rewards[-1] if self.rewards else None,
            **({"competence": self.competence} if self.competence is not None else {}),
        }


class VectorCTSLoop:
    """``B`` independent :class:`CTSLoop` bookkeepings in numpy (rewards ``"alp"``/``"return"``).

    Each loop ``i`` has its own episode budget ``max_episodes[i]`` (settable at each of its
    resets) and its own history; ALP's nearest neighbour is
    :class:`~teacher_student_env.alp.VectorNearestALP` (per-loop uniform grids for
    ``d <= 3``, exhaustive otherwise), with the distance formula and tie rule of
    :class:`~teacher_student_env.alp.NearestNeighbourALP`, so that loop ``i`` gives the same
    observations and rewards as a :class:`CTSLoop` fed the same pairs. The observation is
    kept up to date incrementally (a rolling window), so building it costs a copy.

    Parameters
    ----------
    num_loops:
        ``B`` (>= 1).
    task_space:
        The shared task Box (shape ``(d,)``).
    capacity:
        Largest episode budget any loop will get (ALP stores the whole history,
        ``B * capacity * (d + 1)`` floats; other rewards only the window).
    teacher_reward, history, return_bounds:
        As in :class:`CTSLoop` (``"competence"`` and callables are not vectorised here).
    alp_method:
        ``"auto"``, ``"grid"`` or ``"brute"``: the nearest-neighbour method of ALP (speed
        only; identical values).
    """

    def __init__(
        self,
        num_loops: int,
        task_space: spaces.Box,
        *,
        capacity: int,
        teacher_reward: str = "alp",
        history: int = 10,
        return_bounds: tuple[float, float] | None = None,
        alp_method: str = "auto",
    ) -> None:
        if not isinstance(num_loops, (int, np.integer)) or num_loops < 1:
            raise ValueError(f"num_loops must be an int >= 1; got {num_loops!r}")
        if teacher_reward not in ("alp", "return"):
            raise ValueError(
                f'teacher_reward must be "alp" or "return" in the vectorised loop; '
                f"got {teacher_reward!r}"
            )
        self.B = int(num_loops)
        self.task_space = as_task_space(task_space)
        self.d = int(self.task_space.shape[0])
        cap = check_budget(capacity, "capacity")
        assert cap is not None
        self.capacity = cap
        self.teacher_reward = teacher_reward
        self.history = check_history(history)
        self.return_bounds = check_return_bounds(return_bounds)
        self._rows = np.arange(self.B)
        self.alp_method = alp_method
        if teacher_reward == "alp":
            self._nn = VectorNearestALP(self.B, self.d, self.capacity, method=alp_method)
            self._hist_ret = np.zeros((self.B, self.capacity))
        self.n = np.zeros(self.B, dtype=np.int64)
        self.max_episodes = np.full(self.B, self.capacity, dtype=np.int64)
        self._obs = np.zeros((self.B, self.obs_size), dtype=np.float32)

    @property
    def obs_size(self) -> int:
        return obs_size(self.d, self.history)

    def reset(self, mask: np.ndarray | None = None, max_episodes: Any = None) -> None:
        """Empty the loops where ``mask`` is True (all when None) and set their budgets.

        ``max_episodes``: an int or an array over the reset loops (each in [1, capacity]);
        None keeps their current budgets.
        """
        idx = self._rows if mask is None else np.flatnonzero(mask)
        if max_episodes is not None:
            m = np.broadcast_to(np.asarray(max_episodes, dtype=np.int64), idx.shape)
            if np.any(m < 1) or np.any(m > self.capacity):
                raise ValueError(
                    f"max_episodes must be in [1, capacity={self.capacity}]; got {m.tolist()}"
                )
            self.max_episodes[idx] = m
        if self.teacher_reward == "alp":
            self._nn.reset(idx)
        self.n[idx] = 0
        self._obs[idx] = 0.0

    def record(self, tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
        """Record one episode per loop (raw tasks ``(B, d)``, raw returns ``(B,)``).

        Returns the teacher rewards ``(B,)``. The caller guarantees no loop is exhausted.
        """
        norm = normalise_task(tasks, self.task_space)
        if self.return_bounds is None:
            scaled = np.asarray(returns, dtype=np.float64)
        else:
            lo, hi = self.return_bounds
            scaled = (np.asarray(returns, dtype=np.float64) - lo) / (hi - lo)
        n = self.n
        if self.teacher_reward == "alp":
            j = self._nn.add(norm)
            nn_ret = self._hist_ret[self._rows, np.maximum(j, 0)]
            reward = np.where(j >= 0, np.abs(scaled - nn_ret), 0.0)
            self._hist_ret[self._rows, n] = scaled
        else:
            reward = scaled.copy()
        self.n = n + 1
        d, h = self.d, self.history
        obs = self._obs
        obs[:, :d] = norm
        obs[:, d] = scaled
        obs[:, d + 1] = np.minimum(self.n / self.max_episodes, 1.0)
        if h:
            w = d + 2
            if h > 1:
                obs[:, d + 2 : -w] = obs[:, d + 2 + w :]
            obs[:, -w:-2] = norm
            obs[:, -2] = scaled
            obs[:, -1] = 1.0
        return reward

    @property
    def budget_fraction(self) -> np.ndarray:
        """``(B,)`` fraction of each loop's episode budget used."""
        return np.minimum(self.n / self.max_episodes, 1.0)

    @property
    def exhausted(self) -> np.ndarray:
        """``(B,)`` bool: loops whose budget is used up."""
        return self.n >= self.max_episodes

    def observation(self) -> np.ndarray:
        """``(B, obs_size)`` float32 teacher observations (layout of :class:`CTSLoop`), a copy."""
        return self._obs.copy()

    def state_dict(self) -> dict[str, Any]:
        """Plain data (arrays copied): the budgets, episode counts and observation window.

        For ``teacher_reward="return"`` only; ALP's per-loop history is not serialised here
        (ValueError), so that a resumed run never continues from a silently emptied history.
        """
        if self.teacher_reward != "return":
            raise ValueError('VectorCTSLoop.state_dict() supports teacher_reward="return" only; '
                             f"this loop has {self.teacher_reward!r}")
        return {"loop": "VectorCTSLoop", "B": self.B, "d": self.d, "history": self.history,
                "capacity": self.capacity, "n": self.n.copy(),
                "max_episodes": self.max_episodes.copy(), "obs": self._obs.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of a loop of the same shape; ValueError otherwise
        (this loop is then unchanged)."""
        if not isinstance(state, dict) or state.get("loop") != "VectorCTSLoop":
            raise ValueError("state must be a dict from VectorCTSLoop.state_dict()")
        self.state_dict()  # the reward check
        mine = {"B": self.B, "d": self.d, "history": self.history, "capacity": self.capacity}
        theirs = {k: state.get(k) for k in mine}
        if theirs != mine:
            raise ValueError(f"VectorCTSLoop state: configuration {theirs} differs from this loop's {mine}")
        n = np.asarray(state["n"], dtype=np.int64)
        m = np.asarray(state["max_episodes"], dtype=np.int64)
        obs = np.asarray(state["obs"], dtype=np.float32)
        if n.shape != (self.B,) or m.shape != (self.B,) or obs.shape != self._obs.shape:
            raise ValueError("VectorCTSLoop state: n, max_episodes or obs has the wrong shape")
        if np.any(m < 1) or np.any(m > self.capacity) or np.any(n < 0) or np.any(n > m):
            raise ValueError(f"VectorCTSLoop state: counts must satisfy 0 <= n <= max_episodes <= {self.capacity}")
        self.n, self.max_episodes, self._obs = n.copy(), m.copy(), obs.copy()
