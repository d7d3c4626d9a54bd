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

KD-trees degrade to slow brute force beyond about ten dimensions (toy spaces with irrelevant
dimensions, Hexagon Tracks). There (``method="auto"`` picks it for ``dim > 8``) the database is
searched exhaustively with matrix products instead: squared distances
``|x|^2 - 2 x.q + |q|^2`` for a whole batch of queries in one BLAS call, which bound the exact
(difference-formula) distance within a rounding tolerance; the few candidates within that
tolerance of the minimum are then re-measured with the same difference formula as everywhere
else. The result is the same neighbour, ties included, as the tree method.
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
    method:
        ``"kdtree"`` (tree plus buffer), ``"matmul"`` (exhaustive search by matrix products,
        for high dimensions) or ``"auto"`` (``"kdtree"`` for ``dim <= 8``, else ``"matmul"``).
        Speed only: both give identical values.
    """

    #: ``method="auto"`` uses the KD-tree up to this dimension
    KDTREE_MAX_DIM = 8

    def __init__(
        self,
        dim: int,
        *,
        min_buffer: int = 256,
        buffer_factor: float = 4.0,
        method: str = "auto",
    ) -> None:
        if dim < 1:
            raise ValueError(f"dim must be >= 1; got {dim}")
        if method not in ("auto", "kdtree", "matmul"):
            raise ValueError(f"method must be 'auto', 'kdtree' or 'matmul'; got {method!r}")
        self.dim = int(dim)
        self.min_buffer = int(min_buffer)
        self.buffer_factor = float(buffer_factor)
        if method == "auto":
            method = "kdtree" if self.dim <= self.KDTREE_MAX_DIM else "matmul"
        self.method = method
        self._tasks = np.empty((1024, self.dim))
        self._sqnorms = np.empty(1024)  # |x|^2 of each stored task (matmul method)
        # matmul method: rows [-x, |x|^2 / 2], so that [q, 1] . row = |x - q|^2 / 2 - |q|^2 / 2
        self._aug = np.empty((1024 if self.method == "matmul" else 0, self.dim + 1))
        self._returns = np.empty(1024)
        self._n = 0
        self._tree: cKDTree | None = None
        self._tree_rows = np.empty(0, dtype=np.int64)  # global index of each tree point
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
        q = np.empty(cap)
        q[: self._n] = self._sqnorms[: self._n]
        if self.method == "matmul":
            a = np.empty((cap, self.dim + 1))
            a[: self._n] = self._aug[: self._n]
            self._aug = a
        self._tasks, self._returns, self._sqnorms = t, r, q
        self._tasks.flags.writeable = True

    def _store(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        """Append pairs (capacity already grown)."""
        n, m = self._n, tasks.shape[0]
        self._tasks[n : n + m] = tasks
        self._returns[n : n + m] = returns
        if self.method == "matmul":
            self._sqnorms[n : n + m] = np.einsum("ij,ij->i", tasks, tasks)
            self._aug[n : n + m, :-1] = -tasks
            self._aug[n : n + m, -1] = 0.5 * self._sqnorms[n : n + m]
        self._n = n + m

    # Rows of the database compared per matrix product (keeps the (m, block) block in cache).
    _MATMUL_BLOCK = 1024

    def _matmul_nearest(self, queries: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """Nearest stored task of each query among the first ``visible[i]`` tasks.

        Exhaustive: ``(|x|^2 - 2 x.q) / 2`` by blocks of matrix products differs from half the
        difference formula's squared distance (less the constant ``|q|^2 / 2``) by at most
        ``tol`` (rounding of both formulas: a few ``(d + 2) * eps * (|x| + |q|)^2``). Every
        task within ``2 tol`` of the smallest value is a candidate (a first pass finds each
        block's minimum, a second one lists the candidates of the blocks that can hold one),
        and the candidates are re-measured with the difference formula (earliest index on
        ties), so the answer is the one the other paths give.
        Returns indices, ``-1`` where nothing is visible.
        """
        m = queries.shape[0]
        out = np.full(m, -1, dtype=np.int64)
        n = int(visible.max()) if m else 0
        if n == 0:
            return out
        qq = np.einsum("ij,ij->i", queries, queries)
        xmax = float(np.sqrt(self._sqnorms[:n].max()))
        eps = np.finfo(np.float64).eps
        # half the squared distance, less |q|^2 / 2: v = |x|^2 / 2 - x.q, from one product
        # [q, 1] . [-x, |x|^2 / 2]; its rounding error is at most tol (in these units)
        tol = 4.0 * (self.dim + 2) * eps * (xmax + np.sqrt(qq)) ** 2 + 1e-300
        q_aug = np.empty((m, self.dim + 1))
        q_aug[:, :-1] = queries
        q_aug[:, -1] = 1.0
        block = self._MATMUL_BLOCK
        first_hidden = int(visible.min())

        def block_values(rows: np.ndarray | None, lo: int, hi: int) -> np.ndarray:
            """v of the queries ``rows`` (None: all) against tasks ``lo:hi``; inf where hidden."""
            qa, vis = (q_aug, visible) if rows is None else (q_aug[rows], visible[rows])
            v = qa @ self._aug[lo:hi].T  # (len(rows), hi - lo)
            if hi > first_hidden:  # some queries may not see some of these tasks
                v[vis[:, None] <= np.arange(lo, hi)[None, :]] = np.inf
            return v

        # pass 1: each query's smallest value per block (one product and one min per block)
        starts = range(0, n, block)
        block_min = np.empty((m, len(starts)))
        for b, lo in enumerate(starts):
            block_min[:, b] = block_values(None, lo, min(n, lo + block)).min(axis=1)
        best = block_min.min(axis=1)
        limit = np.where(np.isfinite(best), best + 2.0 * tol, -np.inf)
        # pass 2: only the (query, block) pairs that can hold a candidate, usually one a query
        hit_q, hit_b = np.nonzero(block_min <= limit[:, None])
        cand_q: list[np.ndarray] = []
        cand_j: list[np.ndarray] = []
        for b in np.unique(hit_b):
            rows = hit_q[hit_b == b]
            lo = int(b) * block
            v = block_values(rows, lo, min(n, lo + block))
            qi, jj = np.nonzero(v <= limit[rows, None])
            cand_q.append(rows[qi])
            cand_j.append(jj + lo)
        if not cand_q:
            return out
        qi = np.concatenate(cand_q)
        jj = np.concatenate(cand_j)
        diff = self._tasks[jj] - queries[qi]
        exact = np.einsum("ij,ij->i", diff, diff)
        order = np.lexsort((jj, exact, qi))  # by query, then distance, then index
        qi, jj = qi[order], jj[order]
        first = np.ones(qi.shape[0], dtype=bool)
        first[1:] = qi[1:] != qi[:-1]
        out[qi[first]] = jj[first]
        return out

    def _matmul_add_many(self, tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
        """:meth:`add_many` for the matmul method: each pair sees all earlier pairs."""
        m = tasks.shape[0]
        out = np.empty(m)
        for lo in range(0, m, 256):  # bounded (chunk, block) products
            hi = min(m, lo + 256)
            n0 = self._n
            self._store(tasks[lo:hi], returns[lo:hi])
            nn = self._matmul_nearest(tasks[lo:hi], n0 + np.arange(hi - lo))
            prev = self._returns[np.maximum(nn, 0)]
            out[lo:hi] = np.where(nn >= 0, np.abs(returns[lo:hi] - prev), 0.0)
        return out

    def _buffer_limit(self) -> int:
        return max(self.min_buffer, int(self.buffer_factor * math.sqrt(max(self._n_tree, 1))))

    def _maybe_rebuild(self) -> None:
        if self._n - self._n_tree >= self._buffer_limit():
            self._build_tree(self._n)

    def _build_tree(self, n_tree: int) -> None:
        """KD-tree over the distinct tasks among the first ``n_tree``, each at its earliest index.

        Repeated tasks (a teacher's samples clipped to a corner of the box, for example) are
        stored once in the tree, as their first occurrence: the earliest-index rule needs no
        other copy, and ties among thousands of copies would make every query slow. Rebuilds
        are incremental: the rows since the last build are checked against the old tree.
        """
        old = self._tree_rows if self._tree is not None and n_tree >= self._n_tree else None
        start = self._n_tree if old is not None else 0
        new = np.arange(start, n_tree, dtype=np.int64)
        if new.size and old is not None:
            dist, i = self._tree.query(self._tasks[start:n_tree], k=1)
            seen = (dist == 0) & np.all(self._tasks[old[i]] == self._tasks[start:n_tree], axis=1)
            new = new[~seen]
        if new.size:
            _, first = np.unique(self._tasks[new], axis=0, return_index=True)
            new = new[np.sort(first)]
        rows = new if old is None else np.concatenate([old, new])
        self._n_tree = n_tree
        self._tree_rows = rows
        self._tree = cKDTree(self._tasks[rows]) if rows.size else None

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
        k = min(2, self._tree_rows.size)
        dist, idx = self._tree.query(queries, k=k)
        idx = self._tree_rows[np.asarray(idx, dtype=np.int64).reshape(m, k)[:, 0]]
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
        ball = np.asarray(self._tree.query_ball_point(q, dist * (1 + 1e-9) + 1e-300), dtype=np.int64)
        cand = self._tree_rows[ball]
        dc = self._tasks[cand] - q
        dc2 = np.einsum("ij,ij->i", dc, dc)
        best = dc2.min()
        return int(cand[dc2 == best].min()), float(best)

    def _tree_nearest_one(self, q: np.ndarray) -> tuple[int, float]:
        """:meth:`_tree_nearest` for one query ``q`` of shape ``(1, d)`` (fewer numpy calls)."""
        assert self._tree is not None
        if self._tree_rows.size < 2:
            idx = int(self._tree_rows[0])
        else:
            dist, t_idx = self._tree.query(q[0], k=2)
            if dist[1] <= dist[0] * (1 + 1e-12):
                return self._resolve_tie(q[0], float(dist[0]))
            idx = int(self._tree_rows[t_idx[0]])
        diff = self._tasks[idx : idx + 1] - q
        return idx, float(np.einsum("ij,ij->i", diff, diff)[0])

    def _chunk(self, tasks: np.ndarray, returns: np.ndarray) -> np.ndarray:
        """Query then insert a chunk that fits before the next rebuild."""
        m = tasks.shape[0]
        t_idx, t_d2 = self._nearest_in_tree(tasks)
        # Brute force over the buffer (tasks added since the last rebuild) and the chunk itself.
        start = self._n_tree
        n0 = self._n
        self._store(tasks, returns)
        self._n = n0  # counted below, once the chunk's own neighbours are known
        cand = self._tasks[start : n0 + m]  # (b + m, d)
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
        if q.shape[1] != self.dim:
            raise ValueError(f"tasks must have shape (m, {self.dim}); got {np.shape(tasks)}")
        if self.method == "matmul":
            return self._matmul_nearest(q, np.full(q.shape[0], self._n))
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
        if self.method == "matmul":
            return float(self._matmul_add_many(q, np.array([r]))[0])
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
        if self.method == "matmul":
            return self._matmul_add_many(tasks, returns)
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
        self._sqnorms = np.empty(self._tasks.shape[0])
        self._aug = np.empty((self._tasks.shape[0] if self.method == "matmul" else 0, self.dim + 1))
        self._n = 0
        self._store(tasks, returns)
        self._tree, self._n_tree = None, 0
        self._tree_rows = np.empty(0, dtype=np.int64)
        if self.method == "matmul":
            self._n_tree = n_tree  # kept for the state; no tree is searched
        else:
            self._build_tree(n_tree)
