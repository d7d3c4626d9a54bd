"""Covar-GMM (Moulin-Frier et al. 2014, as adapted in the paper's Sec. 4.1 and Appendix B).

Every ``fit_rate`` (250) updates, mixtures of 2..10 full-covariance Gaussians are fitted on the
last ``window`` (250) triplets (task, relative time, return); the best by AIC is kept. The
relative time of the ``i``-th oldest of the ``w`` fitted triplets is ``i / w`` (with
``window == fit_rate``, as in the paper, this is the original's ``(t mod fit_rate) / fit_rate``).
A Gaussian's learning progress is its positive covariance between time and return
(``max(0, cov[time, return])``); negative progress is ignored. Tasks: uniform during the first
``fit_rate`` (the bootstrap) and then with probability ``random_task_ratio`` (0.2, as the
original implementation and the paper, which gives Covar-GMM ALP-GMM's hyperparameters);
otherwise from a Gaussian chosen proportionally to its progress (uniform choice if all are 0),
its task coordinates clipped to the bounds.

Decisions: tasks are normalised to [0, 1] per dimension for the mixture; returns enter as given
(after ``return_bounds``), so the covariance is in (time x return-unit) units.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ._gmm_teacher import GMMTeacher
from .gmm import MixtureFit

__all__ = ["CovarGMM"]


class CovarGMM(GMMTeacher):
    """Covar-GMM teacher.

    Parameters
    ----------
    task_space: bounded 1-D Box of ``d`` task parameters.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)``: returns mapped linearly to [0, 1] before fitting.
    fit_rate: updates between refits, and length of the uniform bootstrap (paper: 250), >= 1.
    window: number of most recent (task, time, return) triplets fitted (paper: 250).
    n_components: ``(min, max)`` Gaussians tried at each refit (paper: 2..10).
    random_task_ratio: probability of a uniform task after the bootstrap (0.2), in [0, 1].
    gmm_backend: ``"numpy"`` (vectorised EM, :mod:`baselines.gmm`) or ``"sklearn"``.
    """

    name = "covar-gmm"
    n_extra = 2

    def __init__(self, task_space: spaces.Box, **hyperparameters: Any) -> None:
        # the parameters are GMMTeacher's (see the class docstring): declared once, there
        super().__init__(task_space, **hyperparameters)
        # ring buffer of the last `window` (normalised task, return) pairs
        self._ring_tasks = np.empty((self.window, self._dim))
        self._ring_returns = np.empty(self.window)

    # ------------------------------------------------------------------ hooks
    def _scores(self, mixture: MixtureFit) -> np.ndarray:
        d = self._dim
        return np.maximum(mixture.covariances[:, d, d + 1], 0.0)

    def _ordered(self) -> tuple[np.ndarray, np.ndarray]:
        """The ring's contents, oldest first (copies)."""
        w = min(self.window, self._count)
        if w < self.window:
            return self._ring_tasks[:w].copy(), self._ring_returns[:w].copy()
        head = self._count % self.window
        order = np.r_[head : self.window, 0:head]
        return self._ring_tasks[order], self._ring_returns[order]

    @staticmethod
    def _triplets(tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
        w = tasks.shape[0]
        return np.concatenate(
            [tasks, (np.arange(w, dtype=np.float64) / w)[:, None], returns[:, None]], axis=1
        )

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        pos = self._count % self.window
        self._ring_tasks[pos] = self._normalise(task)
        self._ring_returns[pos] = episodic_return
        self._count += 1
        if self._count % self.fit_rate == 0:
            self._refit_between(self._count - 1, self._count, lambda end: self._triplets(*self._ordered()))

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        n = tasks.shape[0]
        old_t, old_r = self._ordered()
        all_t = np.concatenate([old_t, self._normalise(tasks)])
        all_r = np.concatenate([old_r, returns])
        c0 = self._count
        base = c0 - old_t.shape[0]  # update count of all_t[0]

        def data(end: int) -> np.ndarray:
            w = min(self.window, end)
            sl = slice(end - w - base, end - base)
            return self._triplets(all_t[sl], all_r[sl])

        self._count = c0 + n
        self._refit_between(c0, self._count, data)
        # refill the ring with the last `window` pairs at their positions
        w = min(self.window, self._count)
        idx = np.arange(self._count - w, self._count)
        self._ring_tasks[idx % self.window] = all_t[-w:]
        self._ring_returns[idx % self.window] = all_r[-w:]

    # ------------------------------------------------------------------ introspection
    def window_data(self) -> dict[str, np.ndarray]:
        """The triplets the next refit would use (oldest first): ``tasks`` ``(w, d)`` in task
        units, ``times`` ``(w,)`` (relative times ``i / w``) and ``returns`` ``(w,)``."""
        t, r = self._ordered()
        w = t.shape[0]
        return {
            "tasks": self._denormalise(t),
            "times": np.arange(w, dtype=np.float64) / max(w, 1),
            "returns": r,
        }

    def snapshot(self) -> dict[str, Any]:
        """Plain data for plots: as :meth:`ALPGMM.snapshot`, with ``means`` ``(k, d + 2)`` and
        ``covariances`` ``(k, d + 2, d + 2)`` whose last two coordinates are (time, return),
        ``covariance_score`` ``(k,)`` (each Gaussian's time-return covariance, whose positive
        part is its sampling score), and ``window_tasks``, ``window_times``, ``window_returns``.
        """
        out = self._base_snapshot()
        d = self._dim
        out["covariance_score"] = (
            None if self._mixture is None else self._mixture.covariances[:, d, d + 1].copy()
        )
        win = self.window_data()
        out["window_tasks"] = win["tasks"]
        out["window_times"] = win["times"]
        out["window_returns"] = win["returns"]
        return out

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        state = self._base_state()
        t, r = self._ordered()
        state["tasks"] = t
        state["returns"] = r
        return state

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - {"count", "mixture", "fit_info", "tasks", "returns"}
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        count = int(state["count"])
        w = min(self.window, max(count, 0))
        tasks = np.asarray(state["tasks"], dtype=np.float64)
        returns = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        if tasks.shape != (w, self._dim) or returns.shape != (w,):
            raise ValueError(
                f"window must hold min(window, count) = {w} tasks of dimension {self._dim} and "
                f"as many returns; got tasks {tasks.shape}, returns {returns.shape}"
            )
        if not (np.all(np.isfinite(tasks)) and np.all(np.isfinite(returns))):
            raise ValueError("window tasks and returns must be finite")
        self._set_base_state(state)
        idx = np.arange(count - w, count) % self.window
        self._ring_tasks = np.empty((self.window, self._dim))
        self._ring_returns = np.empty(self.window)
        self._ring_tasks[idx] = tasks
        self._ring_returns[idx] = returns
