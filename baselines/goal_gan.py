"""GoalGAN (Florensa et al., ICML 2018) as a teacher: a GAN over tasks of intermediate difficulty.

A least-squares GAN generates tasks. Each generated task is played ``n_rollouts`` times in a
row; its success rate labels it a *goal of intermediate difficulty* (GOID) when it falls in
``intermediate_band``. Every ``update_size`` labelled tasks the GAN is trained: the
discriminator learns to score GOIDs +1 and non-GOIDs and generated tasks -1, the generator to
make tasks the discriminator scores +1. A share ``replay_ratio`` of the proposals replays a
task mastered earlier (success rate above the band), with Gaussian noise. The facts
(architecture, optimiser, defaults) are those of TeachMyAgent's
``TeachMyAgent/teachers/algos/goal_gan.py`` and ``TeachMyAgent/teachers/utils/gan/gan.py``,
``generator.py`` (flowersteam/TeachMyAgent, from florensacc/rllab-curriculum); the code is
this project's. See ``docs/teachers.md``.

torch is imported by this module only; ``import baselines`` does not import torch.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import (
    check_float,
    check_int,
    check_layer_widths,
    check_unit_interval_pair,
)
from teacher_student_env.teacher import Teacher

from ._pending import PendingTasks
from ._torch_nets import (
    RMSProp,
    check_arrays,
    copy_into,
    glorot_uniform,
    params_to_arrays,
    torch,
    torch_threads,
)

__all__ = ["GoalGAN"]


def _mlp_params(rng: np.random.Generator, sizes: list[int]) -> list[Any]:
    out = []
    for n_in, n_out in itertools.pairwise(sizes):
        out.append(torch.tensor(glorot_uniform(rng, n_in, n_out), dtype=torch.float32, requires_grad=True))
        out.append(torch.zeros(n_out, dtype=torch.float32, requires_grad=True))
    return out


class GoalGAN(Teacher):
    """GoalGAN teacher (``"goal-gan"``).

    Source of the facts: ``TeachMyAgent/teachers/algos/goal_gan.py`` with its GAN in
    ``TeachMyAgent/teachers/utils/gan/gan.py`` and ``generator.py`` (flowersteam/TeachMyAgent);
    defaults from ``TeachMyAgent/run_utils/teacher_args_handler.py``.

    Parameters
    ----------
    task_space:
        Bounded 1-D Box of dimension ``d``.
    seed:
        Seed of the teacher's generator; it draws the initial weights, the GAN's noise, the
        task noise and the replay choices (no other random source is used).
    success_threshold:
        Required. An episode is a success when its raw return (before ``return_bounds``
        scaling) is strictly above this (as ``percent_mastered`` counts mastery).
    noise_level:
        Std of the Gaussian noise added to generated and to replayed tasks, as a fraction of
        each dimension's range (``state_noise_level``, 0.01).
    success_distance_threshold:
        A mastered task joins the replay buffer only if it is farther than this fraction of
        the task space's diagonal from every task in it (0.01).
    update_size:
        Number of labelled tasks between GAN trainings (``gg_update_size``, 100).
    n_rollouts:
        Episodes played on each generated task to estimate its success rate (2).
    intermediate_band:
        ``(low, high)``: a task is a GOID when ``low <= success rate <= high`` ((0.25, 0.75));
        above ``high`` it counts as mastered and may be replayed.
    replay_ratio:
        Probability of replaying a mastered task instead of generating one (``p_old``, 0.2).
    generator_layers, discriminator_layers:
        Hidden widths: (256, 256) ReLU for the generator (tanh output), (128, 128) leaky ReLU
        (slope 0.1) for the discriminator (linear output).
    noise_size:
        Dimension of the generator's Gaussian input; ``None``: ``d`` (as the original).
    batch_size:
        GAN batch: this many labelled tasks and this many generated ones per step (64).
    learning_rate:
        RMSProp learning rate of both networks (0.001; decay 0.9, TensorFlow 1 semantics).
    gan_iterations:
        Discriminator/generator step pairs per training (250).
    max_pending:
        At most this many generated tasks wait for their ``n_rollouts`` returns; the oldest
        are forgotten beyond it (a guard for loops that sample without updating).
    initial_distribution:
        Optional task distribution (a ``teacher_student_env.distributions`` object or its
        dict) of easy tasks: the GAN is first trained to generate ``pretrain_size`` (1000)
        draws of it, all labelled GOIDs, for ``pretrain_iterations`` (500) steps, as the
        original does with TeachMyAgent's "original"/"high" expert knowledge. ``None``: an
        untrained generator (its "low" level).
    return_bounds:
        As for every teacher (only the success test uses the returns).

    Returns for tasks the GAN did not generate (replayed ones, or tasks from elsewhere) are
    counted but label nothing, as in the original.
    """

    name = "goal-gan"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        success_threshold: float | None = None,
        initial_distribution: Any = None,
        noise_level: float = 0.01,
        success_distance_threshold: float = 0.01,
        update_size: int = 100,
        n_rollouts: int = 2,
        intermediate_band: tuple[float, float] = (0.25, 0.75),
        replay_ratio: float = 0.2,
        generator_layers: tuple[int, ...] = (256, 256),
        discriminator_layers: tuple[int, ...] = (128, 128),
        noise_size: int | None = None,
        batch_size: int = 64,
        learning_rate: float = 1e-3,
        gan_iterations: int = 250,
        max_pending: int = 10000,
        pretrain_size: int = 1000,
        pretrain_iterations: int = 500,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        if success_threshold is None:
            raise ValueError(
                "GoalGAN needs success_threshold (the raw return above which an episode is a "
                "success); pass success_threshold=... (the env's teacher_defaults declare one)"
            )
        self.success_threshold = check_float("success_threshold", success_threshold)
        self.noise_level = check_float("noise_level", noise_level, 0.0)
        self.success_distance_threshold = check_float("success_distance_threshold", success_distance_threshold, 0.0)
        self.update_size = check_int("update_size", update_size, 1)
        self.n_rollouts = check_int("n_rollouts", n_rollouts, 1)
        self.intermediate_band = check_unit_interval_pair("intermediate_band", intermediate_band)
        self.replay_ratio = check_float("replay_ratio", replay_ratio, 0.0, 1.0)
        self.generator_layers = check_layer_widths("generator_layers", generator_layers)
        self.discriminator_layers = check_layer_widths("discriminator_layers", discriminator_layers)
        d = self.task_space.shape[0]
        self.noise_size = None if noise_size is None else check_int("noise_size", noise_size, 1)
        self.batch_size = check_int("batch_size", batch_size, 1)
        self.learning_rate = check_float("learning_rate", learning_rate, 0.0, lo_open=True)
        self.gan_iterations = check_int("gan_iterations", gan_iterations, 0)
        self.max_pending = check_int("max_pending", max_pending, 1)
        self.pretrain_size = check_int("pretrain_size", pretrain_size, 1)
        self.pretrain_iterations = check_int("pretrain_iterations", pretrain_iterations, 0)
        dist = None
        if initial_distribution is not None:
            try:
                from teacher_student_env.distributions import as_distribution
            except ImportError as exc:  # pragma: no cover - before the distributions module
                raise ImportError(f"initial_distribution needs teacher_student_env.distributions: {exc}") from exc
            dist = as_distribution(initial_distribution, self.task_space, "initial_distribution")
        self.initial_distribution = None if dist is None else dist.to_dict()

        low, high = self.task_space.low, self.task_space.high
        self._center = low + 0.5 * (high - low)
        # the original's normalisation: tasks map to [-1/2, 1/2], the generator's tanh to
        # twice the task space (then clipped); 1e-6 keeps degenerate dimensions finite
        self._span = (high - low) + 2e-6
        self._noise_std = self.noise_level * (high - low)
        self._min_distance = self.success_distance_threshold * float(np.linalg.norm(high - low))
        self._threshold = float(self.scale_return(self.success_threshold))
        nz = d if self.noise_size is None else self.noise_size
        self._nz = nz
        self._gen = _mlp_params(self.rng, [nz, *self.generator_layers, d])
        self._dis = _mlp_params(self.rng, [d, *self.discriminator_layers, 1])
        self._gen_opt = RMSProp(self._gen, self.learning_rate)
        self._dis_opt = RMSProp(self._dis, self.learning_rate)
        self._queue: list[np.ndarray] = []
        # generated task (bytes) -> list of success lists, oldest first (a task generated
        # twice, e.g. after clipping, has two lists; returns go to the first)
        #: generated tasks whose rollouts are under way: (task, [successes so far]), in order
        self._pending = PendingTasks(cap=self.max_pending)
        self._contexts: list[np.ndarray] = []
        self._labels: list[bool] = []
        self._buffer = np.zeros((0, d))
        self._n_trainings = 0
        self._last_losses: list[float] = []
        if dist is not None:  # the original's pretraining: the GAN learns the initial tasks
            tasks = np.clip(dist.sample(self.pretrain_size, self.rng), low, high)
            self._fit(tasks, np.ones(len(tasks), dtype=bool), self.pretrain_iterations)

    # ------------------------------------------------------------------ networks
    def _generate(self, z: np.ndarray) -> np.ndarray:
        """Generator outputs in the task space (before noise), shape ``(n, d)``."""
        with torch.no_grad(), torch_threads(1):
            out = _forward_gen(self._gen, torch.from_numpy(z.astype(np.float32)))
        return self._center + out.double().numpy() * self._span

    def _fit(self, tasks: np.ndarray, goid: np.ndarray, iterations: int) -> None:
        """``iterations`` discriminator/generator step pairs on labelled tasks ``(m, d)``."""
        x = ((np.asarray(tasks) - self._center) / self._span).astype(np.float32)
        y = np.asarray(goid, dtype=np.float32)[:, None]
        m, b = x.shape[0], self.batch_size
        noise = self.rng.standard_normal((iterations, b, self._nz)).astype(np.float32)
        with torch_threads(1):
            X, T = torch.from_numpy(x), torch.from_numpy(2.0 * y - 1.0)
            fake_t = torch.full((b, 1), -1.0)
            start = 0
            d_loss = g_loss = torch.zeros(())
            for i in range(iterations):
                if m <= b:  # the original feeds the whole set when it is smaller than a batch
                    xb, tb = X, T
                else:
                    idx = (start + np.arange(b)) % m
                    start = (start + b) % m
                    xb, tb = X[idx], T[idx]
                # the generator's weights do not change in the discriminator's step, so one
                # forward pass serves both steps (the original runs it twice, same values)
                fake = _forward_gen(self._gen, torch.from_numpy(noise[i]))
                pred = _forward_dis(self._dis, torch.cat([xb, fake.detach()]))
                d_loss = torch.mean((torch.cat([tb, fake_t]) - pred) ** 2)
                self._dis_opt.step(torch.autograd.grad(d_loss, self._dis))
                g_loss = torch.mean((_forward_dis(self._dis, fake) - 1.0) ** 2)
                self._gen_opt.step(torch.autograd.grad(g_loss, self._gen))
        self._last_losses = [float(d_loss.detach()), float(g_loss.detach())]
        if not all(bool(torch.isfinite(p).all()) for p in self._gen + self._dis):
            raise FloatingPointError(
                f"GoalGAN training diverged (losses {self._last_losses}); try a smaller learning_rate")
        self._n_trainings += 1

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        d = self.task_space.shape[0]
        low, high = self.task_space.low, self.task_space.high
        out = np.empty((n, d))
        new_slots: list[int] = []  # slots of freshly generated tasks
        new_z, new_eps = [], []
        copies: list[tuple[int, int]] = []  # (slot, index into new_slots)
        queue = list(self._queue)
        queued_new: list[int] = []  # copies still to play of tasks generated in this call
        for i in range(n):
            if queued_new:
                copies.append((i, queued_new.pop(0)))
                continue
            if queue:
                out[i] = queue.pop(0)
                continue
            u = self.rng.random()
            if u > self.replay_ratio or self._buffer.shape[0] == 0:
                new_z.append(self.rng.standard_normal(self._nz))
                new_eps.append(self.rng.standard_normal(d))
                new_slots.append(i)
                queued_new.extend([len(new_slots) - 1] * (self.n_rollouts - 1))
            else:
                j = int(self.rng.integers(self._buffer.shape[0]))
                out[i] = np.clip(self._buffer[j] + self._noise_std * self.rng.standard_normal(d), low, high)
        new_tasks = np.zeros((0, d))
        if new_slots:
            new_tasks = self._generate(np.asarray(new_z)) + self._noise_std * np.asarray(new_eps)
            new_tasks = np.clip(new_tasks, low, high)
            for k, slot in enumerate(new_slots):
                out[slot] = new_tasks[k]
                self._add_pending(new_tasks[k])
            for slot, k in copies:
                out[slot] = new_tasks[k]
        self._queue = queue + [new_tasks[k].copy() for k in queued_new]
        return out

    def _add_pending(self, task: np.ndarray) -> None:
        self._pending.push(task, [])  # the oldest are dropped past max_pending

    def sampling_horizon(self) -> int:
        """Episodes until a generated task can complete its rollouts (which changes the
        replay buffer or triggers training): at most ``n_rollouts``."""
        need = self.n_rollouts
        for _, results in self._pending.items:
            need = min(need, self.n_rollouts - len(results))
        return max(1, need)

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        hit = self._pending.first(task)
        if hit is not None:
            i, results, t = hit
            results.append(1.0 if episodic_return > self._threshold else 0.0)
            if len(results) >= self.n_rollouts:
                rate = float(np.mean(results))
                lo, hi = self.intermediate_band
                self._contexts.append(t.copy())
                self._labels.append(lo <= rate <= hi)
                if rate > hi:
                    self._add_success(t)
                self._pending.remove_at(i)
        if len(self._contexts) >= self.update_size:
            if any(self._labels):
                self._fit(np.asarray(self._contexts), np.asarray(self._labels), self.gan_iterations)
            self._contexts, self._labels = [], []

    def _add_success(self, task: np.ndarray) -> None:
        if (self._buffer.shape[0] and self._min_distance > 0
                and np.min(np.linalg.norm(self._buffer - task, axis=1)) <= self._min_distance):
            return
        self._buffer = np.vstack([self._buffer, task[None]])

    # ------------------------------------------------------------------ state
    def _get_state(self) -> dict[str, Any]:
        d = self.task_space.shape[0]
        return {
            "generator": params_to_arrays(self._gen),
            "discriminator": params_to_arrays(self._dis),
            "generator_optimizer": self._gen_opt.get_state(),
            "discriminator_optimizer": self._dis_opt.get_state(),
            "queue": np.asarray(self._queue, dtype=np.float64).reshape(-1, d),
            # one row per pending task (a task pending twice: two rows), its results as a
            # one-element list (the format before issue 31 grouped equal tasks' lists)
            "pending_tasks": np.asarray([t for t, _ in self._pending.items], dtype=np.float64).reshape(-1, d),
            "pending_results": [[list(r)] for _, r in self._pending.items],
            "contexts": np.asarray(self._contexts, dtype=np.float64).reshape(-1, d),
            "labels": np.asarray(self._labels, dtype=bool),
            "success_buffer": self._buffer.copy(),
            "n_trainings": int(self._n_trainings),
            "last_losses": list(self._last_losses),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        keys = set(self._get_state())
        if set(state) != keys:
            raise ValueError(f"algorithm state keys must be {sorted(keys)}; got {sorted(state)}")
        d = self.task_space.shape[0]
        gen = check_arrays("generator", state["generator"], self._gen)
        dis = check_arrays("discriminator", state["discriminator"], self._dis)
        gen_ms = self._gen_opt.check_state("generator_optimizer", state["generator_optimizer"])
        dis_ms = self._dis_opt.check_state("discriminator_optimizer", state["discriminator_optimizer"])
        queue = _tasks(state["queue"], d, "queue")
        pending_tasks = _tasks(state["pending_tasks"], d, "pending_tasks")
        results = state["pending_results"]
        if not isinstance(results, list) or len(results) != pending_tasks.shape[0]:
            raise ValueError("pending_results must be a list with one entry per pending task")
        pending = PendingTasks(cap=self.max_pending)
        for t, lists in zip(pending_tasks, results):
            if not isinstance(lists, list) or not lists or not all(
                isinstance(r, list) and len(r) < self.n_rollouts and all(v in (0.0, 1.0) for v in r)
                for r in lists
            ):
                raise ValueError("pending_results entries must be non-empty lists of success lists")
            for r in lists:  # one list per pending instance (several: the format before issue 31)
                pending.items.append((t.copy(), [float(v) for v in r]))
        if len(pending) > self.max_pending:
            raise ValueError(f"{len(pending)} pending tasks, more than max_pending={self.max_pending}")
        contexts = _tasks(state["contexts"], d, "contexts")
        labels = np.asarray(state["labels"])
        if labels.dtype != bool or labels.shape != (contexts.shape[0],):
            raise ValueError(f"labels must be {contexts.shape[0]} booleans (one per context)")
        buffer = _tasks(state["success_buffer"], d, "success_buffer")
        n_tr = state["n_trainings"]
        if isinstance(n_tr, bool) or not isinstance(n_tr, (int, np.integer)) or n_tr < 0:
            raise ValueError(f"n_trainings must be an int >= 0; got {n_tr!r}")
        losses = state["last_losses"]
        if not isinstance(losses, list) or len(losses) not in (0, 2):
            raise ValueError("last_losses must be a list of 0 or 2 numbers")
        # everything checked: assign
        copy_into(self._gen, gen)
        copy_into(self._dis, dis)
        self._gen_opt.set_checked(gen_ms)
        self._dis_opt.set_checked(dis_ms)
        self._queue = [q.copy() for q in queue]
        self._pending = pending
        self._contexts = [c.copy() for c in contexts]
        self._labels = [bool(v) for v in labels]
        self._buffer = buffer.copy()
        self._n_trainings = int(n_tr)
        self._last_losses = [float(v) for v in losses]

    def snapshot(self) -> dict[str, Any]:
        return {
            "kind": self.name,
            "n_trainings": self._n_trainings,
            "n_labelled": len(self._labels),
            "n_goid": int(sum(self._labels)),
            "replay_buffer_size": int(self._buffer.shape[0]),
            "last_losses": list(self._last_losses),
        }


def _tasks(value: Any, d: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != d or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a finite array of shape (n, {d}); got shape {arr.shape}")
    return arr


def _forward_gen(params: list[Any], z: Any) -> Any:
    """ReLU hidden layers, tanh output."""
    h = z
    for i in range(0, len(params) - 2, 2):
        h = torch.relu(torch.addmm(params[i + 1], h, params[i]))
    return torch.tanh(torch.addmm(params[-1], h, params[-2]))


def _forward_dis(params: list[Any], x: Any) -> Any:
    """Leaky-ReLU hidden layers (``max(0.1 h, h)``), linear output."""
    h = x
    for i in range(0, len(params) - 2, 2):
        h = torch.nn.functional.leaky_relu(torch.addmm(params[i + 1], h, params[i]), 0.1)
    return torch.addmm(params[-1], h, params[-2])
