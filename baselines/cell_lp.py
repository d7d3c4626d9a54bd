"""Cell-LP: an epsilon-greedy learning-progress bandit over fixed cells (a reference teacher).

Not from the paper: the simplest teacher that follows learning progress, kept as a yardstick
so that results say how far the sophisticated teachers (RIAC, Covar-GMM, ALP-GMM) are from it.

1. The task space is cut into ``n_cells`` equal bins per dimension (on *every* dimension, the
   irrelevant ones included): ``n_cells ** d`` cells. Bins are closed on the left; the upper
   bound belongs to the last bin.
2. Each cell that received a task keeps its ``window`` most recent returns (oldest first). Its
   learning progress (LP) is ``|mean(newer half) - mean(older half)|`` (the newer half holds
   ``floor(n/2)`` of its ``n`` returns; 0 with fewer than 2), as RIAC's ALP of a region.
3. Sampling: with probability ``random_task_ratio`` (0.2), a task uniform in the whole space;
   otherwise a task uniform in the cell of highest LP (ties broken uniformly at random); when
   no visited cell has LP > 0, a uniform task.

State and cost: only visited cells are stored (sparse), ``O(window)`` floats each. Choosing the
cell is a scan over the visited cells, so the cost of one task grows linearly with their
number: at most ``min(n_cells ** d, episodes)``. With irrelevant dimensions almost every task
opens a new cell (5 cells on 12 dimensions: 244 million cells), no cell collects the two
returns an LP needs, and the teacher degenerates into Random while its per-task cost grows
with the episodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

__all__ = ["CellLP"]


class CellLP(Teacher):
    """Epsilon-greedy learning-progress bandit over a fixed grid of cells (see module doc).

    Parameters
    ----------
    task_space: bounded 1-D Box of ``d`` dimensions.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)``, returns mapped onto [0, 1] before the LP.
    n_cells: bins per dimension, int in [1, 1000] (default 5).
    window: recent returns kept per cell, int in [2, 100000] (default 20).
    random_task_ratio: probability of a uniform task, float in [0, 1] (default 0.2).
    """

    name = "cell-lp"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        n_cells: int = 5,
        window: int = 20,
        random_task_ratio: float = 0.2,
        **hyperparameters: Any,
    ) -> None:
        self.n_cells = check_int("n_cells", n_cells, 1, 1000)
        self.window = check_int("window", window, 2, 100_000)
        self.random_task_ratio = check_float("random_task_ratio", random_task_ratio, 0.0, 1.0)
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self._low = self.task_space.low.astype(np.float64)
        self._span = (self.task_space.high - self.task_space.low).astype(np.float64)
        self._reset_cells()

    # ------------------------------------------------------------------ cells
    def _reset_cells(self) -> None:
        d = self._low.shape[0]
        self._index: dict[tuple[int, ...], int] = {}
        self._cells = np.zeros((0, d), dtype=np.int64)  # (m, d) visited cells, first visit first
        self._returns = np.zeros((0, self.window))  # (m, window) oldest first, left-aligned
        self._n = np.zeros(0, dtype=np.int64)  # (m,) returns held (<= window)
        self._lp = np.zeros(0)  # (m,)

    def _cell_of(self, task: np.ndarray) -> np.ndarray:
        span = np.where(self._span > 0, self._span, 1.0)
        idx = np.floor((task - self._low) / span * self.n_cells).astype(np.int64)
        return np.clip(idx, 0, self.n_cells - 1)

    def _row(self, cell: np.ndarray) -> int:
        key = tuple(cell.tolist())
        row = self._index.get(key)
        if row is None:
            row = len(self._index)
            self._index[key] = row
            if row >= self._cells.shape[0]:  # grow the arrays geometrically
                cap = max(16, 2 * self._cells.shape[0])
                self._cells = _grow(self._cells, cap)
                self._returns = _grow(self._returns, cap)
                self._n = _grow(self._n, cap)
                self._lp = _grow(self._lp, cap)
            self._cells[row] = cell
        return row

    @property
    def n_visited(self) -> int:
        """Number of cells that received at least one task (the state's size)."""
        return len(self._index)

    # ------------------------------------------------------------------ hooks
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        row = self._row(self._cell_of(task))
        n, w = int(self._n[row]), self.window
        buf = self._returns[row]
        if n == w:
            buf[:-1] = buf[1:]
            buf[-1] = episodic_return
        else:
            buf[n] = episodic_return
            n += 1
            self._n[row] = n
        self._lp[row] = _lp(buf[:n])

    def _sample(self) -> np.ndarray:
        d = self._low.shape[0]
        m = self.n_visited
        if self.rng.random() < self.random_task_ratio or m == 0:
            return self._low + self.rng.random(d) * self._span
        lp = self._lp[:m]
        best = lp.max()
        if not best > 0:
            return self._low + self.rng.random(d) * self._span
        ties = np.flatnonzero(lp == best)
        row = int(ties[0] if ties.size == 1 else ties[self.rng.integers(ties.size)])
        u = (self._cells[row] + self.rng.random(d)) / self.n_cells
        return self._low + u * self._span

    def _get_state(self) -> dict[str, Any]:
        m = self.n_visited
        n = self._n[:m]
        flat = np.concatenate([self._returns[i, : n[i]] for i in range(m)]) if m else np.zeros(0)
        return {"cells": self._cells[:m].copy(), "n_returns": n.copy(), "returns": flat}

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - {"cells", "n_returns", "returns"}
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self._low.shape[0]
        cells = np.asarray(state["cells"], dtype=np.int64)
        cells = cells.reshape(0, d) if cells.size == 0 else cells
        n = np.asarray(state["n_returns"], dtype=np.int64).reshape(-1)
        flat = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        if cells.ndim != 2 or cells.shape[1] != d or cells.shape[0] != n.shape[0]:
            raise ValueError(f"cells must be (m, {d}) with one n_returns entry per cell")
        if cells.size and (cells.min() < 0 or cells.max() >= self.n_cells):
            raise ValueError(f"cells must lie in [0, {self.n_cells - 1}]")
        if n.size and (n.min() < 1 or n.max() > self.window):
            raise ValueError(f"n_returns must lie in [1, {self.window}]")
        if int(n.sum()) != flat.shape[0]:
            raise ValueError("returns must hold sum(n_returns) values")
        keys = [tuple(c) for c in cells.tolist()]
        if len(set(keys)) != len(keys):
            raise ValueError("cells must be distinct")
        self._reset_cells()
        m = len(keys)
        self._index = {k: i for i, k in enumerate(keys)}
        self._cells = cells.copy()
        self._returns = np.zeros((m, self.window))
        self._n = n.copy()
        self._lp = np.zeros(m)
        ends = np.cumsum(n)
        for i in range(m):
            self._returns[i, : n[i]] = flat[ends[i] - n[i] : ends[i]]
            self._lp[i] = _lp(self._returns[i, : n[i]])

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "cell-lp", "n_cells": int, "cells": (m, d) visited cell indices,
        "lp": (m,) their learning progress}``."""
        m = self.n_visited
        return {"kind": self.name, "n_cells": self.n_cells, "cells": self._cells[:m].copy(),
                "lp": self._lp[:m].copy()}


def _lp(returns: np.ndarray) -> float:
    """``|mean(newer half) - mean(older half)|`` of returns (oldest first); 0 below 2."""
    n = returns.shape[0]
    if n < 2:
        return 0.0
    h = n // 2
    return float(abs(returns[n - h :].mean() - returns[: n - h].mean()))


def _grow(a: np.ndarray, cap: int) -> np.ndarray:
    out = np.zeros((cap,) + a.shape[1:], dtype=a.dtype)
    out[: a.shape[0]] = a
    return out
