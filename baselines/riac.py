"""RIAC: Robust Intelligent Adaptive Curiosity, with the paper's anti-oversplitting rules.

Paper, Sec. 4.1 and Appendix B (after Baranes & Oudeyer 2009):

1. Each (task, return) pair is added to every region containing the task (the root box and the
   chain of nested regions down to a leaf). A region keeps its ``max_region_size`` (200) most
   recent pairs. When a leaf reaches ``max_region_size`` pairs, a split is attempted.
2. A split attempt draws ``n_split_attempts`` (50) candidates, each a random dimension and a
   threshold uniform in the leaf's range on it. A candidate is valid when both children hold at
   least ``min_region_size`` (20) pairs and are at least ``min_region_fraction`` (1/6) of the
   task space's range wide on every dimension. The valid candidate with the highest score
   ``card(c1) * card(c2) * |ALP(c1) - ALP(c2)|`` is kept (the first one on ties; a valid split
   with score 0 is still a split). The original code dropped the cardinalities from the score
   and gave new children the ALP of the last attempt; here the score is the paper's, and each
   child's ALP is that of its own pairs in the chosen split. With no valid candidate, the leaf
   drops its oldest ``flush_fraction`` (1/4) of pairs.
3. A region's ALP is ``|mean(older half) - mean(newer half)|`` of the returns of its pairs
   (oldest first; the newer half has ``floor(n/2)`` pairs); 0 with fewer than 2 pairs.
4. Sampling: with probability ``random_task_ratio`` (0.2) a uniform task in the whole space;
   with probability ``mutation_ratio`` (0.1) the lowest-return task of a region chosen
   proportionally to ALP, plus Gaussian noise of standard deviation ``mutation_scale`` (0.1)
   times the task space's range on each dimension (on the unit box: the paper's N(p, 0.1)),
   clipped to that region; otherwise (0.7) a uniform task in a region chosen proportionally to
   ALP. A choice "proportional to ALP" is uniform when every ALP is 0. As in the original,
   every region (the root and inner regions too) can be chosen; ``sample_leaves_only=True``
   restricts the choice to leaves.

A task on a split threshold goes to the upper child (children are ``[low, t)`` and
``[t, high]`` on the split dimension). ``update_many`` is vectorised between split attempts
and gives exactly the state of one-by-one updates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

__all__ = ["RIAC"]


class _Region:
    """A box with its most recent (task, return) pairs, kept contiguous in a buffer."""

    __slots__ = (
        "alp",
        "cap",
        "children",
        "dim",
        "end",
        "high",
        "limit",
        "low",
        "parent",
        "returns",
        "start",
        "tasks",
        "threshold",
    )

    def __init__(self, low: np.ndarray, high: np.ndarray, parent: int, cap: int, d: int) -> None:
        self.low = low
        self.high = high
        self.parent = parent
        self.dim = -1
        self.threshold = 0.0
        self.children: tuple[int, int] | None = None
        self.cap = cap
        # the buffer grows from 32 rows up to cap + cap // 4 (then the newest cap rows are
        # moved to the front every cap // 4 appends): memory about 1.25 * cap rows per region
        self.limit = cap + max(1, cap // 4)
        self.tasks = np.empty((min(self.limit, 32), d))
        self.returns = np.empty(self.tasks.shape[0])
        self.start = 0
        self.end = 0
        self.alp = 0.0

    @property
    def size(self) -> int:
        return self.end - self.start

    def _reallocate(self, rows: int) -> None:
        n = self.end - self.start
        tasks = np.empty((rows, self.tasks.shape[1]))
        returns = np.empty(rows)
        tasks[:n] = self.tasks[self.start : self.end]
        returns[:n] = self.returns[self.start : self.end]
        self.tasks, self.returns = tasks, returns
        self.start, self.end = 0, n

    def set_points(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        n = tasks.shape[0]
        if n > self.tasks.shape[0]:
            self.tasks = np.empty((min(self.limit, max(32, n + n // 2)), self.tasks.shape[1]))
            self.returns = np.empty(self.tasks.shape[0])
        self.tasks[:n] = tasks
        self.returns[:n] = returns
        self.start, self.end = 0, n
        self.alp = self.compute_alp()

    def add(self, task: np.ndarray, r: float) -> None:
        if self.end == self.tasks.shape[0]:
            rows = self.tasks.shape[0]
            if rows < self.limit:
                self._reallocate(min(self.limit, 2 * rows))
            else:  # start >= limit - cap >= 1 here: move the pairs to the front
                n = self.end - self.start
                self.tasks[:n] = self.tasks[self.start : self.end]
                self.returns[:n] = self.returns[self.start : self.end]
                self.start, self.end = 0, n
        self.tasks[self.end] = task
        self.returns[self.end] = r
        self.end += 1
        if self.end - self.start > self.cap:
            self.start += 1

    def add_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        """Same pairs as ``add`` one by one (the newest ``cap`` are kept)."""
        k = tasks.shape[0]
        if k == 0:
            return
        n = self.end - self.start
        keep = min(n + k, self.cap)
        old = keep - min(k, keep)  # existing pairs that stay
        rows = self.tasks.shape[0]
        if self.end + min(k, keep) > rows or old < n:
            # rebuild compactly: the newest `old` existing pairs, then the new ones
            size = min(self.limit, max(rows, keep + keep // 2, 32))
            t_new = np.empty((size, self.tasks.shape[1]))
            r_new = np.empty(size)
            t_new[:old] = self.tasks[self.end - old : self.end]
            r_new[:old] = self.returns[self.end - old : self.end]
            t_new[old:keep] = tasks[k - (keep - old) :]
            r_new[old:keep] = returns[k - (keep - old) :]
            self.tasks, self.returns = t_new, r_new
            self.start, self.end = 0, keep
        else:
            self.tasks[self.end : self.end + k] = tasks
            self.returns[self.end : self.end + k] = returns
            self.end += k

    def drop_oldest(self, n: int) -> None:
        self.start += n

    def compute_alp(self) -> float:
        n = self.end - self.start
        if n < 2:
            return 0.0
        h = n // 2
        mid = self.end - h
        older = np.add.reduce(self.returns[self.start : mid]) / (n - h)
        newer = np.add.reduce(self.returns[mid : self.end]) / h
        return abs(float(older) - float(newer))

    def point_tasks(self) -> np.ndarray:
        return self.tasks[self.start : self.end]

    def point_returns(self) -> np.ndarray:
        return self.returns[self.start : self.end]


class RIAC(Teacher):
    """RIAC teacher (see the module docstring for the algorithm).

    Parameters
    ----------
    task_space: bounded 1-D Box of ``d`` task parameters.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)``: returns mapped linearly to [0, 1] first.
    max_region_size: pairs a region keeps; a leaf with that many attempts a split (paper: 200).
    min_region_size: least pairs in each child of a valid split (paper: 20), in [1, max/2].
    n_split_attempts: candidate splits per attempt (paper: 50), >= 1.
    min_region_fraction: least child width, as a fraction of each dimension's range
        (paper: 1/6), in [0, 0.5].
    flush_fraction: share of the oldest pairs a leaf drops after a failed split (1/4), in (0, 1).
    random_task_ratio: probability of a uniform task (paper: 0.2).
    mutation_ratio: probability of a mutated worst task (paper: 0.1); the two ratios sum to <= 1.
    mutation_scale: mutation standard deviation as a fraction of each range (0.1), >= 0.
    sample_leaves_only: choose only among leaves (default False: all regions, as the original).
    """

    name = "riac"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        max_region_size: int = 200,
        min_region_size: int = 20,
        n_split_attempts: int = 50,
        min_region_fraction: float = 1.0 / 6.0,
        flush_fraction: float = 0.25,
        random_task_ratio: float = 0.2,
        mutation_ratio: float = 0.1,
        mutation_scale: float = 0.1,
        sample_leaves_only: bool = False,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self.max_region_size = check_int("max_region_size", max_region_size, 2)
        self.min_region_size = check_int("min_region_size", min_region_size, 1, self.max_region_size // 2)
        self.n_split_attempts = check_int("n_split_attempts", n_split_attempts, 1)
        self.min_region_fraction = check_float("min_region_fraction", min_region_fraction, 0.0, 0.5)
        self.flush_fraction = check_float("flush_fraction", flush_fraction, 0.0, 1.0, lo_open=True, hi_open=True)
        if int(self.flush_fraction * self.max_region_size) < 1:
            raise ValueError(
                f"flush_fraction * max_region_size must be >= 1 pair; got "
                f"{self.flush_fraction} * {self.max_region_size}"
            )
        self.random_task_ratio = check_float("random_task_ratio", random_task_ratio, 0.0, 1.0)
        self.mutation_ratio = check_float("mutation_ratio", mutation_ratio, 0.0, 1.0)
        if self.random_task_ratio + self.mutation_ratio > 1.0:
            raise ValueError(
                f"random_task_ratio + mutation_ratio must be <= 1; got "
                f"{self.random_task_ratio} + {self.mutation_ratio}"
            )
        self.mutation_scale = check_float("mutation_scale", mutation_scale, 0.0)
        if not isinstance(sample_leaves_only, (bool, np.bool_)):
            raise TypeError(f"sample_leaves_only must be a bool; got {sample_leaves_only!r}")
        self.sample_leaves_only = bool(sample_leaves_only)
        self._dim = self.task_space.shape[0]
        self._low = self.task_space.low.astype(np.float64)
        self._high = self.task_space.high.astype(np.float64)
        self._span = self._high - self._low
        self._min_width = self.min_region_fraction * self._span
        self._sigma = self.mutation_scale * self._span
        self._reset_tree()

    # ------------------------------------------------------------------ tree
    def _reset_tree(self) -> None:
        self._regions: list[_Region] = [
            _Region(self._low.copy(), self._high.copy(), -1, self.max_region_size, self._dim)
        ]
        self._n_splits = 0
        self._n_flushes = 0
        self._split_log: list[list[float]] = []  # [update index, region, dim, threshold]
        self._count = 0
        self._refresh_sampling_set()

    def _refresh_sampling_set(self) -> None:
        """Arrays of the regions that sampling chooses from (after a split or a load)."""
        regs = self._regions
        ids = [i for i, r in enumerate(regs) if not self.sample_leaves_only or r.children is None]
        self._sample_ids = np.asarray(ids, dtype=np.int64)
        self._sample_pos = {rid: j for j, rid in enumerate(ids)}
        self._lows = np.stack([regs[i].low for i in ids])
        self._highs = np.stack([regs[i].high for i in ids])
        self._alp_vec = np.array([regs[i].alp for i in ids])

    def _split_or_flush(self, rid: int) -> None:
        reg = self._regions[rid]
        tasks = reg.point_tasks()
        returns = reg.point_returns()
        n = tasks.shape[0]
        m = self.n_split_attempts
        dims = self.rng.integers(self._dim, size=m)
        thr = reg.low[dims] + self.rng.random(m) * (reg.high[dims] - reg.low[dims])
        upper = tasks[:, dims] >= thr[None, :]  # (n, m): True -> child 2
        c2 = upper.sum(axis=0)
        c1 = n - c2
        minw = self._min_width[dims]
        valid = (
            (c1 >= self.min_region_size)
            & (c2 >= self.min_region_size)
            & (thr - reg.low[dims] >= minw)
            & (reg.high[dims] - thr >= minw)
        )
        if not valid.any():
            reg.drop_oldest(int(self.flush_fraction * n))
            self._n_flushes += 1
            return
        a1 = _masked_alp(returns, ~upper)
        a2 = _masked_alp(returns, upper)
        score = np.where(valid, c1 * c2 * np.abs(a1 - a2), -1.0)
        best = int(np.argmax(score))
        dim, t = int(dims[best]), float(thr[best])
        lo_high = reg.high.copy()
        lo_high[dim] = t
        hi_low = reg.low.copy()
        hi_low[dim] = t
        mask = upper[:, best]
        cap = self.max_region_size
        child1 = _Region(reg.low.copy(), lo_high, rid, cap, self._dim)
        child2 = _Region(hi_low, reg.high.copy(), rid, cap, self._dim)
        child1.set_points(tasks[~mask], returns[~mask])
        child2.set_points(tasks[mask], returns[mask])
        k = len(self._regions)
        self._regions.extend([child1, child2])
        reg.dim, reg.threshold, reg.children = dim, t, (k, k + 1)
        self._n_splits += 1
        self._split_log.append([float(self._count), float(rid), float(dim), t])

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        regs = self._regions
        path = []
        rid = 0
        while True:
            reg = regs[rid]
            reg.add(task, episodic_return)
            path.append(rid)
            if reg.children is None:
                break
            rid = reg.children[1] if task[reg.dim] >= reg.threshold else reg.children[0]
        self._count += 1
        split = False
        if regs[rid].size >= self.max_region_size:
            before = len(regs)
            self._split_or_flush(rid)
            split = len(regs) != before
        for p in path:
            regs[p].alp = regs[p].compute_alp()
        if split:
            self._refresh_sampling_set()
        else:
            pos = self._sample_pos
            vec = self._alp_vec
            for p in path:
                j = pos.get(p)
                if j is not None:
                    vec[j] = regs[p].alp

    def _route(self, tasks: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """Every region with the (ascending) indices of the tasks that pass through it."""
        regs = self._regions
        out = []
        stack = [(0, np.arange(tasks.shape[0]))]
        while stack:
            rid, idx = stack.pop()
            out.append((rid, idx))
            reg = regs[rid]
            if reg.children is not None:
                up = tasks[idx, reg.dim] >= reg.threshold
                hi, lo = idx[up], idx[~up]
                if lo.size:
                    stack.append((reg.children[0], lo))
                if hi.size:
                    stack.append((reg.children[1], hi))
        return out

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        """Vectorised between split attempts: the batch is routed through the tree, the pairs
        up to the next leaf reaching ``max_region_size`` are appended in bulk, that leaf is
        split (or flushed) exactly as :meth:`_update` would, and the rest is routed again."""
        regs = self._regions
        cap = self.max_region_size
        n = tasks.shape[0]
        touched: set[int] = set()
        i = 0
        n_regions = len(regs)
        while i < n:
            seg_t, seg_r = tasks[i:], returns[i:]
            routes = self._route(seg_t)
            last = seg_t.shape[0] - 1
            trigger_leaf = -1
            for rid, idx in routes:
                if regs[rid].children is None:
                    room = max(1, cap - regs[rid].size)
                    if idx.size >= room and idx[room - 1] < last + (trigger_leaf < 0):
                        last, trigger_leaf = int(idx[room - 1]), rid
            for rid, idx in routes:
                sel = idx[: np.searchsorted(idx, last, side="right")]
                if sel.size:
                    regs[rid].add_many(seg_t[sel], seg_r[sel])
                    touched.add(rid)
            self._count += last + 1
            i += last + 1
            if trigger_leaf >= 0:
                self._split_or_flush(trigger_leaf)
        for rid in touched:
            regs[rid].alp = regs[rid].compute_alp()
        if len(regs) != n_regions:
            self._refresh_sampling_set()
        else:
            pos, vec = self._sample_pos, self._alp_vec
            for rid in touched:
                j = pos.get(rid)
                if j is not None:
                    vec[j] = regs[rid].alp

    # ------------------------------------------------------------------ sampling
    def _choose(self, u: np.ndarray | float) -> np.ndarray:
        """Positions (in the sampling set) chosen proportionally to ALP for uniforms ``u``."""
        alp = self._alp_vec
        total = alp.sum()
        k = alp.shape[0]
        if not total > 0:
            return np.minimum((np.asarray(u) * k).astype(np.int64), k - 1)
        cum = np.cumsum(alp) / total
        return np.minimum(np.searchsorted(cum, u, side="right"), k - 1)

    def _mutated(self, pos: int) -> np.ndarray:
        reg = self._regions[int(self._sample_ids[pos])]
        if reg.size == 0:
            return reg.low + self.rng.random(self._dim) * (reg.high - reg.low)
        worst = reg.point_tasks()[int(np.argmin(reg.point_returns()))]
        x = worst + self._sigma * self.rng.standard_normal(self._dim)
        return np.clip(x, reg.low, reg.high)

    def _sample(self) -> np.ndarray:
        rng = self.rng
        u = rng.random()
        if u < self.random_task_ratio:
            return self._low + rng.random(self._dim) * self._span
        pos = int(self._choose(rng.random()))
        if u < self.random_task_ratio + self.mutation_ratio:
            return self._mutated(pos)
        lo, hi = self._lows[pos], self._highs[pos]
        return lo + rng.random(self._dim) * (hi - lo)

    def _sample_many(self, n: int) -> np.ndarray:
        rng = self.rng
        d = self._dim
        u = rng.random(n)
        pos = self._choose(rng.random(n))
        lo, hi = self._lows[pos], self._highs[pos]
        out = lo + rng.random((n, d)) * (hi - lo)
        uni = u < self.random_task_ratio
        out[uni] = self._low + rng.random((int(uni.sum()), d)) * self._span
        mut = ~uni & (u < self.random_task_ratio + self.mutation_ratio)
        if mut.any():
            idx = np.flatnonzero(mut)
            worst = np.empty((idx.size, d))
            has = np.ones(idx.size, dtype=bool)
            for p in np.unique(pos[idx]):
                reg = self._regions[int(self._sample_ids[p])]
                sel = pos[idx] == p
                if reg.size == 0:
                    has[sel] = False
                else:
                    worst[sel] = reg.point_tasks()[int(np.argmin(reg.point_returns()))]
            x = worst + self._sigma * rng.standard_normal((idx.size, d))
            x = np.clip(x, lo[idx], hi[idx])
            out[idx[has]] = x[has]
        return out

    # ------------------------------------------------------------------ introspection
    def regions(self) -> list[dict[str, Any]]:
        """Every region, in creation order (index 0 is the root box)::

            {"low": (d,), "high": (d,), "alp": float, "n_points": int, "leaf": bool,
             "parent": int (-1 for the root), "split_dim": int (-1 for a leaf),
             "threshold": float | None, "children": [i, j] | None}
        """
        out = []
        for r in self._regions:
            out.append(
                {
                    "low": r.low.copy(),
                    "high": r.high.copy(),
                    "alp": float(r.alp),
                    "n_points": int(r.size),
                    "leaf": r.children is None,
                    "parent": int(r.parent),
                    "split_dim": int(r.dim),
                    "threshold": None if r.children is None else float(r.threshold),
                    "children": None if r.children is None else list(r.children),
                }
            )
        return out

    def region_points(self, index: int) -> dict[str, np.ndarray]:
        """The pairs region ``index`` holds, oldest first: ``tasks`` ``(n, d)``, ``returns``
        ``(n,)`` (after ``return_bounds``)."""
        if not 0 <= index < len(self._regions):
            raise ValueError(f"index must be in [0, {len(self._regions) - 1}]; got {index}")
        r = self._regions[index]
        return {"tasks": r.point_tasks().copy(), "returns": r.point_returns().copy()}

    def split_history(self) -> np.ndarray:
        """One row per split: (update count, region index, dimension, threshold); ``(s, 4)``."""
        return np.asarray(self._split_log, dtype=np.float64).reshape(-1, 4)

    def snapshot(self) -> dict[str, Any]:
        """Plain data for plots: ``kind``, ``n_updates``, ``n_splits``, ``n_flushes``,
        ``lows``/``highs`` ``(R, d)``, ``alp`` ``(R,)``, ``leaf`` ``(R,)`` bool, ``n_points``
        ``(R,)`` for all ``R`` regions, ``probabilities`` ``(R,)`` (chance of each region when
        sampling by ALP; 0 for regions outside the sampling set), ``regions`` (as
        :meth:`regions`) and ``splits`` (as :meth:`split_history`)."""
        regs = self._regions
        probs = np.zeros(len(regs))
        alp = self._alp_vec
        p = alp / alp.sum() if alp.sum() > 0 else np.full(alp.shape[0], 1.0 / alp.shape[0])
        probs[self._sample_ids] = p
        return {
            "kind": self.name,
            "n_updates": int(self._count),
            "n_splits": int(self._n_splits),
            "n_flushes": int(self._n_flushes),
            "lows": np.stack([r.low for r in regs]),
            "highs": np.stack([r.high for r in regs]),
            "alp": np.array([r.alp for r in regs]),
            "leaf": np.array([r.children is None for r in regs]),
            "n_points": np.array([r.size for r in regs], dtype=np.int64),
            "probabilities": probs,
            "regions": self.regions(),
            "splits": self.split_history(),
        }

    # ------------------------------------------------------------------ state
    _KEYS = frozenset(
        {"count", "n_splits", "n_flushes", "splits", "lows", "highs", "parent", "split_dim",
         "threshold", "sizes", "tasks", "returns"}
    )

    def _get_state(self) -> dict[str, Any]:
        regs = self._regions
        return {
            "count": int(self._count),
            "n_splits": int(self._n_splits),
            "n_flushes": int(self._n_flushes),
            "splits": self.split_history(),
            "lows": np.stack([r.low for r in regs]),
            "highs": np.stack([r.high for r in regs]),
            "parent": np.array([r.parent for r in regs], dtype=np.int64),
            "split_dim": np.array([r.dim for r in regs], dtype=np.int64),
            "threshold": np.array([r.threshold for r in regs]),
            "sizes": np.array([r.size for r in regs], dtype=np.int64),
            "tasks": np.concatenate([r.point_tasks() for r in regs]).reshape(-1, self._dim),
            "returns": np.concatenate([r.point_returns() for r in regs]),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self._dim
        lows = np.asarray(state["lows"], dtype=np.float64)
        highs = np.asarray(state["highs"], dtype=np.float64)
        parent = np.asarray(state["parent"], dtype=np.int64).reshape(-1)
        split_dim = np.asarray(state["split_dim"], dtype=np.int64).reshape(-1)
        threshold = np.asarray(state["threshold"], dtype=np.float64).reshape(-1)
        sizes = np.asarray(state["sizes"], dtype=np.int64).reshape(-1)
        tasks = np.asarray(state["tasks"], dtype=np.float64)
        returns = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        splits = np.asarray(state["splits"], dtype=np.float64)
        count, n_splits, n_flushes = int(state["count"]), int(state["n_splits"]), int(state["n_flushes"])
        n_reg = lows.shape[0] if lows.ndim == 2 else -1
        if n_reg < 1 or lows.shape != (n_reg, d) or highs.shape != (n_reg, d):
            raise ValueError(f"lows and highs must have shape (R, {d}); got {lows.shape}, {highs.shape}")
        if not all(a.shape == (n_reg,) for a in (parent, split_dim, threshold, sizes)):
            raise ValueError(f"parent, split_dim, threshold and sizes must have {n_reg} entries")
        if n_reg != 1 + 2 * n_splits or splits.shape != (n_splits, 4):
            raise ValueError(f"{n_reg} regions and {n_splits} splits do not match")
        if np.any(sizes < 0) or np.any(sizes > self.max_region_size):
            raise ValueError(f"region sizes must be in [0, {self.max_region_size}]")
        if tasks.shape != (int(sizes.sum()), d) or returns.shape != (int(sizes.sum()),):
            raise ValueError(
                f"tasks and returns must hold sum(sizes) = {int(sizes.sum())} pairs; got "
                f"{tasks.shape} and {returns.shape}"
            )
        if not (np.all(np.isfinite(tasks)) and np.all(np.isfinite(returns))):
            raise ValueError("region tasks and returns must be finite")
        if not (np.array_equal(lows[0], self._low) and np.array_equal(highs[0], self._high)):
            raise ValueError("region 0 must be the whole task space")
        if parent[0] != -1 or np.any(split_dim < -1) or np.any(split_dim >= d):
            raise ValueError("region tree is inconsistent (root parent or split dimensions)")
        if min(count, n_splits, n_flushes) < 0:
            raise ValueError("count, n_splits and n_flushes must be >= 0")
        if not (np.all(np.isfinite(lows)) and np.all(np.isfinite(highs))
                and np.all(np.isfinite(threshold)) and np.all(np.isfinite(splits))):
            raise ValueError("region bounds, thresholds and the split log must be finite")
        if np.any(lows > highs) or np.any(lows < self._low) or np.any(highs > self._high):
            raise ValueError("every region must be a box [low, high] inside the task space")
        regs: list[_Region] = []
        offset = 0
        for i in range(n_reg):
            r = _Region(lows[i].copy(), highs[i].copy(), int(parent[i]), self.max_region_size, d)
            n = int(sizes[i])
            pts = tasks[offset : offset + n]
            if n and (np.any(pts < lows[i]) or np.any(pts > highs[i])):
                raise ValueError(f"region {i} holds tasks outside its bounds")
            r.set_points(pts, returns[offset : offset + n])
            offset += n
            regs.append(r)
        for i in range(1, n_reg):
            p = int(parent[i])
            if not 0 <= p < i:
                raise ValueError(f"region {i} has an invalid parent {p}")
        for i in range(n_reg):
            kids = np.flatnonzero(parent == i)
            if split_dim[i] >= 0:
                if kids.shape[0] != 2 or kids[1] != kids[0] + 1:
                    raise ValueError(f"region {i} is split but does not have two children")
                k, t = int(split_dim[i]), float(threshold[i])
                if not lows[i, k] <= t <= highs[i, k]:
                    raise ValueError(f"region {i}: threshold {t} is outside its range on "
                                     f"dimension {k}, [{lows[i, k]}, {highs[i, k]}]")
                a, b = int(kids[0]), int(kids[1])
                want_a_high, want_b_low = highs[i].copy(), lows[i].copy()
                want_a_high[k] = want_b_low[k] = t
                if not (np.array_equal(lows[a], lows[i]) and np.array_equal(highs[a], want_a_high)
                        and np.array_equal(lows[b], want_b_low)
                        and np.array_equal(highs[b], highs[i])):
                    raise ValueError(f"region {i}: its children are not its two halves at the "
                                     f"threshold {t} on dimension {k}")
                regs[i].dim, regs[i].threshold = int(split_dim[i]), float(threshold[i])
                regs[i].children = (int(kids[0]), int(kids[1]))
            elif kids.shape[0]:
                raise ValueError(f"region {i} is a leaf but has children")
        self._regions = regs
        self._count = count
        self._n_splits = n_splits
        self._n_flushes = n_flushes
        self._split_log = [list(map(float, row)) for row in splits]
        self._refresh_sampling_set()


def _masked_alp(returns: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Region ALP of the pairs selected by each column of ``mask`` (``(n, m)``), oldest first:
    ``|mean(older half) - mean(newer floor(c/2))|``, 0 for fewer than 2 pairs. Shape ``(m,)``."""
    c = mask.sum(axis=0)
    h = c // 2
    from_end = np.cumsum(mask[::-1], axis=0)[::-1]  # rank of each selected pair from the newest
    newer = mask & (from_end <= h[None, :])
    older = mask & ~newer
    r = returns[:, None]
    s_new = (r * newer).sum(axis=0)
    s_old = (r * older).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        alp = np.abs(s_old / (c - h) - s_new / h)
    return np.where(c >= 2, alp, 0.0)
