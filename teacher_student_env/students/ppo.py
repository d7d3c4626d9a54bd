"""PPOStudent: Proximal Policy Optimisation (clipped) as a teacher-student ``Student``.

The algorithm is stable-baselines3's ``PPO`` with its defaults (what psclklnk/currot trained
on the point mass), the networks are torchrl ``MLP`` s, the advantages torchrl's GAE
(``torchrl.objectives.value.functional.generalized_advantage_estimate`` semantics, written
here over a flat buffer of episodes that may be cut by rollouts):

* a Gaussian policy with a state-independent log standard deviation (initialised to
  ``log_std_init`` = 0), mean and value from two separate MLPs (``hidden_sizes``, tanh),
  orthogonal initialisation (gains sqrt(2) for hidden layers, 0.01 for the mean head, 1 for
  the value head), one Adam optimiser (``lr``, eps 1e-5) over everything;
* rollouts of ``n_steps`` environment steps; an action sampled from the policy is stored
  unclipped and clipped to the action box for the env; a time-limit truncation bootstraps
  (``r += gamma V(s_T)``), a termination does not;
* after each rollout, GAE(``gamma``, ``gae_lambda``), then ``n_epochs`` passes over shuffled
  minibatches of ``batch_size``: advantages normalised per minibatch, clipped surrogate
  (``clip_range``), value loss ``MSE(returns, V)`` times ``vf_coef``, entropy bonus
  ``ent_coef`` (0), global gradient norm clipped to ``max_grad_norm``.

Differences from stable-baselines3 (speed only, same algorithm): actions are sampled during
collection with a numpy copy of the policy's mean network (refreshed after every update; the
policy does not change within a rollout), and the rollout's values and log-probabilities are
computed by one batched torch forward at update time rather than step by step; minibatch
permutations come from the student's numpy generator. With a vector env, a rollout ends at
the first lockstep row at which ``n_steps`` transitions are stored (up to ``num_envs - 1``
more).

Episodes come from :meth:`PPOStudent.run_episode` (one task, the scalar env, as currot's
single-env ``DummyVecEnv``) or :meth:`PPOStudent.run_episodes` (many tasks at once through
``vector_env``); rollouts continue across calls, so a PPO update may happen in the middle of
an episode, exactly as in stable-baselines3. The return handed back (to the teacher) is
undiscounted, or discounted with ``return_gamma`` when given (currot's wrappers give their
teachers the discounted return, gamma 0.95).

For the walkers (issue 25): :meth:`PPOStudent.run_next_episode` plays ``num_envs`` envs in
lockstep, each on its own task from the one teacher, and hands back finished episodes one at
a time (the driver's loop with ``num_envs`` > 1); ``normalize_obs`` / ``normalize_reward`` are
SB3's ``VecNormalize``; ``fused_update`` computes the minibatch gradients by hand with the two
networks fused per layer (the same gradients as autograd). Helpers live in ``_ppo_stream`` and
``_ppo_fused``; ``docs/students.md`` ("PPO on the walkers") describes them.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import gymnasium as gym
import numpy as np

from ..checks import check_float
from ..envs.parametric import get_task_space, is_parametric
from ..serialization import rng_from_state, rng_state
from ..spaces import check_tasks
from ..student_configs import PPOConfig
from ._ppo_fused import FusedPPOStep
from ._ppo_stream import EpisodeStream, RunningNorm
from .torchrl_student import (
    _cpu_state,
    check_student_task,
    derive_seeds,
    episode_seed,
    flat_box_spaces,
    make_env,
    torch_runtime,
)

try:
    import torch
    from torch import nn
    from torchrl.modules import MLP
except ImportError as exc:  # pragma: no cover
    raise ImportError(
        "PPOStudent needs torch and torchrl: pip install 'teacher-student-env[torchrl]'"
    ) from exc

__all__ = ["PPOStudent"]

STATE_FORMAT = 1
_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}
_LOG_2PI = math.log(2.0 * math.pi)


def _mlp(in_features: int, out_features: int, hidden: tuple[int, ...], activation: str) -> MLP:
    return MLP(in_features=in_features, out_features=out_features, num_cells=list(hidden),
               activation_class=_ACTIVATIONS[activation])


def _ortho_init(net: nn.Module, out_gain: float) -> None:
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    for i, lin in enumerate(linears):
        nn.init.orthogonal_(lin.weight, gain=out_gain if i == len(linears) - 1 else math.sqrt(2.0))
        nn.init.zeros_(lin.bias)


class PPOStudent:
    """A PPO student (stable-baselines3's algorithm and defaults; see the module docstring).

    Parameters
    ----------
    env:
        The learning env: a gymnasium id, a zero-argument callable or an env (flat Box
        observations, bounded Box actions; parametric envs take tasks).
    vector_env:
        Optional vector env for :meth:`run_episodes` and :meth:`evaluate`: a gymnasium
        ``VectorEnv`` (or a zero-argument callable returning one) with autoreset disabled,
        whose ``reset(seed=..., options={"task": (n, d), "reset_mask": (n,)})`` resets the
        masked envs on their tasks (:class:`~teacher_student_env.envs.PointMassGateVectorEnv`).
    eval_env:
        The scalar env of :meth:`evaluate` without a vector env (default: another instance
        made from an id or callable ``env``, else ``env`` itself).
    seed:
        Seed of the student's generators and of the network initialisation (None: fresh
        entropy, recorded as :attr:`seed`).
    config, **hyperparameters:
        The hyperparameters: a :class:`~teacher_student_env.student_configs.PPOConfig` and/or
        its fields as keyword arguments over it (``n_steps``, ``batch_size``, ``n_epochs``,
        ``gamma``, ``gae_lambda``, ``lr``, ``clip_range``, ``ent_coef``, ``vf_coef``,
        ``max_grad_norm``, ``hidden_sizes``, ``activation``, ``log_std_init``,
        ``normalize_advantage``, ``adam_eps``, ``return_gamma``, ``eval_deterministic``,
        ``eval_seed``, ``normalize_obs``, ``normalize_reward``, ``clip_obs``, ``clip_reward``,
        ``num_envs``, ``fused_update``; each field's docstring gives its meaning, bounds and
        reference value). Unknown names: ValueError listing the allowed ones. They are also
        attributes of the student (``student.gamma``) and ``student.config``.
    device:
        Torch device of the networks and updates (``"cpu"`` default).
    num_threads:
        ``torch.set_num_threads`` at construction (default 1); None leaves it.
    """

    #: the hyperparameters' typed config (the run builder checks ``student_params`` against it)
    config_class = PPOConfig

    def __init__(
        self,
        env: Any,
        *,
        vector_env: Any = None,
        eval_env: Any = None,
        seed: int | None = None,
        config: PPOConfig | None = None,
        device: Any = "cpu",
        num_threads: int | None = 1,
        **hyperparameters: Any,
    ) -> None:
        self.config = cfg = PPOConfig.build(config, hyperparameters, "PPOStudent")
        for name in PPOConfig.fields():  # the hyperparameters, as attributes (sklearn's habit)
            setattr(self, name, getattr(cfg, name))
        hidden, activation = cfg.hidden_sizes, cfg.activation
        if self.num_envs > 1 and (isinstance(env, gym.Env) or not (isinstance(env, str) or callable(env))):
            raise ValueError("num_envs > 1 needs env as a gymnasium id or a zero-argument callable "
                             "(the student makes num_envs envs from it)")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        self.seed, self.num_threads, self.device = torch_runtime(seed, num_threads, device)

        self.env = make_env(env)
        self._eval_env_spec = eval_env if eval_env is not None or isinstance(env, gym.Env) else env
        self._eval_env: gym.Env | None = None
        if vector_env is not None and not isinstance(vector_env, gym.vector.VectorEnv):
            vector_env = vector_env() if callable(vector_env) else vector_env
            if not isinstance(vector_env, gym.vector.VectorEnv):
                raise TypeError("vector_env must be a gymnasium VectorEnv or a callable returning one")
        self.vector_env = vector_env
        (self.obs_dim, self.act_dim, self._act_low, self._act_high,
         self._act_dtype) = flat_box_spaces(self.env)
        self.task_space = get_task_space(self.env) if is_parametric(self.env) else None
        if vector_env is not None and (
                tuple(vector_env.single_observation_space.shape) != (self.obs_dim,)
                or tuple(vector_env.single_action_space.shape) != (self.act_dim,)):
            raise ValueError("vector_env's single observation/action spaces differ from env's")

        np_seq, _, init_seed = derive_seeds(self.seed)
        self.rng = np.random.default_rng(np_seq)
        with torch.random.fork_rng():
            torch.manual_seed(init_seed)
            self.pi_net = _mlp(self.obs_dim, self.act_dim, hidden, activation)
            self.vf_net = _mlp(self.obs_dim, 1, hidden, activation)
            _ortho_init(self.pi_net, 0.01)
            _ortho_init(self.vf_net, 1.0)
        self.log_std = nn.Parameter(torch.full((self.act_dim,), self.log_std_init))
        self.pi_net.to(self.device)
        self.vf_net.to(self.device)
        self.log_std.data = self.log_std.data.to(self.device)
        # the fused kernel (one call for all parameters) computes the same update, faster
        self.optimizer = torch.optim.Adam(self._parameters(), lr=self.lr, eps=self.adam_eps,
                                          fused=self.device.type in ("cpu", "cuda"))

        self.total_steps = 0
        self.n_episodes = 0
        self.n_updates = 0  # rollouts trained on
        self.n_gradient_steps = 0
        self.last_episode_length = 0
        self._trace: tuple[Any, ...] | None = None  # the last run_episode's (task, obs, rewards, terminated)
        self.last_episode_success: bool | None = None
        self.last_losses: dict[str, float] = {}
        cap = self.n_steps + max(vector_env.num_envs if vector_env is not None else 1, self.num_envs)
        self._buf = {
            "obs": np.zeros((cap, self.obs_dim), np.float32),
            "next_obs": np.zeros((cap, self.obs_dim), np.float32),
            "act": np.zeros((cap, self.act_dim), np.float32),
            "rew": np.zeros(cap, np.float64),
            "term": np.zeros(cap, bool),
            "trunc": np.zeros(cap, bool),
            "next": np.full(cap, -1, np.int64),
        }
        self._n = 0
        self.norm = RunningNorm(self.obs_dim, normalize_obs=self.normalize_obs,
                                normalize_reward=self.normalize_reward, clip_obs=self.clip_obs,
                                clip_reward=self.clip_reward, gamma=self.gamma)
        self._scalar_ret = np.zeros(1)  # reward scaling's running return of the scalar env
        self._stream: EpisodeStream | None = None
        if self.num_envs > 1:
            from ..envs.parametric_vector import ParametricVectorEnv

            self._stream = EpisodeStream(ParametricVectorEnv([lambda: make_env(env)] * self.num_envs),
                                         self.obs_dim, self.act_dim)
        self._fused = FusedPPOStep(self) if self.fused_update else None
        self._refresh_numpy_policy()

    # ------------------------------------------------------------------ networks
    def _parameters(self) -> list[torch.nn.Parameter]:
        return [*self.pi_net.parameters(), *self.vf_net.parameters(), self.log_std]

    def _refresh_numpy_policy(self) -> None:
        lins = [m for m in self.pi_net.modules() if isinstance(m, nn.Linear)]
        self._np_layers = [(lin.weight.detach().to("cpu").numpy().T.copy(),
                            lin.bias.detach().to("cpu").numpy().copy()) for lin in lins]
        self._np_std = np.exp(self.log_std.detach().to("cpu").numpy().astype(np.float64))
        self._tanh = self.activation == "tanh"

    def _np_mean(self, obs: np.ndarray) -> np.ndarray:
        h = obs
        last = len(self._np_layers) - 1
        for i, (w, b) in enumerate(self._np_layers):
            h = h @ w + b
            if i < last:
                h = np.tanh(h) if self._tanh else np.maximum(h, 0.0)
        return h

    def _sample(self, obs: np.ndarray, deterministic: bool, rng: np.random.Generator) -> np.ndarray:
        """Actions (float64, unclipped) for observations ``(n, obs_dim)``."""
        mean = self._np_mean(obs.astype(np.float32, copy=False)).astype(np.float64)
        if deterministic:
            return mean
        return mean + self._np_std * rng.standard_normal(mean.shape)

    def _to_env(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, self._act_low, self._act_high).astype(self._act_dtype)

    # ------------------------------------------------------------------ buffer and updates
    def _store(self, obs, act, rew, next_obs, term, trunc, prev: int) -> int:
        i = self._n
        b = self._buf
        b["obs"][i] = obs
        b["act"][i] = act
        b["rew"][i] = rew
        b["next_obs"][i] = next_obs
        b["term"][i] = term
        b["trunc"][i] = trunc
        b["next"][i] = -1
        if prev >= 0:
            b["next"][prev] = i
        self._n += 1
        self.total_steps += 1
        return i

    def _values(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.vf_net(torch.as_tensor(obs, device=self.device)).reshape(-1).to(
                "cpu", torch.float64).numpy()

    def _update(self) -> None:
        """GAE over the stored transitions, then ``n_epochs`` of minibatch updates."""
        n = self._n
        b = {k: v[:n] for k, v in self._buf.items()}
        values = self._values(b["obs"])
        next_values = self._values(b["next_obs"])
        g, lam = self.gamma, self.gae_lambda
        # truncation bootstraps (SB3's r += gamma V(terminal obs)); termination does not
        delta = b["rew"] + g * np.where(b["term"], 0.0, next_values) - values
        done = b["term"] | b["trunc"]
        adv = np.zeros(n)
        nxt = b["next"]
        for i in range(n - 1, -1, -1):
            j = nxt[i]
            adv[i] = delta[i] + (g * lam * adv[j] if (j >= 0 and not done[i]) else 0.0)
        returns = adv + values
        obs_t = torch.as_tensor(b["obs"], device=self.device)
        act_t = torch.as_tensor(b["act"], device=self.device)
        with torch.no_grad():
            old_logp = self._log_prob(obs_t, act_t)
        adv_t = torch.as_tensor(adv, dtype=torch.float32, device=self.device)
        ret_t = torch.as_tensor(returns, dtype=torch.float32, device=self.device)
        params = self._parameters()
        stats = torch.zeros(4, device=self.device)
        count = 0
        lo, hi = 1.0 - self.clip_range, 1.0 + self.clip_range
        for _ in range(self.n_epochs):
            perm = torch.as_tensor(self.rng.permutation(n), device=self.device)
            for start in range(0, n, self.batch_size):
                idx = perm[start:start + self.batch_size]
                if self._fused is None:
                    logp = self._log_prob(obs_t[idx], act_t[idx])
                    v = self.vf_net(obs_t[idx]).reshape(-1)
                a = adv_t[idx]
                if self.normalize_advantage and len(idx) > 1:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                if self._fused is not None:  # the same gradients, by hand (see _ppo_fused)
                    pg, vloss, entropy, ratio = self._fused.step(obs_t[idx], act_t[idx], a, old_logp[idx],
                                                                 ret_t[idx])
                else:
                    ratio = torch.exp(logp - old_logp[idx])
                    pg = -torch.min(a * ratio, a * ratio.clamp(lo, hi)).mean()
                    vloss = torch.nn.functional.mse_loss(ret_t[idx], v)
                    entropy = (0.5 + 0.5 * _LOG_2PI + self.log_std).sum()
                    loss = pg - self.ent_coef * entropy + self.vf_coef * vloss
                    self.optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                torch.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                self.optimizer.step()
                self.n_gradient_steps += 1
                count += 1
                with torch.no_grad():
                    stats += torch.stack([pg, vloss, entropy, ((ratio - 1).abs() > self.clip_range).float().mean()])
        vals = (stats / max(count, 1)).tolist()
        self.last_losses = dict(zip(("policy", "value", "entropy", "clip_fraction"), vals))
        self.n_updates += 1
        self._n = 0
        self._refresh_numpy_policy()

    def _log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        mean = self.pi_net(obs)
        z = (act - mean) * torch.exp(-self.log_std)
        return (-0.5 * z * z - self.log_std - 0.5 * _LOG_2PI).sum(-1)

    # ------------------------------------------------------------------ episodes
    def _check_task(self, task: Any) -> np.ndarray | None:
        return check_student_task(task, self.task_space)

    def _episode_seed(self) -> int:
        return episode_seed(self.rng)

    def _episode_return(self, rewards: list[float]) -> float:
        if self.return_gamma is None:
            return float(sum(rewards))
        g = self.return_gamma
        return float(sum(r * g**k for k, r in enumerate(rewards)))

    def run_episode(self, task: Any = None, *, learn: bool = True) -> float:
        """Play one learning episode of the scalar env on ``task`` (a PPO update runs whenever
        the rollout fills); returns its return (undiscounted, or with ``return_gamma``).

        ``learn=False`` (an evaluation-only task of Robust PLR or SFL): the same exploring
        episode with nothing stored in the rollout and no update; it is not counted in
        :attr:`n_episodes`, and :attr:`last_episode_length` holds its length, so a run's step
        budget counts the steps it really played."""
        if not isinstance(learn, bool):
            raise TypeError(f"learn must be a bool; got {learn!r}")
        t = self._check_task(task)
        options = None if t is None else {"task": t}
        obs, _ = self.env.reset(seed=self._episode_seed(), options=options)
        obs = self.norm.obs(np.asarray(obs, np.float32).reshape(1, -1), learn)
        self._scalar_ret[:] = 0.0
        rewards: list[float] = []
        trace_obs = [obs[0]]
        prev = -1
        info: dict[str, Any] = {}
        term = False
        while True:
            action = self._sample(obs, False, self.rng)
            next_obs, reward, term, trunc, info = self.env.step(self._to_env(action[0]))
            next_obs = self.norm.obs(np.asarray(next_obs, np.float32).reshape(1, -1), learn)
            if learn:
                scaled = self.norm.reward(np.array([reward], np.float64), self._scalar_ret,
                                          np.array([term or trunc]), True)[0]
                prev = self._store(obs[0], action[0], float(scaled), next_obs[0], bool(term),
                                   bool(trunc), prev)
            rewards.append(float(reward))
            obs = next_obs
            trace_obs.append(obs[0])
            if learn and self._n >= self.n_steps:
                self._update()
                prev = -1
            if term or trunc:
                break
        if learn:
            self.n_episodes += 1
        self.last_episode_length = len(rewards)
        self.last_episode_success = bool(info["success"]) if "success" in info else None
        self._trace = (None if t is None else t.copy(), np.stack(trace_obs), np.asarray(rewards),
                       bool(term))
        return self._episode_return(rewards)

    def run_episodes(self, tasks: Any) -> np.ndarray:
        """Play one learning episode per row of ``tasks`` (shape ``(n, d)``), ``num_envs`` at
        a time through ``vector_env`` (each env takes the next task when its episode ends);
        returns the returns in task order, shape ``(n,)``. Without a vector env: one
        :meth:`run_episode` per task."""
        if self.task_space is None:
            raise ValueError("run_episodes needs a parametric env (tasks)")
        task_arr = check_tasks(tasks, self.task_space, "tasks")
        if self.vector_env is None:
            return np.array([self.run_episode(t) for t in task_arr])
        out = self._play_vector(task_arr, learn=True, deterministic=False, rng=self.rng)
        self._trace = None  # a batch has no single last episode
        self.n_episodes += len(task_arr)
        return out["returns_teacher"]

    def _play_vector(self, tasks: np.ndarray, *, learn: bool, deterministic: bool,
                     rng: np.random.Generator, seeds: list[int] | None = None,
                     gamma: float | None = None) -> dict[str, np.ndarray]:
        venv = self.vector_env
        m = venv.num_envs
        n = tasks.shape[0]
        undisc = np.zeros(n)
        disc = np.zeros(n)
        disc_eval = np.zeros(n)
        success = np.zeros(n, bool)
        lengths = np.zeros(n, np.int64)
        slot_task = np.full(m, -1)
        slot_prev = np.full(m, -1)
        slot_t = np.zeros(m, np.int64)
        task_buf = np.tile(tasks[:1], (m, 1))
        obs = np.zeros((m, self.obs_dim), np.float32)
        vec_ret = np.zeros(m)  # reward scaling's running returns
        nxt = 0
        rg = 1.0 if self.return_gamma is None else self.return_gamma
        eg = self.gamma if gamma is None else gamma

        def assign(mask: np.ndarray) -> None:
            nonlocal nxt, obs
            slots = np.flatnonzero(mask)
            give = slots[: max(0, n - nxt)]
            if len(give) == 0:
                return
            reset_mask = np.zeros(m, bool)
            reset_mask[give] = True
            seed_list: list[int | None] = [None] * m
            for s in give:
                slot_task[s] = nxt
                task_buf[s] = tasks[nxt]
                seed_list[s] = seeds[nxt] if seeds is not None else self._episode_seed()
                nxt += 1
            o, _ = venv.reset(seed=seed_list, options={"task": task_buf, "reset_mask": reset_mask})
            obs[give] = self.norm.obs(np.asarray(o, np.float32)[give], learn)
            slot_prev[give] = -1
            vec_ret[give] = 0.0
            slot_t[give] = 0

        # envs that must be reset before they can step (all, at first: their state is unknown)
        needs_reset = np.ones(m, bool)
        assign(np.ones(m, bool))
        needs_reset[slot_task >= 0] = False
        while (slot_task >= 0).any():
            idle = (slot_task < 0) & needs_reset
            if idle.any():
                # envs without a task are kept steppable on a copy of a task; their
                # transitions are ignored (not stored, not scored)
                o, _ = venv.reset(seed=None, options={"task": task_buf, "reset_mask": idle})
                obs[idle] = self.norm.obs(np.asarray(o, np.float32)[idle], False)
                needs_reset[idle] = False
            active = slot_task >= 0
            actions = self._sample(obs, deterministic, rng)
            o2, r, te, tr, info = venv.step(self._to_env(actions))
            ended = np.asarray(te) | np.asarray(tr)
            o2, r_store = self._normalize_step(o2, r, ended, active, vec_ret, learn)
            needs_reset |= ended
            for s in np.flatnonzero(active):
                k = slot_task[s]
                rr = float(r[s])
                undisc[k] += rr
                disc[k] += rr * rg ** slot_t[s]
                disc_eval[k] += rr * eg ** slot_t[s]
                slot_t[s] += 1
                if learn:
                    slot_prev[s] = self._store(obs[s], actions[s], float(r_store[s]), o2[s], bool(te[s]),
                                               bool(tr[s]), slot_prev[s])
            done = ended & active
            if "success" in info:
                succ = np.asarray(info["success"])
                for s in np.flatnonzero(done):
                    success[slot_task[s]] = bool(succ[s])
            for s in np.flatnonzero(done):
                lengths[slot_task[s]] = slot_t[s]
                slot_task[s] = -1
            obs = o2
            if learn and self._n >= self.n_steps:
                self._update()
                slot_prev[:] = -1
            if done.any() and nxt < n:
                assign(done)
                needs_reset[slot_task >= 0] = False
        if learn:
            self.last_episode_lengths = lengths
            self.last_episode_length = int(lengths.sum())
        return {"returns": undisc, "returns_teacher": disc if self.return_gamma is not None else undisc,
                "discounted_returns": disc_eval, "success": success, "lengths": lengths}

    def _normalize_step(self, o2: Any, r: Any, ended: np.ndarray, active: np.ndarray,
                        ret: np.ndarray, learn: bool) -> tuple[np.ndarray, np.ndarray]:
        """One vector step's observations and rewards as stored: normalised (statistics
        updated by the active envs when learning); identity without normalisation."""
        o2 = np.asarray(o2, np.float32)
        r = np.asarray(r, np.float64)
        if not self.norm.active:
            return o2, r
        out = np.empty_like(o2)
        upd = active if learn else np.zeros_like(active)
        if upd.any():
            out[upd] = self.norm.obs(o2[upd], True)
        if (~upd).any():
            out[~upd] = self.norm.obs(o2[~upd], False)
        r_store = r.copy()
        if learn and upd.any():
            ret_a = ret[upd]
            r_store[upd] = self.norm.reward(r[upd], ret_a, ended[upd], True)
            ret[upd] = ret_a
        return out, r_store

    def run_next_episode(self, next_task: Any) -> tuple[np.ndarray, float, int, bool]:
        """The stream of ``num_envs`` lockstep envs (``num_envs`` > 1): give every idle env
        a task from ``next_task()`` (which returns ``(task, learn)``: learn False for an
        evaluation-only task, played without storing), step them all (a PPO update runs
        whenever the rollout fills) until an episode ends, and return the next finished
        episode's ``(task, return, length, learned)``; episodes that end on the same step
        are returned by the next calls, in env order, before any env takes a new task.

        The return is raw (or discounted with ``return_gamma``). Episodes in flight are kept
        in :meth:`state_dict` (their tasks, reset seeds and actions) and replayed on load."""
        if self._stream is None:
            raise ValueError("run_next_episode needs num_envs > 1")
        if not callable(next_task):
            raise TypeError("next_task must be a callable returning (task, learn)")

        def checked() -> tuple[np.ndarray, bool]:
            task, learn = next_task()
            return self._check_task(task), bool(learn)

        task, ret, length, learned = self._stream.next_episode(self, checked)
        if learned:
            self.n_episodes += 1
        self.last_episode_length = length
        trace = self._stream.last_trace
        # the per-step values of this episode (last_episode_values): its raw observations
        # normalised with the statistics now, as the critic after the episode sees them
        self._trace = None if trace is None else (
            trace[0].copy(), self.norm.obs(trace[1], False), trace[2], trace[3])
        return task, ret, length, learned

    # ------------------------------------------------------------------ evaluation and values
    def _get_eval_env(self) -> gym.Env:
        if self._eval_env is None:
            self._eval_env = self.env if self._eval_env_spec is None else make_env(self._eval_env_spec)
        return self._eval_env

    def evaluate_episodes(self, tasks: Any, gamma: float | None = None) -> dict[str, np.ndarray]:
        """One episode per task without learning (the learning state is unchanged): returns
        ``{"returns", "discounted_returns" (with ``gamma``, default the student's), "success"
        (last step's info["success"], False when the env reports none), "lengths"}``, each
        ``(n,)``."""
        g = self.gamma if gamma is None else check_float("gamma", gamma, 0.0, 1.0)
        task_arr = check_tasks(tasks, self.task_space, "tasks") if self.task_space is not None else None
        if task_arr is None:
            raise ValueError("evaluate needs a parametric env (tasks)")
        n = task_arr.shape[0]
        eval_rng = np.random.default_rng([self.eval_seed, 7])
        seeds = [self.eval_seed + i for i in range(n)]
        if self.vector_env is not None:
            return self._play_vector(task_arr, learn=False, deterministic=self.eval_deterministic,
                                     rng=eval_rng, seeds=seeds, gamma=g)
        env = self._get_eval_env()
        out = {"returns": np.zeros(n), "discounted_returns": np.zeros(n),
               "success": np.zeros(n, bool), "lengths": np.zeros(n, np.int64)}
        for i, t in enumerate(task_arr):
            obs, _ = env.reset(seed=seeds[i], options={"task": t})
            k = 0
            while True:
                a = self._sample(self.norm.obs(np.asarray(obs, np.float32).reshape(1, -1), False),
                                 self.eval_deterministic, eval_rng)
                obs, r, term, trunc, info = env.step(self._to_env(a[0]))
                out["returns"][i] += float(r)
                out["discounted_returns"][i] += float(r) * g**k
                k += 1
                if term or trunc:
                    out["success"][i] = bool(info.get("success", False))
                    break
            out["lengths"][i] = k
        return out

    def evaluate(self, tasks: Any) -> np.ndarray:
        """Undiscounted return of one evaluation episode per task, shape ``(n,)``."""
        return self.evaluate_episodes(tasks)["returns"]

    @property
    def has_value(self) -> bool:
        return True

    @property
    def return_unit(self) -> str:
        """The unit of the returns :meth:`run_episode` hands back: ``"undiscounted"``, or
        ``"discounted(gamma=return_gamma)"`` when ``return_gamma`` is given."""
        from ..units import UNDISCOUNTED, discounted

        return UNDISCOUNTED if self.return_gamma is None else discounted(self.return_gamma)

    @property
    def value_unit(self) -> str:
        """The unit of :meth:`value`: ``"discounted(gamma=gamma)"``."""
        from ..units import discounted

        return discounted(self.gamma)

    has_episode_values = True

    def last_episode_values(self) -> Any:
        """The last :meth:`run_episode`'s rewards and the critic's values at its states (an
        :class:`~teacher_student_env.student.EpisodeValues`, discounted with ``gamma``; one
        batched forward now, with the critic after the episode); after
        :meth:`run_next_episode`, the episode it returned (its raw observations normalised with
        the statistics now). None before the first episode and after :meth:`run_episodes` (a
        batch has no single last episode)."""
        from ..student import EpisodeValues

        trace = self._trace
        if trace is None:
            return None
        task, obs, rewards, terminated = trace
        v = self._values(obs)
        return EpisodeValues(task=np.zeros(0) if task is None else task, rewards=rewards,
                             values=v[:-1], bootstrap=0.0 if terminated else float(v[-1]),
                             gamma=self.gamma)

    def value(self, tasks: Any) -> np.ndarray:
        """The critic's value (discounted with ``gamma``) at each task's initial observation
        (the evaluation env reset with the task and ``seed=eval_seed + i``), float64 ``(n,)``.

        With ``normalize_reward`` the critic learns scaled rewards; its value is returned in
        the env's reward units, multiplied back by the current scale (the running standard
        deviation of the discounted return), so that a teacher never compares scaled values
        with raw returns."""
        if self.task_space is None:
            raise ValueError("value estimates need a parametric env (tasks)")
        task_arr = check_tasks(tasks, self.task_space, "tasks")
        env = self._get_eval_env()
        obs = np.empty((task_arr.shape[0], self.obs_dim), np.float32)
        for i, t in enumerate(task_arr):
            o, _ = env.reset(seed=self.eval_seed + i, options={"task": t})
            obs[i] = np.asarray(o, np.float32).reshape(-1)
        if len(obs) == 0:
            return np.zeros(0)
        v = self._values(self.norm.obs(obs, False))
        return v * self.norm.reward_scale() if self.normalize_reward else v

    # ------------------------------------------------------------------ state
    @classmethod
    def default_hyperparameters(cls) -> dict[str, Any]:
        """The defaults of every hyperparameter (plain data): :class:`PPOConfig`'s fields but
        those that change how, not what (``fused_update``)."""
        return {k: v for k, v in PPOConfig().to_dict().items() if k not in PPOConfig.NOT_COMPARED}

    def hyperparameters(self) -> dict[str, Any]:
        return {n: (list(getattr(self, n)) if n == "hidden_sizes" else getattr(self, n))
                for n in self.default_hyperparameters()}

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimiser, the partial rollout (tensors), counters and the generator's
        state (plain data). Save with ``torch.save``; load with ``weights_only=True``."""
        n = self._n
        return {
            "format": STATE_FORMAT,
            "student": type(self).__name__,
            "dims": [self.obs_dim, self.act_dim],
            "hyperparameters": self.hyperparameters(),
            "counters": {"total_steps": self.total_steps, "n_episodes": self.n_episodes,
                         "n_updates": self.n_updates, "n_gradient_steps": self.n_gradient_steps,
                         "last_episode_length": self.last_episode_length},
            "rng": rng_state(self.rng),
            "modules": {"pi": _cpu_state(self.pi_net.state_dict()),
                        "vf": _cpu_state(self.vf_net.state_dict()),
                        "log_std": self.log_std.detach().to("cpu").clone()},
            "optimizer": _cpu_state(self.optimizer.state_dict()),
            "rollout": {k: torch.as_tensor(v[:n].copy()) for k, v in self._buf.items()},
            "normalization": self.norm.state(),
            "stream": None if self._stream is None else self._stream.state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output; ValueError (student unchanged) when it is not
        this class's state or does not fit (dimensions, hyperparameters, tensors)."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError("not a PPOStudent state dict (missing or unsupported 'format')")
        if state.get("student") != type(self).__name__:
            raise ValueError(f"state dict is for student {state.get('student')!r}, not {type(self).__name__!r}")
        if list(state.get("dims", [])) != [self.obs_dim, self.act_dim]:
            raise ValueError(f"state dict has dims {state.get('dims')}, this student {[self.obs_dim, self.act_dim]}")
        # states saved before a hyperparameter existed hold its default
        saved_hp = {**self.default_hyperparameters(), **(state.get("hyperparameters") or {})}
        if saved_hp != self.hyperparameters():
            raise ValueError(f"state dict hyperparameters {state.get('hyperparameters')} differ from "
                             f"this student's {self.hyperparameters()}")
        backup = (copy.deepcopy(self.pi_net.state_dict()), copy.deepcopy(self.vf_net.state_dict()),
                  self.log_std.detach().clone(), copy.deepcopy(self.optimizer.state_dict()),
                  None if self._stream is None else self._stream.state(), self._stream_replay_flag())
        try:
            rng = rng_from_state(state["rng"])
            counters = {k: int(v) for k, v in state["counters"].items()}
            rollout = {k: v.numpy() for k, v in state["rollout"].items()}
            n = int(rollout["obs"].shape[0])
            if n > self.n_steps or set(rollout) != set(self._buf):
                raise ValueError("rollout does not fit")
            self.pi_net.load_state_dict(state["modules"]["pi"])
            self.vf_net.load_state_dict(state["modules"]["vf"])
            with torch.no_grad():
                self.log_std.copy_(state["modules"]["log_std"])
            self.optimizer.load_state_dict(state["optimizer"])
            norm = RunningNorm(self.obs_dim, normalize_obs=self.normalize_obs,
                               normalize_reward=self.normalize_reward, clip_obs=self.clip_obs,
                               clip_reward=self.clip_reward, gamma=self.gamma)
            if state.get("normalization") is not None:
                norm.load(state["normalization"])
            if (state.get("stream") is None) != (self._stream is None):
                raise ValueError("the state's episode stream does not fit num_envs")
            if self._stream is not None:
                self._stream.load(state["stream"])
        except (KeyError, TypeError, RuntimeError, ValueError, AttributeError) as exc:
            self.pi_net.load_state_dict(backup[0])
            self.vf_net.load_state_dict(backup[1])
            with torch.no_grad():
                self.log_std.copy_(backup[2])
            self.optimizer.load_state_dict(backup[3])
            if self._stream is not None:
                self._stream.load(backup[4])
                self._stream.needs_replay = backup[5]
            raise ValueError(f"PPOStudent state dict does not fit this student: {exc}") from None
        for k, v in rollout.items():
            self._buf[k][:n] = v
        self._n = n
        self.norm = norm
        self.rng = rng
        self.total_steps = counters["total_steps"]
        self.n_episodes = counters["n_episodes"]
        self.n_updates = counters["n_updates"]
        self.n_gradient_steps = counters["n_gradient_steps"]
        self.last_episode_length = counters["last_episode_length"]
        self._refresh_numpy_policy()

    def _stream_replay_flag(self) -> bool:
        return bool(self._stream is not None and self._stream.needs_replay)

    def __repr__(self) -> str:
        env_id = getattr(getattr(self.env, "spec", None), "id", type(self.env).__name__)
        return (f"PPOStudent(env={env_id!r}, steps={self.total_steps}, episodes={self.n_episodes}, "
                f"updates={self.n_updates})")
