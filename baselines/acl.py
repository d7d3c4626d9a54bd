"""ACL with the Exp3.S bandit (Graves et al., ICML 2017, "Automated Curriculum Learning for
Neural Networks") over a binned Box task space.

The box is cut into ``n_bins`` equal bins per dimension; every bin is an arm. A task is drawn
by picking an arm and then a point uniformly inside that bin. After an episode the arm of the
task (the bin that holds it; a task on a bin edge belongs to the upper bin, the top edge to the
last bin) gets the bandit reward: the absolute learning progress ``|R - R_prev|`` of that arm,
where ``R_prev`` is the arm's previous return (0 on an arm's first episode).

**Exp3.S** (as psclklnk/currot ``deep_sprl/teachers/acl/exp3s.py`` implements it):

* the reward is normalised to ``[-1, 1]`` by the smallest and largest rewards seen so far,
  ``2 (r - r_min) / (r_max - r_min) - 1`` (0 while they coincide);
* the chosen arm's log-weight grows by ``eta * r_norm / pi_i``, with ``pi = softmax(w)`` the
  bandit's policy *before* the exploration mix;
* then the weights mix towards uniform (the "S" of Exp3.S, in log space):
  ``w <- log((1 - a_t) exp(w) + a_t sum(exp(w)) / K)`` with ``a_t = 1 / t``, ``t`` the number
  of updates so far plus one;
* arms are drawn with ``(1 - eps) softmax(w) + eps / K``.

Departures from the reference (documented in ``docs/teachers.md``): the reference bins with
``np.meshgrid`` (its arm ``k`` is bin ``(k % n, k // n)`` in 2-D), ours numbers arms in C order
over the dimensions (arm ``k`` of a 2-D space is bin ``(k // n, k % n)``): the same bandit with
arms renamed. Its unused ``norm_hist_len`` is not a parameter here.

Units: the returns one arm compares are in the run's return unit (the driver gives
undiscounted returns; currot feeds its ACL the discounted return). The bandit's reward is
normalised, so only the ordering of progress magnitudes within one run matters.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

__all__ = ["ACL", "AUTO_MAX_ARMS", "MAX_ARMS", "REFERENCE_BINS", "auto_bins"]

#: The most arms (``n_bins ** d``) an ACL teacher accepts: its state holds three floats per arm.
MAX_ARMS = 1_000_000


#: currot's bins per dimension (its 2-D point mass), kept by ``n_bins="auto"`` while they fit
REFERENCE_BINS = 50


#: the most arms ``n_bins="auto"`` takes above 3-D (an update costs O(arms): about 3 ms at 10^5)
AUTO_MAX_ARMS = 100_000


def auto_bins(d: int) -> int:
    """``n_bins="auto"`` in ``d`` dimensions: :data:`REFERENCE_BINS` while ``50 ** d`` arms fit
    in :data:`MAX_ARMS` (d <= 3), else the largest ``n`` with ``n ** d <= AUTO_MAX_ARMS``."""
    if REFERENCE_BINS ** d <= MAX_ARMS:
        return REFERENCE_BINS
    n = 1
    while (n + 1) ** d <= AUTO_MAX_ARMS:
        n += 1
    return n


def _logsumexp(w: np.ndarray) -> float:
    m = float(np.max(w))
    return float(np.log(np.sum(np.exp(w - m))) + m)


class ACL(Teacher):
    """ACL / Exp3.S over ``n_bins ** d`` equal bins of a bounded Box (defaults: currot's point-mass
    settings, ``point_mass_2d_experiment.py``: 50 bins per dimension, ``eta = 0.025``,
    ``eps = 0.2``).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling (the progress uses scaled returns).
    n_bins: bins per dimension, an int >= 1 with ``n_bins ** d`` at most :data:`MAX_ARMS`, or
        ``"auto"`` (the default): currot's 50 while ``50 ** d`` fits (d <= 3), else the most
        bins per dimension with at most :data:`AUTO_MAX_ARMS` arms (17 in 4-D, 6 in 6-D, 2 in
        12-D). The reference bins only
        2-D and 3-D spaces; above that the choice is ours (documented in ``docs/teachers.md``).
    eta: Exp3.S step size, > 0 (0.025).
    eps: exploration rate of the arm draw, in [0, 1] (0.2).
    """

    name = "acl"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        n_bins: int | str = "auto",
        eta: float = 0.025,
        eps: float = 0.2,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        d = self.task_space.shape[0]
        self.n_bins = auto_bins(d) if isinstance(n_bins, str) and n_bins == "auto" else check_int("n_bins", n_bins, 1)
        self.eta = check_float("eta", eta, 0.0, lo_open=True)
        self.eps = check_float("eps", eps, 0.0, 1.0)
        if self.n_bins ** d > MAX_ARMS:
            raise ValueError(f"n_bins={self.n_bins} gives n_bins ** d = {self.n_bins ** d} arms for "
                             f"d={d}; at most {MAX_ARMS} (use fewer bins per dimension)")
        self.n_arms = self.n_bins ** d
        self._low = self.task_space.low.astype(np.float64)
        self._width = (self.task_space.high - self.task_space.low).astype(np.float64) / self.n_bins
        self._reset()

    def _reset(self) -> None:
        self.log_weights = np.zeros(self.n_arms)
        self.last_returns = np.zeros(self.n_arms)
        self.seen = np.zeros(self.n_arms, dtype=bool)
        self.reward_min: float | None = None
        self.reward_max: float | None = None
        self.count = 1

    # ------------------------------------------------------------------ bins
    def arm_of(self, tasks: np.ndarray) -> np.ndarray:
        """The arm (C-order bin index) of each task of ``tasks`` (shape ``(n, d)``), int ``(n,)``."""
        cells = np.floor((np.asarray(tasks, dtype=np.float64) - self._low) / self._width)
        cells = np.clip(cells, 0, self.n_bins - 1).astype(np.int64)
        return np.ravel_multi_index(tuple(cells.T), (self.n_bins,) * self._low.shape[0])

    def bin_low(self, arms: np.ndarray) -> np.ndarray:
        """The lower corner of each arm's bin, shape ``(n, d)``."""
        cells = np.stack(np.unravel_index(np.asarray(arms, dtype=np.int64),
                                          (self.n_bins,) * self._low.shape[0]), axis=-1)
        return self._low + cells * self._width

    def probabilities(self) -> np.ndarray:
        """The arm-draw probabilities ``(1 - eps) softmax(w) + eps / K``, shape ``(K,)``."""
        policy = np.exp(self.log_weights - _logsumexp(self.log_weights))
        return (1.0 - self.eps) * policy + self.eps / self.n_arms

    # ------------------------------------------------------------------ hooks
    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        p = self.probabilities()
        arms = self.rng.choice(self.n_arms, size=n, p=p / p.sum())
        return self.bin_low(arms) + self.rng.random((n, self._low.shape[0])) * self._width

    def _normalise(self, r: float) -> float:
        self.reward_max = r if self.reward_max is None else max(self.reward_max, r)
        self.reward_min = r if self.reward_min is None else min(self.reward_min, r)
        if np.isclose(self.reward_min, self.reward_max):
            return 0.0
        return 2.0 * (r - self.reward_min) / (self.reward_max - self.reward_min) - 1.0

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        i = int(self.arm_of(task[None, :])[0])
        progress = abs(episodic_return - self.last_returns[i]) if self.seen[i] else 0.0
        self.last_returns[i] = episodic_return
        self.seen[i] = True
        r_norm = self._normalise(float(progress))
        w = self.log_weights
        pi_i = float(np.exp(w[i] - _logsumexp(w)))
        w[i] += self.eta * r_norm / pi_i
        self.count += 1
        alpha = 1.0 / self.count
        t1 = w + np.log1p(-alpha)
        t2 = _logsumexp(w) + np.log(alpha) - np.log(self.n_arms)
        self.log_weights = np.logaddexp(t1, t2)

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        return {
            "log_weights": self.log_weights.copy(),
            "last_returns": self.last_returns.copy(),
            "seen": self.seen.copy(),
            "reward_range": [] if self.reward_min is None else [self.reward_min, self.reward_max],
            "count": int(self.count),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - {"log_weights", "last_returns", "seen", "reward_range", "count"}
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        w = np.asarray(state["log_weights"], dtype=np.float64)
        last = np.asarray(state["last_returns"], dtype=np.float64)
        seen = np.asarray(state["seen"])
        rng_ = [float(v) for v in state["reward_range"]]
        count = state["count"]
        for name, arr in (("log_weights", w), ("last_returns", last), ("seen", seen)):
            if arr.shape != (self.n_arms,):
                raise ValueError(f"{name} must have shape ({self.n_arms},); got {arr.shape}")
        if seen.dtype != bool:
            raise ValueError(f"seen must be booleans; got dtype {seen.dtype}")
        if len(rng_) not in (0, 2) or (rng_ and rng_[0] > rng_[1]):
            raise ValueError(f"reward_range must be [] or [min, max]; got {rng_}")
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError(f"count must be an int >= 1; got {count!r}")
        self.log_weights, self.last_returns, self.seen = w.copy(), last.copy(), seen.copy()
        self.reward_min, self.reward_max = (rng_[0], rng_[1]) if rng_ else (None, None)
        self.count = int(count)

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "acl", "n_bins", "probabilities" (K,), "n_updates"}``."""
        return {"kind": self.name, "n_bins": self.n_bins, "probabilities": self.probabilities(),
                "n_updates": int(self.n_updates)}
