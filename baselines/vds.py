"""VDS, Value Disagreement Sampling (Zhang, Abbeel & Pinto, NeurIPS 2020, "Automatic Curriculum
Learning through Value Disagreement"), for bounded Box task spaces.

An ensemble of ``n_q`` value networks estimates the return of each task; tasks are drawn from a
pool of candidates with probability proportional to the ensemble's disagreement there (the
standard deviation of its ``n_q`` estimates): tasks at the frontier of what the student can do,
where the estimates still differ, come up most.

**Loop.** Until the first fit, tasks are uniform. Every ``update_interval`` episodes the
ensemble is trained on the last ``replay_size`` (task, return) pairs: ``n_epochs`` epochs of
``batches_per_epoch`` Adam steps (learning rate ``lr``), each member on its own minibatch of
``replay_size_now // batches_per_epoch + 1`` pairs drawn with replacement, the loss the mean
squared error averaged over members and pairs. Then ``n_samples`` candidates are drawn uniformly
in the box and weighted by the disagreement; the next tasks are drawn from these candidates
(exactly, as the reference does) until the next fit.

Facts from psclklnk/currot ``deep_sprl/teachers/vds/vds.py`` and its point-mass settings
(``point_mass_2d_experiment.py``): ``n_q = 5`` members, three tanh layers of 128 with a
linear output, PyTorch's default (Kaiming-uniform) initialisation, Adam with ``lr = 1e-3``,
3 epochs of 20 batches per update, one update per PPO iteration (4,096 steps), a replay of 5
iterations (20,480 transitions) and 1,000 uniform candidates per update.

**Departures** (see ``docs/teachers.md``): the reference's Q-ensemble is the teacher's own
(not the learner's critic), trained by temporal differences on the student's transitions with
the learner's policy choosing the next actions, and evaluated at each candidate's initial state
with the policy's action. A teacher here sees only (task, return) pairs: the student protocol
gives no transitions and no policy (its optional ``value(tasks)`` is one critic, which has no
disagreement). So the ensemble regresses the episodic return on the task, a Monte-Carlo target
of the same quantity, the value of the task's initial state under the current policy. The
schedule counts episodes, not steps: ``update_interval = 40`` and ``replay_size = 200`` are the
reference's 4,096 and 20,480 steps at the point mass's 100-step episodes (about 41 and 205).
The inputs are the raw tasks, as the reference's (which also appends the constant initial
state of the point mass and the policy's action).

Units: the ensemble's targets are the returns given to :meth:`~teacher_student_env.Teacher.update`
(after ``return_bounds`` scaling), the run's return unit; the sampling weights are normalised,
so only their ratios matter. The ensemble is numpy (no torch).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

__all__ = ["VDS"]

_BETA1, _BETA2, _ADAM_EPS = 0.9, 0.999, 1e-8


class VDS(Teacher):
    """Value disagreement sampling with a numpy ensemble of ``n_q`` MLPs (defaults: currot's
    point-mass settings, with its step schedule in episodes; see the module docstring).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator (initial weights, minibatches, candidates, draws).
    return_bounds: optional ``(lo, hi)`` return scaling (the ensemble's targets are scaled).
    n_q: ensemble members, >= 2 (5).
    n_samples: uniform candidates drawn at each fit, >= 1 (1000).
    hidden_sizes: widths of the tanh hidden layers, each >= 1 ((128, 128, 128)).
    lr: Adam learning rate, > 0 (1e-3).
    n_epochs: epochs per fit, >= 1 (3).
    batches_per_epoch: Adam steps per epoch, >= 1 (20).
    update_interval: episodes between fits, >= 1 (40).
    replay_size: the last pairs a fit trains on, >= 1 (200).
    """

    name = "vds"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        n_q: int = 5,
        n_samples: int = 1000,
        hidden_sizes: tuple[int, ...] = (128, 128, 128),
        lr: float = 1e-3,
        n_epochs: int = 3,
        batches_per_epoch: int = 20,
        update_interval: int = 40,
        replay_size: int = 200,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self.n_q = check_int("n_q", n_q, 2)
        self.n_samples = check_int("n_samples", n_samples, 1)
        if isinstance(hidden_sizes, (str, bytes)) or not hasattr(hidden_sizes, "__iter__"):
            raise TypeError(f"hidden_sizes must be a sequence of ints; got {hidden_sizes!r}")
        self.hidden_sizes = tuple(check_int("hidden_sizes[i]", h, 1) for h in hidden_sizes)
        self.lr = check_float("lr", lr, 0.0, lo_open=True)
        self.n_epochs = check_int("n_epochs", n_epochs, 1)
        self.batches_per_epoch = check_int("batches_per_epoch", batches_per_epoch, 1)
        self.update_interval = check_int("update_interval", update_interval, 1)
        self.replay_size = check_int("replay_size", replay_size, 1)
        d = self.task_space.shape[0]
        self._low = self.task_space.low.astype(np.float64)
        self._span = (self.task_space.high - self.task_space.low).astype(np.float64)
        self._sizes = [d, *self.hidden_sizes, 1]
        self.tasks = np.empty((0, d))
        self.returns = np.empty(0)
        self.since_fit = 0
        self.n_fits = 0
        self.candidates = np.empty((0, d))
        self.likelihoods = np.empty(0)
        self.params = self._init_params()
        self.adam_m = [np.zeros_like(p) for p in self.params]
        self.adam_v = [np.zeros_like(p) for p in self.params]
        self.adam_t = 0

    # ------------------------------------------------------------------ network
    def _init_params(self) -> list[np.ndarray]:
        """``[W_1, b_1, ..., W_L, b_L]``, ``W_l`` of shape ``(n_q, out, in)``, ``b_l`` ``(n_q, out)``:
        uniform in ``+-1/sqrt(in)`` (PyTorch's ``Linear`` default)."""
        out: list[np.ndarray] = []
        for fan_in, fan_out in zip(self._sizes[:-1], self._sizes[1:]):
            bound = 1.0 / np.sqrt(fan_in)
            out.append(self.rng.uniform(-bound, bound, (self.n_q, fan_out, fan_in)))
            out.append(self.rng.uniform(-bound, bound, (self.n_q, fan_out)))
        return out

    def _inputs(self, tasks: np.ndarray) -> np.ndarray:
        """The networks' inputs: the raw tasks, as the reference feeds its contexts (float64)."""
        return np.asarray(tasks, dtype=np.float64)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """``x`` ``(n, d)`` (shared by the members) or ``(n_q, n, d)``: predictions ``(n_q, n)``
        and the layers' activations (for the backward pass)."""
        h = np.broadcast_to(x, (self.n_q, *x.shape[-2:])) if x.ndim == 2 else x
        acts = [h]
        n_layers = len(self._sizes) - 1
        for layer in range(n_layers):
            w, b = self.params[2 * layer], self.params[2 * layer + 1]
            a = np.matmul(h, w.transpose(0, 2, 1)) + b[:, None, :]
            h = np.tanh(a) if layer < n_layers - 1 else a
            acts.append(h)
        return h[..., 0], acts

    def predict(self, tasks: np.ndarray) -> np.ndarray:
        """The members' return estimates at ``tasks`` (shape ``(n, d)``): ``(n_q, n)``."""
        return self._forward(self._inputs(np.asarray(tasks, dtype=np.float64)))[0]

    def disagreement(self, tasks: np.ndarray) -> np.ndarray:
        """The members' standard deviation at each task, shape ``(n,)``."""
        return np.std(self.predict(tasks), axis=0)

    def _adam_step(self, x: np.ndarray, y: np.ndarray) -> None:
        pred, acts = self._forward(x)
        delta = (2.0 / pred.size) * (pred - y)[..., None]  # d(mean sq. error)/d(output)
        grads: list[np.ndarray] = [np.empty(0)] * len(self.params)
        for layer in range(len(self._sizes) - 2, -1, -1):
            h_in = acts[layer]
            grads[2 * layer] = np.matmul(delta.transpose(0, 2, 1), h_in)
            grads[2 * layer + 1] = delta.sum(axis=1)
            if layer:
                delta = np.matmul(delta, self.params[2 * layer]) * (1.0 - h_in * h_in)
        self.adam_t += 1
        c1, c2 = 1.0 - _BETA1 ** self.adam_t, 1.0 - _BETA2 ** self.adam_t
        for p, g, m, v in zip(self.params, grads, self.adam_m, self.adam_v):
            m *= _BETA1
            m += (1.0 - _BETA1) * g
            v *= _BETA2
            g *= g
            g *= 1.0 - _BETA2
            v += g
            denom = np.sqrt(v / c2)
            denom += _ADAM_EPS
            p -= (self.lr / c1) * m / denom

    def _fit(self) -> None:
        x_all, y_all = self._inputs(self.tasks), self.returns
        size = y_all.shape[0]
        batch = size // self.batches_per_epoch + 1
        for _ in range(self.n_epochs):
            for _ in range(self.batches_per_epoch):
                idx = self.rng.integers(0, size, (self.n_q, batch))
                self._adam_step(x_all[idx], y_all[idx])
        d = self._low.shape[0]
        self.candidates = self._low + self.rng.random((self.n_samples, d)) * self._span
        dis = self.disagreement(self.candidates)
        total = float(dis.sum())
        if not np.isfinite(total) or total <= 0.0:
            # no disagreement anywhere (or a diverged ensemble): uniform over the candidates
            self.likelihoods = np.full(self.n_samples, 1.0 / self.n_samples)
        else:
            self.likelihoods = dis / total
        self.n_fits += 1

    # ------------------------------------------------------------------ hooks
    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        if self.candidates.shape[0] == 0:
            return self._low + self.rng.random((n, self._low.shape[0])) * self._span
        return self.candidates[self.rng.choice(self.candidates.shape[0], size=n, p=self.likelihoods)]

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        self.tasks = np.concatenate([self.tasks, task[None, :]])[-self.replay_size:]
        self.returns = np.append(self.returns, episodic_return)[-self.replay_size:]
        self.since_fit += 1
        if self.since_fit >= self.update_interval:
            self.since_fit = 0
            self._fit()

    def sampling_horizon(self) -> int:
        """The episodes left until the next fit (the candidates' weights change only then)."""
        return self.update_interval - self.since_fit

    # ------------------------------------------------------------------ state
    _KEYS = ("tasks", "returns", "since_fit", "n_fits", "candidates", "likelihoods", "params",
             "adam_m", "adam_v", "adam_t")

    def _get_state(self) -> dict[str, Any]:
        return {
            "tasks": self.tasks.copy(), "returns": self.returns.copy(),
            "since_fit": int(self.since_fit), "n_fits": int(self.n_fits),
            "candidates": self.candidates.copy(), "likelihoods": self.likelihoods.copy(),
            "params": [p.copy() for p in self.params], "adam_m": [m.copy() for m in self.adam_m],
            "adam_v": [v.copy() for v in self.adam_v], "adam_t": int(self.adam_t),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - set(self._KEYS)
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self._low.shape[0]
        tasks = np.asarray(state["tasks"], dtype=np.float64).reshape(-1, d) if np.size(
            state["tasks"]) else np.empty((0, d))
        if np.size(state["tasks"]) != tasks.size:
            raise ValueError("tasks must have shape (n, d)")
        returns = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        if returns.shape[0] != tasks.shape[0] or tasks.shape[0] > self.replay_size:
            raise ValueError(f"tasks ({tasks.shape[0]}) and returns ({returns.shape[0]}) must have "
                             f"one row each, at most replay_size={self.replay_size}")
        cands = np.asarray(state["candidates"], dtype=np.float64)
        cands = cands.reshape(-1, d) if cands.size else np.empty((0, d))
        lik = np.asarray(state["likelihoods"], dtype=np.float64).reshape(-1)
        if cands.shape[0] not in (0, self.n_samples) or lik.shape[0] != cands.shape[0]:
            raise ValueError(f"candidates ({cands.shape[0]}) and likelihoods ({lik.shape[0]}) must "
                             f"both hold 0 or n_samples={self.n_samples} entries")
        if lik.size and (np.any(lik < 0) or not np.isclose(lik.sum(), 1.0)):
            raise ValueError("likelihoods must be >= 0 and sum to 1")
        shapes = [p.shape for p in self.params]
        lists = {}
        for key in ("params", "adam_m", "adam_v"):
            arrs = [np.asarray(a, dtype=np.float64) for a in state[key]]
            if [a.shape for a in arrs] != shapes:
                raise ValueError(f"{key} must hold arrays of shapes {shapes}")
            lists[key] = arrs
        ints = {}
        for key, hi in (("since_fit", self.update_interval - 1), ("n_fits", None), ("adam_t", None)):
            v = state[key]
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0 or (
                    hi is not None and v > hi):
                raise ValueError(f"{key} must be an int in [0, {hi if hi is not None else 'inf'}]; "
                                 f"got {v!r}")
            ints[key] = int(v)
        self.tasks, self.returns, self.candidates, self.likelihoods = tasks, returns, cands, lik
        self.params, self.adam_m, self.adam_v = lists["params"], lists["adam_m"], lists["adam_v"]
        self.since_fit, self.n_fits, self.adam_t = ints["since_fit"], ints["n_fits"], ints["adam_t"]

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "vds", "candidates" (m, d), "likelihoods" (m,), "n_fits"}`` (m = 0 before
        the first fit: uniform tasks)."""
        return {"kind": self.name, "candidates": self.candidates.copy(),
                "likelihoods": self.likelihoods.copy(), "n_fits": int(self.n_fits)}
