"""Skill profiles of the toy student: the challenges a curriculum faces, as plain data.

TeachMyAgent (Romac et al., 2021) judges teachers on Stump Tracks variants, each posing one
challenge (mostly unfeasible or mostly trivial task spaces, a forgetting student, rugged
difficulty, different students). The toy student (:mod:`teacher_student_env.toy`) poses
them in seconds: a :class:`SkillProfile` changes how the toy's cubes are laid out in the task
space, how fast they are learned and what the student returns. The toy's rules live in a
*latent* grid of ``cubes_per_dim ** n_dims`` cubes (start cube, upper neighbours unlocked
after ``unlock_count`` tasks); a profile maps task-space cubes to latent cubes and returns to
raw returns:

``start`` / ``n_starts`` / ``spread``
    ``"origin"``: learning starts at the latent origin cube; ``"random"``: at ``n_starts``
    cubes drawn per student. ``spread="upper"`` unlocks the ``2**n - 1`` upper neighbours of
    a practised cube (the paper's toy); ``"all"`` its ``3**n - 1`` neighbours.
``mirror``
    a random non-empty subset of the relevant axes runs reversed (cube index ``k - 1 - i``).
``permuted``
    the relevant dimensions sit at random positions among all ``n_dims + irrelevant_dims``.
``rugged``
    task-space cubes are a random permutation of the latent cubes: the unlock order is not
    monotone in the task parameters (TeachMyAgent's shuffled hypercubes).
``unfeasible_share``
    that share of the latent cubes (the last in order of index sum, then flat index) can
    never be learned: tasks there always get the floor return and unlock nothing.
``trivial_share``
    that share of the latent cubes (the first in the same order) starts mastered.
``forget_every``
    every that many episodes the student forgets everything it learned (back to its initial
    state), as TeachMyAgent's student reset every 7M of 20M steps; 0: never.
``noise``
    Gaussian noise of that standard deviation on the [0, 1] return (before ``return_range``),
    drawn from a counter-based hash of (student seed, episode number), so that batched and
    sequential play, and a vector row and its scalar twin, draw the same noise.
``unlock_count``
    practice episodes a cube needs: it unlocks its neighbours at ``unlock_count`` counted
    tasks and is mastered beyond it; rewards saturate at ``round(unlock_count * 4 / 3)``
    (the paper's toy: 75 and 100).
``return_range``
    ``(lo, hi)``: the [0, 1] return ``r`` is reported as ``lo + (hi - lo) * r``.
    ``walker-scale`` uses ``(-150, 350)``: a mastered cube's returns (>= 0.76) are >= 230,
    the walkers' success threshold.
``rotation``
    degrees in [0, 90): the latent grid is rotated against the task axes, so that cube
    boundaries and the learning frontier are not axis-aligned. In each plane of consecutive
    relevant dimensions ``(0, 1), (2, 3), ...`` (an odd last one stays as it is) the latent
    coordinates are ``u = 0.5 + s R(theta) (x - 0.5)`` with ``s = cos theta + sin theta``, the
    smallest scale at which every latent point has a task. Tasks whose ``u`` leaves [0, 1] are
    *off the grid*: the floor return, nothing counted (at 30 degrees 46% of the plane, at 45
    degrees 50%). Cubes are then ``1 / (s k)`` wide in task units.
``uneven``
    in [0, 1]: cube boundaries at random offsets and widths. On each relevant latent axis the
    ``k - 1`` inner boundaries are ``(1 - uneven) * j / k + uneven * U_(j)``, ``U_(j)`` the
    sorted draws of ``k - 1`` uniforms (a fresh generator stream of the student's seed, so the
    other layout draws do not move); 1: fully random boundaries, so that some cubes are thin.

Every random choice comes from the student's seed, so a profile plus a seed is a student.
Named profiles are in :data:`PROFILES` (:func:`get_profile`); :class:`ProfileDistribution`
draws profiles at random (for training RL teachers on mixtures). Both are plain data:
``to_dict()`` / ``from_dict()`` round-trip through JSON.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np

from ..checks import check_choice, check_float, check_int

__all__ = [
    "PROFILES",
    "ProfileDistribution",
    "SkillProfile",
    "edge_index",
    "get_profile",
    "hash_normal",
    "hash_normal_keyed",
    "noise_key",
    "profile_names",
    "rotate_pairs",
    "rotation_coefficients",
    "unrotate_pairs",
]

#: The paper's toy: unlock at 75 counted tasks, saturate at 100.
REFERENCE_UNLOCK = 75
#: Profiles that need per-cube tables are limited to this many cubes.
MAX_TABLE_CUBES = 1 << 22


@dataclass(frozen=True)
class SkillProfile:
    """How one toy student is laid out and learns (see the module docstring)."""

    name: str = "custom"
    start: str = "origin"
    n_starts: int = 1
    spread: str = "upper"
    mirror: bool = False
    permuted: bool = False
    rugged: bool = False
    unfeasible_share: float = 0.0
    trivial_share: float = 0.0
    forget_every: int = 0
    noise: float = 0.0
    unlock_count: int = REFERENCE_UNLOCK
    return_range: tuple[float, float] = (0.0, 1.0)
    rotation: float = 0.0
    uneven: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string; got {self.name!r}")
        check_choice("start", self.start, ("origin", "random"))
        check_int("n_starts", self.n_starts, 1, 1 << 20)
        check_choice("spread", self.spread, ("upper", "all"))
        for flag in ("mirror", "permuted", "rugged"):
            if not isinstance(getattr(self, flag), bool):
                raise TypeError(f"{flag} must be a bool; got {getattr(self, flag)!r}")
        u = check_float("unfeasible_share", self.unfeasible_share, 0.0, 1.0, hi_open=True)
        t = check_float("trivial_share", self.trivial_share, 0.0, 1.0, hi_open=True)
        if u + t >= 1.0:
            raise ValueError(
                f"unfeasible_share + trivial_share must be < 1; got {u} + {t}"
            )
        check_int("forget_every", self.forget_every, 0)
        check_float("noise", self.noise, 0.0)
        check_int("unlock_count", self.unlock_count, 1, 1 << 20)
        rr = tuple(float(x) for x in self.return_range)
        if len(rr) != 2 or not all(math.isfinite(x) for x in rr) or not rr[0] < rr[1]:
            raise ValueError(f"return_range must be finite (lo, hi) with lo < hi; got {rr}")
        object.__setattr__(self, "return_range", rr)
        object.__setattr__(self, "unfeasible_share", u)
        object.__setattr__(self, "trivial_share", t)
        object.__setattr__(self, "noise", float(self.noise))
        rot = check_float("rotation", self.rotation, 0.0, 90.0, hi_open=True)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "uneven", check_float("uneven", self.uneven, 0.0, 1.0))

    # ------------------------------------------------------------------ derived
    @property
    def max_count(self) -> int:
        """Counted tasks at which a cube's reward saturates (100 for the paper's 75)."""
        return max(self.unlock_count + 1, round(self.unlock_count * 100 / REFERENCE_UNLOCK))

    @cached_property
    def is_reference(self) -> bool:
        """True when the student is the paper's toy (names aside)."""
        return all(getattr(self, f.name) == f.default for f in fields(self) if f.name != "name")

    @property
    def needs_tables(self) -> bool:
        """True when per-cube tables are built (rugged, unfeasible or trivial cubes)."""
        return self.rugged or self.unfeasible_share > 0 or self.trivial_share > 0

    @property
    def success_threshold(self) -> float:
        """The raw return at and above which a task's cube is mastered (lowest such return)."""
        lo, hi = self.return_range
        return lo + (hi - lo) * (self.unlock_count + 1) / self.max_count

    # ------------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready)."""
        out = asdict(self)
        out["return_range"] = list(self.return_range)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SkillProfile:
        """Inverse of :meth:`to_dict` (unknown keys: ValueError)."""
        if not isinstance(data, dict):
            raise TypeError(f"a profile dict is expected; got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        extra = set(data) - known
        if extra:
            raise ValueError(f"unknown profile keys {sorted(extra)}; known: {sorted(known)}")
        kw = dict(data)
        if "return_range" in kw:
            kw["return_range"] = tuple(kw["return_range"])
        return cls(**kw)

    @classmethod
    def coerce(cls, value: Any) -> SkillProfile:
        """A profile from a profile, a registered name or a dict; None is the reference."""
        if value is None:
            return REFERENCE
        if isinstance(value, SkillProfile):
            return value
        if isinstance(value, str):
            return get_profile(value)
        if isinstance(value, dict):
            return cls.from_dict(value)
        raise TypeError(
            f"profile must be a SkillProfile, a name in {profile_names()} or a dict; "
            f"got {value!r}"
        )


REFERENCE = SkillProfile(name="reference")

#: The named profiles (TeachMyAgent's challenges and a few more).
PROFILES: dict[str, SkillProfile] = {
    p.name: p
    for p in (
        REFERENCE,
        SkillProfile(name="start-anywhere", start="random", n_starts=2, spread="all"),
        SkillProfile(name="mirrored", mirror=True),
        SkillProfile(name="permuted", permuted=True),
        SkillProfile(name="mostly-unfeasible", unfeasible_share=0.8),
        SkillProfile(name="mostly-trivial", trivial_share=0.8),
        SkillProfile(name="forgetting", forget_every=7000),
        SkillProfile(name="rugged", rugged=True),
        SkillProfile(name="noisy", noise=0.2),
        SkillProfile(name="slow", unlock_count=150),
        SkillProfile(name="fast", unlock_count=25),
        SkillProfile(name="walker-scale", return_range=(-150.0, 350.0)),
        SkillProfile(name="rotated", rotation=30.0),
        SkillProfile(name="uneven", uneven=1.0),
        SkillProfile(name="rotated-uneven", rotation=30.0, uneven=1.0),
        SkillProfile(name="disguised", rotation=30.0, uneven=1.0, permuted=True),
    )
}


def profile_names() -> list[str]:
    """Names of :data:`PROFILES`, in order."""
    return list(PROFILES)


def get_profile(name: str) -> SkillProfile:
    """A named profile (ValueError naming the known ones otherwise)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown profile {name!r}; known: {profile_names()}") from None


@dataclass(frozen=True)
class ProfileDistribution:
    """A random mixture of profiles: ``profiles[i]`` with probability ``weights[i]``.

    ``profiles``: profiles, names or dicts; ``weights``: non-negative, not all zero (default
    uniform). Plain data: :meth:`to_dict` / :meth:`from_dict`.
    """

    profiles: tuple[SkillProfile, ...]
    weights: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        profs = tuple(SkillProfile.coerce(p) for p in self.profiles)
        if not profs:
            raise ValueError("profiles must hold at least one profile")
        w = tuple(float(x) for x in self.weights) if self.weights else (1.0,) * len(profs)
        if len(w) != len(profs) or any(not math.isfinite(x) or x < 0 for x in w) or sum(w) <= 0:
            raise ValueError(
                f"weights must be {len(profs)} finite non-negative numbers, not all zero; got {w}"
            )
        object.__setattr__(self, "profiles", profs)
        object.__setattr__(self, "weights", w)

    @classmethod
    def coerce(cls, value: Any) -> ProfileDistribution:
        """A distribution from a distribution, a profile / name / dict of a profile (one
        profile, always), a dict of :meth:`to_dict`, or a list of profiles (uniform)."""
        if isinstance(value, ProfileDistribution):
            return value
        if isinstance(value, dict) and "profiles" in value:
            return cls.from_dict(value)
        if isinstance(value, (list, tuple)):
            return cls(tuple(value))
        return cls((SkillProfile.coerce(value),))

    def sample(self, rng: np.random.Generator) -> SkillProfile:
        """One profile drawn with ``rng`` (no draw when there is a single profile)."""
        if len(self.profiles) == 1:
            return self.profiles[0]
        p = np.asarray(self.weights) / sum(self.weights)
        return self.profiles[int(rng.choice(len(self.profiles), p=p))]

    def to_dict(self) -> dict[str, Any]:
        return {"profiles": [p.to_dict() for p in self.profiles], "weights": list(self.weights)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ProfileDistribution:
        return cls(tuple(data["profiles"]), tuple(data.get("weights", ())))


# ---------------------------------------------------------------------- noise
_M64 = np.uint64(0xFFFFFFFFFFFFFFFF)


def _splitmix(x: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser on uint64 arrays (wrapping arithmetic)."""
    with np.errstate(over="ignore"):
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


def noise_key(seed: Any) -> np.ndarray:
    """The hashed key of a noise seed (uint64 array): :func:`hash_normal_keyed`'s first
    argument, computed once per student."""
    return _splitmix(np.asarray(seed, dtype=np.uint64))


def hash_normal_keyed(key: np.ndarray, counter: np.ndarray) -> np.ndarray:
    """Standard normal draws, one per ``(key, counter)`` pair (uint64 arrays of one shape):
    a pure function, so any batching gives the same numbers (Box-Muller on the two 32-bit
    halves of one SplitMix64 hash)."""
    c = np.asarray(counter, dtype=np.uint64)
    with np.errstate(over="ignore"):
        h = _splitmix(key + c * np.uint64(0xD1B54A32D192ED03))
    u1 = ((h >> np.uint64(32)).astype(np.float64) + 1.0) / 4294967297.0  # (0, 1]
    u2 = (h & np.uint64(0xFFFFFFFF)).astype(np.float64) / 4294967296.0  # [0, 1)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def hash_normal(seed: Any, counter: Any) -> np.ndarray:
    """:func:`hash_normal_keyed` of the seed's :func:`noise_key`."""
    return hash_normal_keyed(noise_key(seed), counter)


# ---------------------------------------------------------------------- structure
@dataclass
class Structure:
    """One student's concrete layout, drawn from (profile, seed, n_dims, k, d)."""

    relevant: np.ndarray  # (n_dims,) task columns of the relevant dimensions
    mirror: np.ndarray  # (n_dims,) bool: reversed axes
    relabel: np.ndarray | None  # (k**n,) task-space cube -> latent cube (rugged), or None
    feasible: np.ndarray | None  # (k**n,) bool over latent cubes, or None (all)
    starts: np.ndarray  # (m,) latent start cubes
    trivial: np.ndarray  # (t,) latent cubes mastered from the start
    noise_seed: int
    rot: tuple[float, float] | None = None  # (s cos theta, s sin theta) of the rotation
    edges: np.ndarray | None = None  # (n_dims, k - 1) inner cube boundaries (uneven), or None


def bfs_order(n_dims: int, k: int) -> np.ndarray:
    """Latent cubes ``(k**n,)`` in order of index sum, then flat index (the reference toy's
    learning order, roughly)."""
    flat = np.arange(k**n_dims, dtype=np.int64)
    idx = (flat[:, None] // (k ** np.arange(n_dims, dtype=np.int64))[None, :]) % k
    return np.lexsort((flat, idx.sum(axis=1)))


def draw_structure(profile: SkillProfile, seed: int, n_dims: int, k: int, d: int) -> Structure:
    """The concrete layout of a student (deterministic in its arguments)."""
    rng = np.random.default_rng([int(seed), 0x70F1])
    n_cubes = k**n_dims
    if (profile.needs_tables or profile.start == "random") and n_cubes > MAX_TABLE_CUBES:
        raise ValueError(
            f"profile {profile.name!r} needs per-cube tables: at most {MAX_TABLE_CUBES} cubes "
            f"(cubes_per_dim ** n_dims); got {n_cubes}"
        )
    relevant = np.arange(n_dims, dtype=np.int64)
    if profile.permuted:
        relevant = np.sort(rng.choice(d, size=n_dims, replace=False)).astype(np.int64)
        relevant = rng.permutation(relevant)
    mirror = np.zeros(n_dims, dtype=bool)
    if profile.mirror:
        while not mirror.any():
            mirror = rng.random(n_dims) < 0.5
    relabel = rng.permutation(n_cubes).astype(np.int64) if profile.rugged else None
    feasible = None
    trivial = np.zeros(0, dtype=np.int64)
    if profile.unfeasible_share > 0 or profile.trivial_share > 0:
        order = bfs_order(n_dims, k)
        n_unf = min(n_cubes - 1, round(profile.unfeasible_share * n_cubes))
        n_triv = min(n_cubes - 1 - n_unf, round(profile.trivial_share * n_cubes))
        if n_unf:
            feasible = np.ones(n_cubes, dtype=bool)
            feasible[order[n_cubes - n_unf :]] = False
        trivial = np.sort(order[:n_triv])
    if profile.start == "random":
        pool = np.arange(n_cubes) if feasible is None else np.flatnonzero(feasible)
        starts = np.sort(rng.choice(pool, size=min(profile.n_starts, pool.size), replace=False))
    else:
        starts = np.zeros(1, dtype=np.int64)
    noise_seed = int(rng.integers(0, 1 << 63))
    # the new layouts draw from their own stream: the draws above stay as they were
    rot = rotation_coefficients(profile.rotation) if profile.rotation else None
    edges = None
    if profile.uneven:
        rng2 = np.random.default_rng([int(seed), 0x70F2])
        g = profile.uneven
        regular = np.arange(1, k, dtype=np.float64) / k
        edges = np.stack([(1.0 - g) * regular + g * np.sort(rng2.random(k - 1))
                          for _ in range(n_dims)])
    return Structure(relevant, mirror, relabel, feasible, starts.astype(np.int64), trivial,
                     noise_seed, rot, edges)


def rotation_coefficients(degrees: float) -> tuple[float, float]:
    """``(a, b) = (s cos theta, s sin theta)`` with ``s = cos theta + sin theta``: the
    rotation-and-scale of :func:`rotate_pairs` for an angle in [0, 90) degrees."""
    th = math.radians(degrees)
    c, s = math.cos(th), math.sin(th)
    return ((c + s) * c, (c + s) * s)


def rotate_pairs(x: np.ndarray, a: Any, b: Any) -> tuple[np.ndarray, np.ndarray]:
    """Latent coordinates of relevant task coordinates ``x`` (``(..., n)``, in [0, 1]) under
    a rotation: in each plane ``(2i, 2i + 1)``, ``u = 0.5 + [[a, -b], [b, a]] (x - 0.5)``
    (an odd last axis is copied). ``a``, ``b``: floats or arrays broadcasting against
    ``x[..., 0]`` (one per vector row). Returns ``(u, off)``: ``u`` of ``x``'s shape (not
    clipped) and ``off`` (``x.shape[:-1]``, bool), True where ``u`` leaves [0, 1]^n. The same
    elementwise operations in every caller, so scalar and vector students agree exactly."""
    u = np.array(x, dtype=np.float64, copy=True)
    for i in range(0, x.shape[-1] - 1, 2):
        d0 = x[..., i] - 0.5
        d1 = x[..., i + 1] - 0.5
        u[..., i] = 0.5 + (a * d0 - b * d1)
        u[..., i + 1] = 0.5 + (b * d0 + a * d1)
    off = ((u < 0.0) | (u > 1.0)).any(axis=-1)
    return u, off


def unrotate_pairs(u: np.ndarray, a: float, b: float) -> np.ndarray:
    """The inverse of :func:`rotate_pairs` (task coordinates of latent ones, ``(..., n)``)."""
    x = np.array(u, dtype=np.float64, copy=True)
    q = a * a + b * b
    for i in range(0, u.shape[-1] - 1, 2):
        d0 = u[..., i] - 0.5
        d1 = u[..., i + 1] - 0.5
        x[..., i] = 0.5 + (a * d0 + b * d1) / q
        x[..., i + 1] = 0.5 + (a * d1 - b * d0) / q
    return x


def edge_index(u: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Cube indices of latent coordinates ``u`` (``(..., n)``, in [0, 1]) between inner
    boundaries ``edges`` (``(n, k - 1)``, or ``(B, n, k - 1)`` against ``u`` of ``(B, n)``,
    padded with +inf): the number of boundaries ``<= u`` (bins closed on the left, 1.0 in the
    last bin), int64 of ``u``'s shape."""
    return (u[..., None] >= edges).sum(axis=-1).astype(np.int64)
