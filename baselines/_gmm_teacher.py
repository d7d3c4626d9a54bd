"""Shared machinery of the GMM teachers (ALP-GMM and Covar-GMM).

Both fit, every ``fit_rate`` updates, Gaussian mixtures with ``n_components`` = (min, max)
components on a window of the most recent data, keep the best by AIC, and sample
``random_task_ratio`` of the tasks uniformly and the others from one Gaussian, chosen with
probability proportional to a per-Gaussian learning-progress score (uniformly if every score is
0), keeping only the task coordinates (the marginal of the task dimensions) and clipping to the
bounds. Before the first fit (the bootstrap: the first ``fit_rate`` tasks) every task is uniform.

Tasks enter the mixture normalised to [0, 1] per dimension (``(p - low) / (high - low)``; a
dimension with ``low == high`` maps to 0), so that dimensions with different ranges weigh the
same; samples are mapped back. :meth:`snapshot` reports the mixture in task units.

Each refit draws one integer from the teacher's generator and seeds the fit with it, so the
generator advances by the same amount whatever the backend, and a batch of updates that crosses
several refit points only fits the last (the earlier fits would be discarded; their seeds are
still drawn in order, so the result is exactly that of one-by-one updates).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_choice, check_float, check_int, check_int_range
from teacher_student_env.teacher import Teacher

from .gmm import MixtureFit, fit_best_mixture

__all__ = ["GMMTeacher"]

_SEED_HIGH = 2**63 - 1


class GMMTeacher(Teacher):
    """Base class of ALP-GMM and Covar-GMM (not registered itself).

    Subclasses give the extra mixture dimensions (``n_extra``), the per-Gaussian score
    (:meth:`_scores`) and the data of a fit.
    """

    name = "gmm"
    #: number of mixture dimensions after the task dimensions
    n_extra = 1

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        fit_rate: int = 250,
        window: int = 250,
        n_components: tuple[int, int] = (2, 10),
        random_task_ratio: float = 0.2,
        gmm_backend: str = "numpy",
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self.fit_rate = check_int("fit_rate", fit_rate, 1)
        self.n_components = check_int_range("n_components", n_components, 1)
        self.window = check_int("window", window, max(2, self.n_components[1]))
        self.random_task_ratio = check_float("random_task_ratio", random_task_ratio, 0.0, 1.0)
        self.gmm_backend = check_choice("gmm_backend", gmm_backend, ("numpy", "sklearn"))
        low, high = self.task_space.low, self.task_space.high
        self._dim = low.shape[0]
        self._low = low.astype(np.float64)
        self._span = (high - low).astype(np.float64)
        self._safe_span = np.where(self._span > 0, self._span, 1.0)
        self._count = 0
        self._mixture: MixtureFit | None = None
        self._fit_info: dict[str, Any] = self._empty_fit_info()
        self._set_sampler()

    # ------------------------------------------------------------------ subclass hooks
    def _scores(self, mixture: MixtureFit) -> np.ndarray:
        """Per-Gaussian learning-progress score, shape ``(k,)``, >= 0."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers
    def _normalise(self, tasks: np.ndarray) -> np.ndarray:
        return (tasks - self._low) / self._safe_span

    def _denormalise(self, x: np.ndarray) -> np.ndarray:
        return self._low + x * self._span

    @staticmethod
    def _empty_fit_info() -> dict[str, Any]:
        return {"fitted_at": -1, "n_fits": 0, "n_failed": 0, "ks": [], "aic": []}

    def _set_sampler(self) -> None:
        """Cache what sampling needs from the current mixture."""
        mix = self._mixture
        if mix is None:
            self._cum = self._tmeans = self._tchol = self._probs = None
            return
        d = self._dim
        scores = np.asarray(self._scores(mix), dtype=np.float64)
        scores = np.where(np.isfinite(scores) & (scores > 0), scores, 0.0)
        total = scores.sum()
        k = mix.n_components
        probs = scores / total if total > 0 else np.full(k, 1.0 / k)
        cum = np.cumsum(probs)
        cum[-1] = 1.0
        self._probs, self._cum = probs, cum
        self._tmeans = mix.means[:, :d].copy()
        self._tchol = np.linalg.cholesky(mix.covariances[:, :d, :d])

    def _draw_seed(self) -> int:
        return int(self.rng.integers(_SEED_HIGH))

    def _refit_between(self, c0: int, c1: int, data: Callable[[int], np.ndarray]) -> None:
        """Do the refits due at update counts in ``(c0, c1]``; ``data(end)`` gives the fit data
        for the refit after update ``end``."""
        first = (c0 // self.fit_rate + 1) * self.fit_rate
        points = list(range(first, c1 + 1, self.fit_rate))
        if not points:
            return
        seeds = [self._draw_seed() for _ in points]
        info = self._fit_info
        info["n_fits"] += len(points)
        for end, seed in zip(reversed(points), reversed(seeds)):
            if self._fit(data(end), seed, end):
                return
            info["n_failed"] += 1

    def _fit(self, X: np.ndarray, seed: int, end: int) -> bool:
        lo, hi = self.n_components
        ks = list(range(lo, min(hi, X.shape[0]) + 1))
        if not ks:
            return False
        with np.errstate(under="ignore"):
            best, fits = fit_best_mixture(
                X, ks, np.random.default_rng(seed), backend=self.gmm_backend
            )
        if best is None:
            return False
        self._mixture = best
        self._fit_info.update(
            fitted_at=int(end),
            ks=[int(k) for k in ks],
            aic=[float(f.aic) if np.isfinite(f.aic) else None for f in fits],
        )
        self._set_sampler()
        return True

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        rng = self.rng
        if self._cum is None or rng.random() < self.random_task_ratio:
            return self._low + rng.random(self._dim) * self._span
        c = min(int(np.searchsorted(self._cum, rng.random(), side="right")), self._cum.shape[0] - 1)
        x = self._tmeans[c] + self._tchol[c] @ rng.standard_normal(self._dim)
        # a Gaussian draw can leave the task space: clipped onto its bounds, as the original
        # (minimum/maximum: the same values as np.clip, faster on a (d,) array)
        return np.minimum(np.maximum(self._denormalise(x), self.task_space.low), self.task_space.high)

    def _sample_many(self, n: int) -> np.ndarray:
        rng = self.rng
        d = self._dim
        if self._cum is None:
            return self._low + rng.random((n, d)) * self._span
        uniform = rng.random(n) < self.random_task_ratio
        comps = np.minimum(np.searchsorted(self._cum, rng.random(n), side="right"), self._cum.shape[0] - 1)
        z = rng.standard_normal((n, d))
        x = self._tmeans[comps] + np.einsum("nij,nj->ni", self._tchol[comps], z)
        out = np.clip(self._denormalise(x), self.task_space.low, self.task_space.high)  # as _sample
        out[uniform] = self._low + rng.random((int(uniform.sum()), d)) * self._span
        return out

    def sampling_horizon(self) -> int | None:
        """Tasks left until the next refit (the distribution is fixed between refits)."""
        return self.fit_rate - self._count % self.fit_rate

    # ------------------------------------------------------------------ introspection
    @property
    def mixture(self) -> MixtureFit | None:
        """The current mixture in normalised coordinates (``None`` during the bootstrap)."""
        return self._mixture

    def _mixture_snapshot(self) -> dict[str, Any]:
        """The mixture in task units (task dimensions scaled back; extra dimensions as fitted)."""
        mix = self._mixture
        d = self._dim
        if mix is None:
            return {"means": None, "covariances": None, "weights": None, "probabilities": None}
        scale = np.r_[self._span, np.ones(mix.means.shape[1] - d)]
        shift = np.r_[self._low, np.zeros(mix.means.shape[1] - d)]
        return {
            "means": shift + mix.means * scale,
            "covariances": mix.covariances * scale[None, :, None] * scale[None, None, :],
            "weights": mix.weights.copy(),
            "probabilities": self._probs.copy(),
        }

    def _base_snapshot(self) -> dict[str, Any]:
        info = self._fit_info
        out = {
            "kind": self.name,
            "n_updates": int(self._count),
            "bootstrap": self._mixture is None,
            "fitted_at": int(info["fitted_at"]),
            "n_components": None if self._mixture is None else self._mixture.n_components,
            "candidate_ks": list(info["ks"]),
            "candidate_aic": list(info["aic"]),
            "random_task_ratio": self.random_task_ratio,
        }
        out.update(self._mixture_snapshot())
        return out

    # ------------------------------------------------------------------ state
    def _base_state(self) -> dict[str, Any]:
        info = self._fit_info
        return {
            "count": int(self._count),
            "mixture": None if self._mixture is None else self._mixture.to_dict(),
            "fit_info": {
                "fitted_at": int(info["fitted_at"]),
                "n_fits": int(info["n_fits"]),
                "n_failed": int(info["n_failed"]),
                "ks": [int(k) for k in info["ks"]],
                "aic": list(info["aic"]),
            },
        }

    def _set_base_state(self, state: dict[str, Any]) -> None:
        count = int(state["count"])
        if count < 0:
            raise ValueError(f"count must be >= 0; got {count}")
        mix_data = state["mixture"]
        mixture = None
        if mix_data is not None:
            mixture = MixtureFit.from_dict(mix_data)
            D = self._dim + self.n_extra
            lo, hi = self.n_components
            if mixture.means.shape[1] != D or not lo <= mixture.n_components <= hi:
                raise ValueError(
                    f"mixture must have {lo}..{hi} components in {D} dimensions; got "
                    f"{mixture.n_components} in {mixture.means.shape[1]}"
                )
            try:
                np.linalg.cholesky(mixture.covariances)
            except np.linalg.LinAlgError:
                raise ValueError("mixture covariances must be positive definite") from None
        fi = state["fit_info"]
        info = {
            "fitted_at": int(fi["fitted_at"]),
            "n_fits": int(fi["n_fits"]),
            "n_failed": int(fi["n_failed"]),
            "ks": [int(k) for k in fi["ks"]],
            "aic": [None if a is None else float(a) for a in fi["aic"]],
        }
        if len(info["ks"]) != len(info["aic"]):
            raise ValueError("fit_info ks and aic differ in length")
        if not (-1 <= info["fitted_at"] <= count and 0 <= info["n_failed"] <= info["n_fits"]):
            raise ValueError(
                f"fit_info is inconsistent: fitted_at {info['fitted_at']} must be in [-1, count="
                f"{count}] and 0 <= n_failed {info['n_failed']} <= n_fits {info['n_fits']}")
        self._count = count
        self._mixture = mixture
        self._fit_info = info
        self._set_sampler()
