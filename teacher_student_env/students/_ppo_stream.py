"""PPOStudent's helpers for the walkers: running normalisation and the episode stream.

* :class:`RunningNorm`: stable-baselines3's ``VecNormalize`` (running mean/variance of the
  observations, ``epsilon`` 1e-8, count initialised to 1e-4; rewards divided by the running
  standard deviation of each env's discounted return; both clipped), as plain data for the
  student's ``state_dict``. Evaluation and value estimates use the statistics frozen.
* :class:`EpisodeStream`: ``num_envs`` envs played in lockstep in one process, each on its own
  task; whenever an env's episode ends the driver gets it back (task, raw return, length)
  before the env takes its next task from the same teacher (so the teacher sees every finished
  episode, in the order they finish, and updates before it picks the freed env's next task).
  Its state (each in-flight episode's task, reset seed and actions so far) is plain data; a
  restored stream rebuilds each env's physics by replaying the episode's actions from its
  reset, and refuses to continue (ValueError) if the replay does not reproduce the saved
  observation (a non-deterministic env cannot resume exactly).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["EpisodeStream", "RunningNorm"]


class _MeanStd:
    """Running mean and variance (SB3's ``RunningMeanStd``, parallel update)."""

    def __init__(self, shape: tuple[int, ...], epsilon: float = 1e-4) -> None:
        self.mean = np.zeros(shape, np.float64)
        self.var = np.ones(shape, np.float64)
        self.count = float(epsilon)

    def update(self, x: np.ndarray) -> None:
        bm, bv, bc = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = bm - self.mean
        tot = self.count + bc
        self.mean = self.mean + delta * bc / tot
        m2 = self.var * self.count + bv * bc + delta**2 * self.count * bc / tot
        self.var = m2 / tot
        self.count = tot

    def state(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": self.count}

    def load(self, s: dict[str, Any]) -> None:
        mean, var = np.asarray(s["mean"], np.float64), np.asarray(s["var"], np.float64)
        if mean.shape != self.mean.shape or var.shape != self.var.shape:
            raise ValueError(f"normalisation statistics of shape {mean.shape}, expected {self.mean.shape}")
        self.mean, self.var, self.count = mean, var, float(s["count"])


class RunningNorm:
    """Observation normalisation and reward scaling as SB3's ``VecNormalize``."""

    EPS = 1e-8

    def __init__(self, obs_dim: int, *, normalize_obs: bool, normalize_reward: bool,
                 clip_obs: float, clip_reward: float, gamma: float) -> None:
        self.normalize_obs = normalize_obs
        self.normalize_reward = normalize_reward
        self.clip_obs, self.clip_reward, self.gamma = clip_obs, clip_reward, gamma
        self.obs_rms = _MeanStd((obs_dim,))
        self.ret_rms = _MeanStd(())

    @property
    def active(self) -> bool:
        return self.normalize_obs or self.normalize_reward

    def obs(self, raw: np.ndarray, update: bool) -> np.ndarray:
        """``raw`` (k, obs_dim) normalised (float32); the statistics first take ``raw`` when
        ``update`` (SB3 updates, then normalises)."""
        if not self.normalize_obs:
            return np.asarray(raw, np.float32)
        raw = np.asarray(raw, np.float64)
        if update:
            self.obs_rms.update(raw)
        out = (raw - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.EPS)
        return np.clip(out, -self.clip_obs, self.clip_obs).astype(np.float32)

    def reward(self, r: np.ndarray, ret: np.ndarray, done: np.ndarray, update: bool) -> np.ndarray:
        """Scaled rewards of one step of ``k`` envs; ``ret`` (k,) is each env's running
        discounted return (updated in place, reset where ``done``)."""
        if not self.normalize_reward:
            return np.asarray(r, np.float64)
        r = np.asarray(r, np.float64)
        ret *= self.gamma
        ret += r
        if update:
            self.ret_rms.update(ret.copy())
        out = np.clip(r / np.sqrt(self.ret_rms.var + self.EPS), -self.clip_reward, self.clip_reward)
        ret[np.asarray(done, bool)] = 0.0
        return out

    def reward_scale(self) -> float:
        """What the scaled rewards are multiplied by to give raw ones (1 without scaling)."""
        return float(np.sqrt(self.ret_rms.var + self.EPS)) if self.normalize_reward else 1.0

    def state(self) -> dict[str, Any]:
        return {"obs_rms": self.obs_rms.state(), "ret_rms": self.ret_rms.state()}

    def load(self, s: dict[str, Any]) -> None:
        obs, ret = _MeanStd(self.obs_rms.mean.shape), _MeanStd(())
        obs.load(s["obs_rms"])
        ret.load(s["ret_rms"])
        self.obs_rms, self.ret_rms = obs, ret


class EpisodeStream:
    """The lockstep envs of :meth:`PPOStudent.run_next_episode` (see the module docstring).

    ``student`` provides ``_sample``, ``_to_env``, ``_store``, ``_update``, ``_episode_seed``,
    ``norm``, ``rng``, ``n_steps``, ``_n``, ``n_updates``, ``return_gamma``.
    """

    def __init__(self, venv: Any, obs_dim: int, act_dim: int) -> None:
        self.venv = venv
        m = self.m = venv.num_envs
        d = venv.task_space.shape[0]
        self.tasks = np.zeros((m, d))
        self.learn = np.ones(m, bool)
        self.seeds = np.zeros(m, np.int64)
        self.active = np.zeros(m, bool)  # an episode is in flight
        self.prev = np.full(m, -1, np.int64)
        self.ret = np.zeros(m)  # reward scaling's running discounted return
        self.obs = np.zeros((m, obs_dim), np.float32)  # normalised, what the policy sees
        self.raw_obs = np.zeros((m, obs_dim), np.float32)
        self.actions: list[list[np.ndarray]] = [[] for _ in range(m)]
        self.rewards: list[list[float]] = [[] for _ in range(m)]
        self.finished: list[tuple[np.ndarray, float, int, bool]] = []
        # each in-flight episode's raw observations (reset's, then every step's), rebuilt by
        # the replay on load; each finished episode's (raw observations, rewards, terminated), in the
        # order of ``finished``; the one last returned (for the student's per-step values)
        self.obs_trace: list[list[np.ndarray]] = [[] for _ in range(m)]
        self.finished_traces: list[tuple[np.ndarray, np.ndarray, bool] | None] = []
        self.last_trace: tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None = None
        self.updates_seen = -1
        self.needs_replay = False

    # ------------------------------------------------------------------ playing
    def next_episode(self, student: Any, next_task: Callable[[], tuple[np.ndarray, bool]]
                     ) -> tuple[np.ndarray, float, int, bool]:
        """Fill idle envs with tasks from ``next_task()`` (``(task, learn)``), step all until
        an episode ends; ``(task, return, length, learned)`` of the next finished one."""
        if self.needs_replay:
            self._replay(student)
        if self.updates_seen != student.n_updates:
            self.prev[:] = -1  # a rollout was trained on elsewhere: its indices are gone
            self.updates_seen = student.n_updates
        while not self.finished:
            idle = ~self.active
            if idle.any():
                self._assign(student, idle, next_task)
            acts = student._sample(self.obs, False, student.rng)
            env_acts = student._to_env(acts)
            o2, r, te, tr, _ = self.venv.step(env_acts)
            te, tr = np.asarray(te, bool), np.asarray(tr, bool)
            ended = te | tr
            learn = self.learn
            nobs = student.norm.obs(o2[learn], update=True) if learn.any() else None
            n2 = np.empty_like(self.obs)
            if nobs is not None:
                n2[learn] = nobs
            if (~learn).any():
                n2[~learn] = student.norm.obs(o2[~learn], update=False)
            scaled = np.zeros(self.m)
            if learn.any():
                ret_l = self.ret[learn]  # a copy (fancy indexing): written back below
                scaled[learn] = student.norm.reward(r[learn], ret_l, ended[learn], True)
                self.ret[learn] = ret_l
            raw2 = np.asarray(o2, np.float32)
            for s in range(self.m):
                self.actions[s].append(env_acts[s].copy())
                self.rewards[s].append(float(r[s]))
                self.obs_trace[s].append(raw2[s].copy())
                if learn[s]:
                    self.prev[s] = student._store(self.obs[s], acts[s], float(scaled[s]), n2[s],
                                                  bool(te[s]), bool(tr[s]), int(self.prev[s]))
            self.obs = n2
            self.raw_obs = raw2.copy()
            if student._n >= student.n_steps:
                student._update()
                self.prev[:] = -1
                self.updates_seen = student.n_updates
            for s in np.flatnonzero(ended):
                rews = self.rewards[s]
                g = student.return_gamma
                ret = float(sum(rews)) if g is None else float(sum(x * g**k for k, x in enumerate(rews)))
                self.finished.append((self.tasks[s].copy(), ret, len(rews), bool(self.learn[s])))
                self.finished_traces.append((np.stack(self.obs_trace[s]), np.asarray(rews, np.float64),
                                             bool(te[s])))
                self.active[s] = False
                self.actions[s], self.rewards[s], self.obs_trace[s] = [], [], []
        task, ret, length, learned = self.finished.pop(0)
        trace = self.finished_traces.pop(0)  # kept beside ``finished``, one per episode
        self.last_trace = None if trace is None else (task, *trace)
        return task, ret, length, learned

    def _assign(self, student: Any, idle: np.ndarray, next_task: Callable[[], tuple[np.ndarray, bool]]) -> None:
        for s in np.flatnonzero(idle):
            task, learn = next_task()
            self.tasks[s] = task
            self.learn[s] = bool(learn)
            self.seeds[s] = student._episode_seed()
        seeds: list[int | None] = [int(x) if i else None for x, i in zip(self.seeds, idle)]
        o, _ = self.venv.reset(seed=seeds, options={"task": self.tasks, "reset_mask": idle})
        o = np.asarray(o, np.float32)
        for s in np.flatnonzero(idle):
            self.obs[s] = student.norm.obs(o[s:s + 1], update=bool(self.learn[s]))[0]
            self.raw_obs[s] = o[s]
            self.obs_trace[s] = [o[s].copy()]
            self.prev[s] = -1
            self.ret[s] = 0.0
            self.active[s] = True

    # ------------------------------------------------------------------ state
    def state(self) -> dict[str, Any]:
        return {
            "tasks": self.tasks.tolist(), "learn": self.learn.tolist(), "seeds": self.seeds.tolist(),
            "active": self.active.tolist(), "prev": self.prev.tolist(), "ret": self.ret.tolist(),
            "obs": self.obs.astype(np.float64).tolist(), "raw_obs": self.raw_obs.astype(np.float64).tolist(),
            "actions": [np.asarray(a, np.float64).tolist() for a in self.actions],
            "rewards": [list(r) for r in self.rewards],
            "finished": [[t.tolist(), r, n, lrn] for t, r, n, lrn in self.finished],
            # the finished episodes' raw observations and rewards (the in-flight ones' are
            # rebuilt by the replay): the per-step values of episodes not yet handed out
            "finished_traces": [None if tr is None else [tr[0].astype(np.float64).tolist(), tr[1].tolist(), tr[2]]
                                for tr in self.finished_traces],
            "updates_seen": self.updates_seen,
        }

    def load(self, s: dict[str, Any]) -> None:
        if len(s["active"]) != self.m:
            raise ValueError(f"the saved stream has {len(s['active'])} envs, this student {self.m}")
        self.tasks = np.asarray(s["tasks"], np.float64).reshape(self.tasks.shape)
        self.learn = np.asarray(s["learn"], bool)
        self.seeds = np.asarray(s["seeds"], np.int64)
        self.active = np.asarray(s["active"], bool)
        self.prev = np.asarray(s["prev"], np.int64)
        self.ret = np.asarray(s["ret"], np.float64)
        self.obs = np.asarray(s["obs"], np.float32).reshape(self.obs.shape)
        self.raw_obs = np.asarray(s["raw_obs"], np.float32).reshape(self.raw_obs.shape)
        act_dim = self.venv.single_action_space.shape[0]
        self.actions = [[np.asarray(x, np.float32).reshape(act_dim) for x in a] for a in s["actions"]]
        self.rewards = [[float(x) for x in r] for r in s["rewards"]]
        self.finished = [(np.asarray(t, np.float64), float(r), int(n), bool(lrn)) for t, r, n, lrn in s["finished"]]
        # states saved before the traces were kept have none: those episodes report no values
        traces = s.get("finished_traces") or [None] * len(self.finished)
        if len(traces) != len(self.finished):
            raise ValueError(f"the saved stream has {len(self.finished)} finished episodes and "
                             f"{len(traces)} traces")
        self.finished_traces = [None if tr is None else (np.asarray(tr[0], np.float32), np.asarray(tr[1], np.float64),
                                                         bool(tr[2])) for tr in traces]
        self.obs_trace = [[] for _ in range(self.m)]
        self.last_trace = None
        self.updates_seen = int(s["updates_seen"])
        self.needs_replay = bool(self.active.any())

    def _replay(self, student: Any) -> None:
        """Rebuild the in-flight episodes' envs: reset on (task, seed), replay the actions."""
        act = self.active
        seeds: list[int | None] = [int(x) if a else None for x, a in zip(self.seeds, act)]
        o, _ = self.venv.reset(seed=seeds, options={"task": self.tasks, "reset_mask": act})
        raw = np.asarray(o, np.float32).copy()
        for s in np.flatnonzero(act):
            self.obs_trace[s] = [raw[s].copy()]
        longest = max((len(self.actions[s]) for s in np.flatnonzero(act)), default=0)
        zero = np.zeros(self.venv.single_action_space.shape, self.venv.single_action_space.dtype)
        for k in range(longest):
            # envs whose episode is shorter than k (or idle) are stepped on their own copies:
            # replay each env separately so no env takes a step it did not take
            for s in np.flatnonzero(act):
                if k < len(self.actions[s]):
                    o2, *_ = self.venv.envs[s].step(self.actions[s][k].astype(zero.dtype))
                    raw[s] = o2
                    self.obs_trace[s].append(np.asarray(o2, np.float32).copy())
        for s in np.flatnonzero(act):
            if not np.array_equal(raw[s], self.raw_obs[s]):
                raise ValueError(
                    f"cannot resume exactly: replaying env {s}'s episode (task {self.tasks[s].tolist()}, "
                    f"seed {int(self.seeds[s])}, {len(self.actions[s])} actions) does not reproduce its "
                    "saved observation (the env is not deterministic given seed, task and actions)")
        # idle envs are reset before they step again (their episodes were over)
        self.venv.done[:] = ~act
        self.needs_replay = False
