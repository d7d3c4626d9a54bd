"""ADR: Automatic Domain Randomization (OpenAI et al., 2019, "Solving Rubik's Cube with a
Robot Hand", arXiv:1910.07113), as benchmarked in TeachMyAgent (Romac et al., ICML 2021).

Per-dimension bounds ``[lo_i, hi_i]`` start at one point (``lo = hi = start``). A task is
uniform inside the current bounds; with probability ``boundary_sampling_p`` one dimension
``i`` (uniform) is pinned to one of its two current bounds (each with probability 1/2). The
return of every task whose ``i``-th coordinate equals a current bound goes to that bound's
queue (at the start, when ``lo_i == hi_i``, every task goes to both queues of every
dimension). When a queue holds ``queue_len`` returns, its mean decides: at or above
``success_threshold`` the bound moves outwards by ``step_size`` (widening, clipped to the task
space), at or below ``failure_threshold`` inwards (narrowing, never past the other bound);
then the queue is emptied.

Facts from the reference, TeachMyAgent (flowersteam/TeachMyAgent):
``TeachMyAgent/teachers/algos/adr.py`` (the mechanism, the queue reset, the boundary choice:
when both bounds of the drawn dimension already sit on the task space's bounds no dimension
is pinned) and ``TeachMyAgent/run_utils/teacher_args_handler.py`` (the defaults it ran with:
``boundary_sampling_p=0.7``, ``step_size=0.1``, ``queue_len=10``, thresholds 0 and 180 on the
walkers' raw returns).

Knowledge (TeachMyAgent's levels): the thresholds are always needed (TeachMyAgent refuses
ADR without expert knowledge), so the lowest level ADR runs at is *low*: thresholds and a
random starting point (``start="random"``); *high* adds the starting point, here the mean of
``initial_distribution`` (of its heaviest component for a mixture) or an explicit ``start``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int, check_vector
from teacher_student_env.distributions import as_distribution
from teacher_student_env.teacher import Teacher

__all__ = ["ADR"]


class ADR(Teacher):
    """Automatic Domain Randomization (source: TeachMyAgent/teachers/algos/adr.py; defaults
    from TeachMyAgent/run_utils/teacher_args_handler.py).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator (also draws ``start="random"``).
    return_bounds: optional ``(lo, hi)`` return scaling; the thresholds are raw returns and
        are scaled the same way before they are compared.
    success_threshold: raw return; a bound widens when the mean of its queue is ``>=`` it
        (TeachMyAgent's ``max_reward_thr``, 180 on the walkers). Required.
    failure_threshold: raw return, ``< success_threshold``; a bound narrows when the mean of
        its queue is ``<=`` it (``min_reward_thr``, 0 on the walkers). Required.
    initial_distribution: a task distribution (or its dict); the starting point is its mean,
        for a Gaussian mixture the mean of its heaviest component (first on ties): the
        mixture's mean can lie between the components, on no easy task at all.
    start: the starting point (``d`` numbers inside the task space), or ``"random"`` (uniform
        in the task space, TeachMyAgent's low-knowledge setting). Give this or
        ``initial_distribution``, not both.
    boundary_sampling_p: probability in [0, 1] of pinning one dimension to a bound (0.7).
    step_size: how far a bound moves, in task units, > 0 (a scalar or one per dimension;
        0.1).
    queue_len: returns per bound before it is tested, >= 1 (10).
    """

    name = "adr"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        success_threshold: float | None = None,
        failure_threshold: float | None = None,
        initial_distribution: Any = None,
        start: Any = None,
        boundary_sampling_p: float = 0.7,
        step_size: Any = 0.1,
        queue_len: int = 10,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        d = self.task_space.shape[0]
        missing = [n for n, v in (("success_threshold", success_threshold),
                                  ("failure_threshold", failure_threshold)) if v is None]
        if missing:
            raise ValueError(
                f"ADR needs {' and '.join(missing)} (raw returns: widen at or above "
                "success_threshold, narrow at or below failure_threshold; TeachMyAgent used "
                "180 and 0 on the walkers)")
        self.success_threshold = check_float("success_threshold", success_threshold)
        self.failure_threshold = check_float("failure_threshold", failure_threshold)
        if not self.failure_threshold < self.success_threshold:
            raise ValueError(
                f"failure_threshold must be below success_threshold; got "
                f"{self.failure_threshold} >= {self.success_threshold}")
        self.boundary_sampling_p = check_float("boundary_sampling_p", boundary_sampling_p, 0.0, 1.0)
        steps = check_vector("step_size", step_size, d)
        if any(s <= 0 for s in steps):
            raise ValueError(f"step_size must be > 0 on every dimension; got {list(steps)}")
        self.step_size = step_size if np.ndim(step_size) == 0 else list(steps)
        self.queue_len = check_int("queue_len", queue_len, 1)
        low, high = self.task_space.low, self.task_space.high
        if initial_distribution is not None and start is not None:
            raise ValueError("give initial_distribution or start, not both")
        if initial_distribution is None and start is None:
            raise ValueError(
                "ADR needs a starting point: initial_distribution (its mean is the start) or "
                "start (a task, or 'random' for a uniform draw: TeachMyAgent's low knowledge)")
        if initial_distribution is not None:
            dist = as_distribution(initial_distribution, self.task_space, "initial_distribution")
            self.initial_distribution = dist.to_dict()
            self.start = None
            point = np.clip(_start_of(dist), low, high)
        elif isinstance(start, str):
            if start != "random":
                raise ValueError(f"start must be d numbers or 'random'; got {start!r}")
            self.initial_distribution = None
            self.start = "random"
            point = low + self.rng.random(d) * (high - low)
        else:
            self.initial_distribution = None
            self.start = list(check_vector("start", start, d))
            point = np.asarray(self.start)
            tol = 1e-12 * np.maximum(high - low, 1.0)
            if np.any(point < low - tol) or np.any(point > high + tol):
                raise ValueError(
                    f"start {self.start} is outside the task space "
                    f"[{low.tolist()}, {high.tolist()}]")
            point = np.clip(point, low, high)
        self._steps = np.asarray(steps, dtype=np.float64)
        self._tol = 1e-12 * np.maximum(high - low, 1.0)
        self._hi_thr = float(self.scale_return(self.success_threshold))
        self._lo_thr = float(self.scale_return(self.failure_threshold))
        self._low = point.astype(np.float64).copy()
        self._high = point.astype(np.float64).copy()
        self._start_point = point.copy()
        self._low_queues: list[list[float]] = [[] for _ in range(d)]
        self._high_queues: list[list[float]] = [[] for _ in range(d)]
        self._n_changes = 0

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        d = self._low.shape[0]
        task = self._low + self.rng.random(d) * (self._high - self._low)
        if self.rng.random() < self.boundary_sampling_p:
            i = int(self.rng.integers(d))
            if not (self._low[i] <= self.task_space.low[i] and self._high[i] >= self.task_space.high[i]):
                task[i] = self._low[i] if self.rng.random() < 0.5 else self._high[i]
        return task

    def _sample_many(self, n: int) -> np.ndarray:
        d = self._low.shape[0]
        tasks = self._low + self.rng.random((n, d)) * (self._high - self._low)
        pin = self.rng.random(n) < self.boundary_sampling_p
        dims = self.rng.integers(d, size=n)
        to_low = self.rng.random(n) < 0.5
        capped = (self._low <= self.task_space.low) & (self._high >= self.task_space.high)
        pin &= ~capped[dims]
        rows = np.flatnonzero(pin)
        cols = dims[rows]
        tasks[rows, cols] = np.where(to_low[rows], self._low[cols], self._high[cols])
        return tasks

    def sampling_horizon(self) -> int | None:
        """Returns still needed by the fullest queue: no bound can move before then."""
        fill = max(max(len(q) for q in self._low_queues), max(len(q) for q in self._high_queues))
        return self.queue_len - fill

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        at_low = np.flatnonzero(np.abs(task - self._low) <= self._tol)
        at_high = np.flatnonzero(np.abs(task - self._high) <= self._tol)
        if at_low.size == 0 and at_high.size == 0:
            return
        # both tests of a dimension use the bounds as they were before this task
        low_before, high_before = self._low.copy(), self._high.copy()
        for i in at_low.tolist():
            q = self._low_queues[i]
            q.append(episodic_return)
            if len(q) == self.queue_len:
                mean = math.fsum(q) / self.queue_len
                if mean >= self._hi_thr:
                    self._low[i] = max(self._low[i] - self._steps[i], self.task_space.low[i])
                elif mean <= self._lo_thr:
                    self._low[i] = min(self._low[i] + self._steps[i], high_before[i])
                self._low_queues[i] = []
        for i in at_high.tolist():
            q = self._high_queues[i]
            q.append(episodic_return)
            if len(q) == self.queue_len:
                mean = math.fsum(q) / self.queue_len
                if mean >= self._hi_thr:
                    self._high[i] = min(self._high[i] + self._steps[i], self.task_space.high[i])
                elif mean <= self._lo_thr:
                    self._high[i] = max(self._high[i] - self._steps[i], self._low[i])
                self._high_queues[i] = []
        if not (np.array_equal(low_before, self._low) and np.array_equal(high_before, self._high)):
            self._n_changes += 1

    # ------------------------------------------------------------------ introspection
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The current sampling bounds ``(low, high)``, each shape ``(d,)``."""
        return self._low.copy(), self._high.copy()

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "adr", "low": (d,), "high": (d,), "start": (d,), "n_changes": int,
        "queue_lengths_low": [d ints], "queue_lengths_high": [d ints], "n_updates": int}``."""
        return {
            "kind": self.name,
            "low": self._low.copy(),
            "high": self._high.copy(),
            "start": self._start_point.copy(),
            "n_changes": int(self._n_changes),
            "queue_lengths_low": [len(q) for q in self._low_queues],
            "queue_lengths_high": [len(q) for q in self._high_queues],
            "n_updates": int(self.n_updates),
        }

    # ------------------------------------------------------------------ state
    _STATE_KEYS = frozenset({"low", "high", "start_point", "low_queues", "high_queues", "n_changes"})

    def _get_state(self) -> dict[str, Any]:
        return {
            "low": self._low.copy(),
            "high": self._high.copy(),
            "start_point": self._start_point.copy(),
            "low_queues": [list(q) for q in self._low_queues],
            "high_queues": [list(q) for q in self._high_queues],
            "n_changes": int(self._n_changes),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._STATE_KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self.task_space.shape[0]
        low = np.asarray(state["low"], dtype=np.float64)
        high = np.asarray(state["high"], dtype=np.float64)
        start = np.asarray(state["start_point"], dtype=np.float64)
        for name, a in (("low", low), ("high", high), ("start_point", start)):
            if a.shape != (d,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be {d} finite numbers; got shape {a.shape}")
        if np.any(low > high) or np.any(low < self.task_space.low) or np.any(high > self.task_space.high):
            raise ValueError("low/high must satisfy task low <= low <= high <= task high")
        queues = []
        for key in ("low_queues", "high_queues"):
            qs = state[key]
            if not isinstance(qs, (list, tuple)) or len(qs) != d:
                raise ValueError(f"{key} must hold {d} lists")
            out = []
            for q in qs:
                arr = np.asarray(q, dtype=np.float64).reshape(-1)
                if arr.shape[0] >= self.queue_len or not np.all(np.isfinite(arr)):
                    raise ValueError(f"{key}: each queue holds fewer than queue_len={self.queue_len} finite returns")
                out.append([float(v) for v in arr])
            queues.append(out)
        n_changes = int(state["n_changes"])
        if n_changes < 0:
            raise ValueError("n_changes must be >= 0")
        self._low, self._high, self._start_point = low.copy(), high.copy(), start.copy()
        self._low_queues, self._high_queues = queues
        self._n_changes = n_changes


def _start_of(dist: Any) -> np.ndarray:
    """ADR's starting point: the mean of the heaviest component of a Gaussian mixture (first
    on ties), else the distribution's mean."""
    means = getattr(dist, "means", None)
    weights = getattr(dist, "weights", None)
    if means is not None and weights is not None and np.asarray(means).ndim == 2:
        return np.asarray(means[int(np.argmax(np.asarray(weights)))], dtype=np.float64)
    return np.asarray(dist.mean(), dtype=np.float64)
