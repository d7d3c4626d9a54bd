"""Training the RL teacher with torchrl: PPO (``ClipPPOLoss`` + ``GAE``) on the vectorised toy
teacher env.

One training "group" is a :class:`~teacher_student_env.envs.vector_toy.VectorToyTeacherEnv`
of ``num_students`` sub-envs of one task dimension (``n_dims`` relevant plus
``irrelevant_dims``); every sub-env draws a fresh toy space (cubes per dimension, from the
group's list) and a budget (log-uniform in ``budget_range``) at each of its resets. Groups of
several dimensions are trained in turn (one rollout each, round robin), all with the same
dimension-agnostic :class:`~baselines.rl_teacher.WindowPolicy`.

Each rollout of ``rollout_len`` steps per sub-env becomes a TensorDict of batch shape
``(num_students, rollout_len)`` (keys ``tasks``, ``returns``, ``valid``, ``budget`` parsed from
the env's observation, ``action``, ``action_log_prob``, and the ``next`` entries with
``reward``, ``done``, ``terminated``); torchrl's ``GAE`` computes advantages with the value
network, and ``ClipPPOLoss`` is minimised for ``epochs`` passes over shuffled minibatches.
The end of the budget is treated as terminal (the policy observes the budget fraction).

The teacher's reward (``reward="zpd"``, the default) is 1 when the proposed task fell in the
student's zone of proximal development, i.e. in an unlocked cube that is not mastered yet
(toy return in ``(0, 0.76]``), else 0; ``reward="competence"`` is the change of the student's
% mastered after each step; ``reward="return"`` the toy return (mapped onto [0, 1] from its
profile's return range). See ``docs/rl_teacher.md``.

The recipe is deterministic given ``seed`` (numpy generators and a forked torch generator;
one torch thread by default).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from baselines.rl_teacher import (
    WindowPolicy,
    WindowValue,
    add_search_head,
    load_checkpoint,
    parse_observation,
    save_checkpoint,
    widen_return_features,
)
from teacher_student_env.checks import check_float
from teacher_student_env.toy import MASTERED_COUNT, MAX_COUNT
from teacher_student_env.toy_profiles import ProfileDistribution, SkillProfile

__all__ = [
    "DEFAULT_GROUPS",
    "HELD_OUT_PROFILE_SEED",
    "TRAIN_PROFILE_SEED",
    "ToyTrainingGroup",
    "evaluate_policy",
    "make_actor",
    "make_critic",
    "profile_mixture",
    "random_profile",
    "train_rl_teacher",
]

OBS_KEYS = ["tasks", "returns", "valid", "budget"]

#: Highest toy return of a task that still brings its cube closer to mastered: the
#: (MASTERED_COUNT + 1)-th counted task of a cube gets (MASTERED_COUNT + 1) / MAX_COUNT = 0.76.
ZPD_HIGH = (MASTERED_COUNT + 1) / MAX_COUNT

#: (relevant dims, irrelevant dims, cubes-per-dim choices) of the training groups.
DEFAULT_GROUPS: tuple[tuple[int, int, tuple[int, ...]], ...] = (
    (1, 0, (5, 8, 12, 16, 25, 30)),
    (2, 0, (4, 5, 6, 7, 8, 9, 12, 14)),
    (2, 2, (4, 6, 8, 12)),
    (3, 0, (3, 4, 5, 7)),
    (1, 3, (6, 12, 20)),
)


#: Seed of the pool of random profile combinations drawn for training (``profiles="mixture"``).
TRAIN_PROFILE_SEED = 19
#: Seed of the held-out pool (evaluation only; its combinations are continuous draws, so none
#: equals a training one).
HELD_OUT_PROFILE_SEED = 1019


def random_profile(rng: np.random.Generator, name: str) -> SkillProfile:
    """One random combination of the skill profiles' challenges, drawn with ``rng``.

    Each challenge is present independently: learning starts at 1-3 random cubes (spreading
    to all or only upper neighbours) with probability 0.5, else at the latent origin; mirrored
    axes 0.5; permuted relevant dims 0.3; rugged (shuffled cubes) 0.2; an unfeasible share in
    [0.3, 0.85] 0.3; a trivial share in [0.3, 0.85] (the two below 0.95) 0.15; forgetting every 1,500-8,000 episodes
    0.2; return noise of sd 0.05-0.3 0.3; a learner speed of 20-200 counted tasks per cube
    (log-uniform) 0.5, else the toy's 75; walker-like raw returns (a range of span 50-1,000
    starting at -300..100) 0.2. So about 1 draw in 5 has the reference structure (origin start,
    no mirror, not rugged).
    """
    kw: dict[str, Any] = {"name": name}
    if rng.random() < 0.5:
        kw.update(start="random", n_starts=int(rng.integers(1, 4)),
                  spread="all" if rng.random() < 0.5 else "upper")
    kw["mirror"] = bool(rng.random() < 0.5)
    kw["permuted"] = bool(rng.random() < 0.3)
    kw["rugged"] = bool(rng.random() < 0.2)
    if rng.random() < 0.3:
        kw["unfeasible_share"] = float(rng.uniform(0.3, 0.85))
    if rng.random() < 0.15:  # with room left by the unfeasible share (total below 0.95)
        hi = min(0.85, 0.95 - kw.get("unfeasible_share", 0.0))
        if hi > 0.3:
            kw["trivial_share"] = float(rng.uniform(0.3, hi))
    if rng.random() < 0.2:
        kw["forget_every"] = int(rng.integers(1500, 8001))
    if rng.random() < 0.3:
        kw["noise"] = float(rng.uniform(0.05, 0.3))
    if rng.random() < 0.5:
        kw["unlock_count"] = round(math.exp(rng.uniform(math.log(20), math.log(200))))
    if rng.random() < 0.2:
        lo = float(rng.uniform(-300.0, 100.0))
        kw["return_range"] = (lo, lo + float(math.exp(rng.uniform(math.log(50), math.log(1000)))))
    return SkillProfile(**kw)


#: Challenges whose share of the mixture ``profile_mixture(upweight=...)`` can raise.
UPWEIGHTABLE = ("rugged", "mirror", "permuted", "forgetting", "noise", "unfeasible", "trivial",
                "random_start", "return_range")


def _has(profile: SkillProfile, challenge: str) -> bool:
    return {"rugged": profile.rugged, "mirror": profile.mirror, "permuted": profile.permuted,
            "forgetting": profile.forget_every > 0, "noise": profile.noise > 0,
            "unfeasible": profile.unfeasible_share > 0, "trivial": profile.trivial_share > 0,
            "random_start": profile.start == "random",
            "return_range": profile.return_range != (0.0, 1.0)}[challenge]


def profile_mixture(n: int = 512, seed: int = TRAIN_PROFILE_SEED,
                    prefix: str = "mix",
                    upweight: dict[str, float] | None = None) -> ProfileDistribution:
    """A :class:`~teacher_student_env.toy_profiles.ProfileDistribution` over ``n``
    profiles of :func:`random_profile` (named ``f"{prefix}-{i}"``, unique), drawn from
    ``np.random.default_rng(seed)``: the training mixture (``seed=TRAIN_PROFILE_SEED``) or a
    held-out one (``seed=HELD_OUT_PROFILE_SEED``). Uniform, unless ``upweight`` maps
    challenges (:data:`UPWEIGHTABLE`) to factors > 0: a profile with that challenge weighs
    that much more (factors multiply). The profiles drawn are the same either way."""
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an int >= 1; got {n!r}")
    rng = np.random.default_rng(seed)
    profiles = tuple(random_profile(rng, f"{prefix}-{i}") for i in range(int(n)))
    weights = np.ones(len(profiles))
    for challenge, factor in (upweight or {}).items():
        if challenge not in UPWEIGHTABLE:
            raise ValueError(f"upweight: unknown challenge {challenge!r}; one of {UPWEIGHTABLE}")
        factor = check_float(f"upweight[{challenge!r}]", factor, 0.0, lo_open=True)
        weights *= np.where([_has(p, challenge) for p in profiles], factor, 1.0)
    return ProfileDistribution(profiles, tuple(weights) if upweight else ())


class ToyTrainingGroup:
    """``num_students`` toy teacher envs of one task dimension, each on its own random toy space.

    A thin adapter over :class:`~teacher_student_env.envs.vector_toy.VectorToyTeacherEnv`
    (``teacher_reward="return"``: the env's observation and bookkeeping; the teacher reward
    is computed here from the students' returns). Every sub-env draws its cubes per dimension
    from ``cubes_choices`` and its budget log-uniformly from ``budget_range`` at each of its
    resets (the first budgets are shortened at random so that resets do not all coincide).
    :meth:`obs` gives the policy's inputs parsed from the env's flat observation; :meth:`step`
    takes actions (clipped to [-1, 1]^d by the env), returns ``(reward, done)`` and restarts
    finished sub-envs on new spaces.

    ``profiles`` (a :class:`~teacher_student_env.toy_profiles.ProfileDistribution`, or None
    for the paper's toy): every sub-env also draws its student's skill profile at each reset
    (the env's ``profiles=``). The policy then sees each sub-env's returns mapped from its
    profile's ``return_range`` onto [0, 1] (what :class:`~baselines.rl_teacher.RLTeacher` gets
    with ``reward_bounds``), and the ``"zpd"`` reward is read from the student's state
    (``VectorToyStudent.evaluate`` before the step, no noise, any return range or learner
    speed): 1 when the task is in an unlocked cube that still counts towards mastery.
    """

    def __init__(
        self,
        num_students: int,
        n_dims: int,
        irrelevant_dims: int,
        cubes_choices: Sequence[int],
        *,
        window: int,
        budget_range: tuple[int, int],
        reward: str,
        rng: np.random.Generator,
        stagger: bool = True,
        mirror: bool = False,
        profiles: ProfileDistribution | None = None,
        random_task_ratio: float = 0.0,
    ) -> None:
        from teacher_student_env.envs.vector_toy import VectorToyTeacherEnv

        self.B = int(num_students)
        self.n, self.irr = int(n_dims), int(irrelevant_dims)
        self.d = self.n + self.irr
        self.cubes_choices = np.asarray(cubes_choices, dtype=np.int64)
        self.window = int(window)
        self.budget_range = (int(budget_range[0]), int(budget_range[1]))
        self.reward = reward
        self.rng = rng
        self.env = VectorToyTeacherEnv(
            self.B, n_dims=self.n, irrelevant_dims=self.irr,
            cubes_per_dim=(int(self.cubes_choices.min()), int(self.cubes_choices.max())),
            budget=self.budget_range, teacher_reward="return", history=self.window,
            clip_actions=True, autoreset_mode="disabled", profiles=profiles,
        )
        self.profiles = profiles
        self._by_name = {} if profiles is None else {p.name: p for p in profiles.profiles}
        self.lo, self.span = np.zeros(self.B), np.ones(self.B)
        self.zpd_high = np.full(self.B, ZPD_HIGH)
        self.mirror = bool(mirror)
        self.flip = np.ones((self.B, self.d))
        self.random_task_ratio = float(random_task_ratio)
        #: rows whose last action was replaced by a uniform task (see :meth:`step`)
        self.explored = np.zeros(self.B, dtype=bool)
        cubes, budgets = self._draw()
        if stagger:
            budgets = np.maximum(1, (budgets * self.rng.uniform(0.1, 1.0, self.B)).astype(np.int64))
        self._obs, info = self.env.reset(
            seed=int(self.rng.integers(2**31)), options={"cubes_per_dim": cubes, "budget": budgets}
        )
        self.mastered = np.asarray(info["percent_mastered"], dtype=np.float64).copy()
        self._read_profiles(np.ones(self.B, dtype=bool))
        self.episode_return = np.zeros(self.B)
        self.finished: list[tuple[float, float, int]] = []  # (return, % mastered, budget)

    @property
    def students(self):
        """The env's :class:`~teacher_student_env.toy.VectorToyStudent`."""
        return self.env.students

    def _draw(self, rows: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        if self.mirror:  # each sub-env sees its toy space mirrored along random dimensions
            signs = self.rng.choice(np.array([-1.0, 1.0]), (self.B, self.d))
            if rows is None:
                self.flip = signs
            else:
                self.flip[rows] = signs[rows]
        lo, hi = self.budget_range
        budgets = np.exp(self.rng.uniform(math.log(lo), math.log(hi), self.B)).astype(np.int64)
        return self.rng.choice(self.cubes_choices, self.B), np.clip(budgets, lo, hi)

    def _read_profiles(self, rows: np.ndarray) -> None:
        """Return range and zpd threshold of the (re)started sub-envs' students."""
        if self.profiles is None:
            return
        for i in np.flatnonzero(rows):
            prof = self._by_name[self.env.profile_names[i]]
            lo, hi = prof.return_range
            self.lo[i], self.span[i] = lo, hi - lo
            self.zpd_high[i] = (prof.unlock_count + 1) / prof.max_count

    def obs(self) -> dict[str, np.ndarray]:
        t, r, v, b = parse_observation(self._obs, self.d, self.window)
        if self.profiles is not None:  # each student's returns onto [0, 1], as reward_bounds do
            r = (v * (r - self.lo[:, None]) / self.span[:, None]).astype(np.float32)
        if self.mirror:
            t = (t * self.flip[:, None, :]).astype(np.float32)
        return {"tasks": t, "returns": r, "valid": v, "budget": b}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Play ``actions`` ``(B, d)``, or ``(B, d + 1)`` from a policy with a search head
        (last entry > 0: a uniform task instead); returns ``(reward, done)``."""
        a = np.array(actions, dtype=np.float64)
        if a.shape[1] == self.d + 1:  # the policy's own search switch (its choice: trained on)
            search = a[:, self.d] > 0.0
            a = a[:, : self.d]
        else:
            search = np.zeros(self.B, dtype=bool)
        if self.random_task_ratio > 0.0:  # as RLTeacher does: some tasks are uniform instead
            self.explored = self.rng.random(self.B) < self.random_task_ratio
            search = search | self.explored
        if search.any():
            a[search] = self.rng.uniform(-1.0, 1.0, (int(search.sum()), self.d))
        a = a * self.flip if self.mirror else a
        useful = None
        if self.profiles is not None and self.reward == "zpd":
            # the student's state before the step: would this task count towards mastery?
            ev = self.env.students.evaluate(0.5 * (np.clip(a, -1.0, 1.0) + 1.0))
            e = (ev - self.lo) / self.span
            useful = (e > 0.0) & (e <= self.zpd_high + 1e-12)
        obs, _, _, trunc, info = self.env.step(a)
        ret = np.asarray(info["episode_return"], dtype=np.float64)
        mastered = np.asarray(info["percent_mastered"], dtype=np.float64)
        if useful is not None:
            rew = useful.astype(np.float64)
        elif self.reward == "zpd":
            rew = ((ret > 0.0) & (ret <= ZPD_HIGH)).astype(np.float64)
        elif self.reward == "competence":
            rew = mastered - self.mastered
        else:  # "return": on [0, 1] whatever the profile's raw return range
            rew = (ret - self.lo) / self.span
        self.mastered = mastered.copy()
        self.episode_return += rew
        done = np.asarray(trunc, dtype=bool)
        if done.any():
            budgets = info["budget"]
            for i in np.flatnonzero(done):
                self.finished.append((float(self.episode_return[i]), float(mastered[i]),
                                      int(budgets[i])))
            cubes, new_budgets = self._draw(np.flatnonzero(done))
            obs, info = self.env.reset(options={"reset_mask": done, "cubes_per_dim": cubes,
                                                "budget": new_budgets})
            self.episode_return[done] = 0.0
            self.mastered[done] = np.asarray(info["percent_mastered"], dtype=np.float64)[done]
            self._read_profiles(done)
        self._obs = obs
        return rew, done

def make_actor(policy: WindowPolicy) -> ProbabilisticActor:
    """torchrl actor: ``WindowPolicy`` -> independent Gaussian, writing ``action`` (the env
    clips it to [-1, 1]^d; the log-probability is that of the unclipped sample)."""
    module = TensorDictModule(policy, in_keys=OBS_KEYS, out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        out_keys=["action"],
        distribution_class=IndependentNormal,
        return_log_prob=True,
    )


def make_critic(value: WindowValue) -> ValueOperator:
    """torchrl value operator: ``WindowValue`` -> ``state_value``."""
    return ValueOperator(value, in_keys=OBS_KEYS)


def _to_td(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32)) for k, v in obs.items()}


def train_rl_teacher(
    *,
    seed: int = 0,
    total_steps: int = 20_000_000,
    groups: Sequence[tuple[int, int, Sequence[int]]] = DEFAULT_GROUPS,
    num_students: int = 256,
    budget_range: tuple[int, int] = (1000, 20000),
    window: int = 16,
    hidden: int = 64,
    max_scale: float | None = None,
    reward: str = "zpd",
    mirror: bool = False,
    profiles: str | None = None,
    profile_pool: int = 512,
    profile_seed: int = TRAIN_PROFILE_SEED,
    profile_upweight: dict[str, float] | None = None,
    init_checkpoint: str | None = None,
    critic_warmup: int = 0,
    random_task_ratio: float = 0.0,
    return_features: int | None = None,
    search_head: bool | None = None,
    stop_after: int | None = None,
    save_every: int = 0,
    rollout_len: int = 32,
    epochs: int = 2,
    minibatch_size: int = 4096,
    lr: float = 3e-4,
    gamma: float = 0.98,
    lmbda: float = 0.95,
    clip_epsilon: float = 0.2,
    entropy_coeff: float = 1e-2,
    max_grad_norm: float = 1.0,
    num_threads: int = 1,
    checkpoint: str | None = None,
    log: Callable[[str], None] | None = print,
    log_every: int = 50,
) -> tuple[WindowPolicy, dict[str, Any]]:
    """Train a :class:`WindowPolicy` teacher with PPO on random toy spaces.

    ``total_steps`` counts teacher steps (= student episodes) over all groups. Returns the
    policy and a plain-data summary (config, per-iteration mean reward of finished episodes);
    writes the checkpoint (``.pt`` + ``.json``) when ``checkpoint`` is a path.

    ``profiles="mixture"``: every sub-env draws its student's skill profile at each reset
    from :func:`profile_mixture` ``(profile_pool, profile_seed)`` (random combinations of all
    the challenges, see :func:`random_profile`); None: the paper's toy only.
    ``init_checkpoint``: start the policy from that checkpoint's weights (its window and
    hidden size replace ``window`` and ``hidden``; its scale bound is used unless
    ``max_scale`` is given, which bounds a loaded unbounded policy); the value network
    always starts fresh; ``critic_warmup`` teacher steps at the start update the value
    network only (so that a loaded policy is not moved by the fresh critic's noise).
    ``save_every`` (iterations, 0: never): also write the checkpoint during training (its
    config's ``steps_done`` says how far), so that a run cut short leaves its latest policy.
    ``random_task_ratio``: probability that a sub-env plays a uniform task instead of the
    policy's (what :class:`~baselines.rl_teacher.RLTeacher` does with the same ratio, which
    the checkpoint records); those steps are left out of the PPO loss (the policy did not
    choose them) but stay in the window and in GAE's returns.
    ``return_features`` (1 or 2, see :data:`~baselines.rl_teacher.RETURN_FEATURES`; None: the
    initial checkpoint's, else 1): 2 also feeds the networks amplified returns; a loaded
    policy with fewer channels is widened with zero weights (it computes the same function).
    ``stop_after``: end the run once that many steps are done, with the learning-rate
    schedule of ``total_steps`` (the checkpoint is the policy at that step: how the
    ``rl-teacher-v2`` snapshot is reproduced).
    ``search_head`` (None: the initial checkpoint's, else False): the policy's own switch to
    a uniform task (see :class:`~baselines.rl_teacher.WindowPolicy`); added to a loaded policy
    without one at a constant probability of 0.2 (:func:`~baselines.rl_teacher.add_search_head`).
    """
    if reward not in ("zpd", "competence", "return"):
        raise ValueError(f"reward must be 'zpd', 'competence' or 'return'; got {reward!r}")
    if total_steps < 1 or num_students < 1 or rollout_len < 1:
        raise ValueError("total_steps, num_students and rollout_len must be >= 1")
    random_task_ratio = check_float("random_task_ratio", random_task_ratio, 0.0, 1.0, hi_open=True)
    if stop_after is not None and (isinstance(stop_after, bool) or not isinstance(
            stop_after, (int, np.integer)) or stop_after < 1):
        raise ValueError(f"stop_after must be None or an int >= 1 (teacher steps); got {stop_after!r}")
    if profiles not in (None, "mixture"):
        raise ValueError(f"profiles must be None or 'mixture'; got {profiles!r}")
    init_policy = None
    if init_checkpoint is not None:
        init_policy, init_cfg = load_checkpoint(init_checkpoint)
        window, hidden = int(init_cfg["window"]), int(init_cfg["hidden"])
        if max_scale is None:  # the checkpoint's scale bound, unless one is asked for
            max_scale = init_cfg.get("max_scale")
        if return_features is None:
            return_features = init_policy.return_features
        if return_features != init_policy.return_features:
            init_policy = widen_return_features(init_policy, return_features)
        if search_head is None:
            search_head = init_policy.search_head
        if search_head and not init_policy.search_head:
            init_policy = add_search_head(init_policy)
        elif init_policy.search_head and not search_head:
            raise ValueError("search_head=False cannot start from a checkpoint with a search head")
    if return_features is None:
        return_features = 1
    search_head = bool(search_head)
    mixture = None if profiles is None else profile_mixture(profile_pool, profile_seed,
                                                            upweight=profile_upweight)
    torch.set_num_threads(int(num_threads))
    config = {
        "seed": seed, "total_steps": total_steps, "num_students": num_students,
        "budget_range": list(budget_range), "window": window, "hidden": hidden,
        "max_scale": max_scale, "return_features": return_features, "search_head": search_head,
        "reward": reward, "mirror": mirror, "profiles": profiles,
        "profile_pool": profile_pool if profiles else None,
        "profile_seed": profile_seed if profiles else None,
        "profile_upweight": dict(profile_upweight or {}) if profiles else None,
        "init_checkpoint": None if init_checkpoint is None else Path(init_checkpoint).name,
        "critic_warmup": critic_warmup, "random_task_ratio": random_task_ratio,
        "stop_after": stop_after,
        "rollout_len": rollout_len, "epochs": epochs,
        "minibatch_size": minibatch_size, "lr": lr, "gamma": gamma, "lmbda": lmbda,
        "clip_epsilon": clip_epsilon, "entropy_coeff": entropy_coeff,
        "groups": [[n, i, list(c)] for n, i, c in groups],
    }
    rng = np.random.default_rng(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        policy = WindowPolicy(window=window, hidden=hidden, max_scale=max_scale,
                              return_features=return_features, search_head=search_head)
        if init_policy is not None:
            policy.load_state_dict(init_policy.state_dict())
        value = WindowValue(window=window, hidden=hidden, return_features=return_features)
        actor, critic = make_actor(policy), make_critic(value)
        envs = [
            ToyTrainingGroup(num_students, n, irr, cubes, window=window, budget_range=budget_range,
                             reward=reward, rng=np.random.default_rng(rng.integers(2**63)),
                             mirror=mirror, profiles=mixture,
                             random_task_ratio=random_task_ratio)
            for n, irr, cubes in groups
        ]
        adv = GAE(gamma=gamma, lmbda=lmbda, value_network=critic, average_gae=False)
        loss_fn = ClipPPOLoss(
            actor, critic, clip_epsilon=clip_epsilon, entropy_coeff=entropy_coeff,
            normalize_advantage=True, critic_coeff=0.5, loss_critic_type="l2",
        )
        params = list(policy.parameters()) + list(value.parameters())
        opt = torch.optim.Adam(params, lr=lr)
        gen = torch.Generator().manual_seed(seed)
        steps, it, t0 = 0, 0, time.perf_counter()
        n_iters = max(1, total_steps // (num_students * rollout_len))
        curve: list[list[float]] = []
        group_reward = [float("nan")] * len(envs)
        group_scale = [float("nan")] * len(envs)
        end = total_steps if stop_after is None else min(total_steps, int(stop_after))
        while steps < end:
            env = envs[it % len(envs)]
            frac = steps / total_steps
            for g in opt.param_groups:
                g["lr"] = lr * (1.0 - frac)
            tds, rewards, scales = [], [], []
            obs = env.obs()
            with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
                for _ in range(rollout_len):
                    td = TensorDict(_to_td(obs), batch_size=[env.B])
                    actor(td)
                    rew, done = env.step(td["action"].numpy())
                    obs = env.obs()
                    nxt = TensorDict(_to_td(obs), batch_size=[env.B])
                    nxt["reward"] = torch.from_numpy(rew.astype(np.float32))[:, None]
                    nxt["done"] = torch.from_numpy(done)[:, None]
                    nxt["terminated"] = torch.from_numpy(done)[:, None]
                    td["next"] = nxt
                    td["explored"] = torch.from_numpy(env.explored.copy())
                    tds.append(td.exclude("loc", "scale"))
                    rewards.append(rew.mean())
                    scales.append(float(td["scale"][..., : env.d].mean()))  # not the switch's
                batch = torch.stack(tds, dim=1)  # (B, T)
                adv(batch)
            group_reward[it % len(envs)] = float(np.mean(rewards))
            group_scale[it % len(envs)] = float(np.mean(scales))
            flat = batch.reshape(-1)
            if random_task_ratio > 0.0:  # the policy's own choices only
                flat = flat[~flat["explored"]]
            n = flat.shape[0]
            for _ in range(epochs):
                perm = torch.randperm(n, generator=gen)
                for s in range(0, n, minibatch_size):
                    mb = flat[perm[s : s + minibatch_size]]
                    losses = loss_fn(mb)
                    loss = losses["loss_critic"]
                    if steps >= critic_warmup:
                        loss = loss + losses["loss_objective"] + losses["loss_entropy"]
                    opt.zero_grad()
                    loss.backward()
                    torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
                    opt.step()
            steps += env.B * rollout_len
            it += 1
            if checkpoint is not None and save_every and it % save_every == 0:
                _save_progress(checkpoint, policy, config, steps, t0)
            if it % log_every == 0 or steps >= end:
                fin = [f for e in envs for f in e.finished]
                for e in envs:
                    e.finished.clear()
                mean_m = float(np.mean([f[1] for f in fin])) if fin else float("nan")
                mean_r = float(np.mean([f[0] / f[2] for f in fin])) if fin else float("nan")
                curve.append([steps, float(np.mean(rewards)), mean_r, mean_m, len(fin)])
                if log is not None:
                    log(f"it {it}/{n_iters} steps {steps} reward/step {np.mean(rewards):.3f} "
                        f"finished {len(fin)} ep reward/step {mean_r:.3f} %mastered {mean_m:.1f} "
                        f"groups {' '.join(f'{g:.2f}' for g in group_reward)} "
                        f"scale {' '.join(f'{g:.2f}' for g in group_scale)} "
                        f"({time.perf_counter() - t0:.0f} s)")
    summary = {"config": config, "curve": curve, "seconds": time.perf_counter() - t0,
               "steps_done": steps}
    if checkpoint is not None:
        _save_progress(checkpoint, policy, config, steps, t0)
    return policy, summary


def _save_progress(path: str, policy: WindowPolicy, config: dict[str, Any], steps: int,
                   t0: float) -> None:
    """The training checkpoint: the policy with its training config, the budget and uniform
    share :class:`~baselines.rl_teacher.RLTeacher` defaults to, and how far the run got."""
    save_checkpoint(path, policy, {
        "training": config, "default_budget": int(config["budget_range"][1]),
        "random_task_ratio": config["random_task_ratio"],
        "steps_done": steps, "train_seconds": time.perf_counter() - t0})


def evaluate_policy(
    policy: WindowPolicy,
    *,
    n_dims: int = 2,
    irrelevant_dims: int = 0,
    cubes_per_dim: int = 10,
    budget: int = 1000,
    num_students: int = 32,
    seed: int = 0,
    deterministic: bool = False,
    hide_budget: bool = False,
    window_used: int | None = None,
    profile: Any = None,
    random_task_ratio: float = 0.0,
) -> dict[str, float]:
    """Play ``budget`` steps of ``num_students`` toy students (one space) with ``policy``.

    Returns the mean teacher reward per step (``"zpd"``: the fraction of proposed tasks that
    brought a cube closer to mastered) and the mean final % mastered / % unlocked. Sampling
    noise comes from ``np.random.default_rng(seed)``. Ablations: ``hide_budget`` shows the
    policy a budget fraction of 0 throughout; ``window_used=k`` marks all but the newest ``k``
    window entries as missing. ``profile``: the students' skill profile (a name, dict,
    profile or distribution; None: the paper's toy), each student with its own layout; the
    policy sees returns normalised per profile, as in training. ``random_task_ratio``: that
    share of the tasks is uniform instead (as :class:`~baselines.rl_teacher.RLTeacher` does).
    Also returns ``"median_mastered"`` over the students.
    """
    rng = np.random.default_rng(seed)
    dist = None if profile is None else ProfileDistribution.coerce(profile)
    # budget + 1: no reset inside the evaluation (the last step is not the budget's end)
    group = ToyTrainingGroup(num_students, n_dims, irrelevant_dims, (cubes_per_dim,),
                             window=policy.window, budget_range=(budget + 1, budget + 1),
                             reward="zpd", rng=np.random.default_rng(seed), stagger=False,
                             profiles=dist, random_task_ratio=random_task_ratio)
    total = 0.0
    for _ in range(budget):
        raw = group.obs()
        if hide_budget:
            raw["budget"][:] = 0.0
        if window_used is not None:
            cut = policy.window - int(window_used)
            raw["tasks"][:, :cut] = 0.0
            raw["returns"][:, :cut] = 0.0
            raw["valid"][:, :cut] = 0.0
        obs = _to_td(raw)
        with torch.no_grad():
            loc, scale = policy(obs["tasks"], obs["returns"], obs["valid"], obs["budget"])
        a = loc.double().numpy()
        if not deterministic:
            a = a + scale.double().numpy() * rng.standard_normal(a.shape)
        rew, _ = group.step(a)
        total += float(rew.mean())
    return {
        "reward_per_step": total / budget,
        "percent_mastered": float(np.mean(group.students.percent_mastered())),
        "median_mastered": float(np.median(group.students.percent_mastered())),
        "percent_unlocked": float(np.mean(group.students.percent_unlocked())),
    }


def build_parser() -> Any:
    """Command line of ``python -m baselines.rl_teacher_training`` (see ``docs/rl_teacher.md``)."""
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m baselines.rl_teacher_training",
        description="Train the RL teacher with torchrl PPO on the vectorised toy teacher env "
                    "and write its checkpoint (.pt + .json).")
    p.add_argument("--checkpoint", required=True, help="where to write the .pt (its .json beside)")
    p.add_argument("--total-steps", type=int, default=20_000_000,
                   help="teacher steps (student episodes) over all groups")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profiles", choices=["none", "mixture"], default="mixture",
                   help="students' skill profiles: a random mixture (default) or the paper's toy")
    p.add_argument("--profile-pool", type=int, default=512,
                   help="number of random profile combinations in the training mixture")
    p.add_argument("--upweight", nargs="*", default=[], metavar="CHALLENGE=FACTOR",
                   help="weigh the mixture's profiles with that challenge FACTOR times more "
                        "(e.g. rugged=3)")
    p.add_argument("--init-checkpoint", default=None,
                   help="start the policy from this checkpoint's weights")
    p.add_argument("--critic-warmup", type=int, default=0,
                   help="teacher steps at the start that train the value network only")
    p.add_argument("--random-task-ratio", type=float, default=0.0,
                   help="share of uniform tasks, played instead of the policy's (as ALP-GMM's)")
    p.add_argument("--return-features", type=int, choices=[1, 2], default=None,
                   help="2: the networks also read amplified returns (default: the initial "
                        "checkpoint's, else 1)")
    p.add_argument("--search-head", action=argparse.BooleanOptionalAction, default=None,
                   help="the policy's own switch to a uniform task (default: the initial "
                        "checkpoint's, else off)")
    p.add_argument("--reward", choices=["zpd", "competence", "return"], default="zpd",
                   help="the teacher's reward (see the module docstring)")
    p.add_argument("--stop-after", type=int, default=None,
                   help="end after this many steps, keeping the --total-steps schedule")
    p.add_argument("--save-every", type=int, default=0,
                   help="also write the checkpoint every this many iterations (0: at the end)")
    p.add_argument("--num-students", type=int, default=256, help="sub-envs per group")
    p.add_argument("--budget-range", type=int, nargs=2, default=(1000, 20000),
                   metavar=("LO", "HI"), help="teacher-episode budgets, log-uniform")
    p.add_argument("--entropy-coeff", type=float, default=1e-2)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--window", type=int, default=16)
    p.add_argument("--max-scale", type=float, default=None,
                   help="bound of the policy's scale (default: unbounded softplus)")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--log-every", type=int, default=50, help="iterations between log lines")
    p.add_argument("--summary", default=None, help="write the training summary (JSON) here")
    return p


def _upweights(items: Sequence[str]) -> dict[str, float] | None:
    out = {}
    for item in items:
        name, sep, factor = item.partition("=")
        if not sep:
            raise SystemExit(f"--upweight: expected CHALLENGE=FACTOR, got {item!r}")
        out[name] = float(factor)
    return out or None


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run :func:`train_rl_teacher` from the command line; prints CPU and wall time."""
    import json

    args = build_parser().parse_args(argv)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    _, summary = train_rl_teacher(
        seed=args.seed, total_steps=args.total_steps,
        profiles=None if args.profiles == "none" else args.profiles,
        profile_pool=args.profile_pool, profile_upweight=_upweights(args.upweight),
        init_checkpoint=args.init_checkpoint,
        critic_warmup=args.critic_warmup, save_every=args.save_every,
        random_task_ratio=args.random_task_ratio, reward=args.reward,
        return_features=args.return_features, search_head=args.search_head,
        stop_after=args.stop_after,
        num_students=args.num_students, budget_range=tuple(args.budget_range),
        entropy_coeff=args.entropy_coeff, lr=args.lr,
        window=args.window, max_scale=args.max_scale, num_threads=args.threads,
        checkpoint=args.checkpoint, log=lambda s: print(s, flush=True), log_every=args.log_every,
    )
    summary["wall_seconds"] = time.perf_counter() - wall0
    summary["cpu_seconds"] = time.process_time() - cpu0
    print(f"trained {summary['steps_done']:,} teacher steps in {summary['wall_seconds']:.0f} s wall, "
          f"{summary['cpu_seconds']:.0f} s CPU -> {args.checkpoint}", flush=True)
    if args.summary is not None:
        Path(args.summary).write_text(json.dumps(summary) + "\n")
    return summary


if __name__ == "__main__":
    main()
