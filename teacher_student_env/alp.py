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
            self._tree = cKDTree(self._tasks[: self._n].copy())
            self._n_tree = self._n

    def _nearest_in_tree(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index and squared distance (numpy formula) of each query's nearest tree point."""
        m = queries.shape[0]
        if self._tree is None or self._n_tree == 0:
            return np.full(m, -1, dtype=np.int64), np.full(m, np.inf)
        _, idx = self._tree.query(queries, k=1)
        idx = np.asarray(idx, dtype=np.int64).reshape(m)
        diff = self._tasks[idx] - queries
        return idx, np.einsum("ij,ij->i", diff, diff)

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
            _, t_idx = self._tree.query(q, k=1)
            diff = self._tasks[t_idx] - q
            best_d2 = np.einsum("ij,ij->i", diff, diff)[0]
            best = int(t_idx[0])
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
        self._n_tree = n_tree
        self._tree = cKDTree(self._tasks[:n_tree].copy()) if n_tree else None
