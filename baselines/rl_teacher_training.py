"""Training the RL teacher with torchrl: PPO (``ClipPPOLoss`` + ``GAE``) on the vectorised toy
teacher env.

One training "group" is a :class:`~teacher_student_env.toy.teacher_env.VectorToyTeacherEnv`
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

import dataclasses
import functools
import math
import pickle  # only for its UnpicklingError: torch.load(weights_only=True) raises it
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
    SHIPPED_CHECKPOINTS,  # the names init_checkpoint also accepts
    WindowPolicy,
    WindowValue,
    add_search_head,
    load_checkpoint,
    parse_observation,
    save_checkpoint,
    widen_return_features,
)
from baselines.rl_teacher_config import DEFAULT_TOY_FAMILIES, RLTeacherTrainingConfig, StudentFamily
from baselines.rl_teacher_students import policy_actions
from teacher_student_env.checks import check_float
from teacher_student_env.serialization import load_state, rng_from_state, rng_state, save_state
from teacher_student_env.toy import MASTERED_COUNT, MAX_COUNT
from teacher_student_env.toy.profiles import ProfileDistribution, SkillProfile

__all__ = [
    "DEFAULT_GROUPS",
    "HELD_OUT_PROFILE_SEED",
    "TRAIN_PROFILE_SEED",
    "RLTeacherTrainer",
    "RLTeacherTrainingConfig",
    "StudentFamily",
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
DEFAULT_GROUPS: tuple[tuple[int, int, tuple[int, ...]], ...] = DEFAULT_TOY_FAMILIES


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
    """A :class:`~teacher_student_env.toy.profiles.ProfileDistribution` over ``n``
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

    A thin adapter over :class:`~teacher_student_env.toy.teacher_env.VectorToyTeacherEnv`
    (``teacher_reward="return"``: the env's observation and bookkeeping; the teacher reward
    is computed here from the students' returns). Every sub-env draws its cubes per dimension
    from ``cubes_choices`` and its budget log-uniformly from ``budget_range`` at each of its
    resets (the first budgets are shortened at random so that resets do not all coincide).
    :meth:`obs` gives the policy's inputs parsed from the env's flat observation; :meth:`step`
    takes actions (clipped to [-1, 1]^d by the env), returns ``(reward, done)`` and restarts
    finished sub-envs on new spaces.

    ``profiles`` (a :class:`~teacher_student_env.toy.profiles.ProfileDistribution`, or None
    for the paper's toy): every sub-env also draws its student's skill profile at each reset
    (the env's ``profiles=``). The policy then sees each sub-env's returns mapped from its
    profile's ``return_range`` onto [0, 1] (what :class:`~baselines.rl_teacher.RLTeacher` gets
    with ``return_bounds``), and the ``"zpd"`` reward is read from the student's state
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
        from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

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
            max_episodes=self.budget_range, teacher_reward="return", history=self.window,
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
            seed=int(self.rng.integers(2**31)), options={"cubes_per_dim": cubes, "max_episodes": budgets}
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
        if self.profiles is not None:  # each student's returns onto [0, 1], as return_bounds do
            r = (v * (r - self.lo[:, None]) / self.span[:, None]).astype(np.float32)
        if self.mirror:
            t = (t * self.flip[:, None, :]).astype(np.float32)
        return {"tasks": t, "returns": r, "valid": v, "budget": b}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Play ``actions`` ``(B, d)``, or ``(B, d + 1)`` from a policy with a search head
        (last entry > 0: a uniform task instead); returns ``(reward, done)``."""
        a, self.explored = policy_actions(actions, self.d, self.rng, self.random_task_ratio)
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
            budgets = info["max_episodes"]
            for i in np.flatnonzero(done):
                self.finished.append((float(self.episode_return[i]), float(mastered[i]),
                                      int(budgets[i])))
            cubes, new_budgets = self._draw(np.flatnonzero(done))
            obs, info = self.env.reset(options={"reset_mask": done, "cubes_per_dim": cubes,
                                                "max_episodes": new_budgets})
            self.episode_return[done] = 0.0
            self.mastered[done] = np.asarray(info["percent_mastered"], dtype=np.float64)[done]
            self._read_profiles(done)
        self._obs = obs
        return rew, done

    def state_dict(self) -> dict[str, Any]:
        """Plain data of the group (its env, generator and bookkeeping), for exact resume."""
        return {"group": "ToyTrainingGroup", "env": self.env.state_dict(), "rng": rng_state(self.rng),
                "flip": self.flip.copy(), "lo": self.lo.copy(), "span": self.span.copy(),
                "zpd_high": self.zpd_high.copy(), "explored": self.explored.copy(),
                "obs": np.asarray(self._obs).copy(), "mastered": self.mastered.copy(),
                "episode_return": self.episode_return.copy(),
                "finished": [list(f) for f in self.finished]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of a group built with the same arguments."""
        if not isinstance(state, dict) or state.get("group") != "ToyTrainingGroup":
            raise ValueError("state must be a dict from ToyTrainingGroup.state_dict()")
        arrays = {k: np.asarray(state[k]) for k in ("flip", "lo", "span", "zpd_high", "explored",
                                                     "obs", "mastered", "episode_return")}
        for k, v in arrays.items():
            if v.shape[:1] != (self.B,):
                raise ValueError(f"ToyTrainingGroup state: {k} has shape {v.shape}; expected ({self.B}, ...)")
        rng = rng_from_state(state["rng"])
        self.env.load_state_dict(state["env"])
        self.rng.bit_generator.state = rng.bit_generator.state
        self.flip, self.lo, self.span = (arrays[k].astype(np.float64) for k in ("flip", "lo", "span"))
        self.zpd_high = arrays["zpd_high"].astype(np.float64)
        self.explored = arrays["explored"].astype(bool)
        self._obs = arrays["obs"].astype(np.float32)
        self.mastered = arrays["mastered"].astype(np.float64)
        self.episode_return = arrays["episode_return"].astype(np.float64)
        self.finished = [(float(a), float(b), int(c)) for a, b, c in state["finished"]]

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
    config: RLTeacherTrainingConfig | None = None,
    *,
    groups: Sequence[tuple[int, int, Sequence[int]]] = DEFAULT_GROUPS,
    profiles: str | None = None,
    stop_after: int | None = None,
    save_every: int = 0,
    checkpoint: str | None = None,
    log: Callable[[str], None] | None = print,
    log_every: int = 50,
    **training: Any,
) -> tuple[WindowPolicy, dict[str, Any]]:
    """Train a :class:`WindowPolicy` teacher with PPO on random toy spaces.

    ``config`` (an :class:`~baselines.rl_teacher_config.RLTeacherTrainingConfig`, e.g. with
    calibrated or user student families) is the training; without one, ``training`` holds the
    config's fields as keywords (``seed``, ``total_steps``, ``num_students``, ``budget_range``,
    ``window``, ``hidden``, ``lr``, ...; each documented on the config), with ``groups``
    ``(n_dims, irrelevant_dims, cubes)`` and ``profiles`` (None or ``"mixture"``) for its toy
    families. Both at once is a TypeError (a config's fields are not overridden silently);
    ``stop_after``, ``save_every``, ``checkpoint``, ``log`` and ``log_every`` apply to either.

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
    if config is None:  # (the config checks the values of every training keyword)
        if profiles not in (None, "mixture"):
            raise ValueError(f"profiles must be None or 'mixture'; got {profiles!r}")
        known = {f.name for f in dataclasses.fields(RLTeacherTrainingConfig)} - {"students"}
        unknown = sorted(set(training) - known)
        if unknown:
            raise TypeError(f"train_rl_teacher() got unknown keyword argument(s) {unknown}; the "
                            f"training keywords are RLTeacherTrainingConfig's: {sorted(known)}")
        family = "toy" if profiles is None else "profiles"
        if "profile_upweight" in training:
            training["profile_upweight"] = dict(training["profile_upweight"] or {})
        if "budget_range" in training:
            training["budget_range"] = tuple(training["budget_range"])
        config = RLTeacherTrainingConfig(
            students=tuple(StudentFamily(family, int(n), int(i), tuple(int(k) for k in c))
                           for n, i, c in groups),
            **training)
    elif training or groups is not DEFAULT_GROUPS or profiles is not None:
        raise TypeError("train_rl_teacher() takes a config or its fields as keywords, not both: "
                        f"got config= and {sorted(training) + (['groups'] if groups is not DEFAULT_GROUPS else []) + (['profiles'] if profiles is not None else [])}")
    trainer = RLTeacherTrainer(config, stop_after=stop_after, log=log, log_every=log_every)
    trainer.run(checkpoint=checkpoint, save_every=save_every)
    if checkpoint is not None:
        trainer.save_policy(checkpoint)
    return trainer.policy, trainer.summary()


#: Version of the training-state files (``state.json`` + ``state.pt``).
STATE_FORMAT = 1


def _import_factory(ref: str) -> Callable[..., Any]:
    """``"package.module:callable"`` imported with importlib (``file.py:callable`` references
    are resolved by ``tse train-teacher`` and passed in ``factories``)."""
    import importlib

    module_part, _, attr = ref.rpartition(":")
    if module_part.endswith(".py"):
        raise ValueError(f"student family {ref!r}: a file reference is resolved by tse "
                         "train-teacher; from Python pass factories={ref: callable}")
    try:
        obj: Any = importlib.import_module(module_part)
    except ImportError as exc:
        raise ValueError(f"student family {ref!r}: cannot import {module_part!r} ({exc})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"student family {ref!r}: {module_part} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"student family {ref!r} is not callable")
    return obj


class RLTeacherTrainer:
    """One RL-teacher training run with its whole state explicit (PPO via torchrl).

    Built from an :class:`~baselines.rl_teacher_config.RLTeacherTrainingConfig`;
    :meth:`run` trains until ``total_steps`` (or ``stop_after``, or ``until``);
    :meth:`state_dict` / :meth:`load_state_dict` and :meth:`save` / :meth:`load` hold
    everything the run depends on (networks, optimiser, torch and numpy generators, every
    group's students and windows), so that a run saved and resumed continues exactly as the
    uninterrupted run would have. ``factories`` maps a user family's ``"module:callable"`` to
    its callable (resolved by the caller; default: imported by module name).
    """

    def __init__(self, config: RLTeacherTrainingConfig, *, stop_after: int | None = None,
                 log: Callable[[str], None] | None = print, log_every: int = 50,
                 factories: dict[str, Callable[..., Any]] | None = None) -> None:
        if not isinstance(config, RLTeacherTrainingConfig):
            raise TypeError(f"config must be an RLTeacherTrainingConfig; got {type(config).__name__}")
        if stop_after is not None and (isinstance(stop_after, bool) or not isinstance(
                stop_after, (int, np.integer)) or stop_after < 1):
            raise ValueError(f"stop_after must be None or an int >= 1 (teacher steps); got {stop_after!r}")
        self.config, self.log, self.log_every = config, log, int(log_every)
        self.factories = dict(factories or {})
        c = config
        window, hidden, max_scale = c.window, c.hidden, c.max_scale
        return_features, search_head = c.return_features, c.search_head
        init_policy = None
        if c.init_checkpoint is not None:
            init_policy, init_cfg = load_checkpoint(SHIPPED_CHECKPOINTS.get(c.init_checkpoint, c.init_checkpoint))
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
        self.window = window
        mixture = (profile_mixture(c.profile_pool, c.profile_seed, upweight=c.profile_upweight or None)
                   if c.uses_profiles else None)
        torch.set_num_threads(int(c.num_threads))
        toy = [f for f in c.students if f.is_toy]
        self.train_config: dict[str, Any] = {
            "seed": c.seed, "total_steps": c.total_steps, "num_students": c.num_students,
            "budget_range": list(c.budget_range), "window": window, "hidden": hidden,
            "max_scale": max_scale, "return_features": return_features, "search_head": search_head,
            "reward": c.reward, "return_map": c.return_map, "mirror": c.mirror, "profiles": "mixture" if mixture else None,
            "profile_pool": c.profile_pool if mixture else None,
            "profile_seed": c.profile_seed if mixture else None,
            "profile_upweight": dict(c.profile_upweight or {}) if mixture else None,
            "init_checkpoint": None if c.init_checkpoint is None else Path(c.init_checkpoint).name,
            "critic_warmup": c.critic_warmup, "random_task_ratio": c.random_task_ratio,
            "stop_after": stop_after,
            "rollout_len": c.rollout_len, "epochs": c.epochs,
            "minibatch_size": c.minibatch_size, "lr": c.lr, "gamma": c.gamma, "lmbda": c.lmbda,
            "clip_epsilon": c.clip_epsilon, "entropy_coeff": c.entropy_coeff,
            "groups": [[f.n_dims, f.irrelevant_dims, list(f.cubes)] for f in toy],
        }
        if len(toy) != len(c.students):
            self.train_config["students"] = [f.to_dict() for f in c.students]
        rng = np.random.default_rng(c.seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(c.seed)
            self.policy = WindowPolicy(window=window, hidden=hidden, max_scale=max_scale,
                                       return_features=return_features, search_head=search_head)
            if init_policy is not None:
                self.policy.load_state_dict(init_policy.state_dict())
            self.value = WindowValue(window=window, hidden=hidden, return_features=return_features)
            actor, critic = make_actor(self.policy), make_critic(self.value)
            self.groups = [self._make_group(i, f, mixture, np.random.default_rng(rng.integers(2**63)))
                           for i, f in enumerate(c.students)]
            self.adv = GAE(gamma=c.gamma, lmbda=c.lmbda, value_network=critic, average_gae=False)
            self.actor = actor
            self.loss_fn = ClipPPOLoss(
                actor, critic, clip_epsilon=c.clip_epsilon, entropy_coeff=c.entropy_coeff,
                normalize_advantage=True, critic_coeff=0.5, loss_critic_type="l2",
            )
            self.params = list(self.policy.parameters()) + list(self.value.parameters())
            self.opt = torch.optim.Adam(self.params, lr=c.lr)
            self.gen = torch.Generator().manual_seed(c.seed)
            self._torch_rng = torch.get_rng_state()
        self.steps, self.iteration = 0, 0
        self.n_iters = max(1, c.total_steps // (c.num_students * c.rollout_len))
        self.curve: list[list[float]] = []
        self.group_reward = [float("nan")] * len(self.groups)
        self.group_scale = [float("nan")] * len(self.groups)
        self.end = c.total_steps if stop_after is None else min(c.total_steps, int(stop_after))
        self.seconds = 0.0

    def _make_group(self, i: int, f: StudentFamily, mixture: ProfileDistribution | None,
                    rng: np.random.Generator) -> Any:
        c = self.config
        reward = f.reward_for(c.reward)
        if f.is_toy:
            return ToyTrainingGroup(c.num_students, f.n_dims, f.irrelevant_dims, f.cubes,
                                    window=self.window, budget_range=c.budget_range, reward=reward,
                                    rng=rng, mirror=c.mirror,
                                    profiles=mixture if f.family == "profiles" else None,
                                    random_task_ratio=c.random_task_ratio)
        from baselines.rl_teacher_students import StudentGroup, make_calibrated_block

        if f.family == "calibrated":
            factory = functools.partial(make_calibrated_block, base=f.params or None,
                                        n_dims=f.n_dims, spread=f.spread,
                                        success_threshold=f.success_threshold)
        else:
            fn = self.factories.get(f.family) or _import_factory(f.family)
            factory = functools.partial(fn, **f.params)
        return StudentGroup(factory, num_students=c.num_students, block_size=f.block_size,
                            window=self.window, budget_range=c.budget_range, reward=reward,
                            rng=rng, return_bounds=f.return_bounds,
                            random_task_ratio=c.random_task_ratio,
                            name=f"students[{i}] ({f.family})",
                            success_threshold=f.success_threshold if c.return_map == "mastery" else None)

    @property
    def done(self) -> bool:
        """Whether the run has reached its end (``total_steps`` or ``stop_after``)."""
        return self.steps >= self.end

    def run(self, until: int | None = None, *, checkpoint: str | None = None, save_every: int = 0,
            save_dir: str | Path | None = None) -> None:
        """Train until ``until`` teacher steps (default: the run's end). Every ``save_every``
        iterations (0: never) write the policy to ``checkpoint`` and/or the whole state to
        ``save_dir`` (:meth:`save`)."""
        end = self.end if until is None else min(self.end, int(until))
        t0 = time.perf_counter()
        seconds0 = self.seconds
        with torch.random.fork_rng(devices=[]):
            torch.set_rng_state(self._torch_rng)
            while self.steps < end:
                self._iteration()
                self.seconds = seconds0 + time.perf_counter() - t0
                if save_every and self.iteration % save_every == 0:
                    self._torch_rng = torch.get_rng_state()
                    if checkpoint is not None:
                        self.save_policy(checkpoint)
                    if save_dir is not None:
                        self.save(save_dir)
            self._torch_rng = torch.get_rng_state()
        self.seconds = seconds0 + time.perf_counter() - t0

    def _iteration(self) -> None:
        c = self.config
        env = self.groups[self.iteration % len(self.groups)]
        frac = self.steps / c.total_steps
        for g in self.opt.param_groups:
            g["lr"] = c.lr * (1.0 - frac)
        tds, rewards, scales = [], [], []
        obs = env.obs()
        with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
            for _ in range(c.rollout_len):
                td = TensorDict(_to_td(obs), batch_size=[env.B])
                self.actor(td)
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
            self.adv(batch)
        k = self.iteration % len(self.groups)
        self.group_reward[k] = float(np.mean(rewards))
        self.group_scale[k] = float(np.mean(scales))
        flat = batch.reshape(-1)
        if c.random_task_ratio > 0.0:  # the policy's own choices only
            flat = flat[~flat["explored"]]
        n = flat.shape[0]
        for _ in range(c.epochs):
            perm = torch.randperm(n, generator=self.gen)
            for s in range(0, n, c.minibatch_size):
                mb = flat[perm[s : s + c.minibatch_size]]
                losses = self.loss_fn(mb)
                loss = losses["loss_critic"]
                if self.steps >= c.critic_warmup:
                    loss = loss + losses["loss_objective"] + losses["loss_entropy"]
                self.opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.params, c.max_grad_norm)
                self.opt.step()
        self.steps += env.B * c.rollout_len
        self.iteration += 1
        if self.iteration % self.log_every == 0 or self.steps >= self.end:
            fin = [f for e in self.groups for f in e.finished]
            for e in self.groups:
                e.finished.clear()
            mean_m = float(np.mean([f[1] for f in fin])) if fin else float("nan")
            mean_r = float(np.mean([f[0] / f[2] for f in fin])) if fin else float("nan")
            self.curve.append([self.steps, float(np.mean(rewards)), mean_r, mean_m, len(fin)])
            if self.log is not None:
                self.log(f"it {self.iteration}/{self.n_iters} steps {self.steps} reward/step "
                         f"{np.mean(rewards):.3f} finished {len(fin)} ep reward/step {mean_r:.3f} "
                         f"%mastered {mean_m:.1f} "
                         f"groups {' '.join(f'{g:.2f}' for g in self.group_reward)} "
                         f"scale {' '.join(f'{g:.2f}' for g in self.group_scale)} "
                         f"({self.seconds:.0f} s)")

    # ------------------------------------------------------------------ results
    def summary(self) -> dict[str, Any]:
        """Plain data: the training config, the curve rows ``[steps, reward/step, episode
        reward/step, final % mastered (competence), finished episodes]``, seconds, steps."""
        return {"config": self.train_config, "curve": [list(r) for r in self.curve],
                "seconds": self.seconds, "steps_done": self.steps}

    def save_policy(self, path: str | Path) -> None:
        """The policy checkpoint (``.pt`` + ``.json``) that ``baselines.make("rl-teacher",
        space, checkpoint=path)`` loads, with the training config and how far the run got."""
        save_checkpoint(path, self.policy, {
            "training": self.train_config, "default_budget": int(self.train_config["budget_range"][1]),
            "random_task_ratio": self.train_config["random_task_ratio"],
            "return_map": self.train_config.get("return_map", "bounds"),
            "steps_done": self.steps, "train_seconds": self.seconds})

    # ------------------------------------------------------------------ state
    def state_dict(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """``(tensors, plain)``: the torch part (networks, optimiser, generators; for
        ``torch.save``) and the plain-data rest (counters, curve, every group's state)."""
        tensors = {"policy": self.policy.state_dict(), "value": self.value.state_dict(),
                   "optimizer": self.opt.state_dict(), "gen": self.gen.get_state(),
                   "torch_rng": self._torch_rng.clone()}

        def nan_free(xs: list[float]) -> list[float | None]:
            return [None if math.isnan(x) else x for x in xs]

        plain = {"format": STATE_FORMAT, "config": self.config.to_dict(), "end": self.end,
                 "steps": self.steps, "iteration": self.iteration,
                 "curve": [nan_free(r) for r in self.curve],
                 "group_reward": nan_free(self.group_reward),
                 "group_scale": nan_free(self.group_scale), "seconds": self.seconds,
                 "groups": [g.state_dict() for g in self.groups]}
        return tensors, plain

    def load_state_dict(self, tensors: dict[str, Any], plain: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of a run with an equal config; ValueError naming
        the config fields that differ."""
        if not isinstance(plain, dict) or plain.get("format") != STATE_FORMAT:
            raise ValueError(f"training state: format {plain.get('format') if isinstance(plain, dict) else None!r} "
                             f"is not {STATE_FORMAT}")
        differ = self.config.differences(RLTeacherTrainingConfig.from_dict(plain["config"]))
        if differ:
            raise ValueError(f"training state: its config differs from this run's in {differ}")
        if len(plain["groups"]) != len(self.groups):
            raise ValueError("training state: wrong number of groups")

        def nans(xs: list[Any]) -> list[float]:
            return [float("nan") if x is None else x for x in xs]

        self.policy.load_state_dict(tensors["policy"])
        self.value.load_state_dict(tensors["value"])
        self.opt.load_state_dict(tensors["optimizer"])
        self.gen.set_state(tensors["gen"])
        self._torch_rng = tensors["torch_rng"].clone()
        for g, s in zip(self.groups, plain["groups"], strict=True):
            g.load_state_dict(s)
        self.steps, self.iteration = int(plain["steps"]), int(plain["iteration"])
        self.curve = [nans(r) for r in plain["curve"]]
        self.group_reward, self.group_scale = nans(plain["group_reward"]), nans(plain["group_scale"])
        self.seconds = float(plain["seconds"])

    def save(self, directory: str | Path) -> Path:
        """Write the whole training state into ``directory`` (``state.pt``: tensors, read back
        with ``weights_only=True``; ``state.json`` (+ ``.npz``): the rest; never pickles of
        objects) and the policy as ``teacher.pt`` + ``teacher.json``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        tensors, plain = self.state_dict()
        tmp = directory / "state.pt.tmp"
        torch.save(tensors, tmp)
        tmp.replace(directory / "state.pt")
        save_state(directory / "state.json", plain)
        self.save_policy(directory / "teacher.pt")
        return directory

    def load(self, directory: str | Path) -> None:
        """Continue from :meth:`save`'s files; ValueError when they are missing or corrupt."""
        directory = Path(directory)
        for name in ("state.pt", "state.json"):
            if not (directory / name).is_file():
                raise ValueError(f"{directory}: no {name} (not a training state written by save())")
        try:
            tensors = torch.load(directory / "state.pt", map_location="cpu", weights_only=True)
        except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:  # truncated or foreign
            raise ValueError(f"{directory / 'state.pt'}: corrupt training state ({exc})") from None
        self.load_state_dict(tensors, load_state(directory / "state.json"))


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
