"""CURROT: curriculum by constrained optimal transport (Klink et al., ICML 2022, "Curriculum
Reinforcement Learning via Constrained Optimal Transport"), the improved version of
psclklnk/currot's main branch (``deep_sprl/teachers/spl/currot.py``,
``wasserstein_interpolation.py``, ``sliced_wasserstein.py``).

The task distribution is a set of ``n_samples`` particles; a task is a particle drawn
uniformly plus uniform noise of 0.1% of each range. Every ``update_interval`` episodes:

1. **Success buffer.** The episodes' (task, return) pairs update a buffer of at most
   ``n_samples`` tasks: until its median return exceeds ``delta`` (``success_threshold``) it
   keeps the best returns seen (new pairs at or above the median replace the lower half);
   then successes (return >= delta) replace failures, and once it holds only successes the
   successes closest to a sample of the target are kept, by an optimal assignment
   (``scipy.optimize.linear_sum_assignment`` on squared distances).
2. **Performance model.** Nadaraya-Watson kernel regression on the buffer's pairs (plus,
   once delta was reached, the last ``n_samples`` rejected pairs): a Gaussian kernel of
   bandwidth ``0.3 sqrt(epsilon)``, truncated at 3 bandwidths (the 10 nearest pairs when none
   is that close).
3. **Particles.** Particles whose estimated performance is below delta are replaced by
   buffer tasks (jittered by Gaussian noise that shrinks as their return approaches delta),
   again by an optimal assignment. Each particle is matched to a target sample by a sliced
   Wasserstein step (100 random projections) and then moves to the candidate closest to its
   match among 100 candidates drawn in the ball of radius ``min(sqrt(epsilon), distance to
   the match)`` (the half-ball facing the match when its performance is reached) whose
   estimated performance exceeds delta; when none does, to the candidate of highest
   estimated performance. Particles therefore move towards the target only through regions
   whose estimated performance stays above delta.

Until the mean estimated performance of the particles first reaches delta the particles move
only when ``wait_until_threshold`` is False.

**Differences from the reference** (docs/teachers.md): the kernel regression uses the 16
nearest pairs within 3 bandwidths (a KD-tree query; the reference's C++ extension keeps a
random subset of at most half of the pairs within 3 bandwidths: both bound the cost, ours is
deterministic and fast enough for >= 1,000 episodes per CPU second), the candidates of each particle are scored nearest-to-its-match
first, and the rest only when none of the 10 nearest succeeds (the same choice as scoring all
of them); a ``delta - min_return`` of 0 in the noise scale is floored at 1e-12.

Defaults: those of the repository's point-mass experiment
(``deep_sprl/experiments/point_mass_2d_experiment.py``: 100 initial particles,
``EP_PER_UPDATE=20``, ``wait_until_threshold=True``) with the step bound in the relative form
of its TeachMyAgent wrapper (``currot_tma.py``: ``epsilon=0.05 * ||high - low||``; the point
mass's ``METRIC_EPS=0.5`` is 0.046 of its range's norm), in squared-distance units as there:
particles move at most ``sqrt(epsilon)`` per update. The wrapper's 500 particles and 50
episodes per update are one keyword away (``n_samples=500, update_interval=50,
wait_until_threshold=False``); they cost about 4x more per episode (the assignments grow as
``n_samples**3``). Knowledge:
``initial_distribution`` (the initial particles), ``target_distribution`` and
``success_threshold`` (delta) are required.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.distributions import as_distribution
from teacher_student_env.teacher import Teacher

from ._knowledge import CurriculumKnowledgeMixin
from ._value_fn import UnitsMixin

__all__ = ["CURROT", "nadaraya_watson"]

_N_CANDIDATES = 100
_N_PROJECTIONS = 100
_FIRST_ROUND = 10
_NW_NEIGHBOURS = 16


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d2 = np.einsum("ij,ij->i", a, a)[:, None] + np.einsum("ij,ij->i", b, b)[None, :] - 2.0 * (a @ b.T)
    return np.maximum(d2, 0.0, out=d2)


def nadaraya_watson(x: np.ndarray, y: np.ndarray, query: np.ndarray, bandwidth: float,
                    radius_scale: float = 3.0, k: int = _NW_NEIGHBOURS) -> np.ndarray:
    """Kernel regression of ``y`` ``(n,)`` at ``query`` ``(m, d)``: Gaussian weights
    ``exp(-|q - x|^2 / (2 bandwidth^2))`` over the ``k`` nearest pairs within ``radius_scale``
    bandwidths (a KD-tree query), or over the 10 nearest pairs when none is that close;
    returns ``(m,)``."""
    tree = cKDTree(x)
    k = min(k, x.shape[0])
    dist, idx = tree.query(query, k=k, distance_upper_bound=radius_scale * bandwidth)
    dist, idx = dist.reshape(query.shape[0], k), idx.reshape(query.shape[0], k)
    inside = idx < x.shape[0]
    empty = ~inside[:, 0]
    if empty.any():
        k10 = min(10, x.shape[0])
        d10, i10 = tree.query(query[empty], k=k10)
        d10, i10 = d10.reshape(-1, k10), i10.reshape(-1, k10)
        dist[empty] = np.inf
        idx[empty] = x.shape[0]
        dist[empty, :k10] = d10
        idx[empty, :k10] = i10
        inside = idx < x.shape[0]
    logits = np.where(inside, -(np.where(inside, dist, 0.0) ** 2) / (2.0 * bandwidth * bandwidth), -np.inf)
    logits -= logits.max(axis=1, keepdims=True)
    w = np.exp(logits)
    yy = np.where(inside, y[np.minimum(idx, x.shape[0] - 1)], 0.0)
    return np.einsum("ij,ij->i", w, yy) / w.sum(axis=1)


class CURROT(CurriculumKnowledgeMixin, UnitsMixin, Teacher):
    """CURROT (source: psclklnk/currot deep_sprl/teachers/spl/currot.py and
    wasserstein_interpolation.py; defaults from deep_sprl/experiments/point_mass_2d_experiment.py
    and deep_sprl/teachers/spl/currot_tma.py).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling (``success_threshold`` is raw and is
        scaled alike).
    initial_distribution: distribution (or its dict) of the initial particles. Required.
    target_distribution: distribution (or its dict) to move to; sampled at every update.
        Required.
    success_threshold: delta, raw return. Required.
    success_threshold_unit: its unit, ``"undiscounted"`` (default) or
        ``"discounted(gamma=g)"`` (currot's point mass, 0.95); it must be the unit of the
        returns ``update`` receives (declared by the run builder from the student's
        ``return_unit``), else the first update raises a ValueError naming both.
    n_samples: number of particles and success-buffer size, >= 2 (100).
    update_interval: episodes between updates, in [1, n_samples - 1] (20).
    epsilon: squared step bound in task units, > 0 (None: ``0.05 * ||high - low||``).
    wait_until_threshold: move the particles only once their estimated performance reached
        delta (True).
    """

    name = "currot"

    knowledge_help = ("the initial and target task distributions (distributions or their dicts) "
                      "and success_threshold (delta, the raw return a particle's region must keep)")

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        n_samples: int = 100,
        update_interval: int = 20,
        epsilon: float | None = None,
        wait_until_threshold: bool = True,
        **hyperparameters: Any,
    ) -> None:
        # seed, return_bounds and the knowledge (success_threshold, initial_distribution,
        # target_distribution, success_threshold_unit) are declared by the bases
        super().__init__(task_space, **hyperparameters)
        self.n_samples = check_int("n_samples", n_samples, 2)
        self.update_interval = check_int("update_interval", update_interval, 1, self.n_samples - 1)
        low, high = self.task_space.low, self.task_space.high
        span = high - low
        if epsilon is None:
            self.epsilon = None
            eps = 0.05 * float(np.linalg.norm(span))
        else:
            self.epsilon = eps = check_float("epsilon", epsilon, 0.0, lo_open=True)
        if not isinstance(wait_until_threshold, (bool, np.bool_)):
            raise TypeError("wait_until_threshold must be a bool")
        self.wait_until_threshold = bool(wait_until_threshold)
        init = as_distribution(self._initial_arg, self.task_space, "initial_distribution")
        target = as_distribution(self._target_arg, self.task_space, "target_distribution")
        self.initial_distribution = init.to_dict()
        self.target_distribution = target.to_dict()
        self._target = target
        self._eps = eps
        self._radius = math.sqrt(eps)
        self._bandwidth = 0.3 * self._radius
        self._delta = float(self.scale_return(self.success_threshold))
        self._noise = 1e-3 * span
        self._delta_stds = span / 4.0
        self._min_stds = np.full(span.shape[0], 0.005 * eps)
        d = span.shape[0]
        self._particles = init.sample(self.n_samples, self.rng)
        self._buf_x = np.zeros((0, d))  # success buffer, sorted by return while delta unreached
        self._buf_y = np.zeros(0)
        self._buf_delta_reached = False
        self._min_ret: float | None = None
        self._fail_x = np.zeros((0, d))
        self._fail_y = np.zeros(0)
        self._threshold_reached = False
        self._new_x: list[list[float]] = []
        self._new_y: list[float] = []
        self._n_updates_done = 0
        self._last_perf: float | None = None

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        p = self._particles[int(self.rng.integers(self.n_samples))]
        # the noise can push a particle near the boundary out of the space: clipped back
        return np.minimum(np.maximum(p + self.rng.uniform(-self._noise, self._noise),
                                     self.task_space.low), self.task_space.high)

    def _sample_many(self, n: int) -> np.ndarray:
        idx = self.rng.integers(self.n_samples, size=n)
        noisy = self._particles[idx] + self.rng.uniform(-self._noise, self._noise,
                                                        size=(n, self._noise.shape[0]))
        return np.clip(noisy, self.task_space.low, self.task_space.high)  # as _sample

    def sampling_horizon(self) -> int | None:
        """Episodes left before the next update (the particles are fixed until then)."""
        return self.update_interval - len(self._new_y)

    # ------------------------------------------------------------------ learning
    def compared_units(self) -> dict[str, str]:
        """The returns (their estimated performance) and delta: one unit."""
        return {"the observed returns": self.returns_unit,
                "success_threshold (delta)": self.success_threshold_unit}

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        self.check_units_once()
        self._new_x.append(task.tolist())
        self._new_y.append(float(episodic_return))
        if len(self._new_y) >= self.update_interval:
            x, y = np.asarray(self._new_x), np.asarray(self._new_y)
            self._new_x, self._new_y = [], []
            self._update_distribution(x, y)

    def estimated_performance(self, tasks: np.ndarray) -> np.ndarray:
        """The current kernel-regression estimate at ``tasks`` ``(n, d)`` (scaled returns);
        NaN before the first update."""
        tasks = np.asarray(tasks, dtype=np.float64)
        if self._buf_y.shape[0] == 0:
            return np.full(tasks.shape[0], np.nan)
        x, y = self._train_set()
        return nadaraya_watson(x, y, tasks, self._bandwidth)

    def _train_set(self) -> tuple[np.ndarray, np.ndarray]:
        if self._fail_y.shape[0] == 0:
            return self._buf_x, self._buf_y
        return np.concatenate([self._fail_x, self._buf_x]), np.concatenate([self._fail_y, self._buf_y])

    def _update_distribution(self, x: np.ndarray, y: np.ndarray) -> None:
        target_samples = self._target.sample(self.n_samples, self.rng)
        fail = self._buffer_update(x, y, target_samples)
        if self._threshold_reached:
            self._fail_x = np.concatenate([self._fail_x, x[fail]])[-self.n_samples :]
            self._fail_y = np.concatenate([self._fail_y, y[fail]])[-self.n_samples :]
        tx, ty = self._train_set()
        particle_perf = nadaraya_watson(tx, ty, self._particles, self._bandwidth)
        perf = float(np.mean(particle_perf))
        self._last_perf = perf
        if self._threshold_reached or perf >= self._delta:
            self._threshold_reached = True
        elif self.wait_until_threshold:
            return
        self._move(tx, ty, self._read_update(), particle_perf)
        self._n_updates_done += 1

    # success buffer --------------------------------------------------------------
    def _buffer_update(self, x: np.ndarray, y: np.ndarray, target_samples: np.ndarray) -> np.ndarray:
        """Update the success buffer; returns the mask of the new pairs it did not keep."""
        if self._min_ret is None:
            self._min_ret = float(np.min(y))
        if not self._buf_delta_reached:
            m = self._buf_y.shape[0]
            med = m // 2
            thr = self._buf_y[med] if m else -np.inf
            mask = y >= thr
            k = int(mask.sum())
            offset = min(med + 1, k) if m else 0
            new_y = np.concatenate([y[mask], self._buf_y[offset:]])
            new_x = np.concatenate([x[mask], self._buf_x[offset:]])
            order = np.argsort(new_y, kind="stable")
            rem = ~mask
            if new_y.shape[0] > self.n_samples:
                order = order[-self.n_samples :]
                kept = np.zeros(new_y.shape[0], dtype=bool)
                kept[order] = True
                rem[np.flatnonzero(mask)] = ~kept[:k]
            reached = bool(m) and self._buf_y[med] > self._delta
            self._buf_x, self._buf_y = new_x[order], new_y[order]
            self._buf_delta_reached = reached
            return rem
        mask = y >= self._delta
        k = int(mask.sum())
        if k == 0:
            return ~mask
        remove = self._buf_y < self._delta
        if not remove.any() and self._buf_y.shape[0] >= self.n_samples:
            ext_x = np.concatenate([self._buf_x, x[mask]])
            ext_y = np.concatenate([self._buf_y, y[mask]])
            rows, _ = linear_sum_assignment(_sqdist(ext_x, target_samples))
            old = self._buf_y.shape[0]
            kept_new = set((rows[rows >= old] - old).tolist())
            mask[np.flatnonzero(mask)] = [i in kept_new for i in range(k)]
            self._buf_x, self._buf_y = ext_x[rows], ext_y[rows]
            return ~mask
        if k < int(remove.sum()):
            idx = np.argpartition(self._buf_y, k)[:k]
            remove = np.zeros(self._buf_y.shape[0], dtype=bool)
            remove[idx] = True
        self._buf_y = np.concatenate([y[mask], self._buf_y[~remove]])[: self.n_samples]
        self._buf_x = np.concatenate([x[mask], self._buf_x[~remove]])[: self.n_samples]
        return ~mask

    def _read_update(self) -> np.ndarray:
        """``n_samples`` jittered buffer tasks (the reference's ``read_update``)."""
        n = self.n_samples
        low, high = self.task_space.low, self.task_space.high
        denom = max(self._delta - float(self._min_ret), 1e-12)
        scales = np.clip(self._delta - self._buf_y, 0.0, np.inf) / denom
        stds = self._min_stds[None, :] + scales[:, None] * self._delta_stds[None, :]
        m = self._buf_y.shape[0]
        if not self._buf_delta_reached:
            off = m // 2
            sub_y = self._buf_y[off:]
            probs = sub_y - self._buf_y[off - 1] if off > 0 else np.zeros(sub_y.shape[0])
            z = probs.sum()
            probs = probs / z if z > 0 else np.full(sub_y.shape[0], 1.0 / sub_y.shape[0])
            idx = off + self.rng.choice(sub_y.shape[0], n, p=probs)
        else:
            idx = np.concatenate([np.arange(m), self.rng.integers(m, size=n - m)])
        base, sd = self._buf_x[idx], stds[idx]
        out = base + self.rng.normal(0.0, 1.0, size=base.shape) * sd
        bad = np.any((out < low) | (out > high), axis=1)
        for _ in range(10):
            if not bad.any():
                break
            out[bad] = base[bad] + self.rng.normal(0.0, 1.0, size=(int(bad.sum()), base.shape[1])) * sd[bad]
            bad = np.any((out < low) | (out > high), axis=1)
        return np.clip(out, low, high)

    # particles --------------------------------------------------------------------
    def _move(self, tx: np.ndarray, ty: np.ndarray, success: np.ndarray,
              particle_perf: np.ndarray) -> None:
        n, d = self._particles.shape
        low, high = self.task_space.low, self.task_space.high
        init = self._particles.copy()
        reached = particle_perf >= self._delta
        repl = ~reached
        if repl.any():
            valid = nadaraya_watson(tx, ty, success, self._bandwidth) >= self._delta
            if int(valid.sum()) >= int(repl.sum()):
                success = success[valid]
                valid = np.ones(success.shape[0], dtype=bool)
            _, cols = linear_sum_assignment(_sqdist(init[repl], success))
            init[repl] = success[cols]
            reached[repl] = valid[cols]
        target = self._target.sample(n, self.rng)
        goal = init + self._sliced_wasserstein_step(init, target)
        # candidates in the (half-)ball towards the goal
        direc = self.rng.normal(0.0, 1.0, size=(_N_CANDIDATES, d))
        r = self.rng.random((_N_CANDIDATES, 1)) ** (1.0 / d)
        noise = r * direc / np.linalg.norm(direc, axis=1, keepdims=True)
        dirs = goal - init
        norms2 = np.maximum(np.einsum("ij,ij->i", dirs, dirs), 1e-300)
        proj = (dirs / norms2[:, None]) @ noise.T  # (n, c)
        cand = np.where((proj > 0)[..., None], noise[None], noise[None] - 2.0 * proj[..., None] * dirs[:, None, :])
        cand[~reached] = noise
        scale = np.minimum(self._radius, np.sqrt(norms2))[:, None, None]
        cand = np.clip(init[:, None, :] + scale * cand, low, high)  # (n, c, d)
        dist = np.linalg.norm(cand - goal[:, None, :], axis=-1)
        order = np.argsort(dist, axis=1, kind="stable")
        rows = np.arange(n)[:, None]
        cand, dist = cand[rows, order], dist[rows, order]
        # nearest-first: a particle whose 10 nearest candidates include a success is done
        best = np.zeros(n, dtype=np.int64)
        first = min(_FIRST_ROUND, _N_CANDIDATES)
        perf1 = nadaraya_watson(tx, ty, cand[:, :first].reshape(-1, d), self._bandwidth).reshape(n, first)
        ok1 = perf1 > self._delta
        solved = ok1.any(axis=1)
        best[solved] = np.argmax(ok1[solved], axis=1)
        rest = np.flatnonzero(~solved)
        if rest.size:
            perf = nadaraya_watson(tx, ty, cand[rest].reshape(-1, d), self._bandwidth).reshape(rest.size, -1)
            ok = perf > self._delta
            has = ok.any(axis=1)
            best[rest] = np.where(has, np.argmax(ok, axis=1), np.argmax(perf, axis=1))
        self._particles = cand[np.arange(n), best].copy()

    def _sliced_wasserstein_step(self, source: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The reference's sliced-Wasserstein movement of ``source`` towards ``target``."""
        d = source.shape[1]
        dirs = self.rng.normal(0.0, 1.0, size=(_N_PROJECTIONS, d))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        sp = dirs @ source.T  # (k, n)
        tp = dirs @ target.T
        src_rank = np.argsort(np.argsort(sp, axis=1, kind="stable"), axis=1, kind="stable")
        tp_sorted = np.sort(tp, axis=1)
        diffs = np.take_along_axis(tp_sorted, src_rank, axis=1) - sp
        return (diffs.T @ dirs) / _N_PROJECTIONS

    # ------------------------------------------------------------------ introspection
    def particles(self) -> np.ndarray:
        """The current particles ``(n_samples, d)`` (a copy)."""
        return self._particles.copy()

    def snapshot(self) -> dict[str, Any]:
        """``{"kind", "particles" (n, d), "success_buffer" (m, d), "threshold_reached",
        "n_distribution_updates"}``."""
        return {"kind": self.name, "particles": self._particles.copy(),
                "success_buffer": self._buf_x.copy(),
                "threshold_reached": bool(self._threshold_reached),
                "n_distribution_updates": int(self._n_updates_done)}

    # ------------------------------------------------------------------ state
    _STATE_KEYS = frozenset({"particles", "buffer_x", "buffer_y", "buffer_delta_reached",
                             "min_return", "fail_x", "fail_y", "threshold_reached", "new_x",
                             "new_y", "n_distribution_updates"})

    def _get_state(self) -> dict[str, Any]:
        return {
            "particles": self._particles.copy(),
            "buffer_x": self._buf_x.copy(),
            "buffer_y": self._buf_y.copy(),
            "buffer_delta_reached": bool(self._buf_delta_reached),
            "min_return": [] if self._min_ret is None else [float(self._min_ret)],
            "fail_x": self._fail_x.copy(),
            "fail_y": self._fail_y.copy(),
            "threshold_reached": bool(self._threshold_reached),
            "new_x": [list(t) for t in self._new_x],
            "new_y": list(self._new_y),
            "n_distribution_updates": int(self._n_updates_done),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._STATE_KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self.task_space.shape[0]

        def rows(key: str, lo: int, hi: int) -> np.ndarray:
            a = np.asarray(state[key], dtype=np.float64)
            a = a.reshape(-1, d) if a.size else np.zeros((0, d))
            if not lo <= a.shape[0] <= hi:
                raise ValueError(f"{key} must hold {lo}..{hi} tasks; got {a.shape[0]}")
            if np.any(a < self.task_space.low) or np.any(a > self.task_space.high):
                raise ValueError(f"{key}: tasks outside the task space")
            return a

        particles = rows("particles", self.n_samples, self.n_samples)
        bx = rows("buffer_x", 0, self.n_samples)
        fx = rows("fail_x", 0, self.n_samples)
        nx = rows("new_x", 0, self.update_interval - 1)
        by = np.asarray(state["buffer_y"], dtype=np.float64).reshape(-1)
        fy = np.asarray(state["fail_y"], dtype=np.float64).reshape(-1)
        ny = np.asarray(state["new_y"], dtype=np.float64).reshape(-1)
        for key, a, b in (("buffer_y", by, bx), ("fail_y", fy, fx), ("new_y", ny, nx)):
            if a.shape[0] != b.shape[0]:
                raise ValueError(f"{key} must hold {b.shape[0]} returns; got {a.shape[0]}")
        mr = list(state["min_return"])
        if len(mr) > 1:
            raise ValueError("min_return must be [] or [float]")
        n_up = int(state["n_distribution_updates"])
        if n_up < 0:
            raise ValueError("n_distribution_updates must be >= 0")
        self._particles, self._buf_x, self._buf_y = particles, bx, by
        self._fail_x, self._fail_y = fx, fy
        self._buf_delta_reached = bool(state["buffer_delta_reached"])
        self._min_ret = float(mr[0]) if mr else None
        self._threshold_reached = bool(state["threshold_reached"])
        self._new_x = nx.tolist()
        self._new_y = ny.tolist()
        self._n_updates_done = n_up
