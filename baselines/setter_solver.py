"""Setter-Solver (Racanière, Lampinen et al., ICLR 2020) as a teacher.

A *judge* predicts, from a task, the probability that the student succeeds on it. A *setter*,
a conditional RNVP normalising flow over the unit cube (mapped onto the task space), turns a
Gaussian latent and a desired feasibility ``f`` in (0, 1) into a task. Each proposal draws
``f`` uniformly, so the setter proposes tasks of every difficulty. Every ``update_frequency``
episodes the judge takes one step on the success labels, then the setter one step on the sum
of three losses:

* validity: ``-log p_setter(g + noise | f)`` of the tasks the student succeeded on;
* feasibility: ``(judge_logit(setter(z, f)) - logit(f))**2``, so condition ``f`` yields tasks
  the judge rates ``f``;
* coverage: ``log p_setter(setter(z, f) | f)``, i.e. maximise the setter's entropy.

The facts (architecture, losses, weights, defaults) are those of TeachMyAgent's
``TeachMyAgent/teachers/algos/setter_solver.py`` and
``TeachMyAgent/teachers/utils/setter_solver_utils.py`` (flowersteam/TeachMyAgent, itself from
the authors' released building blocks); the code is this project's. See ``docs/teachers.md``.

torch is imported by this module only; ``import baselines`` does not import torch.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

from ._pending import PendingTasks
from ._torch_nets import (
    Adam,
    check_arrays,
    copy_into,
    params_to_arrays,
    torch,
    torch_threads,
    truncated_normal,
)

__all__ = ["SetterSolver"]

_MIN_SCALE = 1e-2  # smallest coupling scale (the original's _MIN_SCALE)
_GOAL_CLIP = 1e-4  # goals are kept in [1e-4, 1 - 1e-4] before the inverse sigmoid
_DTYPE = torch.float32  # the original runs in float64; float32 is faster here (docs)


def _nice_softplus(x: Any) -> Any:
    """The original's slowly decaying softplus: ``x (atan(x)/pi + 1/2) + 1/pi`` after a soft
    clip at 1e6, and its asymptote ``1 / (3 pi x**2)`` below -30."""
    c = 1e6 / (math.pi / 2.0)
    x = c * torch.atan(x / c)
    y = x * (torch.atan(x) / math.pi + 0.5) + 1.0 / math.pi
    x_neg = torch.clamp(x, max=-30.0)  # keeps the unused branch finite (and its gradient)
    return torch.where(x < -30.0, 1.0 / (3.0 * math.pi * x_neg * x_neg), y)


def _log_sigmoid_derivative(x: Any) -> Any:
    """``log(sigmoid'(x)) = log sigmoid(x) + log sigmoid(-x)``."""
    return torch.nn.functional.logsigmoid(x) + torch.nn.functional.logsigmoid(-x)


def _couplings(d: int) -> list[tuple[list[int], list[int]]]:
    """(conditioning indices, transformed indices) of the 3 couplings of one block:
    left-to-right halves, right-to-left halves, odd positions -> even positions."""
    n1 = d // 2
    first, second = list(range(n1)), list(range(n1, d))
    even, odd = list(range(0, d, 2)), list(range(1, d, 2))
    return [(first, second), (second, first), (odd, even)]


class _Flow:
    """The setter: a conditional RNVP over ``(0, 1)^d``.

    Every coupling has a scale net and a translation net, each a highway network (a linear
    layer and tanh, ``n_layers`` single-gate highway blocks, a linear output); the two are
    evaluated together as a batch of two networks.
    """

    def __init__(self, rng: np.random.Generator, d: int, n_blocks: int, n_layers: int, hidden: int) -> None:
        self.d, self.n_layers = d, n_layers
        self.layers: list[tuple[list[int], list[int]]] = []
        self.params: list[Any] = []
        self._slices: list[tuple[int, int]] = []
        for _ in range(n_blocks):
            for cond, trans in _couplings(d):
                if not trans:
                    continue  # nothing to transform (d = 1): the identity
                start = len(self.params)
                sizes = [(len(cond) + 1, hidden)] + [(hidden, 2 * hidden)] * n_layers + [(hidden, len(trans))]
                for n_in, n_out in sizes:
                    w = np.stack([truncated_normal(rng, n_in, n_out) for _ in range(2)])
                    self.params.append(torch.tensor(w, dtype=_DTYPE, requires_grad=True))
                    self.params.append(torch.zeros((2, 1, n_out), dtype=_DTYPE, requires_grad=True))
                self.layers.append((cond, trans))
                self._slices.append((start, len(self.params)))

    def _scale_shift(self, k: int, z_cond: Any, f: Any) -> tuple[Any, Any]:
        a, b = self._slices[k]
        p = self.params[a:b]
        x = torch.cat([z_cond, f], dim=1).expand(2, -1, -1)  # (2, n, in)
        h = torch.tanh(torch.baddbmm(p[1], x, p[0]))
        hid = h.shape[-1]
        for i in range(self.n_layers):
            g = torch.baddbmm(p[3 + 2 * i], h, p[2 + 2 * i])
            h = h + (torch.tanh(g[..., :hid]) - h) * torch.sigmoid(g[..., hid:])
        out = torch.baddbmm(p[-1], h, p[-2])
        return _MIN_SCALE + _nice_softplus(out[0]), out[1]

    def sample(self, latent: Any, f: Any) -> tuple[Any, Any]:
        """Goals in (0, 1)^d and their log densities (up to a constant) from latents ``(n, d)``
        and feasibilities ``(n, 1)``."""
        z = latent
        log_p = -0.5 * torch.sum(z * z, dim=1)
        for k, (cond, trans) in enumerate(self.layers):
            scale, shift = self._scale_shift(k, z[:, cond], f)
            z = z.clone()
            z[:, trans] = z[:, trans] * scale + shift
            log_p = log_p - torch.sum(torch.log(scale), dim=1)
        log_p = log_p - torch.sum(_log_sigmoid_derivative(z), dim=1)
        return torch.sigmoid(z), log_p

    def infer(self, goals: Any, f: Any) -> tuple[Any, Any]:
        """Latents and log densities of goals ``(n, d)`` in (0, 1) under conditions ``f``."""
        z = torch.logit(goals)
        log_p = -torch.sum(_log_sigmoid_derivative(z), dim=1)
        for k in range(len(self.layers) - 1, -1, -1):
            cond, trans = self.layers[k]
            scale, shift = self._scale_shift(k, z[:, cond], f)
            z = z.clone()
            z[:, trans] = (z[:, trans] - shift) / scale
            log_p = log_p - torch.sum(torch.log(scale), dim=1)
        return z, log_p - 0.5 * torch.sum(z * z, dim=1)


def _judge_logits(params: list[Any], goals: Any) -> Any:
    h = goals
    for i in range(0, len(params) - 2, 2):
        h = torch.relu(torch.addmm(params[i + 1], h, params[i]))
    return torch.addmm(params[-1], h, params[-2])


class SetterSolver(Teacher):
    """Setter-Solver teacher (``"setter-solver"``).

    Source of the facts: ``TeachMyAgent/teachers/algos/setter_solver.py`` and
    ``TeachMyAgent/teachers/utils/setter_solver_utils.py`` (flowersteam/TeachMyAgent);
    defaults from ``TeachMyAgent/run_utils/teacher_args_handler.py``.

    Parameters
    ----------
    task_space:
        Bounded 1-D Box of dimension ``d``; the setter works on ``(0, 1)^d`` mapped onto it.
    seed:
        Seed of the teacher's generator: initial weights, feasibilities, latents and the
        validity noise all come from it.
    success_threshold:
        Required. An episode is a success when its raw return (before ``return_bounds``
        scaling) is strictly above this.
    update_frequency:
        Episodes between trainings (``ss_update_frequency``, 100); each training is one
        judge step and one setter step on the episodes since the last one.
    goal_noise:
        Upper end of the uniform noise added to succeeded goals (unit cube) in the validity
        loss (``setter_loss_noise_ub``, 0.05, the benchmark's default).
    setter_hidden:
        Width of the setter's highway networks (``setter_hidden_size``, 128).
    setter_blocks:
        RNVP blocks, each of three couplings (3).
    setter_layers:
        Highway blocks per coupling network (``num_layers_per_block``, 3).
    judge_layers:
        Hidden widths of the judge's ReLU network ((64, 64): the original declares
        ``[64, 64, 64]`` but builds the MLP from ``sizes[1:] + [1]``, i.e. two hidden layers).
    learning_rate:
        Adam learning rate of the setter and of the judge (3e-4).
    max_pending:
        At most this many proposed tasks remember their feasibility until their return
        comes back; the oldest are forgotten beyond it.
    return_bounds:
        As for every teacher (only the success test uses the returns).

    A return for a task the setter did not propose (or whose record was forgotten) still
    trains the judge and the setter; its feasibility is the judge's estimate at training
    time (the original raises an error instead).
    """

    name = "setter-solver"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        success_threshold: float | None = None,
        update_frequency: int = 100,
        goal_noise: float = 0.05,
        setter_hidden: int = 128,
        setter_blocks: int = 3,
        setter_layers: int = 3,
        judge_layers: tuple[int, ...] = (64, 64),
        learning_rate: float = 3e-4,
        max_pending: int = 10000,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        if success_threshold is None:
            raise ValueError(
                "SetterSolver needs success_threshold (the raw return above which an episode is "
                "a success); pass success_threshold=... (the env's teacher_defaults declare one)"
            )
        self.success_threshold = check_float("success_threshold", success_threshold)
        self.update_frequency = check_int("update_frequency", update_frequency, 1)
        self.goal_noise = check_float("goal_noise", goal_noise, 0.0, 1.0)
        self.setter_hidden = check_int("setter_hidden", setter_hidden, 1)
        self.setter_blocks = check_int("setter_blocks", setter_blocks, 1)
        self.setter_layers = check_int("setter_layers", setter_layers, 0)
        if isinstance(judge_layers, (int, np.integer)) or not hasattr(judge_layers, "__iter__"):
            raise TypeError(f"judge_layers must be a sequence of layer widths; got {judge_layers!r}")
        self.judge_layers = tuple(check_int(f"judge_layers[{i}]", v, 1) for i, v in enumerate(judge_layers))
        self.learning_rate = check_float("learning_rate", learning_rate, 0.0, lo_open=True)
        self.max_pending = check_int("max_pending", max_pending, 1)

        d = self.task_space.shape[0]
        self._span = self.task_space.high - self.task_space.low
        self._safe_span = np.where(self._span > 0, self._span, 1.0)
        self._threshold = float(self.scale_return(self.success_threshold))
        self._setter = _Flow(self.rng, d, self.setter_blocks, self.setter_layers, self.setter_hidden)
        sizes = [d, *self.judge_layers, 1]
        self._judge = []
        for n_in, n_out in itertools.pairwise(sizes):
            self._judge.append(torch.tensor(truncated_normal(self.rng, n_in, n_out), dtype=_DTYPE, requires_grad=True))
            self._judge.append(torch.zeros(n_out, dtype=_DTYPE, requires_grad=True))
        self._setter_opt = Adam(self._setter.params, self.learning_rate)
        self._judge_opt = Adam(self._judge, self.learning_rate)
        self._cache_tasks = np.zeros((0, d))  # drawn from the current setter, not yet served
        self._cache_f = np.zeros(0)
        #: proposed tasks not back yet: (task, [its feasibility]), in order
        self._pending = PendingTasks(cap=self.max_pending)
        self._goals: list[np.ndarray] = []  # unit-cube goals since the last training
        self._feasibility: list[float] = []  # -1: not proposed by the setter
        self._success: list[float] = []
        self._n_episodes = 0
        self._n_trainings = 0
        self._last_losses: list[float] = []

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        # The setter is fixed until the next training, so proposals are drawn in blocks of
        # the episodes left until then (one forward pass) and served in order: one call of
        # sample_tasks(n) and n calls of sample_task() give the same tasks.
        if self._cache_tasks.shape[0] < n:
            self._draw_block(max(n - self._cache_tasks.shape[0], self.sampling_horizon()))
        tasks, self._cache_tasks = self._cache_tasks[:n], self._cache_tasks[n:]
        fs, self._cache_f = self._cache_f[:n], self._cache_f[n:]
        for task, fi in zip(tasks, fs):
            self._add_pending(task, float(fi))
        return tasks.copy()

    def _draw_block(self, n: int) -> None:
        d = self.task_space.shape[0]
        f = self.rng.uniform(1e-8, 1.0, size=(n, 1))
        latent = self.rng.standard_normal((n, d))
        with torch.no_grad(), torch_threads(1):
            goals, _ = self._setter.sample(torch.from_numpy(latent.astype(np.float32)),
                                           torch.from_numpy(f.astype(np.float32)))
        tasks = self.task_space.low + goals.double().numpy() * self._span
        tasks = np.clip(tasks, self.task_space.low, self.task_space.high)
        self._cache_tasks = np.concatenate([self._cache_tasks, tasks])
        self._cache_f = np.concatenate([self._cache_f, f[:, 0]])

    def _add_pending(self, task: np.ndarray, f: float) -> None:
        self._pending.push(task, [f])  # the oldest are dropped past max_pending

    def sampling_horizon(self) -> int:
        """Episodes left until the next training (the setter is fixed until then)."""
        return self.update_frequency - self._n_episodes % self.update_frequency

    def judge(self, tasks: Any) -> np.ndarray:
        """The judge's success probability for ``tasks`` ``(n, d)`` (or one task ``(d,)``),
        shape ``(n,)`` (or a float)."""
        from teacher_student_env.spaces import check_task, check_tasks

        arr = np.asarray(tasks, dtype=np.float64)
        one = arr.ndim == 1
        arr = check_task(arr, self.task_space)[None] if one else check_tasks(arr, self.task_space)
        p = self._judge_probability(self._to_goals(arr))
        return float(p[0]) if one else p

    def _to_goals(self, tasks: np.ndarray) -> np.ndarray:
        g = (tasks - self.task_space.low) / self._safe_span
        return np.where(self._span > 0, g, 0.5)

    def _judge_probability(self, goals: np.ndarray) -> np.ndarray:
        with torch.no_grad(), torch_threads(1):
            logits = _judge_logits(self._judge, torch.from_numpy(np.asarray(goals, dtype=np.float32)))
        return torch.sigmoid(logits[:, 0]).double().numpy()

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        hit = self._pending.pop(task)
        f = -1.0 if hit is None else float(hit[0][0])
        self._goals.append(self._to_goals(task))
        self._feasibility.append(f)
        self._success.append(1.0 if episodic_return > self._threshold else 0.0)
        self._n_episodes += 1
        if self._n_episodes % self.update_frequency == 0:
            self._train()
            self._goals, self._feasibility, self._success = [], [], []
            self._cache_tasks, self._cache_f = self._cache_tasks[:0], self._cache_f[:0]

    def _train(self) -> None:
        goals = np.asarray(self._goals, dtype=np.float64)
        success = np.asarray(self._success, dtype=np.float64)
        f = np.asarray(self._feasibility, dtype=np.float64)
        foreign = f < 0
        if foreign.any():  # tasks not proposed here: the judge's estimate as their condition
            f[foreign] = np.clip(self._judge_probability(goals[foreign]), 1e-8, 1.0 - 1e-8)
        f = f[:, None]
        logit_f = np.log(f / (1.0 - f)).astype(np.float32)  # in float64: f < 1 stays finite
        won = success == 1.0
        noise = self.rng.uniform(0.0, self.goal_noise, size=(int(won.sum()), goals.shape[1]))
        with torch_threads(1):
            g = torch.from_numpy(goals.astype(np.float32))
            judge_loss = torch.nn.functional.binary_cross_entropy_with_logits(
                _judge_logits(self._judge, g), torch.from_numpy(success[:, None].astype(np.float32)))
            self._judge_opt.step(torch.autograd.grad(judge_loss, self._judge))
            ft = torch.from_numpy(f.astype(np.float32))
            with torch.no_grad():
                latent, _ = self._setter.infer(torch.clamp(g, _GOAL_CLIP, 1.0 - _GOAL_CLIP), ft)
            samples, sample_log_p = self._setter.sample(latent, ft)
            feasibility_loss = torch.mean((_judge_logits(self._judge, samples) - torch.from_numpy(logit_f)) ** 2)
            coverage_loss = torch.mean(sample_log_p)
            loss = feasibility_loss + coverage_loss
            validity_loss = torch.zeros((), dtype=_DTYPE)
            if won.any():  # the original's mean over no goals is NaN and adds no gradient
                noisy = np.clip(goals[won] + noise, _GOAL_CLIP, 1.0 - _GOAL_CLIP).astype(np.float32)
                _, infer_log_p = self._setter.infer(torch.from_numpy(noisy), ft[torch.from_numpy(won)])
                validity_loss = -torch.mean(infer_log_p)
                loss = loss + validity_loss
            if not (torch.isfinite(loss) and torch.isfinite(judge_loss)):
                raise FloatingPointError(
                    f"Setter-Solver training diverged (judge loss {float(judge_loss)}, setter loss "
                    f"{float(loss)}); try a smaller learning_rate")
            grads = torch.autograd.grad(loss, self._setter.params, allow_unused=True)
            self._setter_opt.step(grads)
        self._n_trainings += 1
        self._last_losses = [float(judge_loss.detach()), float(validity_loss.detach()),
                             float(feasibility_loss.detach()), float(coverage_loss.detach())]

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        d = self.task_space.shape[0]
        return {
            "setter": params_to_arrays(self._setter.params),
            "judge": params_to_arrays(self._judge),
            "setter_optimizer": self._setter_opt.get_state(),
            "judge_optimizer": self._judge_opt.get_state(),
            "cache_tasks": self._cache_tasks.copy(),
            "cache_feasibility": self._cache_f.copy(),
            # one row per pending task (a task proposed twice: two rows), its feasibility as a
            # one-element list (the format before issue 31 grouped equal tasks' values)
            "pending_tasks": np.asarray([t for t, _ in self._pending.items], dtype=np.float64).reshape(-1, d),
            "pending_feasibility": [list(f) for _, f in self._pending.items],
            "goals": np.asarray(self._goals, dtype=np.float64).reshape(-1, d),
            "feasibility": np.asarray(self._feasibility, dtype=np.float64),
            "success": np.asarray(self._success, dtype=np.float64),
            "n_episodes": int(self._n_episodes),
            "n_trainings": int(self._n_trainings),
            "last_losses": list(self._last_losses),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        keys = set(self._get_state())
        if set(state) != keys:
            raise ValueError(f"algorithm state keys must be {sorted(keys)}; got {sorted(state)}")
        d = self.task_space.shape[0]
        setter = check_arrays("setter", state["setter"], self._setter.params)
        judge = check_arrays("judge", state["judge"], self._judge)
        s_opt = self._setter_opt.check_state("setter_optimizer", state["setter_optimizer"])
        j_opt = self._judge_opt.check_state("judge_optimizer", state["judge_optimizer"])
        c_tasks = np.asarray(state["cache_tasks"], dtype=np.float64)
        c_f = np.asarray(state["cache_feasibility"], dtype=np.float64)
        if c_tasks.ndim != 2 or c_tasks.shape[1] != d or c_f.shape != (c_tasks.shape[0],):
            raise ValueError(f"cache_tasks (n, {d}) and cache_feasibility (n,) do not match")
        low, high = self.task_space.low, self.task_space.high
        if not (np.all(c_tasks >= low) and np.all(c_tasks <= high) and np.all((c_f > 0) & (c_f <= 1))):
            raise ValueError("cached tasks must lie in the task space and feasibilities in (0, 1]")
        p_tasks = np.asarray(state["pending_tasks"], dtype=np.float64)
        p_f = state["pending_feasibility"]
        if p_tasks.ndim != 2 or p_tasks.shape[1] != d or not isinstance(p_f, list) or len(p_f) != p_tasks.shape[0]:
            raise ValueError("pending_tasks (n, d) and pending_feasibility (n lists) do not match")
        pending = PendingTasks(cap=self.max_pending)
        for t, fs in zip(p_tasks, p_f):
            if not isinstance(fs, list) or not fs or not all(0.0 < float(v) <= 1.0 for v in fs):
                raise ValueError("pending_feasibility entries must be non-empty lists in (0, 1]")
            for v in fs:  # one value per pending instance (several: the format before issue 31)
                pending.items.append((t.copy(), [float(v)]))
        if len(pending) > self.max_pending:
            raise ValueError(f"{len(pending)} pending tasks, more than max_pending={self.max_pending}")
        goals = np.asarray(state["goals"], dtype=np.float64)
        feas = np.asarray(state["feasibility"], dtype=np.float64)
        succ = np.asarray(state["success"], dtype=np.float64)
        m = goals.shape[0] if goals.ndim == 2 else -1
        if goals.ndim != 2 or goals.shape[1] != d or feas.shape != (m,) or succ.shape != (m,):
            raise ValueError(f"goals (n, {d}), feasibility (n,) and success (n,) do not match")
        n_ep, n_tr = state["n_episodes"], state["n_trainings"]
        for name, v in (("n_episodes", n_ep), ("n_trainings", n_tr)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name} must be an int >= 0; got {v!r}")
        if m != n_ep % self.update_frequency:
            raise ValueError(f"{m} buffered episodes do not fit n_episodes={n_ep}")
        losses = state["last_losses"]
        if not isinstance(losses, list) or len(losses) not in (0, 4):
            raise ValueError("last_losses must be a list of 0 or 4 numbers")
        copy_into(self._setter.params, setter)
        copy_into(self._judge, judge)
        self._setter_opt.set_checked(s_opt)
        self._judge_opt.set_checked(j_opt)
        self._cache_tasks, self._cache_f = c_tasks.copy(), c_f.copy()
        self._pending = pending
        self._goals = [g.copy() for g in goals]
        self._feasibility = [float(v) for v in feas]
        self._success = [float(v) for v in succ]
        self._n_episodes, self._n_trainings = int(n_ep), int(n_tr)
        self._last_losses = [float(v) for v in losses]

    def snapshot(self) -> dict[str, Any]:
        return {
            "kind": self.name,
            "n_trainings": self._n_trainings,
            "n_buffered": len(self._goals),
            "last_losses": list(self._last_losses),
        }
