"""Expert knowledge an environment declares for teachers (TeachMyAgent's "expert knowledge").

Teachers differ in what they must be told (TeachMyAgent, Romac et al. 2021, levels *no*,
*low*, *high*). The same three names are used by every teacher that takes them:

* ``success_threshold``: raw episodic return (before any ``return_bounds`` scaling) above
  which an episode counts as a success (ADR's widening threshold, SPDL's performance bound,
  GoalGAN's and Setter-Solver's definition of success);
* ``initial_distribution``: a task distribution of easy tasks to start from (ADR starts at its
  mean; SPDL starts from it);
* ``target_distribution``: the task distribution the curriculum should end at (SPDL).

The functions here build what each environment declares, as plain data (distributions as
their dicts, :mod:`teacher_student_env.distributions`), in the shape of
``teacher_defaults(cls, task_space)``: ``{"*": {knowledge}, "<teacher>": {...}}``. The run
builder merges ``"*"`` (kept only for teachers whose constructor takes the name) under the
teacher's own entry under the user's parameters.

What each amounts to (TeachMyAgent's levels): ``success_threshold`` alone (with ADR's
``failure_threshold``) is *low* knowledge; with ``initial_distribution`` (and the target) it is
*high* knowledge. A teacher run with the env's defaults therefore runs at *high*; to run it at
*low*, override the distributions (``start="random"`` for ADR, ``initial_distribution=
"random"`` and ``target_distribution="wide"`` for SPDL).
"""

from __future__ import annotations

import copy
import inspect
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from .distributions import GaussianMixture, SampleSet, TaskDistribution, as_distribution
from .spaces import as_task_space, dim_names

__all__ = [
    "PLR_FAMILY",
    "SFL_SMALL_BUDGET",
    "accepted_parameters",
    "declared_knowledge",
    "easy_corner_distribution",
    "is_uniform_target",
    "knowledge",
    "knowledge_source",
    "merge_declared",
    "point_mass_knowledge",
    "stump_tracks_easy_distribution",
    "teacher_params_for",
    "toy_knowledge",
    "uniform_target",
    "walker_knowledge",
]

_UNIFORM_STD = 1.0 / math.sqrt(12.0)

#: The registry names of the PLR family (Robust PLR, ACCEL, the original PLR).
PLR_FAMILY: tuple[str, ...] = ("robust-plr", "accel", "plr")

#: SFL's probing for budgets of thousands of episodes, declared by the toy students and the
#: point mass with a gate. Its JaxNav defaults probe 5,000 candidates x 10 rollouts (50,000
#: evaluation-only episodes) before training, more than such a whole run: the student would
#: never train. Here: 100 candidates x 4 rollouts per round, the 10 most learnable saved (the
#: original keeps 2 %, which would leave a buffer of 2), and the original's 1.3 training
#: episodes per probing episode (520): rounds of 920 episodes.
SFL_SMALL_BUDGET: dict[str, int] = {"n_candidates": 100, "n_rollouts": 4, "n_to_save": 10,
                                    "update_interval": 520}


def uniform_target(task_space: spaces.Box) -> GaussianMixture:
    """The Gaussian with the moments of the uniform distribution over the task space (mean
    the centre, std ``range / sqrt(12)`` per dimension): the target when the goal is the
    whole space (the paper's uniform test sets). TeachMyAgent's default target is the same
    shape with std ``range / 4``."""
    space = as_task_space(task_space)
    span = np.maximum(space.high - space.low, 1e-12)
    return GaussianMixture.gaussian(space, (space.low + space.high) / 2.0, std=span * _UNIFORM_STD)


def is_uniform_target(distribution: Any, task_space: spaces.Box) -> bool:
    """Whether ``distribution`` (a task distribution or its dict) is :func:`uniform_target` of
    ``task_space`` (to 1e-9 relative): the declaration that the goal is the whole space, as
    the toy and the walkers make it. A teacher that can search the whole box reads it so."""
    space = as_task_space(task_space)
    dist = as_distribution(distribution, space, "target_distribution")
    if not isinstance(dist, GaussianMixture) or dist.means.shape[0] != 1:
        return False
    ref = uniform_target(space)
    return bool(np.allclose(dist.means, ref.means, rtol=1e-9, atol=0.0)
                and np.allclose(dist.covariances, ref.covariances, rtol=1e-9, atol=0.0)
                and np.allclose(dist.weights, ref.weights, rtol=1e-9, atol=0.0))


def easy_corner_distribution(task_space: spaces.Box, corner: Sequence[float],
                             std_fraction: float | Sequence[float] = 0.1) -> GaussianMixture:
    """TeachMyAgent's initial distribution of easy tasks: mean at the easy ``corner`` (``d``
    numbers inside the space), std ``std_fraction`` of each dimension's range (0.1 in
    TeachMyAgent's ``environment_args_handler.py`` for Stump Tracks)."""
    space = as_task_space(task_space)
    span = np.maximum(space.high - space.low, 1e-12)
    frac = np.broadcast_to(np.asarray(std_fraction, dtype=np.float64), span.shape)
    return GaussianMixture.gaussian(space, np.asarray(corner, dtype=np.float64), std=frac * span)


def knowledge(task_space: spaces.Box, *, success_threshold: float, initial: GaussianMixture,
              target: GaussianMixture, failure_threshold: float) -> dict[str, dict[str, Any]]:
    """The ``teacher_defaults`` entries: ``"*"`` with the three knowledge names, ``"adr"``
    with its failure (narrowing) threshold."""
    return {
        "*": {
            "success_threshold": float(success_threshold),
            "initial_distribution": initial.to_dict(),
            "target_distribution": target.to_dict(),
        },
        "adr": {"failure_threshold": float(failure_threshold)},
    }


def toy_knowledge(task_space: spaces.Box, success_threshold: float = 0.765,
                  failure_threshold: float = 0.0) -> dict[str, dict[str, Any]]:
    """The toy space's knowledge (high level).

    Success: a return above ``success_threshold`` (0.765: the task fell in a cube that already
    held more than 75 tasks, the toy's mastery). Initial: TeachMyAgent's rule, the easy
    corner (the origin cube, the only one unlocked at the start) with std 10% of the range on
    the relevant dimensions; on the irrelevant ones (named ``irrelevant*``) the target's
    marginal (an expert knows they do not matter). Target: the uniform distribution's moments
    (every cube is to be unlocked). ADR narrows when its boundary returns average
    ``failure_threshold`` (0: every boundary task in a locked cube).
    """
    space = as_task_space(task_space)
    relevant = np.array([not n.startswith("irrelevant") for n in dim_names(space)])
    target = uniform_target(space)
    mean = np.where(relevant, space.low, target.means[0])
    std = np.where(relevant, 0.1 * (space.high - space.low), np.sqrt(np.diag(target.covariances[0])))
    initial = GaussianMixture.gaussian(space, mean, std=std)
    entries = knowledge(space, success_threshold=success_threshold, initial=initial, target=target,
                        failure_threshold=failure_threshold)
    # the toy student has no critic: the PLR family scores by |R - R_prev|, named as such
    for name in PLR_FAMILY:
        entries[name] = {"score": "learning_progress"}
    return entries


def walker_knowledge(task_space: spaces.Box, easy_corner: Sequence[float],
                     std_fraction: float | Sequence[float] = 0.1,
                     success_threshold: float = 230.0,
                     easy_distribution: TaskDistribution | None = None) -> dict[str, dict[str, Any]]:
    """A walker env's knowledge (high level), from TeachMyAgent
    (``TeachMyAgent/run_utils/environment_args_handler.py`` and ``teacher_args_handler.py``).

    Success: return above 230 (the paper's mastery). Initial: the easy corner (Stump Tracks:
    no stumps, widest spacing; Hexagon Tracks: the flat hexagon) with std 10% of each range.
    Target: the uniform distribution's moments (the test set is uniform). ADR: TeachMyAgent's
    thresholds on the raw walker return, widen at 180 and narrow at 0. SPDL: the observed
    returns (``use_value_fn=False``; a SAC or PPO critic's values are discounted, delta is
    not). ACCEL: new tasks from ``easy_distribution`` when given (dcd's easy generator mapped
    to the env's task space; :func:`stump_tracks_easy_distribution`), else uniform.
    """
    space = as_task_space(task_space)
    entries = knowledge(space, success_threshold=success_threshold,
                        initial=easy_corner_distribution(space, easy_corner, std_fraction),
                        target=uniform_target(space), failure_threshold=0.0)
    entries["adr"]["success_threshold"] = 180.0
    # SPDL: the observed (undiscounted) returns against delta = 230, as currot compares
    # Monte-Carlo returns with its delta; a critic's discounted values would be refused
    entries["spdl"] = {"use_value_fn": False}
    if easy_distribution is not None:
        entries["accel"] = {"new_level_distribution": easy_distribution.to_dict()}
    return entries


def stump_tracks_easy_distribution(task_space: spaces.Box, n: int = 1000) -> SampleSet:
    """ACCEL's new levels on Stump Tracks (``(stump_height, obstacle_spacing)``): dcd's
    ``PARAM_RANGES_EASY`` of the bipedal walker (``envs/bipedalwalker/adversarial.py``) gives
    stump heights in [0, 0.4] (of [0, 5]); on Stump Tracks the stump height (the mean of the
    stumps' heights) is uniform on [0, 0.4] (clipped to the task space). dcd's walker has no
    spacing parameter (its easy levels keep the default stump widths), so the spacing is
    uniform over its whole range. As plain data: ``n`` (1000) such draws from a fixed
    generator (seed 0), a sample set (the library has no uniform-box distribution)."""
    space = as_task_space(task_space)
    low = space.low.astype(np.float64).copy()
    high = space.high.astype(np.float64).copy()
    high[0] = min(float(high[0]), max(float(low[0]), 0.4))
    rng = np.random.default_rng(0)
    return SampleSet(space, rng.uniform(low, high, (int(n), space.shape[0])))


def point_mass_knowledge(task_space: spaces.Box, success_threshold: float = 50.0) -> dict[str, dict[str, Any]]:
    """PointMassReach's knowledge (high level): success above the mastery threshold (50: in the
    goal about half of the episode); initial: near goals in a draggy medium (goal distance at
    its low bound, drag at its high bound; the easy corner of the env's docstring), std 10%
    of each range; target: uniform moments. ADR narrows when the boundary returns average 0
    (no progress towards the goal)."""
    space = as_task_space(task_space)
    corner = np.array([space.low[0], space.high[1]]) if space.shape[0] == 2 else space.low
    entries = knowledge(space, success_threshold=success_threshold,
                        initial=easy_corner_distribution(space, corner), target=uniform_target(space),
                        failure_threshold=0.0)
    # SPDL: the observed (undiscounted) returns against the undiscounted threshold 50
    entries["spdl"] = {"use_value_fn": False}
    return entries


def merge_declared(*declared: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Merge ``teacher_defaults`` dicts key by key (later ones win inside each key)."""
    out: dict[str, dict[str, Any]] = {}
    for d in declared:
        for key, entry in d.items():
            out.setdefault(key, {}).update(entry)
    return out



def knowledge_source(obj: Any) -> Any:
    """The object that declares ``teacher_defaults`` for ``obj``: ``obj`` itself (an env class or
    instance, a toy student), a gymnasium env's ``unwrapped`` env (through wrappers), or the env
    a student trains on (its ``env`` attribute); ``None`` when none declares any."""
    seen = 0
    while obj is not None and seen < 8:
        if callable(getattr(obj, "teacher_defaults", None)):
            return obj
        inner = getattr(obj, "unwrapped", None)
        if inner is not None and inner is not obj and callable(getattr(inner, "teacher_defaults", None)):
            return inner
        obj = getattr(obj, "env", None)
        seen += 1
    return None


def declared_knowledge(source: Any, task_space: spaces.Box) -> dict[str, dict[str, Any]]:
    """What ``source`` declares for teachers on ``task_space``: ``{"*": {...}, "<teacher>": {...}}``
    with teacher names normalised (``"ALP_GMM"`` -> ``"alp-gmm"``).

    ``source`` is an env (class or instance, wrapped or not), a student (the toy student, or one
    with an ``env``), or such a dict itself; an object declaring nothing gives ``{}``.
    """
    if isinstance(source, dict):
        declared = source
        where = "knowledge"
    else:
        owner = knowledge_source(source)
        if owner is None:
            return {}
        declared = owner.teacher_defaults(task_space)
        where = f"{getattr(owner, '__name__', type(owner).__name__)}.teacher_defaults"
    if not isinstance(declared, dict) or not all(isinstance(v, dict) for v in declared.values()):
        raise TypeError(f"{where} must be {{teacher name or '*': {{parameter: value}}}}; got {declared!r}")
    return {str(k).strip().lower().replace("_", "-"): dict(v) for k, v in declared.items()}


def accepted_parameters(teacher_cls: type) -> set[str] | None:
    """Keyword parameters the teacher's constructor accepts (``None``: any; it takes ``**kwargs``
    beyond its declared ones and no Teacher-style declaration is available).

    A constructor without ``**kwargs`` accepts exactly its own parameters, even when a base class
    declares more (a user's ``__init__(self, task_space, *, seed=None)`` does not take
    ``return_bounds``). One with ``**kwargs`` forwards them to its bases, so a ``Teacher``
    subclass accepts every keyword-only parameter declared along its MRO."""
    try:
        params = inspect.signature(teacher_cls).parameters
    except (TypeError, ValueError):
        params = None
    if params is not None and not any(p.kind == p.VAR_KEYWORD for p in params.values()):
        return set(params)
    names = getattr(teacher_cls, "param_names", None)
    if callable(names):
        return set(names())
    return None


def teacher_params_for(teacher: str, teacher_cls: type, declared: dict[str, dict[str, Any]],
                       user: dict[str, Any]) -> dict[str, Any]:
    """A teacher's keyword arguments: ``declared["*"]`` (only the names ``teacher_cls`` accepts) <
    ``declared[teacher]`` < ``user`` (later ones win). Returns a deep copy."""
    accepted = accepted_parameters(teacher_cls)
    key = teacher.strip().lower().replace("_", "-")
    renamed = getattr(teacher_cls, "renamed_params", lambda: {"reward_bounds": "return_bounds"})()
    star = _renew(declared.get("*", {}), renamed, "the env's teacher_defaults['*']")
    star = {k: v for k, v in star.items() if accepted is None or k in accepted}
    own = _renew(declared.get(key, {}), renamed, f"the env's teacher_defaults[{key!r}]")
    user = _renew(user, renamed, "the teacher params")
    missing = [n for n in getattr(teacher_cls, "required_knowledge", ()) if n not in own and n not in user]
    if missing:
        raise ValueError(
            f"teacher {teacher!r} needs {missing} from the env (a teacher_defaults entry "
            f"{key!r}) or from you (teacher params): its defaults hold for one testbed only, and "
            f"this env declares no {key!r} entry (declared: {sorted(declared)})")
    merged = {**star, **own, **user}
    if isinstance(merged.get("return_bounds"), list):
        merged["return_bounds"] = tuple(merged["return_bounds"])
    return copy.deepcopy(merged)


def _renew(params: dict[str, Any], renamed: dict[str, str], where: str) -> dict[str, Any]:
    """``params`` with deprecated names (``renamed``: old -> new) under their new names, a
    DeprecationWarning naming ``where`` for each (ValueError when both names are given)."""
    old = [k for k in params if k in renamed]
    if not old:
        return params
    out = dict(params)
    for k in old:
        new = renamed[k]
        if new in out:
            raise ValueError(f"{where} give both {k!r} and {new!r}; {k!r} is the deprecated name of {new!r}")
        warnings.warn(f"{where}: {k!r} is deprecated; use {new!r}", DeprecationWarning, stacklevel=4)
        out[new] = out.pop(k)
    return out
