"""PAIRED (Dennis et al., NeurIPS 2020, "Emergent Complexity and Zero-shot Transfer via
Unsupervised Environment Design") for bounded Box task spaces.

Three learners: the **protagonist** (the run's student), the **antagonist** (a second student
of the same kind, :meth:`PAIRED.set_antagonist`; the run builder makes it) and the
**adversary**, this teacher, an RL agent whose action is a task. Each task the adversary
proposes is played by both students, each training on its own episode; the adversary's reward
is the **regret** ``R_antagonist - R_protagonist``. The adversary thus proposes tasks that a
student can solve (the antagonist does) but the protagonist cannot yet.

**The adversary** here is a policy-gradient agent with one action per episode and no
observation (the paper's adversary builds a grid level step by step; a Box task is one action):
a diagonal Gaussian over ``z`` in ``R^d``, the task ``low + (high - low) (tanh(z) + 1) / 2``.
Every ``update_interval`` episodes it takes one Adam ascent step (learning rate ``lr``) on
``mean(A_i log pi(z_i)) + entropy_coef * H(pi)``, where ``A_i`` is the batch's regret,
centred and divided by its standard deviation (0 when all regrets are equal); ``z_i`` is
recovered from the task (``atanh``, so tasks the teacher did not propose count too). Its
log-std stays in ``[log 1e-3, log 10]``.

**Compute.** Every episode costs two: the antagonist plays (and learns on) each task too, so a
run costs about twice the protagonist's steps and updates. As in the original, the antagonist's
steps count in the budget: :meth:`PAIRED.pop_extra_steps` gives them to the training driver,
which adds them to its step counter (a run of ``total_steps`` gives the protagonist about half).

**Units.** The regret subtracts two returns of the same kind of student on the same task, both
raw episodic returns of the run (undiscounted from the driver), both scaled by the same
``return_bounds``: one unit.

**State.** :meth:`state_dict` holds the adversary (plain data); the antagonist is a student and
is saved beside the protagonist by the training driver's checkpoints (``antagonist.*`` in each
checkpoint directory), not inside the teacher's state. Set it again after building a teacher.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.spaces import check_return
from teacher_student_env.teacher import Teacher

__all__ = ["PAIRED"]

_BETA1, _BETA2, _ADAM_EPS = 0.9, 0.999, 1e-8
_LOG_STD_RANGE = (float(np.log(1e-3)), float(np.log(10.0)))
_EDGE = 1.0 - 1e-6


class PAIRED(Teacher):
    """PAIRED's adversary on a Box task space; the antagonist is set with :meth:`set_antagonist`.

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling, applied to both students' returns.
    lr: the adversary's Adam learning rate, > 0 (0.05).
    update_interval: episodes per policy-gradient step, >= 2 (16).
    entropy_coef: weight of the policy's entropy in the adversary's objective, >= 0 (0.0).
    init_log_std: initial log-std of the Gaussian over ``z``, in ``[log 1e-3, log 10]`` (0.0:
        tasks spread over the whole box, denser in the middle).
    """

    name = "paired"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        lr: float = 0.05,
        update_interval: int = 16,
        entropy_coef: float = 0.0,
        init_log_std: float = 0.0,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self.lr = check_float("lr", lr, 0.0, lo_open=True)
        self.update_interval = check_int("update_interval", update_interval, 2)
        self.entropy_coef = check_float("entropy_coef", entropy_coef, 0.0)
        self.init_log_std = check_float("init_log_std", init_log_std, *_LOG_STD_RANGE)
        d = self.task_space.shape[0]
        self._low = self.task_space.low.astype(np.float64)
        self._span = (self.task_space.high - self.task_space.low).astype(np.float64)
        self.antagonist: Any = None
        self.mean = np.zeros(d)
        self.log_std = np.full(d, self.init_log_std)
        self.adam_m = np.zeros(2 * d)
        self.adam_v = np.zeros(2 * d)
        self.adam_t = 0
        self.batch_z = np.empty((0, d))
        self.batch_regret = np.empty(0)
        self.pending_steps = 0
        self.antagonist_episodes = 0
        self.last_regret = 0.0

    # ------------------------------------------------------------------ antagonist
    def set_antagonist(self, student: Any) -> None:
        """Use ``student`` (a :class:`~teacher_student_env.Student` of the protagonist's kind)
        as the antagonist: it plays every task given to :meth:`update`, learning on it."""
        if not callable(getattr(student, "run_episode", None)):
            raise TypeError(f"antagonist must be a Student (with run_episode); got {type(student).__name__}")
        if getattr(student, "task_space", None) is not None and (
                student.task_space.shape != self.task_space.shape
                or not np.array_equal(student.task_space.low, self.task_space.low)
                or not np.array_equal(student.task_space.high, self.task_space.high)):
            raise ValueError(f"antagonist task space {student.task_space} differs from the teacher's "
                             f"{self.task_space}")
        self.antagonist = student

    def pop_extra_steps(self) -> int:
        """Environment steps the antagonist played since the last call (the driver adds them
        to the run's budget); resets the count."""
        steps, self.pending_steps = self.pending_steps, 0
        return steps

    def _antagonist_return(self, task: np.ndarray) -> float:
        if self.antagonist is None:
            raise RuntimeError("PAIRED has no antagonist: call teacher.set_antagonist(student) with "
                               "a second student of the protagonist's kind (the run builder does)")
        r = check_return(self.antagonist.run_episode(task.copy()), "antagonist return")
        length = getattr(self.antagonist, "last_episode_length", None)
        steps = 1 if length is None else check_int("antagonist last_episode_length", length, 1)
        self.pending_steps += steps
        self.antagonist_episodes += 1
        return float(self.scale_return(r))

    # ------------------------------------------------------------------ adversary
    def _to_task(self, z: np.ndarray) -> np.ndarray:
        return self._low + self._span * (np.tanh(z) + 1.0) / 2.0

    def _to_z(self, task: np.ndarray) -> np.ndarray:
        u = 2.0 * (task - self._low) / np.where(self._span > 0, self._span, 1.0) - 1.0
        return np.arctanh(np.clip(u, -_EDGE, _EDGE))

    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        z = self.mean + np.exp(self.log_std) * self.rng.standard_normal((n, self.mean.shape[0]))
        return self._to_task(z)

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        regret = self._antagonist_return(task) - episodic_return
        self.last_regret = float(regret)
        self.batch_z = np.concatenate([self.batch_z, self._to_z(task)[None, :]])
        self.batch_regret = np.append(self.batch_regret, regret)
        if self.batch_regret.shape[0] >= self.update_interval:
            self._policy_step()
            self.batch_z = self.batch_z[:0]
            self.batch_regret = self.batch_regret[:0]

    def _policy_step(self) -> None:
        r = self.batch_regret
        sd = float(r.std())
        adv = (r - r.mean()) / sd if sd > 1e-12 else np.zeros_like(r)
        var = np.exp(2.0 * self.log_std)
        diff = self.batch_z - self.mean
        g_mean = np.mean(adv[:, None] * diff / var, axis=0)
        g_log_std = np.mean(adv[:, None] * (diff ** 2 / var - 1.0), axis=0) + self.entropy_coef
        g = np.concatenate([g_mean, g_log_std])
        self.adam_t += 1
        self.adam_m = _BETA1 * self.adam_m + (1.0 - _BETA1) * g
        self.adam_v = _BETA2 * self.adam_v + (1.0 - _BETA2) * g * g
        step = self.lr * (self.adam_m / (1.0 - _BETA1 ** self.adam_t)) / (
            np.sqrt(self.adam_v / (1.0 - _BETA2 ** self.adam_t)) + _ADAM_EPS)
        d = self.mean.shape[0]
        self.mean = self.mean + step[:d]
        self.log_std = np.clip(self.log_std + step[d:], *_LOG_STD_RANGE)

    # ------------------------------------------------------------------ state
    _KEYS = ("mean", "log_std", "adam_m", "adam_v", "adam_t", "batch_z", "batch_regret",
             "pending_steps", "antagonist_episodes", "last_regret")

    def _get_state(self) -> dict[str, Any]:
        return {"mean": self.mean.copy(), "log_std": self.log_std.copy(), "adam_m": self.adam_m.copy(),
                "adam_v": self.adam_v.copy(), "adam_t": int(self.adam_t),
                "batch_z": self.batch_z.copy(), "batch_regret": self.batch_regret.copy(),
                "pending_steps": int(self.pending_steps),
                "antagonist_episodes": int(self.antagonist_episodes),
                "last_regret": float(self.last_regret)}

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - set(self._KEYS)
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self.mean.shape[0]
        vecs = {}
        for key, n in (("mean", d), ("log_std", d), ("adam_m", 2 * d), ("adam_v", 2 * d)):
            v = np.asarray(state[key], dtype=np.float64)
            if v.shape != (n,):
                raise ValueError(f"{key} must have shape ({n},); got {v.shape}")
            vecs[key] = v.copy()
        if np.any(vecs["log_std"] < _LOG_STD_RANGE[0]) or np.any(vecs["log_std"] > _LOG_STD_RANGE[1]):
            raise ValueError(f"log_std must lie in {_LOG_STD_RANGE}")
        if np.any(vecs["adam_v"] < 0):
            raise ValueError("adam_v must be >= 0")
        regret = np.asarray(state["batch_regret"], dtype=np.float64).reshape(-1)
        z = np.asarray(state["batch_z"], dtype=np.float64)
        z = z.reshape(-1, d) if z.size else np.empty((0, d))
        if np.size(state["batch_z"]) != z.size or z.shape[0] != regret.shape[0] or (
                regret.shape[0] >= self.update_interval):
            raise ValueError(f"batch_z and batch_regret must hold the same number (< update_interval="
                             f"{self.update_interval}) of rows")
        ints = {}
        for key in ("adam_t", "pending_steps", "antagonist_episodes"):
            v = state[key]
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{key} must be an int >= 0; got {v!r}")
            ints[key] = int(v)
        last = float(state["last_regret"])
        self.mean, self.log_std = vecs["mean"], vecs["log_std"]
        self.adam_m, self.adam_v = vecs["adam_m"], vecs["adam_v"]
        self.batch_z, self.batch_regret = z, regret
        self.adam_t, self.pending_steps = ints["adam_t"], ints["pending_steps"]
        self.antagonist_episodes, self.last_regret = ints["antagonist_episodes"], last

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "paired", "mean_task" (d,), "log_std" (d,), "last_regret",
        "antagonist_episodes"}``; ``mean_task`` is the task at the Gaussian's mean."""
        return {"kind": self.name, "mean_task": self._to_task(self.mean), "log_std": self.log_std.copy(),
                "last_regret": float(self.last_regret),
                "antagonist_episodes": int(self.antagonist_episodes)}
