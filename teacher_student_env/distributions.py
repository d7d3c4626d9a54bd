"""Task distributions bounded to a task space: Gaussian mixtures and finite sample sets.

They carry the knowledge a teacher may be given (``initial_distribution``,
``target_distribution``; TeachMyAgent's "expert knowledge") and build test sets
(:meth:`teacher_student_env.evaluation.TestSet.from_distribution`).

* :class:`GaussianMixture`: weights ``(k,)``, means ``(k, d)`` (inside the task space),
  covariances ``(k, d, d)`` (symmetric positive definite), *restricted* to the task space:
  :meth:`~GaussianMixture.sample` draws from the mixture and rejects draws outside the
  bounds, for up to ``max_rounds`` (default 100) rounds of redraws; a draw still outside
  after that is **clipped** onto the bounds (so a mixture with almost no mass inside still
  returns tasks, concentrated on the boundary; :attr:`~GaussianMixture.inside_mass` tells how
  much mass is inside). :meth:`~GaussianMixture.log_density` is the restricted density:
  ``log(sum_k w_k N(x; m_k, C_k)) - log Z`` inside the bounds, ``-inf`` outside, with ``Z``
  the mixture's mass inside the bounds (exact for diagonal covariances, as a product of
  normal CDF differences; otherwise a Monte-Carlo estimate from 2**16 draws of a fixed-seed
  generator, so it is deterministic).
* :class:`SampleSet`: a finite set of tasks ``(n, d)`` inside the bounds, drawn uniformly or
  with ``weights``. It has no density (``log_density`` raises); :meth:`~SampleSet.mean` and
  :meth:`~SampleSet.covariance` give its moments.

Sampling takes an explicit ``np.random.Generator`` (no global state). Both round-trip through
plain JSON-able dicts with a ``"kind"`` field (:meth:`to_dict`, :func:`distribution_from_dict`);
:func:`as_distribution` accepts an object or its dict, the form experiment files and
env-declared defaults use::

    {"kind": "gaussian_mixture", "means": [[0.05, 0.05]], "stds": [[0.05, 0.05]]}
    {"kind": "gaussian_mixture", "weights": [0.5, 0.5], "means": [...], "covariances": [...]}
    {"kind": "sample_set", "tasks": [[0.1, 0.2], [0.3, 0.4]]}

(``stds``: per-dimension standard deviations, i.e. diagonal covariances; ``task_space`` may
be omitted when the receiver supplies it.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from scipy.special import logsumexp, ndtr

from .checks import check_int, check_real_array
from .spaces import as_task_space, check_tasks, task_space_from_dict, task_space_to_dict

__all__ = [
    "GaussianMixture",
    "SampleSet",
    "TaskDistribution",
    "as_distribution",
    "distribution_from_dict",
]

_MC_DRAWS = 1 << 16
_MC_SEED = 12345


def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    return rng


def _check_n(n: Any) -> int:
    return check_int("n", n, 0)


def _same_space(a: spaces.Box, b: spaces.Box) -> bool:
    return a.shape == b.shape and np.array_equal(a.low, b.low) and np.array_equal(a.high, b.high)


class TaskDistribution:
    """Base class: a distribution over tasks of a bounded task space (shape ``(d,)``)."""

    kind: str = "distribution"

    def __init__(self, task_space: spaces.Box) -> None:
        self.task_space = as_task_space(task_space)

    @property
    def dim(self) -> int:
        """Task dimension ``d``."""
        return int(self.task_space.shape[0])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` tasks, float64 ``(n, d)``, inside the task space, drawn from ``rng``."""
        raise NotImplementedError

    def mean(self) -> np.ndarray:
        """Mean task ``(d,)`` (of the unrestricted mixture / of the weighted set)."""
        raise NotImplementedError

    def covariance(self) -> np.ndarray:
        """Covariance ``(d, d)`` (of the unrestricted mixture / of the weighted set)."""
        raise NotImplementedError

    def log_density(self, tasks: Any) -> np.ndarray:
        """Log-density of tasks ``(n, d)`` restricted to the task space, shape ``(n,)``."""
        raise ValueError(f"a {type(self).__name__} has no density")

    def to_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def with_task_space(self, task_space: spaces.Box) -> TaskDistribution:
        """The same distribution on ``task_space`` (revalidated against its bounds)."""
        d = self.to_dict()
        d.pop("task_space", None)
        return distribution_from_dict(d, task_space)


class GaussianMixture(TaskDistribution):
    """A mixture of Gaussians restricted to the task space (see the module docstring).

    Parameters
    ----------
    task_space:
        Bounded 1-D Box, shape ``(d,)``.
    means:
        ``(k, d)`` (or ``(d,)`` for one component), each inside the task space.
    covariances:
        ``(k, d, d)``, or ``(d, d)`` for one component, symmetric positive definite. Give
        either this or ``stds``.
    stds:
        Per-dimension standard deviations ``(k, d)`` (or ``(d,)``, or a scalar), > 0:
        diagonal covariances.
    weights:
        ``(k,)`` non-negative, summing to a positive number (normalised); default uniform.
    """

    kind = "gaussian_mixture"

    def __init__(
        self,
        task_space: spaces.Box,
        means: Any,
        covariances: Any = None,
        *,
        stds: Any = None,
        weights: Any = None,
    ) -> None:
        super().__init__(task_space)
        d = self.dim
        m = check_real_array("means", means)  # strings and bools refused, never parsed
        if m.ndim == 1:
            m = m[None]
        if m.ndim != 2 or m.shape[1] != d or m.shape[0] < 1:
            raise ValueError(f"means must have shape (k, {d}) (or ({d},)); got {np.shape(means)}")
        if not np.all(np.isfinite(m)):
            raise ValueError("means must be finite")
        tol = 1e-12 * np.maximum(self.task_space.high - self.task_space.low, 1.0)
        out = np.any((m < self.task_space.low - tol) | (m > self.task_space.high + tol), axis=1)
        if np.any(out):
            i = int(np.argmax(out))
            raise ValueError(
                f"means[{i}] = {m[i].tolist()} is outside the task space "
                f"[{self.task_space.low.tolist()}, {self.task_space.high.tolist()}]"
            )
        k = m.shape[0]
        if (covariances is None) == (stds is None):
            raise ValueError("give exactly one of covariances and stds")
        if stds is not None:
            s = check_real_array("stds", stds)
            try:
                s = np.broadcast_to(s, (k, d))
            except ValueError:
                raise ValueError(
                    f"stds must have shape ({k}, {d}), ({d},) or be a scalar; got {np.shape(stds)}"
                ) from None
            if not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise ValueError(f"stds must be finite and > 0; got {s.tolist()}")
            c = np.zeros((k, d, d))
            c[:, np.arange(d), np.arange(d)] = s**2
        else:
            c = check_real_array("covariances", covariances)
            if c.ndim == 2:
                c = c[None]
            if c.shape != (k, d, d):
                raise ValueError(f"covariances must have shape ({k}, {d}, {d}); got {np.shape(covariances)}")
            if not np.all(np.isfinite(c)):
                raise ValueError("covariances must be finite")
            if not np.allclose(c, np.swapaxes(c, 1, 2), rtol=1e-9, atol=1e-12):
                raise ValueError("covariances must be symmetric")
            c = 0.5 * (c + np.swapaxes(c, 1, 2))
        try:
            chol = np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            raise ValueError("covariances must be positive definite") from None
        if weights is None:
            w = np.full(k, 1.0 / k)
        else:
            w = check_real_array("weights", weights)
            if w.shape != (k,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
                raise ValueError(
                    f"weights must be {k} finite non-negative numbers with a positive sum; got {weights!r}"
                )
            w = w / w.sum()
        self.weights = w
        self.means = m.copy()
        self.covariances = c
        self._chol = chol
        self._log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        self._log_z: float | None = None
        for a in (self.weights, self.means, self.covariances, self._chol):
            a.setflags(write=False)

    @classmethod
    def gaussian(cls, task_space: spaces.Box, mean: Any, covariance: Any = None, *,
                 std: Any = None) -> GaussianMixture:
        """One Gaussian (``covariance`` ``(d, d)`` or per-dimension ``std``)."""
        d = as_task_space(task_space).shape[0]
        return cls(task_space, [check_real_array("mean", mean)],
                   None if covariance is None else [check_real_array("covariance", covariance)],
                   stds=None if std is None else [np.broadcast_to(check_real_array("std", std), (d,))])

    @classmethod
    def wide(cls, task_space: spaces.Box) -> GaussianMixture:
        """TeachMyAgent's default target without knowledge: centred, std = range / 4 per
        dimension (about 95% of the mass inside the bounds)."""
        space = as_task_space(task_space)
        span = np.maximum(space.high - space.low, 1e-12)
        return cls.gaussian(space, (space.low + space.high) / 2.0, std=span / 4.0)

    @classmethod
    def random_subspace(cls, task_space: spaces.Box, rng: np.random.Generator) -> GaussianMixture:
        """TeachMyAgent's default initial distribution without knowledge: mean uniform in
        the task space (drawn from ``rng``), std = 10% of each dimension's range."""
        space = as_task_space(task_space)
        rng = _check_rng(rng)
        span = np.maximum(space.high - space.low, 1e-12)
        return cls.gaussian(space, space.low + rng.random(space.shape[0]) * (space.high - space.low),
                            std=0.1 * span)

    @property
    def n_components(self) -> int:
        return int(self.means.shape[0])

    def mean(self) -> np.ndarray:
        return self.weights @ self.means

    def covariance(self) -> np.ndarray:
        mu = self.mean()
        diff = self.means - mu
        return np.einsum("k,kij->ij", self.weights, self.covariances) + np.einsum(
            "k,ki,kj->ij", self.weights, diff, diff)

    # ------------------------------------------------------------------ sampling
    def sample_unrestricted(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` draws of the mixture itself, ``(n, d)`` (may lie outside the bounds)."""
        n = _check_n(n)
        rng = _check_rng(rng)
        comp = rng.choice(self.n_components, size=n, p=self.weights) if self.n_components > 1 \
            else np.zeros(n, dtype=np.int64)
        z = rng.standard_normal((n, self.dim))
        return self.means[comp] + np.einsum("nij,nj->ni", self._chol[comp], z)

    def sample(self, n: int, rng: np.random.Generator, *, max_rounds: int = 100) -> np.ndarray:
        """``n`` tasks inside the bounds: rejection sampling, up to ``max_rounds`` rounds of
        redraws of the rejected ones, then clipping of those still outside."""
        n = _check_n(n)
        rng = _check_rng(rng)
        low, high = self.task_space.low, self.task_space.high
        out = self.sample_unrestricted(n, rng)
        bad = np.flatnonzero(np.any((out < low) | (out > high), axis=1))
        rounds = 0
        while bad.size and rounds < max_rounds:
            out[bad] = self.sample_unrestricted(bad.size, rng)
            bad = bad[np.any((out[bad] < low) | (out[bad] > high), axis=1)]
            rounds += 1
        if bad.size:
            out[bad] = np.clip(out[bad], low, high)
        return out

    # ------------------------------------------------------------------ densities
    def log_density_unrestricted(self, tasks: Any) -> np.ndarray:
        """Log-density of the mixture itself at points ``(n, d)`` (no bounds), shape ``(n,)``."""
        x = np.asarray(tasks, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ValueError(f"tasks must have shape (n, {self.dim}); got {x.shape}")
        diff = x[None, :, :] - self.means[:, None, :]  # (k, n, d)
        z = np.stack([np.linalg.solve(L, diff[i].T).T for i, L in enumerate(self._chol)])
        comp = -0.5 * np.sum(z * z, axis=2) - 0.5 * self._log_det[:, None] \
            - 0.5 * self.dim * math.log(2 * math.pi)
        return logsumexp(comp + np.log(np.maximum(self.weights, 1e-300))[:, None], axis=0)

    @property
    def inside_mass(self) -> float:
        """The mixture's probability mass inside the task space, ``Z`` in (0, 1]."""
        if self._log_z is None:
            low, high = self.task_space.low, self.task_space.high
            off = self.covariances * (1.0 - np.eye(self.dim))
            if not np.any(off):
                s = np.sqrt(np.einsum("kii->ki", self.covariances))
                per = ndtr((high - self.means) / s) - ndtr((low - self.means) / s)
                z = float(self.weights @ np.prod(per, axis=1))
            else:
                x = self.sample_unrestricted(_MC_DRAWS, np.random.default_rng(_MC_SEED))
                z = float(np.mean(np.all((x >= low) & (x <= high), axis=1)))
            self._log_z = math.log(max(z, 1e-300))
        return math.exp(self._log_z)

    def log_density(self, tasks: Any) -> np.ndarray:
        """Restricted log-density ``(n,)``: the mixture's minus ``log Z`` inside, ``-inf``
        outside the bounds."""
        x = np.asarray(tasks, dtype=np.float64)
        lp = self.log_density_unrestricted(x)
        self.inside_mass  # noqa: B018 (computes log Z)
        assert self._log_z is not None
        inside = np.all((x >= self.task_space.low) & (x <= self.task_space.high), axis=1)
        return np.where(inside, lp - self._log_z, -np.inf)

    def density(self, tasks: Any) -> np.ndarray:
        """``exp(log_density(tasks))``."""
        return np.exp(self.log_density(tasks))

    # ------------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "task_space": task_space_to_dict(self.task_space),
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
        }

    def __repr__(self) -> str:
        return f"GaussianMixture(k={self.n_components}, d={self.dim}, means={self.means.tolist()})"


class SampleSet(TaskDistribution):
    """A finite set of tasks ``(n, d)`` inside the task space, drawn uniformly or by
    ``weights`` (``(n,)``, non-negative with a positive sum, normalised)."""

    kind = "sample_set"

    def __init__(self, task_space: spaces.Box, tasks: Any, *, weights: Any = None) -> None:
        super().__init__(task_space)
        t = check_tasks(tasks, self.task_space, "tasks")
        if t.shape[0] < 1:
            raise ValueError("a sample set needs at least one task")
        if weights is None:
            w = None
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (t.shape[0],) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
                raise ValueError(
                    f"weights must be {t.shape[0]} finite non-negative numbers with a positive sum")
            w = w / w.sum()
            w.setflags(write=False)
        t.setflags(write=False)
        self.tasks = t
        self.weights = w

    def __len__(self) -> int:
        return int(self.tasks.shape[0])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        n = _check_n(n)
        rng = _check_rng(rng)
        idx = rng.choice(len(self), size=n, p=self.weights)
        return self.tasks[idx].copy()

    def _w(self) -> np.ndarray:
        return self.weights if self.weights is not None else np.full(len(self), 1.0 / len(self))

    def mean(self) -> np.ndarray:
        return self._w() @ self.tasks

    def covariance(self) -> np.ndarray:
        diff = self.tasks - self.mean()
        return np.einsum("n,ni,nj->ij", self._w(), diff, diff)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "task_space": task_space_to_dict(self.task_space),
            "tasks": self.tasks.tolist(),
            "weights": None if self.weights is None else self.weights.tolist(),
        }

    def __repr__(self) -> str:
        return f"SampleSet(n={len(self)}, d={self.dim}, weighted={self.weights is not None})"


_KINDS = {"gaussian_mixture": GaussianMixture, "sample_set": SampleSet}


def distribution_from_dict(data: Any, task_space: spaces.Box | None = None) -> TaskDistribution:
    """Build a distribution from its plain-data dict (see the module docstring).

    ``task_space`` is used when the dict has none; when both are given they must agree.
    ValueError naming the problem otherwise.
    """
    if not isinstance(data, dict) or "kind" not in data:
        raise ValueError(f"a task distribution dict needs a 'kind' ({sorted(_KINDS)}); got {data!r}")
    kind = data["kind"]
    if kind not in _KINDS:
        raise ValueError(f"unknown task distribution kind {kind!r}; known: {sorted(_KINDS)}")
    space = None
    if data.get("task_space") is not None:
        space = task_space_from_dict(data["task_space"])
    if task_space is not None:
        given = as_task_space(task_space)
        if space is not None and not _same_space(space, given):
            raise ValueError(
                f"the distribution's task space {task_space_to_dict(space)} differs from "
                f"{task_space_to_dict(given)}")
        space = given
    if space is None:
        raise ValueError("the distribution dict has no 'task_space' and none was given")
    allowed = {"gaussian_mixture": {"kind", "task_space", "weights", "means", "covariances", "stds"},
               "sample_set": {"kind", "task_space", "tasks", "weights"}}[kind]
    extra = sorted(set(data) - allowed)
    if extra:
        raise ValueError(f"unexpected keys {extra} in a {kind!r} dict; allowed: {sorted(allowed)}")
    try:
        if kind == "gaussian_mixture":
            return GaussianMixture(space, data["means"], data.get("covariances"),
                                   stds=data.get("stds"), weights=data.get("weights"))
        return SampleSet(space, data["tasks"], weights=data.get("weights"))
    except KeyError as exc:
        raise ValueError(f"a {kind!r} dict needs the key {exc}") from None


def as_distribution(x: Any, task_space: spaces.Box, name: str = "distribution") -> TaskDistribution:
    """``x`` (a :class:`TaskDistribution` or its dict) as a distribution on ``task_space``.

    A distribution object must be on the same task space (ValueError naming ``name``
    otherwise).
    """
    space = as_task_space(task_space)
    if isinstance(x, TaskDistribution):
        if not _same_space(x.task_space, space):
            raise ValueError(
                f"{name} is on the task space {task_space_to_dict(x.task_space)}, not "
                f"{task_space_to_dict(space)}")
        return x
    if isinstance(x, dict):
        try:
            return distribution_from_dict(x, space)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    raise ValueError(
        f"{name} must be a TaskDistribution or its dict (with 'kind'); got {type(x).__name__}")
