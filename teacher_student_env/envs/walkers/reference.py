"""Replaying the original walker env's recorded rollouts (numpy and gymnasium only).

Two reference files ship in ``tests/data/`` (provenance in ``tests/data/README.md``), both
recorded from flowersteam/teachDeepRL at commit 747cda2 (``bipedal_walker_continuous.py``, run
unchanged under gym 0.26.2 and Box2D 2.3.10, with ``np_random = RandomState(seed)`` and no
initial push):

- ``walker_reference.json.gz``: Stump Tracks, 48 cases;
- ``walker_reference_hexagon.json.gz``: Hexagon Tracks, the 36 open-loop cases of
  ``original_hexagon_rollouts.json.gz`` and a few scripted cases that walk into a hexagon.

Per case they give the track, the gait (or the actions) played and the observations and rewards
the original returned. :func:`replay` plays a case in this package's ``fidelity="paper"`` mode
and compares.

The actions: the files store the open-loop gaits' actions rounded to 7 significant digits, and
Box2D's float32 motor torques are sensitive to that rounding (through contacts a replay with the
rounded actions departs from the recording within a hundred steps or so). :func:`gait_actions`
rebuilds them at full precision from the gait's name; each rebuilt action rounds to the stored
one. The scripted contact cases store their actions exactly (float32 values, played as such).

Two tracks can be replayed:

- ``"exact"``: the track at full precision, rebuilt from the case's task and seed with the
  original's generators: :func:`original_stump_track` (``RandomState(seed)``, drawn in the
  original's order) and :func:`original_hexagon_track` (the original's global
  ``numpy.random`` draws, reproduced on a private ``RandomState(seed)``);
- ``"recorded"``: the ground and obstacle vertices as stored in the file. For Stump Tracks they
  are rounded to 7 significant digits (up to about 7e-6 off the original's values); the lidar's
  first-reported fixture depends on Box2D's broad-phase tree, which a 1e-6 change of the
  geometry can reorder, so exact stump replays need the exact track. For Hexagon Tracks they are
  stored at full precision (the float32 vertices Box2D held), so both tracks are exact.
"""

from __future__ import annotations

import gzip
import json
import os
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...checks import check_choice, check_float, check_int, check_seed
from .tracks import (
    DEFAULT_HEXAGON,
    HEXAGON_OFFSET_STD,
    HEXAGON_SPACING,
    MIN_STUMP_GAP,
    MIN_STUMP_HEIGHT,
    STUMP_HEIGHT_STD,
    TERRAIN_HEIGHT,
    TERRAIN_STEP,
    Obstacle,
    Track,
    _as_task,
    _ground,
    _paper_layout,
    convex_hull,
    make_track,
)

__all__ = [
    "GAIT_NOISE",
    "ReplayResult",
    "gait_actions",
    "load_reference",
    "original_hexagon_track",
    "original_stump_track",
    "recorded_track",
    "replay",
]

_TRACKS = ("exact", "recorded")
_ACTIONS = ("exact", "recorded")
#: the noise scale ``s`` of each recorded sine gait (the recordings' generator used these)
GAIT_NOISE: dict[str, float] = {"sine_a0.3_p40": 0.05, "sine_a0.9_p40": 0.1}
_SINE = re.compile(r"^sine_a([0-9]+(?:\.[0-9]*)?)_p([0-9]+(?:\.[0-9]*)?)$")
#: the env id of each reference file's ``kind``
_ENV_IDS = {"stump": "teacher_student_env/StumpTracks-v0", "hexagon": "teacher_student_env/HexagonTracks-v0"}


def load_reference(path: str | os.PathLike) -> dict[str, Any]:
    """A reference file (gzipped JSON: ``cases`` -> recorded data; ``gaits`` -> the 7-digit
    actions of the Stump file; ``tracks`` -> the Hexagon file's tracks, one per (task, seed)).

    The Hexagon file stores each track once; its cases name it by index (``case["track"]``),
    and the loaded cases carry the track's fields (``terrain_x``, ``terrain_y``, ``hexagons``,
    ``hexagon_offsets``, ``hexagon_anchors``) as the Stump file's cases do.
    """
    with gzip.open(path, "rt") as f:
        data = json.load(f)
    data.setdefault("kind", "stump")
    tracks = data.get("tracks")
    if tracks is not None:
        for case in data["cases"]:
            tr = tracks[case["track"]]
            case.update({k: v for k, v in tr.items() if k not in ("task", "seed")})
    return data


def gait_actions(gait: str, n_actuators: int, steps: int = 300, noise: float | None = None) -> np.ndarray:
    """The actions of one of the recordings' open-loop gaits, at full precision.

    Args:
        gait: ``"zero"`` (all 0) or ``"sine_aA_pP"`` (amplitude ``A`` in action units, period
            ``P`` in steps).
        n_actuators: actions per step, an even int >= 2 (4 for the bipeds, 8 for the quadruped).
        steps: number of steps, >= 1.
        noise: the noise scale ``s`` of a sine gait; None: the recorded gaits' value
            (:data:`GAIT_NOISE`; a sine gait not in it needs ``noise``).

    Returns:
        float64 ``(steps, n_actuators)`` in ``[-1, 1]``: for step ``t`` (0-based) and actuator
        ``j``, ``clip(A * sin(2*pi*t/P + phi_j) + s * n[t, j], -1, 1)``. The actuators come in
        (hip, knee) pairs per leg ``k``; with ``base_k = pi*(k % 2) + (pi/2)*(k // 2)`` the hip's
        phase is ``base_k`` and the knee's ``base_k + pi/2``. ``n`` is
        ``numpy.random.RandomState(0).randn(steps, n_actuators)`` (its first 300 rows are the
        recordings', whatever ``steps``), drawn on a private generator: numpy's global state is
        not touched.
    """
    if not isinstance(gait, str):
        raise TypeError(f"gait must be 'zero' or 'sine_aA_pP' (a str); got {gait!r}")
    n = check_int("n_actuators", n_actuators, 2)
    if n % 2:
        raise ValueError(f"n_actuators must be even (a hip and a knee per leg); got {n}")
    steps = check_int("steps", steps, 1)
    if gait == "zero":
        return np.zeros((steps, n))
    m = _SINE.match(gait)
    if m is None:
        raise ValueError(f"gait must be 'zero' or 'sine_aA_pP' (e.g. 'sine_a0.3_p40'); got {gait!r}")
    amp, period = float(m.group(1)), float(m.group(2))
    if not period > 0:
        raise ValueError(f"gait's period must be > 0; got {gait!r}")
    if noise is None:
        if gait not in GAIT_NOISE:
            raise ValueError(f"gait {gait!r} has no recorded noise scale (known: {sorted(GAIT_NOISE)}): "
                             "pass noise")
        noise = GAIT_NOISE[gait]
    noise = check_float("noise", noise, 0.0)
    phases = []
    for k in range(n // 2):
        base = np.pi * (k % 2) + (np.pi / 2) * (k // 2)
        phases += [base, base + np.pi / 2]
    t = np.arange(steps)[:, None]
    n_tj = np.random.RandomState(0).randn(steps, n)  # the recordings' noise, a private generator
    return np.clip(amp * np.sin(2 * np.pi * t / period + np.array(phases)) + noise * n_tj, -1.0, 1.0)


def original_stump_track(task: Any, seed: int) -> Track:
    """The original's Stump Track for ``task = (mu_h, delta_s)`` and ``RandomState(seed)``.

    The original draws, in order: the first terrain state (``randint(1, 2)``), then per stump
    its height ``max(0.05, normal(mu_h, 0.1))``, and per grass pass a roughness
    (``uniform(-0, 0)``) and the next state (``randint(1, 2)``). Positions follow its loop
    (:func:`~teacher_student_env.envs.walkers.tracks.stump_track` with ``fidelity="paper"``).
    """
    mu_h, spacing = (float(v) for v in task)
    anchors, xs = _paper_layout(TERRAIN_STEP, max(spacing, MIN_STUMP_GAP))
    rs = np.random.RandomState(seed)  # the original's generator, for its tracks only
    rs.randint(1, 2)
    polys = []
    y = TERRAIN_HEIGHT
    for k, x in enumerate(anchors):
        if k:
            rs.uniform(-0.0, 0.0)
            rs.randint(1, 2)
        h = max(MIN_STUMP_HEIGHT, rs.normal(mu_h, STUMP_HEIGHT_STD))
        top = y + h * TERRAIN_STEP
        polys.append([(x, y), (x + TERRAIN_STEP, y), (x + TERRAIN_STEP, top), (x, top)])
    ground = np.stack([np.array(xs), np.full(len(xs), y)], axis=1)
    return make_track(ground, polys, task=[mu_h, spacing], kind="stump")


def original_hexagon_track(task: Any, seed: int) -> Track:
    """The original's Hexagon Track for ``task`` (12 numbers) after ``numpy.random.seed(seed)``.

    The original (teachDeepRL's ``bipedal_walker_continuous.py``) draws its hexagon offsets from
    numpy's *global* generator, the only global draws between seeding it and the hexagons:
    ``set_environment`` maps the task through ``np.interp(task, [0, 4], [0, 4])`` (a clip to
    ``[0, 4]``); then, for each hexagon from left to right (anchors every
    :data:`~teacher_student_env.envs.walkers.tracks.HEXAGON_SPACING` world units from the end of
    the start pad, the original's loop: 1 unit past the anchor, then 8 of grass) and each vertex
    ``i`` of the default hexagon in order, one call ``normal(task[2i:2i+2], 0.1)`` (two values,
    ``dx`` then ``dy``, in terrain steps, kept as drawn, negative ones included). Vertex ``i``
    is ``(x + bx*step + dx*step, y + by*step + dy*step)``, evaluated in that order, with
    ``y + by*step`` for vertices 0 and 5 (they stay on the ground), for the default hexagon's
    vertex ``(bx, by)``, anchor ``x``, ground height ``y`` and ``step = TERRAIN_STEP``; the
    obstacle is their convex hull (what Box2D keeps). Its other draws (terrain states, clouds)
    come from the env's own ``np_random`` and do not move a hexagon.

    The draws are made on a private ``numpy.random.RandomState(seed)``: numpy's global state is
    neither read nor changed. The ground is the original's (the loop's x positions, ending at
    91.33). Colour as the original: ``(1, clip(dy0 / 3, 0, 1), clip(dy5 / 3, 0, 1))``.

    Args:
        task: 12 finite numbers ``(dx0, dy0, ..., dx5, dy5)``, terrain steps.
        seed: the seed the original's global generator was given, an int >= 0.

    Returns:
        A paper-layout :class:`~teacher_student_env.envs.walkers.tracks.Track` of kind
        ``"hexagon"``; ``details["hexagon_offsets"]`` is the ``(n, 6, 2)`` array of the draws,
        ``details["hexagon_anchors"]`` the ``(n,)`` anchors' x.
    """
    task_a = _as_task(task, 12)
    seed = check_seed(seed, allow_none=False)
    shape = np.interp(task_a, [0, 4], [0, 4]).tolist()  # the original's set_environment
    anchors, xs = _paper_layout(1.0, HEXAGON_SPACING - 1.0)
    rs = np.random.RandomState(seed)  # stands for the original's global generator
    y, step = TERRAIN_HEIGHT, TERRAIN_STEP
    base = DEFAULT_HEXAGON.tolist()
    obstacles, draws = [], []
    for x in anchors:
        delta = [tuple(rs.normal(shape[i:i + 2], HEXAGON_OFFSET_STD)) for i in range(0, 12, 2)]
        poly = []
        for i, (b, d) in enumerate(zip(base, delta)):
            if i in (0, 5):
                poly.append((x + (b[0] * step) + (d[0] * step), y + (b[1] * step)))
            else:
                poly.append((x + (b[0] * step) + (d[0] * step), y + (b[1] * step) + (d[1] * step)))
        hull = convex_hull(np.array(poly))
        hull.setflags(write=False)
        fill = (1.0, float(np.clip(delta[0][1] / 3, 0, 1)), float(np.clip(delta[-1][1] / 3, 0, 1)))
        obstacles.append(Obstacle(vertices=hull, fill=fill, kind="hexagon"))
        draws.append(delta)
    ground, colors = _ground(xs)
    offsets = np.array(draws, dtype=np.float64)
    offsets.setflags(write=False)
    anchors_a = np.array(anchors, dtype=np.float64)
    anchors_a.setflags(write=False)
    return Track(
        kind="hexagon",
        task=task_a,
        ground=ground,
        ground_colors=colors,
        obstacles=tuple(obstacles),
        length=float(ground[-1, 0]),
        details={"hexagon_offsets": offsets, "hexagon_anchors": anchors_a, "fidelity": "paper",
                 "original_seed": seed},
    )


def recorded_track(case: dict[str, Any]) -> Track:
    """The track of a reference case as recorded: its ground and its stumps (``stumps``) or
    hexagons (``hexagons``), obstacles sorted left to right, as created."""
    kind = "hexagon" if "hexagons" in case else "stump"
    polys = sorted(case[kind + "s"], key=lambda p: min(v[0] for v in p))
    ground = np.stack([case["terrain_x"], case["terrain_y"]], axis=1)
    return make_track(ground, polys, task=case["task"], kind=kind)


def _case_actions(reference: dict[str, Any], case: dict[str, Any], actions: str, n: int) -> np.ndarray:
    """The actions of ``case`` (``n`` per step), float64, truncated where its episode ended."""
    key = f"{case['walker']}/{case['gait']}"
    scripted = reference.get("scripted_gaits", {})
    if key in scripted:  # a scripted case: float32 values, played as such
        return np.asarray(scripted[key]["actions"], dtype=np.float32).astype(np.float64)[: case["n_steps"]]
    if actions == "recorded":
        if "gaits" not in reference:
            raise ValueError("actions='recorded': this reference file stores no rounded actions "
                             "(its gaits are rebuilt exactly); use actions='exact'")
        rec = np.asarray(reference["gaits"][f"{case['walker']}/{case['gait']}"], dtype=np.float32)
        return rec.astype(np.float64)[: case["n_steps"]]
    return gait_actions(case["gait"], n, steps=max(case["n_steps"], 1))[: case["n_steps"]]


@dataclass(frozen=True)
class ReplayResult:
    """One replayed case.

    Attributes:
        first_departure: the first step (0 = the reset observation) at which an observation
            (at the recorded steps) or a reward differs by more than the tolerance; None if none.
        max_error: the largest difference over every compared step (observations at the
            recorded steps, rewards at every step), in the observation's and reward's units.
        max_error_before: the largest difference before ``first_departure`` (or overall).
        return_difference: our episode's summed reward minus the original's, each over its
            episode within the recorded steps (the actions run out where the original's
            recording ends).
        end: the step (0-based index of the action) at which our episode terminated, None if it
            ran through the recorded steps; ``reference_end``: the original's.
        reset_error: largest difference of the reset observation.
        hexagon_contact_steps: the steps (0-based action index) after which a walker body
            touched a hexagon in our replay (the backend's ``obstacle_contact()``; Box2D only:
            empty for other backends and for Stump Tracks).
    """

    first_departure: int | None
    max_error: float
    max_error_before: float
    return_difference: float
    end: int | None
    reference_end: int | None
    reset_error: float
    hexagon_contact_steps: tuple[int, ...] = ()


def replay(
    reference: dict[str, Any],
    index: int,
    backend: str = "box2d",
    track: str = "exact",
    tolerance: float = 1e-6,
    actions: str = "exact",
) -> ReplayResult:
    """Play case ``index`` of ``reference`` in paper mode on ``backend`` with no push.

    Args:
        reference: a file loaded by :func:`load_reference` (Stump or Hexagon Tracks).
        index: the case.
        backend: a walker backend name (``"box2d"``, ``"pymunk"``).
        track: ``"exact"`` (rebuilt from the case's task and seed) or ``"recorded"`` (as stored).
        tolerance: the largest difference counted as agreement (observation units; rewards).
        actions: ``"exact"`` (the gait rebuilt at full precision by :func:`gait_actions`) or
            ``"recorded"`` (the Stump file's 7-digit actions, as float32). Scripted cases play
            their stored actions either way.
    """
    import gymnasium as gym

    import teacher_student_env  # noqa: F401 - registers the ids

    check_choice("track", track, _TRACKS)
    check_choice("actions", actions, _ACTIONS)
    kind = reference.get("kind", "stump")
    case = reference["cases"][index]
    if track == "recorded":
        tr = recorded_track(case)
    elif kind == "hexagon":
        tr = original_hexagon_track(case["task"], case["seed"])
    else:
        tr = original_stump_track(case["task"], case["seed"])
    env = gym.make(_ENV_IDS[kind], walker=case["walker"], backend=backend, fidelity="paper",
                   initial_push=0.0).unwrapped
    contacts: list[int] = []
    try:
        acts = _case_actions(reference, case, actions, env.action_space.shape[0])
        obs, _ = env.reset(seed=0, options={"track": tr, "task": case["task"]})
        ref_obs = dict(zip(case["obs_steps"], (np.asarray(o) for o in case["obs"])))
        ref_rew = case["reward"]
        errors = [float(np.abs(obs - ref_obs[0]).max())]
        total, end = 0.0, None
        track_contacts = kind == "hexagon" and backend == "box2d"
        for t, a in enumerate(acts):
            obs, r, term, trunc, _ = env.step(a)
            err = abs(r - ref_rew[t])
            if t + 1 in ref_obs:
                err = max(err, float(np.abs(obs - ref_obs[t + 1]).max()))
            errors.append(err)
            total += r
            if track_contacts and env.world.obstacle_contact():
                contacts.append(t)
            if term or trunc:
                end = t
                break
    finally:
        env.close()
    err = np.asarray(errors)
    bad = np.flatnonzero(err > tolerance)
    first = int(bad[0]) if bad.size else None
    before = err[: first] if first else (err if first is None else err[:1])
    return ReplayResult(
        first_departure=first,
        max_error=float(err.max()),
        max_error_before=float(before.max()),
        return_difference=total - float(np.sum(ref_rew)),
        end=end,
        reference_end=case["end"],
        reset_error=float(err[0]),
        hexagon_contact_steps=tuple(contacts),
    )
