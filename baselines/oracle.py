"""Oracle: a hand-made curriculum, a sliding window moved when the student succeeds.

Paper, Sec. 4.2 and Appendix B (Algorithm 2): tasks are uniform in a window ``W_size = R/6``
wide (``R`` the range of each dimension); after every ``memory`` (50) returns, if their mean
exceeds ``threshold`` (230), the window moves by ``sigma_W = R/30`` in the expert's direction
(clipped so that it stays inside the task space).

Decisions where the paper is silent (following the original implementation):

* the mean is taken over consecutive, non-overlapping blocks of ``memory`` returns (the block
  is emptied after each test), so the window moves at most once per ``memory`` episodes; the
  paper's "average of the last 50 tasks" read as a sliding mean would move it up to 50 times
  faster;
* ``direction`` is per dimension ``+1`` (towards ``high``), ``-1`` (towards ``low``) or ``0``
  (fixed); the default is ``+1`` everywhere. ``start`` is the window's initial lower corner;
  by default ``low`` on ``+1``/``0`` dimensions and ``high - W_size`` on ``-1`` dimensions.
  For Stump Tracks (height, spacing) the paper's expert curriculum, from low stumps far
  apart towards high stumps close together, is ``direction=(+1, -1)``;
* ``success_threshold`` is a raw return, as every teacher's (issue 31: it was ``threshold``,
  compared after ``return_bounds`` scaling); the mean of a block's raw returns is compared
  with it (the same as comparing the scaled mean with the scaled threshold).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int, check_vector, renamed_argument
from teacher_student_env.teacher import Teacher

__all__ = ["OracleTeacher"]


class OracleTeacher(Teacher):
    """Sliding-window curriculum with expert start and direction.

    Parameters
    ----------
    task_space: bounded 1-D Box.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling (the threshold stays a raw return).
    success_threshold: mean raw return over a block of ``memory`` episodes above which the
        window moves (paper: 230, a walker return). ``threshold``: its deprecated name.
    memory: block length (paper: 50 episodes), >= 1.
    window_fraction: window width as a fraction of each dimension's range, in (0, 1]
        (paper: 1/6).
    step_fraction: step as a fraction of each dimension's range, in [0, 1] (paper: 1/30).
    direction: per-dimension step direction in {-1, 0, +1} (a scalar is repeated); default +1.
    start: initial lower corner of the window (``d`` numbers inside
        ``[low, high - window]``); default from ``direction`` (see module docstring).
    """

    name = "oracle"
    #: an expert curriculum is testbed knowledge: 230 is a walker return (Stump Tracks)
    required_knowledge = ("success_threshold",)
    deprecated_params: ClassVar[dict[str, str]] = {"threshold": "success_threshold"}

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        success_threshold: float = 230.0,
        memory: int = 50,
        window_fraction: float = 1.0 / 6.0,
        step_fraction: float = 1.0 / 30.0,
        direction: Any = None,
        start: Any = None,
        threshold: float | None = None,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        d = self.task_space.shape[0]
        if threshold is not None:  # the name before issue 31 (success_threshold has a default)
            success_threshold = renamed_argument("OracleTeacher", "threshold", threshold,
                                                 "success_threshold (a raw return)", None)
        self.success_threshold = check_float("success_threshold", success_threshold)
        # the block's mean is of scaled returns: compared with the scaled threshold (identity
        # without return_bounds), which is the raw comparison
        self._scaled_threshold = float(self.scale_return(self.success_threshold))
        self.memory = check_int("memory", memory, 1)
        self.window_fraction = check_float("window_fraction", window_fraction, 0.0, 1.0, lo_open=True)
        self.step_fraction = check_float("step_fraction", step_fraction, 0.0, 1.0)
        if direction is None:
            direction = (1.0,) * d
        dirs = check_vector("direction", direction, d)
        if any(v not in (-1.0, 0.0, 1.0) for v in dirs):
            raise ValueError(f"direction entries must be -1, 0 or +1; got {list(dirs)}")
        self.direction = dirs
        low, high = self.task_space.low, self.task_space.high
        self._range = high - low
        self._size = self._range * self.window_fraction
        self._step = self._range * self.step_fraction * np.asarray(dirs)
        self._max_low = high - self._size
        if start is None:
            self.start = None
            start_arr = np.where(np.asarray(dirs) < 0, self._max_low, low)
        else:
            self.start = check_vector("start", start, d)
            start_arr = np.asarray(self.start)
            tol = 1e-12 * np.maximum(self._range, 1.0)
            if np.any(start_arr < low - tol) or np.any(start_arr > self._max_low + tol):
                raise ValueError(
                    f"start must lie in [low, high - window] per dimension, i.e. "
                    f"{[[float(a), float(b)] for a, b in zip(low, self._max_low)]}; "
                    f"got {list(self.start)}"
                )
            start_arr = np.clip(start_arr, low, self._max_low)
        self._window_low = np.asarray(start_arr, dtype=np.float64).copy()
        self._block = np.empty(self.memory)
        self._block_len = 0
        self._n_moves = 0

    @property
    def threshold(self) -> float:
        """Deprecated: :attr:`success_threshold`."""
        warnings.warn("OracleTeacher.threshold is deprecated; read success_threshold",
                      DeprecationWarning, stacklevel=2)
        return self.success_threshold

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        return self._window_low + self.rng.random(self._window_low.shape[0]) * self._size

    def _sample_many(self, n: int) -> np.ndarray:
        return self._window_low + self.rng.random((n, self._window_low.shape[0])) * self._size

    def sampling_horizon(self) -> int | None:
        """Episodes left in the current block (the window can only move at its end)."""
        return self.memory - self._block_len

    # ------------------------------------------------------------------ learning
    def _end_block(self) -> None:
        mean = math.fsum(self._block[: self.memory]) / self.memory
        self._block_len = 0
        if mean > self._scaled_threshold:
            new = np.clip(self._window_low + self._step, self.task_space.low, self._max_low)
            if not np.array_equal(new, self._window_low):
                self._n_moves += 1
            self._window_low = new

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        self._block[self._block_len] = episodic_return
        self._block_len += 1
        if self._block_len == self.memory:
            self._end_block()

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        i, n = 0, returns.shape[0]
        while i < n:
            take = min(self.memory - self._block_len, n - i)
            self._block[self._block_len : self._block_len + take] = returns[i : i + take]
            self._block_len += take
            i += take
            if self._block_len == self.memory:
                self._end_block()

    # ------------------------------------------------------------------ introspection
    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """The current sampling window ``(low, high)``, each shape ``(d,)``."""
        return self._window_low.copy(), self._window_low + self._size

    def recent_returns(self) -> np.ndarray:
        """The (scaled) returns of the current, unfinished block, oldest first."""
        return self._block[: self._block_len].copy()

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "oracle", "window_low": (d,), "window_high": (d,), "n_moves": int,
        "block_returns": (b,), "threshold": float, "n_updates": int}``."""
        lo, hi = self.window()
        return {
            "kind": self.name,
            "window_low": lo,
            "window_high": hi,
            "n_moves": int(self._n_moves),
            "block_returns": self.recent_returns(),
            "threshold": self.success_threshold,
            "n_updates": int(self.n_updates),
        }

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        return {
            "window_low": self._window_low.copy(),
            "block": self._block[: self._block_len].copy(),
            "n_moves": int(self._n_moves),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        low = np.asarray(state["window_low"], dtype=np.float64)
        block = np.asarray(state["block"], dtype=np.float64).reshape(-1)
        n_moves = int(state["n_moves"])
        d = self.task_space.shape[0]
        if low.shape != (d,) or not np.all(np.isfinite(low)):
            raise ValueError(f"window_low must be {d} finite numbers; got shape {low.shape}")
        if np.any(low < self.task_space.low) or np.any(low > self._max_low):
            raise ValueError("window_low puts the window outside the task space")
        if block.shape[0] >= self.memory or not np.all(np.isfinite(block)):
            raise ValueError(f"block must hold fewer than memory={self.memory} finite returns")
        if n_moves < 0:
            raise ValueError("n_moves must be >= 0")
        extra = set(state) - {"window_low", "block", "n_moves"}
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        self._window_low = low.copy()
        self._block = np.empty(self.memory)
        self._block[: block.shape[0]] = block
        self._block_len = block.shape[0]
        self._n_moves = n_moves
