"""Absolute learning progress (ALP) from a nearest-neighbour database of (task, return).

For a new pair ``(p_new, r_new)``, ALP is ``|r_new - r_old|`` where ``r_old`` is the return
of the closest earlier task (Euclidean distance over ALL earlier tasks; paper, Sec. 3).
The first task has no neighbour and gets ALP 0.

:class:`NearestNeighbourALP` keeps the database incrementally: a ``scipy.spatial.cKDTree``
over the older tasks plus a brute-force buffer of the newest ones; the tree is rebuilt when
the buffer grows past ``max(min_buffer, buffer_factor * sqrt(n))``, so that inserts cost
amortised ``O(sqrt(n) log n)`` and queries ``O(log n + sqrt(n))``. The nearest neighbour is
decided with one distance formula everywhere (ties go to the earliest task), so
:meth:`add_many` gives exactly the values of the same pairs added one by one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["NearestNeighbourALP"]


class NearestNeighbourALP:
    """Incremental nearest-neighbour ALP over ``d``-dimensional tasks.

    Parameters
    ----------
    dim:
        Task dimension ``d``.
    min_buffer, buffer_factor:
        Rebuild schedule of the KD-tree (see module docstring). They change speed only,
        never results.
    """

    def __init__(self, dim: int, *, min_buffer: int = 256, buffer_factor: float = 4.0) -> None:
        if dim < 1:
            raise ValueError(f"dim must be >= 1; got {dim}")
        self.dim = int(dim)
        self.min_buffer = int(min_buffer)
        self.buffer_factor = float(buffer_factor)
        self._tasks = np.empty((1024, self.dim))
        self._returns = np.empty(1024)
        self._n = 0
        self._tree: cKDTree | None = None
        self._n_tree = 0

    def __len__(self) -> int:
        return self._n

    @property
    def tasks(self) -> np.ndarray:
        """All tasks so far, shape ``(n, d)`` (a read-only view)."""
        v = self._tasks[: self._n]
        v.flags.writeable = False
        return v

    @property
    def returns(self) -> np.ndarray:
        """All returns so far, shape ``(n,)`` (a read-only view)."""
        v = self._returns[: self._n]
        v.flags.writeable = False
        return v

    # ------------------------------------------------------------------ internals
    def _grow(self, extra: int) -> None:
        need = self._n + extra
        if need <= self._tasks.shape[0]:
            return
        cap = max(need, 2 * self._tasks.shape[0])
        t = np.empty((cap, self.dim))
        t[: self._n] = self._tasks[: self._n]
        r = np.empty(cap)
        r[: self._n] = self._returns[: self._n]
        self._tasks, self._returns = t, r
        self._tasks.flags.writeable = True

    def _buffer_limit(self) -> int:
        return max(self.min_buffer, int(self.buffer_factor * math.sqrt(max(self._n_tree, 1))))

    def _maybe_rebuild(self) -> None:
        if self._n - self._n_tree >= self._buffer_limit():
            self._build_tree(self._n)

    def _build_tree(self, n_tree: int) -> None:
        """KD-tree over the first ``n_tree`` tasks."""
        self._n_tree = n_tree
        self._tree = cKDTree(self._tasks[:n_tree].copy()) if n_tree else None

    def _nearest_in_tree(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index and squared distance (numpy formula) of each query's nearest tree point."""
        m = queries.shape[0]
        if self._tree is None or self._n_tree == 0:
            return np.full(m, -1, dtype=np.int64), np.full(m, np.inf)
        return self._tree_nearest(queries)

    def _tree_nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest tree point of each query by the numpy distance formula, earliest on ties.

        The tree breaks exact ties (repeated tasks, equidistant ones) any way it likes, so a
        tie between the two nearest is resolved over the tie's ball by (numpy squared
        distance, index): ties go to the earliest task, as in the brute-force buffer.
        """
        assert self._tree is not None
        m = queries.shape[0]
        k = min(2, self._n_tree)
        dist, idx = self._tree.query(queries, k=k)
        idx = np.asarray(idx, dtype=np.int64).reshape(m, k)[:, 0].copy()
        diff = self._tasks[idx] - queries
        d2 = np.einsum("ij,ij->i", diff, diff)
        if k == 2:
            dist = np.asarray(dist).reshape(m, 2)
            for i in np.flatnonzero(dist[:, 1] <= dist[:, 0] * (1 + 1e-12)):
                idx[i], d2[i] = self._resolve_tie(queries[i], float(dist[i, 0]))
        return idx, d2

    def _resolve_tie(self, q: np.ndarray, dist: float) -> tuple[int, float]:
        """Earliest tree point at the smallest numpy squared distance within ``dist``."""
        assert self._tree is not None
        cand = np.asarray(self._tree.query_ball_point(q, dist * (1 + 1e-9) + 1e-300), dtype=np.int64)
        dc = self._tasks[cand] - q
        dc2 = np.einsum("ij,ij->i", dc, dc)
        best = dc2.min()
        return int(cand[dc2 == best].min()), float(best)

    def _tree_nearest_one(self, q: np.ndarray) -> tuple[int, float]:
        """:meth:`_tree_nearest` for one query ``q`` of shape ``(1, d)`` (fewer numpy calls)."""
        assert self._tree is not None
        if self._n_tree < 2:
            idx = 0
        else:
            dist, t_idx = self._tree.query(q[0], k=2)
            if dist[1] <= dist[0] * (1 + 1e-12):
                return self._resolve_tie(q[0], float(dist[0]))
            idx = int(t_idx[0])
        diff = self._tasks[idx : idx + 1] - q
        return idx, float(np.einsum("ij,ij->i", diff, diff)[0])

    def _chunk(self, tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
        """Query then insert a chunk that fits before the next rebuild."""
        m = tasks.shape[0]
        t_idx, t_d2 = self._nearest_in_tree(tasks)
        # Brute force over the buffer (tasks added since the last rebuild) and the chunk itself.
        start = self._n_tree
        self._tasks[self._n : self._n + m] = tasks
        self._returns[self._n : self._n + m] = returns
        cand = self._tasks[start : self._n + m]  # (b + m, d)
        diff = tasks[:, None, :] - cand[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)  # (m, b + m)
        b = self._n - start
        # chunk item i may only see buffer items and chunk items before it
        mask = np.arange(b + m)[None, :] >= (b + np.arange(m))[:, None]
        d2[mask] = np.inf
        if b + m > 0:
            j = np.argmin(d2, axis=1)
            b_d2 = d2[np.arange(m), j]
            b_idx = start + j
        else:
            b_d2 = np.full(m, np.inf)
            b_idx = np.full(m, -1)
        use_tree = t_d2 <= b_d2  # ties go to the older (tree) point
        nn = np.where(use_tree, t_idx, b_idx)
        alp = np.where(nn >= 0, np.abs(returns - self._returns[np.maximum(nn, 0)]), 0.0)
        self._n += m
        return alp

    # ------------------------------------------------------------------ public API
    def nearest(self, tasks: np.ndarray) -> np.ndarray:
        """Index of each query's nearest stored task (shape ``(m,)``; -1 when empty)."""
        q = np.atleast_2d(np.asarray(tasks, dtype=np.float64))
        t_idx, t_d2 = self._nearest_in_tree(q)
        start = self._n_tree
        if self._n > start:
            cand = self._tasks[start : self._n]
            diff = q[:, None, :] - cand[None, :, :]
            d2 = np.einsum("ijk,ijk->ij", diff, diff)
            j = np.argmin(d2, axis=1)
            b_d2 = d2[np.arange(q.shape[0]), j]
            return np.where(t_d2 <= b_d2, t_idx, start + j)
        return t_idx

    def add(self, task: np.ndarray, episodic_return: float) -> float:
        """ALP of ``(task, return)`` against all earlier pairs; then store the pair.

        A fast path for one pair: the same distance formulas and tie rules as
        :meth:`add_many` (so the two give identical values), without the batch machinery.
        """
        q = np.asarray(task, dtype=np.float64).reshape(1, self.dim)
        r = float(episodic_return)
        n = self._n
        if n + 1 > self._tasks.shape[0]:
            self._grow(1)
        start = self._n_tree
        best = -1
        if self._tree is not None and start > 0:
            best, best_d2 = self._tree_nearest_one(q)
        if n > start:
            diff = q[:, None, :] - self._tasks[start:n][None, :, :]
            d2 = np.einsum("ijk,ijk->ij", diff, diff)[0]
            j = int(d2.argmin())
            if best < 0 or not best_d2 <= d2[j]:  # ties go to the older (tree) point
                best = start + j
        alp = abs(r - float(self._returns[best])) if best >= 0 else 0.0
        self._tasks[n] = q[0]
        self._returns[n] = r
        self._n = n + 1
        if self._n - start >= self._buffer_limit():
            self._maybe_rebuild()
        return alp

    def add_many(self, tasks: np.ndarray, returns: Any) -> np.ndarray:
        """ALP of each pair in order (each against all earlier ones, batch included)."""
        tasks = np.asarray(tasks, dtype=np.float64).reshape(-1, self.dim)
        returns = np.asarray(returns, dtype=np.float64).reshape(-1)
        out = np.empty(tasks.shape[0])
        self._grow(tasks.shape[0])
        i = 0
        while i < tasks.shape[0]:
            room = self._buffer_limit() - (self._n - self._n_tree)
            # keep the (m, b + m) distance matrix small
            m = max(1, min(room, tasks.shape[0] - i, 512))
            out[i : i + m] = self._chunk(tasks[i : i + m], returns[i : i + m])
            i += m
            self._maybe_rebuild()
        return out

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """Plain data: the stored tasks and returns (the tree is rebuilt on load)."""
        return {
            "tasks": self._tasks[: self._n].copy(),
            "returns": self._returns[: self._n].copy(),
            "n_tree": int(self._n_tree),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        tasks = np.asarray(state["tasks"], dtype=np.float64).reshape(-1, self.dim)
        returns = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        n_tree = int(state["n_tree"])
        if returns.shape[0] != tasks.shape[0] or not 0 <= n_tree <= tasks.shape[0]:
            raise ValueError("ALP database: tasks, returns and n_tree are inconsistent")
        self._tasks = np.empty((max(1024, tasks.shape[0] * 2), self.dim))
        self._returns = np.empty(self._tasks.shape[0])
        self._n = tasks.shape[0]
        self._tasks[: self._n] = tasks
        self._returns[: self._n] = returns
        self._build_tree(n_tree)
