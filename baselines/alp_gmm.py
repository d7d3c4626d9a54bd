"""ALP-GMM: Absolute Learning Progress Gaussian Mixture Model (paper, Sec. 4.1, Algorithm 1).

For every new pair (task ``p``, return ``r``), ALP is ``|r - r_old|`` with ``r_old`` the return
of the nearest earlier task (Euclidean, over ALL earlier tasks:
:class:`teacher_student_env.alp.NearestNeighbourALP`; the first task gets 0). Every ``fit_rate``
(250) updates, mixtures of 2..10 full-covariance Gaussians are fitted on the last ``window``
(250) (task, ALP) pairs and the best by AIC is kept. Tasks: uniform during the first
``fit_rate`` (the bootstrap) and then with probability ``random_task_ratio`` (0.2); otherwise
from a Gaussian chosen proportionally to its mean ALP (the ALP coordinate of its mean; uniform
choice if all are 0), its task coordinates clipped to the bounds.

Decisions: tasks are normalised to [0, 1] per dimension both for the mixture and for the
nearest-neighbour search (so that ranges of different sizes weigh the same; on a unit box this
changes nothing); ALP is in the units of the scaled returns (``return_bounds``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.alp import NearestNeighbourALP

from ._gmm_teacher import GMMTeacher
from .gmm import MixtureFit

__all__ = ["ALPGMM"]


class ALPGMM(GMMTeacher):
    """ALP-GMM teacher.

    Parameters
    ----------
    task_space: bounded 1-D Box of ``d`` task parameters.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)``: returns mapped linearly to [0, 1] before ALP
        (the original used ``(-150, 350)`` for the walkers).
    fit_rate: updates between refits, and length of the uniform bootstrap (paper: 250), >= 1.
    window: number of most recent (task, ALP) pairs fitted (paper: 250), >= max components.
    n_components: ``(min, max)`` Gaussians tried at each refit (paper: 2..10).
    random_task_ratio: probability of a uniform task after the bootstrap (paper: 0.2), in [0, 1].
    gmm_backend: ``"numpy"`` (vectorised EM, :mod:`baselines.gmm`) or ``"sklearn"``.
    """

    name = "alp-gmm"
    n_extra = 1

    def __init__(self, task_space: spaces.Box, **hyperparameters: Any) -> None:
        # the parameters are GMMTeacher's (see the class docstring): declared once, there
        super().__init__(task_space, **hyperparameters)
        self._db = NearestNeighbourALP(self._dim)
        self._alps = np.empty(1024)
        self._pending_t = np.empty((min(self.fit_rate, 1024), self._dim))
        self._pending_r = np.empty(self._pending_t.shape[0])
        self._n_pending = 0

    # ------------------------------------------------------------------ hooks
    def _scores(self, mixture: MixtureFit) -> np.ndarray:
        return np.maximum(mixture.means[:, -1], 0.0)

    def _store_alps(self, start: int, alps: np.ndarray) -> None:
        need = start + alps.shape[0]
        if need > self._alps.shape[0]:
            grown = np.empty(max(need, 2 * self._alps.shape[0]))
            grown[:start] = self._alps[:start]
            self._alps = grown
        self._alps[start:need] = alps

    def _flush(self) -> None:
        """Compute the ALP of the pending pairs (one batched nearest-neighbour pass)."""
        m = self._n_pending
        if m:
            start = len(self._db)
            self._store_alps(start, self._db.add_many(self._pending_t[:m], self._pending_r[:m]))
            self._n_pending = 0

    def _fit_data(self, end: int) -> np.ndarray:
        self._flush()
        w = min(self.window, end)
        return np.concatenate(
            [self._db.tasks[end - w : end], self._alps[end - w : end, None]], axis=1
        )

    # Sampling between refits does not depend on ALP, so single updates only queue their pair;
    # the queue goes through NearestNeighbourALP.add_many (exactly equal to one-by-one adds) at
    # the next refit or whenever ALP values are read.
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        m = self._n_pending
        if m == self._pending_r.shape[0]:
            self._flush()
            m = 0
        self._pending_t[m] = (task - self._low) / self._safe_span
        self._pending_r[m] = episodic_return
        self._n_pending = m + 1
        self._count += 1
        if self._count % self.fit_rate == 0:
            self._refit_between(self._count - 1, self._count, self._fit_data)

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        self._flush()
        start = len(self._db)
        self._store_alps(start, self._db.add_many(self._normalise(tasks), returns))
        c0 = self._count
        self._count = c0 + tasks.shape[0]
        self._refit_between(c0, self._count, self._fit_data)

    # ------------------------------------------------------------------ introspection
    def history(self) -> dict[str, np.ndarray]:
        """Every update so far, oldest first: ``tasks`` ``(n, d)`` (task units, recovered from
        the normalised store to rounding), ``returns`` ``(n,)`` (after ``return_bounds``) and
        ``alp`` ``(n,)``."""
        self._flush()
        return {
            "tasks": self._denormalise(np.array(self._db.tasks)),
            "returns": np.array(self._db.returns),
            "alp": self._alps[: self._count].copy(),
        }

    def window_data(self) -> dict[str, np.ndarray]:
        """The (task, ALP) pairs the next refit would use: the last ``window`` updates."""
        self._flush()
        w = min(self.window, self._count)
        n = self._count
        return {
            "tasks": self._denormalise(np.array(self._db.tasks[n - w : n])),
            "alp": self._alps[n - w : n].copy(),
        }

    def snapshot(self) -> dict[str, Any]:
        """Plain data for plots.

        ``kind``, ``n_updates``, ``bootstrap`` (no mixture yet), ``fitted_at`` (update count of
        the current mixture's fit), ``n_components``, ``candidate_ks``/``candidate_aic`` (AIC of
        every candidate at that fit), ``means`` ``(k, d + 1)`` and ``covariances``
        ``(k, d + 1, d + 1)`` in task units (last coordinate: ALP), ``weights`` ``(k,)``,
        ``alp`` ``(k,)`` (each Gaussian's mean ALP, its sampling score), ``probabilities``
        ``(k,)`` (chance of each Gaussian when not sampling uniformly), ``window_tasks``
        ``(w, d)`` and ``window_alp`` ``(w,)``. Mixture entries are ``None`` during the bootstrap.
        """
        out = self._base_snapshot()
        out["alp"] = None if self._mixture is None else self._mixture.means[:, -1].copy()
        win = self.window_data()
        out["window_tasks"] = win["tasks"]
        out["window_alp"] = win["alp"]
        return out

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        self._flush()
        state = self._base_state()
        state["alp_database"] = self._db.state_dict()
        state["alp"] = self._alps[: self._count].copy()
        return state

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - {"count", "mixture", "fit_info", "alp_database", "alp"}
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        alps = np.asarray(state["alp"], dtype=np.float64).reshape(-1)
        db = NearestNeighbourALP(self._dim)
        db.load_state_dict(state["alp_database"])
        count = int(state["count"])
        if not (len(db) == alps.shape[0] == count):
            raise ValueError(
                f"ALP database ({len(db)} pairs), ALP values ({alps.shape[0]}) and count "
                f"({count}) must agree"
            )
        if not np.all(np.isfinite(alps)) or np.any(alps < 0):
            raise ValueError("ALP values must be finite and >= 0")
        if len(db) and not (np.all(np.isfinite(db.tasks)) and np.all(np.isfinite(db.returns))):
            raise ValueError("ALP database must hold finite tasks and returns")
        self._set_base_state(state)
        self._db = db
        self._alps = np.empty(max(1024, 2 * count))
        self._alps[:count] = alps
        self._n_pending = 0
