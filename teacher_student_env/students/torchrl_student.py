"""TorchRLStudent: any off-policy torchrl agent as a teacher-student ``Student``.

The student owns a gymnasium env (usually a parametric one), a torchrl policy, a loss
module, an optimiser, a replay buffer and optional target-network updates, and implements:

* the core's :class:`~teacher_student_env.student.Student` protocol: ``run_episode(task)``
  (one learning episode on ``task``), ``evaluate(tasks)`` (deterministic, no learning, state
  unchanged), ``state_dict()`` / ``load_state_dict()``;
* a transition-level API for loops that are not its own (PettingZoo's ``TeacherStudentEnv``,
  a ``CurriculumWrapper`` or any hand-written loop): :meth:`TorchRLStudent.act` and
  :meth:`TorchRLStudent.observe`, which stores one transition and runs the scheduled updates;
* :meth:`TorchRLStudent.learn`, which plays whole episodes of the env without a task (e.g. a
  ``CurriculumWrapper``, whose teacher picks them).

Conventions
-----------
* Policies act in the normalised box ``[-1, 1]^m`` (:attr:`TorchRLStudent.action_spec`);
  the student maps actions affinely onto the env's ``action_space`` bounds. Transitions are
  stored with normalised actions.
* Tensordict keys: ``"observation"``, ``"action"``, ``("next", "observation")``,
  ``("next", "reward")``, ``("next", "done")``, ``("next", "terminated")``,
  ``("next", "truncated")``; rewards and flags have shape ``(1,)`` per transition.
  Bootstrapping uses ``terminated`` (a time-limit truncation is not a terminal state).
* Schedule: the first ``random_steps`` environment steps use uniform random actions; from
  ``update_after`` stored transitions on, every ``update_every`` environment steps run
  ``gradient_steps`` gradient steps on batches of ``batch_size`` drawn uniformly.
* Randomness: a numpy generator (random actions, episode seeds) and one torch generator
  state (policy noise, network initialisation, replay sampling and the loss's own sampling,
  swapped in around every torch call that draws), both made from ``seed`` and saved in
  :meth:`state_dict`; on the CPU a restored student continues exactly.
* Threads: ``num_threads`` (default 1) is passed to ``torch.set_num_threads`` when the
  student is built; that is process-wide, ``None`` leaves torch's setting alone.
"""

from __future__ import annotations

import contextlib
import copy
import logging
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

try:  # torch is an optional dependency of the library
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded
    from torchrl.envs.utils import ExplorationType, set_exploration_type
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        "teacher_student_env.students needs torch and torchrl: "
        "pip install 'teacher-student-env[torchrl]'"
    ) from exc

import gymnasium as gym
from gymnasium import spaces

from ..checks import check_float, check_int, check_seed
from ..envs.parametric import get_task_space, is_parametric
from ..serialization import rng_from_state, rng_state
from ..spaces import check_task, check_tasks
from ..student_configs import UpdateSchedule

__all__ = ["STATE_FORMAT", "TorchRLStudent", "derive_seeds", "make_env"]

STATE_FORMAT = 1


def make_env(env: Any) -> gym.Env:
    """Build an env from a gymnasium id string, a zero-argument callable, or return an env."""
    if isinstance(env, str):
        if env.startswith("teacher_student_env/"):
            import teacher_student_env  # noqa: F401  (registers the ids)
        return gym.make(env)
    if isinstance(env, gym.Env):
        return env
    if callable(env):
        made = env()
        if not isinstance(made, gym.Env):
            raise TypeError(f"env callable must return a gymnasium.Env; got {type(made).__name__}")
        return made
    raise ValueError(
        f"env must be a gymnasium id, a callable returning an env, or an env; got {env!r}"
    )


def derive_seeds(seed: int | None) -> tuple[np.random.SeedSequence, int, int]:
    """Independent streams from one seed: (numpy seed sequence, torch generator seed,
    network-initialisation seed). ``None`` draws fresh entropy."""
    np_seq, torch_seq, init_seq = np.random.SeedSequence(seed).spawn(3)
    return (
        np_seq,
        int(torch_seq.generate_state(1, np.uint64)[0] >> np.uint64(1)),
        int(init_seq.generate_state(1, np.uint64)[0] >> np.uint64(1)),
    )


def check_student_task(task: Any, task_space: Any) -> np.ndarray | None:
    """A student's episode task: None (the env's own reset), or a checked task of the env's
    ``task_space`` (ValueError when the env is not parametric)."""
    if task is None:
        return None
    if task_space is None:
        raise ValueError("this student's env is not parametric (no task_space): pass task=None")
    return check_task(task, task_space, "task")


def episode_seed(rng: np.random.Generator) -> int:
    """The next episode's env seed, from the student's generator."""
    return int(rng.integers(0, 2**31 - 1))


def torch_runtime(seed: Any, num_threads: Any, device: Any) -> tuple[int | None, int | None, torch.device]:
    """A torch student's runtime, set up once for every student (TorchRLStudent, PPOStudent):
    the checked ``seed``; ``num_threads`` checked (an int >= 1, or None) and passed to
    ``torch.set_num_threads`` (process-wide: default threading is up to 30x slower on two
    shared cores); the resolved ``device`` (ValueError for an unknown one, or ``"cuda"``
    without CUDA)."""
    seed = check_seed(seed)
    if num_threads is not None:
        num_threads = check_int("num_threads", num_threads, 1)
        if torch.get_num_threads() != num_threads:
            torch.set_num_threads(num_threads)
    return seed, num_threads, _resolve_device(device)


def flat_box_spaces(env: Any, *, what: str = "the env") -> tuple[int, int, np.ndarray, np.ndarray, Any]:
    """``(obs_dim, act_dim, action low, action high, action dtype)`` of an env whose
    observation space is a flat Box and whose action space is a flat Box bounded on both
    sides; ValueError naming the space otherwise."""
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"{what}'s observation_space must be a flat Box; got {obs_space!r}")
    if not isinstance(act_space, spaces.Box) or len(act_space.shape) != 1:
        raise ValueError(f"{what}'s action_space must be a flat Box; got {act_space!r}")
    if not act_space.is_bounded("both"):
        raise ValueError(f"{what}'s action_space must be bounded on both sides; got {act_space!r}")
    return (int(obs_space.shape[0]), int(act_space.shape[0]), act_space.low.astype(np.float64),
            act_space.high.astype(np.float64), act_space.dtype)


def _resolve_device(device: Any) -> torch.device:
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device must be a torch device such as 'cpu' or 'cuda'; got {device!r}") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError("device='cuda' was given but torch finds no CUDA device")
    if dev.type == "cuda" and dev.index is None:
        dev = torch.device("cuda", torch.cuda.current_device())
    return dev


class TorchRLStudent:
    """A ``Student`` driving a user's torchrl policy, loss, optimiser and replay buffer.

    Parameters
    ----------
    env:
        A gymnasium id (``"teacher_student_env/PointMassReach-v0"``), a zero-argument callable
        returning an env, or an env. Observations must be a flat float ``Box``; actions a
        bounded ``Box``. When the env is parametric (``task_space``), tasks go through
        ``reset(options={"task": p})``.
    policy:
        A tensordict module reading ``"observation"`` and writing ``"action"`` in
        ``[-1, 1]^m``: stochastic under ``ExplorationType.RANDOM`` (exploration), deterministic
        under ``ExplorationType.DETERMINISTIC`` (evaluation).
    loss_module:
        A torchrl ``LossModule``; called on sampled batches, the sum of its ``"loss_*"``
        outputs is minimised.
    optimizer:
        A torch optimiser over the loss module's trainable parameters.
    replay_buffer:
        A torchrl ``ReplayBuffer`` (e.g. on a ``LazyTensorStorage`` placed on ``device``) with
        the default uniform sampler and round-robin writer.
    target_updater:
        Optional torchrl ``SoftUpdate`` / ``HardUpdate``; ``step()`` after each gradient step.
    eval_env:
        The env :meth:`evaluate` plays (id, callable or env). Default: a second instance made
        from ``env`` when that is an id or a callable, the same instance when it is an env.
        Pass one when ``env`` is a ``CurriculumWrapper`` (evaluation episodes would
        otherwise update its teacher).
    fast_act:
        Optional ``f(observation, deterministic, generator) -> action``: a lean equivalent of
        ``policy`` on plain tensors (observation shape ``(1, n)`` on ``device``, action shape
        ``(1, m)`` in ``[-1, 1]``; draw noise from ``generator``, a CPU ``torch.Generator``).
        Without it, each step builds a one-row TensorDict for ``policy``.
    schedule, **schedule_options:
        When it learns: an :class:`~teacher_student_env.student_configs.UpdateSchedule` and/or
        its fields as keywords over it (``batch_size``, ``random_steps``, ``update_after``
        (counts stored transitions), ``update_every``, ``gradient_steps``, ``max_grad_norm``,
        ``precision``, ``eval_seed``; see the module docstring). ``precision="bfloat16"`` runs
        the loss's forward (and so its backward) under ``torch.autocast`` (parameters,
        optimiser state, replay buffer and acting stay float32; about 2x faster updates on
        CPUs with AMX/AVX-512 bf16 and on GPUs; numerics differ, so it is opt-in).
        ``evaluate`` plays task ``i`` with ``reset(seed=eval_seed + i)``, reproducible and
        without drawing from the student's generators. Unknown names: ValueError.
    seed:
        Seed of the student's generators (None: fresh entropy).
    device:
        Where networks, replay storage and batches live (``"cpu"``, ``"cuda"``, ...). The
        modules given must already be on it.
    num_threads:
        ``torch.set_num_threads(num_threads)`` at construction (process-wide); None: unchanged.
    value_fn:
        Optional critic for :meth:`value`: ``f(observations) -> values``, a float tensor
        ``(n, obs_dim)`` on ``device`` to a tensor ``(n,)`` (or ``(n, 1)``), called under
        ``torch.no_grad()``. Without it, :meth:`value` uses the loss module's Q networks when
        it has them (torchrl's ``SACLoss``, ``TD3Loss``, ...: ``qvalue_network`` and
        ``qvalue_network_params``), at the policy's deterministic action, minimum over the
        Q networks; a student with neither has no :meth:`value` (``has_value`` is False).
    gamma:
        The discount in [0, 1] the critic's values are in (the loss module's), or None
        (unknown). It declares :attr:`value_unit` (``"discounted(gamma=...)"``) and enables
        :meth:`last_episode_values`; without it a teacher cannot compare the values with
        anything and refuses them.
    """

    def __init__(
        self,
        env: Any,
        *,
        policy: Any,
        loss_module: Any,
        optimizer: Any,
        replay_buffer: Any,
        target_updater: Any = None,
        fast_act: Callable[..., torch.Tensor] | None = None,
        eval_env: Any = None,
        seed: int | None = None,
        device: Any = "cpu",
        num_threads: int | None = 1,
        value_fn: Callable[[torch.Tensor], torch.Tensor] | None = None,
        gamma: float | None = None,
        schedule: UpdateSchedule | None = None,
        **schedule_options: Any,
    ) -> None:
        self.schedule = sched = UpdateSchedule.build(schedule, schedule_options, type(self).__name__)
        self.batch_size = sched.batch_size
        self.gamma = None if gamma is None else check_float("gamma", gamma, 0.0, 1.0)
        self._trace: tuple[Any, ...] | None = None  # the last run_episode's (task, obs, rewards, terminated)
        if value_fn is not None and not callable(value_fn):
            raise TypeError(f"value_fn must be callable or None; got {type(value_fn).__name__}")
        self.value_fn = value_fn
        self.random_steps = sched.random_steps
        self.update_after = sched.update_after
        self.update_every = sched.update_every
        self.gradient_steps = sched.gradient_steps
        self.max_grad_norm = sched.max_grad_norm
        self.precision = sched.precision
        self.eval_seed = sched.eval_seed
        self.seed, self.num_threads, self.device = torch_runtime(seed, num_threads, device)
        self._autocast = self.precision == "bfloat16"

        self.env = make_env(env)
        if eval_env is None and not isinstance(env, gym.Env):
            eval_env = env
        self._eval_env_spec = eval_env
        self._eval_env: gym.Env | None = None
        (self.obs_dim, self.act_dim, self._act_low, self._act_high,
         self._act_dtype) = flat_box_spaces(self.env)
        self._act_half = (self._act_high - self._act_low) / 2.0
        self._act_mid = (self._act_high + self._act_low) / 2.0
        self.task_space = get_task_space(self.env) if is_parametric(self.env) else None

        self.policy = policy
        self.loss_module = loss_module
        self.optimizer = optimizer
        self.replay_buffer = replay_buffer
        self.target_updater = target_updater
        self.fast_act = fast_act

        np_seq, torch_seed, _ = derive_seeds(self.seed)
        self.rng = np.random.default_rng(np_seq)
        self._gen = torch.Generator(device="cpu")
        self._gen.manual_seed(torch_seed)
        self._cuda_state: torch.Tensor | None = None
        if self.device.type == "cuda":
            with torch.random.fork_rng(devices=[self.device]), torch.cuda.device(self.device):
                torch.cuda.manual_seed(int(torch.randint(0, 2**62, (1,), generator=self._gen)))
                self._cuda_state = torch.cuda.get_rng_state(self.device)

        self.total_steps = 0  # environment steps taken while learning
        self.n_episodes = 0  # learning episodes finished
        self.n_updates = 0  # gradient steps taken
        self.last_episode_length = 0  # env steps of the last run_episode
        self.last_losses: dict[str, float] = {}
        self._since_update = 0

        # Pending transitions, written row by row as numpy and moved to the buffer in blocks.
        self._pend_cap = max(1, min(self.update_every, 1024))
        f32 = np.float32
        self._p_obs = np.zeros((self._pend_cap, self.obs_dim), f32)
        self._p_next = np.zeros((self._pend_cap, self.obs_dim), f32)
        self._p_act = np.zeros((self._pend_cap, self.act_dim), f32)
        self._p_rew = np.zeros((self._pend_cap, 1), f32)
        self._p_term = np.zeros((self._pend_cap, 1), bool)
        self._p_trunc = np.zeros((self._pend_cap, 1), bool)
        self._n_pend = 0

    # ------------------------------------------------------------------ randomness
    @contextlib.contextmanager
    def _torch_rng(self) -> Iterator[None]:
        """Run a block with the student's torch generator state as torch's global state."""
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.set_rng_state(self._gen.get_state())
            if self._cuda_state is not None:
                torch.cuda.set_rng_state(self._cuda_state, self.device)
            try:
                yield
            finally:
                self._gen.set_state(torch.get_rng_state())
                if self._cuda_state is not None:
                    self._cuda_state = torch.cuda.get_rng_state(self.device)

    # ------------------------------------------------------------------ acting
    @property
    def action_spec(self) -> Bounded:
        """The normalised action box ``[-1, 1]^m`` policies act in (for losses' ``action_spec``)."""
        return Bounded(-1.0, 1.0, (self.act_dim,), device=self.device)

    def _to_env_action(self, a: np.ndarray) -> np.ndarray:
        return np.clip(self._act_mid + self._act_half * a, self._act_low, self._act_high).astype(
            self._act_dtype
        )

    def _to_unit_action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(self.act_dim)
        half = np.where(self._act_half > 0, self._act_half, 1.0)
        return np.clip((a - self._act_mid) / half, -1.0, 1.0)

    def _policy_action(self, observation: Any, deterministic: bool) -> np.ndarray:
        obs = torch.as_tensor(np.asarray(observation, dtype=np.float32).reshape(1, self.obs_dim))
        obs = obs.to(self.device, non_blocking=True)
        if self.fast_act is not None:
            with torch.no_grad():
                a = self.fast_act(obs, deterministic, self._gen)
        else:
            mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
            td = TensorDict({"observation": obs[0]}, batch_size=[], device=self.device)
            with torch.no_grad(), set_exploration_type(mode):
                if deterministic:
                    a = self.policy(td)["action"]
                else:
                    with self._torch_rng():
                        a = self.policy(td)["action"]
        return a.reshape(self.act_dim).to("cpu", torch.float64).numpy()

    def act(self, observation: Any, deterministic: bool = False) -> np.ndarray:
        """The action for ``observation`` (shape ``(n,)``), in the env's action bounds.

        ``deterministic=False`` (exploration): uniform random during the first
        ``random_steps`` learning steps, then a sample of the policy. ``deterministic=True``:
        the policy's deterministic action; draws from no generator.
        """
        if not deterministic and self.total_steps < self.random_steps:
            return self._to_env_action(self.rng.uniform(-1.0, 1.0, self.act_dim))
        return self._to_env_action(self._policy_action(observation, deterministic))

    # ------------------------------------------------------------------ learning
    def observe(
        self,
        observation: Any,
        action: Any,
        reward: float,
        next_observation: Any,
        terminated: bool,
        truncated: bool,
    ) -> dict[str, float] | None:
        """Store one transition (``action`` in env bounds, as from :meth:`act`), count one
        learning step, and run the gradient steps that fall due.

        Returns the last gradient step's losses (floats) when updates ran, else None.
        """
        i = self._n_pend
        self._p_obs[i] = observation
        self._p_next[i] = next_observation
        self._p_act[i] = self._to_unit_action(action)
        self._p_rew[i, 0] = reward
        self._p_term[i, 0] = terminated
        self._p_trunc[i, 0] = truncated
        self._n_pend = i + 1
        if self._n_pend == self._pend_cap:
            self._flush()
        self.total_steps += 1
        self._since_update += 1
        if self._since_update >= self.update_every:
            self._since_update = 0
            if self.gradient_steps and self.n_stored() >= self.update_after:
                return self.update(self.gradient_steps)
        return None

    def _flush(self) -> None:
        n = self._n_pend
        if n == 0:
            return
        term = torch.from_numpy(self._p_term[:n].copy())
        trunc = torch.from_numpy(self._p_trunc[:n].copy())
        td = TensorDict(
            {
                "observation": torch.from_numpy(self._p_obs[:n].copy()),
                "action": torch.from_numpy(self._p_act[:n].copy()),
                "next": TensorDict(
                    {
                        "observation": torch.from_numpy(self._p_next[:n].copy()),
                        "reward": torch.from_numpy(self._p_rew[:n].copy()),
                        "terminated": term,
                        "truncated": trunc,
                        "done": term | trunc,
                    },
                    batch_size=[n],
                ),
            },
            batch_size=[n],
        )
        self._n_pend = 0
        self._extend(td.to(self.device))

    def _extend(self, td: TensorDict) -> None:
        storage = getattr(self.replay_buffer, "storage", None)
        if getattr(storage, "initialized", True):
            self.replay_buffer.extend(td)
            return
        # torchrl logs an INFO line when a lazy storage allocates; keep the first write quiet
        log = logging.getLogger("torchrl")
        level = log.level
        log.setLevel(max(level, logging.WARNING))
        try:
            self.replay_buffer.extend(td)
        finally:
            log.setLevel(level)

    def n_stored(self) -> int:
        """Transitions stored (replay buffer plus not yet flushed)."""
        return len(self.replay_buffer) + self._n_pend

    def update(self, n: int = 1) -> dict[str, float]:
        """Run ``n`` gradient steps now (regardless of the schedule); returns the last losses."""
        n = check_int("n", n, 1)
        self._flush()
        if len(self.replay_buffer) == 0:
            raise ValueError("cannot update: the replay buffer is empty")
        with self._torch_rng():
            for _ in range(n):
                batch = self.replay_buffer.sample(self.batch_size)
                if batch.device != self.device:
                    batch = batch.to(self.device)
                with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self._autocast):
                    out = self.loss_module(batch)
                loss = sum(v for k, v in out.items() if k.startswith("loss_") and v.requires_grad)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if self.max_grad_norm is not None:
                    params = [p for g in self.optimizer.param_groups for p in g["params"]]
                    torch.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                self.optimizer.step()
                if self.target_updater is not None:
                    self.target_updater.step()
                self.n_updates += 1
        self.last_losses = {
            k: float(v.detach()) for k, v in out.items() if k.startswith("loss_") and v.numel() == 1
        }
        return self.last_losses

    # ------------------------------------------------------------------ episodes
    def _check_task(self, task: Any) -> np.ndarray | None:
        return check_student_task(task, self.task_space)

    def _episode_seed(self) -> int:
        return episode_seed(self.rng)

    def run_episode(self, task: Any = None, *, learn: bool = True) -> float:
        """Play one episode on ``task`` while learning; returns its undiscounted return.

        The env is reset with ``seed`` from the student's generator and ``options={"task":
        task}`` (no options when ``task`` is None). :attr:`last_episode_length` holds the
        number of environment steps played.

        ``learn=False``: the same exploring episode (the training env, the exploration policy,
        the student's generator) with no transition stored, no learning step counted and no
        gradient step: an evaluation-only episode of Robust PLR/ACCEL/SFL
        (:attr:`teacher_student_env.Teacher.last_task_eval_only`), which the training driver
        plays this way. It is not counted in :attr:`n_episodes`.
        """
        t = self._check_task(task)
        options = None if t is None else {"task": t}
        obs, _ = self.env.reset(seed=self._episode_seed(), options=options)
        total, length = 0.0, 0
        trace_obs, trace_rew = [np.asarray(obs, np.float32).reshape(-1)], []
        while True:
            action = self.act(obs)
            next_obs, reward, terminated, truncated, _ = self.env.step(action)
            if learn:
                self.observe(obs, action, reward, next_obs, terminated, truncated)
            total += float(reward)
            length += 1
            obs = next_obs
            trace_obs.append(np.asarray(obs, np.float32).reshape(-1))
            trace_rew.append(float(reward))
            if terminated or truncated:
                break
        if learn:
            self.n_episodes += 1
        self.last_episode_length = length
        self._trace = (None if t is None else t.copy(), np.stack(trace_obs), np.asarray(trace_rew),
                       bool(terminated))
        return total

    def learn(self, total_steps: int) -> list[float]:
        """Play episodes without a task (the env chooses, e.g. a ``CurriculumWrapper``) until at
        least ``total_steps`` more learning steps are taken; returns the episodes' returns."""
        total_steps = check_int("total_steps", total_steps, 0)
        target = self.total_steps + total_steps
        returns = []
        while self.total_steps < target:
            returns.append(self.run_episode(None))
        return returns

    def _get_eval_env(self) -> gym.Env:
        if self._eval_env is None:
            if self._eval_env_spec is None:
                self._eval_env = self.env
            else:
                self._eval_env = make_env(self._eval_env_spec)
        return self._eval_env

    def evaluate(self, tasks: Any) -> np.ndarray:
        """Play one deterministic episode per task (rows of ``tasks``, shape ``(n, d)``) without
        learning; returns the returns, shape ``(n,)``. The student's state is unchanged.

        For a non-parametric env, ``tasks`` may be an int: that many episodes without tasks.
        """
        if self.task_space is None and isinstance(tasks, (int, np.integer)):
            task_list: list[np.ndarray | None] = [None] * int(tasks)
        else:
            if self.task_space is None:
                raise ValueError("this student's env is not parametric: pass an episode count")
            task_list = list(check_tasks(tasks, self.task_space, "tasks"))
        env = self._get_eval_env()
        out = np.empty(len(task_list))
        for i, t in enumerate(task_list):
            options = None if t is None else {"task": t}
            obs, _ = env.reset(seed=self.eval_seed + i, options=options)
            total = 0.0
            while True:
                obs, reward, terminated, truncated, _ = env.step(self.act(obs, deterministic=True))
                total += float(reward)
                if terminated or truncated:
                    break
            out[i] = total
        return out

    # ------------------------------------------------------------------ value estimates
    @property
    def has_value(self) -> bool:
        """Whether :meth:`value` can estimate values (a ``value_fn`` or Q networks)."""
        return self.value_fn is not None or (
            hasattr(self.loss_module, "qvalue_network")
            and hasattr(self.loss_module, "qvalue_network_params")
        )

    def initial_observations(self, tasks: Any) -> np.ndarray:
        """The first observation of each task's episode, float32 ``(n, obs_dim)``: the
        evaluation env reset with ``options={"task": task}`` and ``seed=eval_seed + i``, as
        :meth:`evaluate` does (no step is played; the learning state is unchanged)."""
        if self.task_space is None:
            raise ValueError("this student's env is not parametric: value estimates need tasks")
        task_list = check_tasks(tasks, self.task_space, "tasks")
        env = self._get_eval_env()
        obs = np.empty((task_list.shape[0], self.obs_dim), dtype=np.float32)
        for i, t in enumerate(task_list):
            o, _ = env.reset(seed=self.eval_seed + i, options={"task": t})
            obs[i] = np.asarray(o, dtype=np.float32).reshape(self.obs_dim)
        return obs

    def value(self, tasks: Any) -> np.ndarray:
        """Value estimates at each task's initial observation, float64 ``(n,)`` (the optional
        part of the :class:`~teacher_student_env.student.Student` protocol, used by SPDL).

        With ``value_fn``: its output. Otherwise, with Q networks in the loss module:
        ``min_j Q_j(s_0, a*(s_0))`` where ``a*`` is the policy's deterministic action (the one
        :meth:`evaluate` plays) and ``j`` runs over the Q networks (SAC's clipped double Q,
        without the entropy term). Raises NotImplementedError when the student has neither.
        """
        if not self.has_value:
            raise NotImplementedError(
                "this TorchRLStudent has no critic: pass value_fn=... or a loss module with Q "
                "networks (qvalue_network, qvalue_network_params)")
        return self._values_of(self.initial_observations(tasks))

    @property
    def return_unit(self) -> str:
        """The unit of :meth:`run_episode`'s returns: ``"undiscounted"``."""
        return "undiscounted"

    @property
    def value_unit(self) -> str | None:
        """The unit of :meth:`value`: ``"discounted(gamma=...)"`` with :attr:`gamma`; None
        when the student has no critic or no declared gamma."""
        from ..units import discounted

        return discounted(self.gamma) if self.has_value and self.gamma is not None else None

    @property
    def has_episode_values(self) -> bool:
        """Whether :meth:`last_episode_values` can report values (a critic and a gamma)."""
        return self.value_unit is not None

    def last_episode_values(self) -> Any:
        """The last :meth:`run_episode`'s rewards and the critic's values at its states, an
        :class:`~teacher_student_env.student.EpisodeValues` (values by one batched forward
        now, with the critic as it is after the episode); None before the first episode.
        Raises NotImplementedError without a critic or a gamma."""
        from ..student import EpisodeValues

        if not self.has_episode_values:
            raise NotImplementedError(
                "this TorchRLStudent reports no per-step values: it needs a critic (value_fn or "
                "Q networks) and gamma=... (the discount its values are in)")
        if self._trace is None:
            return None
        task, obs, rewards, terminated = self._trace
        v = self._values_of(obs)
        return EpisodeValues(task=np.zeros(0) if task is None else task, rewards=rewards,
                             values=v[:-1], bootstrap=0.0 if terminated else float(v[-1]),
                             gamma=float(self.gamma))

    def _values_of(self, obs_np: np.ndarray) -> np.ndarray:
        """The critic's values at observations ``(n, obs_dim)``, float64 ``(n,)``."""
        n = obs_np.shape[0]
        if n == 0:
            return np.zeros(0)
        obs = torch.as_tensor(obs_np).to(self.device)
        with torch.no_grad():
            if self.value_fn is not None:
                out = self.value_fn(obs)
            else:
                out = self._q_value(obs)
        values = torch.as_tensor(out).reshape(-1).to("cpu", torch.float64).numpy()
        if values.shape != (n,) or not np.all(np.isfinite(values)):
            raise ValueError(f"the value estimate must be {n} finite numbers; got shape {values.shape}")
        return values

    def _q_value(self, obs: torch.Tensor) -> torch.Tensor:
        n = obs.shape[0]
        td = TensorDict({"observation": obs}, batch_size=[n], device=self.device)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            action = self.policy(td.clone())["action"]
        td.set("action", action)
        loss = self.loss_module
        params = loss.qvalue_network_params
        qs = []
        for j in range(params.batch_size[0]):
            with params[j].to_module(loss.qvalue_network):
                qs.append(loss.qvalue_network(td.clone())["state_action_value"].reshape(n))
        return torch.stack(qs).min(dim=0).values

    # ------------------------------------------------------------------ state
    def hyperparameters(self) -> dict[str, Any]:
        """The schedule's hyperparameters (plain data)."""
        return {
            "batch_size": self.batch_size,
            "random_steps": self.random_steps,
            "update_after": self.update_after,
            "update_every": self.update_every,
            "gradient_steps": self.gradient_steps,
            "max_grad_norm": self.max_grad_norm,
            "precision": self.precision,
            "eval_seed": self.eval_seed,
        }

    def _modules(self) -> dict[str, Any]:
        mods = {"loss_module": self.loss_module}
        policy_params = {id(p) for p in self.loss_module.parameters()}
        own = [p for p in self.policy.parameters() if id(p) not in policy_params]
        if own:  # a policy whose parameters the loss module does not hold
            mods["policy"] = self.policy
        return mods

    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        """The whole learning state: torch tensors plus plain data.

        Networks (with target networks), the optimiser, counters, the numpy generator's state
        (plain data), the torch generator states and, with ``include_buffer``, the replay
        buffer's contents and write position. Save with ``torch.save``; load with
        ``torch.load(path, weights_only=True)`` and :meth:`load_state_dict`.
        """
        self._flush()
        state: dict[str, Any] = {
            "format": STATE_FORMAT,
            "student": type(self).__name__,
            "dims": [self.obs_dim, self.act_dim],
            "hyperparameters": self.hyperparameters(),
            "counters": {
                "total_steps": self.total_steps,
                "n_episodes": self.n_episodes,
                "n_updates": self.n_updates,
                "last_episode_length": self.last_episode_length,
                "since_update": self._since_update,
            },
            "rng": rng_state(self.rng),
            "torch_rng": self._gen.get_state().clone(),
            "cuda_rng": None if self._cuda_state is None else self._cuda_state.clone(),
            "modules": {k: _cpu_state(m.state_dict()) for k, m in self._modules().items()},
            "optimizer": _cpu_state(self.optimizer.state_dict()),
            "buffer": self._buffer_state() if include_buffer else None,
        }
        return state

    def _buffer_state(self) -> dict[str, Any]:
        rb = self.replay_buffer
        n = len(rb)
        data: dict[str, torch.Tensor] = {}
        if n:
            td = rb.storage[torch.arange(n)]
            for key, value in td.items(include_nested=True, leaves_only=True):
                name = key if isinstance(key, str) else ".".join(key)
                data[name] = value.detach().to("cpu").clone()
        return {"size": n, "writer": _cpu_state(rb.writer.state_dict()), "data": data}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`state_dict` of a student built the same way.

        Raises ValueError (leaving this student unchanged) when the state is not a student
        state, belongs to another class, other dimensions or other hyperparameters, or when
        its tensors do not fit the networks.
        """
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError("not a student state dict (missing or unsupported 'format')")
        if state.get("student") != type(self).__name__:
            raise ValueError(
                f"state dict is for student {state.get('student')!r}, not {type(self).__name__!r}"
            )
        if list(state.get("dims", [])) != [self.obs_dim, self.act_dim]:
            raise ValueError(
                f"state dict has (observation, action) dims {state.get('dims')}, this student "
                f"{[self.obs_dim, self.act_dim]}"
            )
        if state.get("hyperparameters") != self.hyperparameters():
            raise ValueError(
                f"state dict hyperparameters {state.get('hyperparameters')} differ from this "
                f"student's {self.hyperparameters()}"
            )
        try:
            rng = rng_from_state(state["rng"])
            counters = {k: int(v) for k, v in state["counters"].items()}
            mods = self._modules()
            if set(state["modules"]) != set(mods):
                raise ValueError(f"modules {sorted(state['modules'])}, expected {sorted(mods)}")
            backup = {k: copy.deepcopy(m.state_dict()) for k, m in mods.items()}
            opt_backup = copy.deepcopy(self.optimizer.state_dict())
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"inconsistent student state dict: {exc!r}") from None
        try:
            for k, m in mods.items():
                m.load_state_dict(state["modules"][k])
            # torch casts the optimiser's state onto each parameter's device and dtype
            self.optimizer.load_state_dict(state["optimizer"])
            if state.get("buffer") is not None:
                self._load_buffer(state["buffer"])
            self._gen.set_state(state["torch_rng"])
            if self._cuda_state is not None and state.get("cuda_rng") is not None:
                self._cuda_state = state["cuda_rng"].clone()
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            for k, m in mods.items():
                m.load_state_dict(backup[k])
            self.optimizer.load_state_dict(opt_backup)
            raise ValueError(f"student state dict does not fit this student: {exc}") from None
        self.rng = rng
        self._n_pend = 0
        self.total_steps = counters["total_steps"]
        self.n_episodes = counters["n_episodes"]
        self.n_updates = counters["n_updates"]
        self.last_episode_length = counters["last_episode_length"]
        self._since_update = counters["since_update"]

    def _load_buffer(self, buf: dict[str, Any]) -> None:
        rb = self.replay_buffer
        n = int(buf["size"])
        rb.empty()
        if n:
            tree: dict[str, Any] = {}
            for name, value in buf["data"].items():
                parts = name.split(".")
                node = tree
                for p in parts[:-1]:
                    node = node.setdefault(p, {})
                node[parts[-1]] = value
            self._extend(TensorDict(tree, batch_size=[n]).to(self.device))
        rb.writer.load_state_dict(buf["writer"])

    def __repr__(self) -> str:
        env_id = getattr(getattr(self.env, "spec", None), "id", type(self.env).__name__)
        return (
            f"{type(self).__name__}(env={env_id!r}, steps={self.total_steps}, "
            f"episodes={self.n_episodes}, updates={self.n_updates}, device={str(self.device)!r})"
        )


def _cpu_state(obj: Any) -> Any:
    """Copy a nested state onto the CPU (tensors cloned; containers rebuilt as dict/list)."""
    if isinstance(obj, torch.Tensor):
        return obj.detach().to("cpu").clone()
    if isinstance(obj, dict):
        return {k: _cpu_state(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_cpu_state(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(_cpu_state(v) for v in obj)
    return obj
