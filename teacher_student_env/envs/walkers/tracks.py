"""Backend-neutral track generation for Stump Tracks and Hexagon Tracks (numpy only).

A track is plain data: a flat ground polyline, a tuple of convex obstacle polygons sitting on
it, and the colour of each piece. Physics backends turn a :class:`Track` into static bodies;
the renderer draws it. Nothing here imports a physics engine.

Units and conventions (shared by every backend, see ``backend.py``):

- world units: 1 unit = :data:`SCALE` = 30 pixels; x grows to the right (the walking
  direction), y grows upwards; the ground is the horizontal line ``y = TERRAIN_HEIGHT``.
- the track starts at ``x = 0`` and ends at ``x = TERRAIN_LENGTH * TERRAIN_STEP`` (93.33);
  the first :data:`TERRAIN_STARTPAD` terrain steps (9.33 units) are flat and free of obstacles;
  a walker whose hull passes :attr:`Track.finish_x` (``(TERRAIN_LENGTH - TERRAIN_GRASS) *
  TERRAIN_STEP`` = 88.67) has reached the end.
- polygons are float64 arrays of shape ``(n, 2)``, convex, counter-clockwise, in world units.
- colours are RGB triples of floats in ``[0, 1]``.

Fidelity (``fidelity=``, :data:`FIDELITIES`): ``"default"`` tracks run the flat ground to the
end of the track (``TRACK_LENGTH``) and keep hexagon offsets positive; ``"paper"`` tracks are
laid out as the original's generation loop did (flowersteam/teachDeepRL): the ground's vertices
are the loop's x positions (a duplicate at the end of the start pad, a vertex at each side of
every stump or hexagon anchor), so the ground ends at the last x the loop reached (before the
finish line for about 2% of the stump spacings in ``[0, 6]``: a cliff), and hexagon offsets are
``N(task, 0.1)`` without absolute value.

An explicit track (custom ground and obstacles) is built with :func:`make_track`, which checks
it; the walker env takes one through ``reset(options={"track": ...})``.

Randomness: every random draw comes from the ``rng`` argument (a ``numpy.random.Generator``, or
anything ``numpy.random.default_rng`` accepts, e.g. an int seed), so the same task and the same
generator state give the same track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_HEXAGON",
    "FIDELITIES",
    "FINISH_X",
    "FPS",
    "FRICTION",
    "GROUND_FILL",
    "HEXAGON_OFFSET_STD",
    "HEXAGON_SPACING",
    "MIN_STUMP_GAP",
    "MIN_STUMP_HEIGHT",
    "SCALE",
    "STUMP_HEIGHT_STD",
    "TERRAIN_GRASS",
    "TERRAIN_HEIGHT",
    "TERRAIN_LENGTH",
    "TERRAIN_STARTPAD",
    "TERRAIN_STEP",
    "TRACK_LENGTH",
    "Obstacle",
    "Track",
    "as_track",
    "convex_hull",
    "hexagon_track",
    "hexagon_vertices",
    "make_track",
    "stump_track",
]

#: fidelity modes of tracks, morphologies and the walker env: ``"default"`` (this project's
#: corrections) and ``"paper"`` (the original's layout, spawn pose, sensors and lidar)
FIDELITIES: tuple[str, ...] = ("default", "paper")
#: most vertices of one obstacle polygon (Box2D's ``b2_maxPolygonVertices``)
MAX_POLYGON_VERTICES: int = 8

#: pixels per world unit (rendering only; physics is in world units)
SCALE: float = 30.0
#: simulation steps per second (one env step advances ``1 / FPS`` seconds)
FPS: int = 50
#: width of one terrain step, world units
TERRAIN_STEP: float = 14.0 / SCALE
#: track length in terrain steps
TERRAIN_LENGTH: int = 200
#: flat, obstacle-free start pad, in terrain steps
TERRAIN_STARTPAD: int = 20
#: the finish line lies this many terrain steps before the end of the track
TERRAIN_GRASS: int = 10
#: height of the ground line, world units (a quarter of the 400-pixel viewport)
TERRAIN_HEIGHT: float = 400.0 / SCALE / 4.0
#: x of the end of the track, world units
TRACK_LENGTH: float = TERRAIN_LENGTH * TERRAIN_STEP
#: x the hull must pass to finish, world units
FINISH_X: float = (TERRAIN_LENGTH - TERRAIN_GRASS) * TERRAIN_STEP
#: friction coefficient of the ground and of every obstacle
FRICTION: float = 2.5

#: standard deviation of a stump's height around the task's mean, terrain steps
STUMP_HEIGHT_STD: float = 0.1
#: a stump is at least this high, terrain steps
MIN_STUMP_HEIGHT: float = 0.05
#: the gap between consecutive stumps is at least this, world units (spacing 0 would weld them)
MIN_STUMP_GAP: float = 0.01

#: standard deviation of each hexagon vertex offset around the task's value, terrain steps
HEXAGON_OFFSET_STD: float = 0.1
#: distance between the anchors of consecutive hexagons, world units
HEXAGON_SPACING: float = 9.0
#: the default hexagon, in terrain steps relative to its anchor on the ground; vertices 0 and 5
#: lie on the ground and stay there
DEFAULT_HEXAGON: np.ndarray = np.array(
    [(-0.5, 0.0), (-0.5, 0.25), (-0.25, 0.5), (0.25, 0.5), (0.5, 0.25), (0.5, 0.0)]
)
DEFAULT_HEXAGON.setflags(write=False)

#: fill colour of the ground below the ground line
GROUND_FILL: tuple[float, float, float] = (0.4, 0.6, 0.3)
_GROUND_LINE = ((0.3, 1.0, 0.3), (0.3, 0.8, 0.3))
_STUMP_FILL = (1.0, 1.0, 1.0)
_OUTLINE = (0.6, 0.6, 0.6)


@dataclass(frozen=True)
class Obstacle:
    """A static convex obstacle.

    Attributes:
        vertices: float64 array ``(n, 2)``, 3 <= n <= 8, convex and counter-clockwise, world units.
        fill: RGB fill colour in ``[0, 1]`` (rendering only).
        outline: RGB outline colour in ``[0, 1]`` (rendering only).
        kind: ``"stump"`` or ``"hexagon"``.
    """

    vertices: np.ndarray
    fill: tuple[float, float, float]
    outline: tuple[float, float, float] = _OUTLINE
    kind: str = "stump"


@dataclass(frozen=True)
class Track:
    """A generated track: the plain data every backend and the renderer share.

    Attributes:
        kind: ``"stump"`` or ``"hexagon"``.
        task: the task it was generated from, float64 ``(d,)``.
        ground: the ground polyline, float64 ``(n, 2)`` with non-decreasing x; each segment
            is a static edge. Default tracks: ``TERRAIN_LENGTH + 1`` points at ``x = i *
            TERRAIN_STEP``, ``y = TERRAIN_HEIGHT``; paper tracks: the original's vertices.
        ground_colors: RGB colour of each ground segment's line, ``(n - 1, 3)``.
        obstacles: the obstacles, left to right.
        friction: friction coefficient of the ground and the obstacles.
        ground_y: height of the ground line, world units.
        start_x: x of the walker's spawn point (middle of the start pad), world units.
        finish_x: x the hull must pass to finish, world units.
        length: x of the end of the track (of the ground), world units.
        details: generation details for inspection (``stump_heights`` in terrain steps and
            ``stump_lefts``; or ``hexagon_offsets`` ``(n, 6, 2)`` and ``hexagon_anchors``).
    """

    kind: str
    task: np.ndarray
    ground: np.ndarray
    ground_colors: np.ndarray
    obstacles: tuple[Obstacle, ...]
    friction: float = FRICTION
    ground_y: float = TERRAIN_HEIGHT
    start_x: float = TERRAIN_STARTPAD * TERRAIN_STEP / 2.0
    finish_x: float = FINISH_X
    length: float = TRACK_LENGTH
    details: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def obstacle_vertices(self) -> list[np.ndarray]:
        """The obstacles' vertex arrays, left to right."""
        return [o.vertices for o in self.obstacles]

    @property
    def obstacle_bounds(self) -> np.ndarray:
        """Axis-aligned bounds of each obstacle, float64 ``(n_obstacles, 4)``:
        ``(x_min, y_min, x_max, y_max)``."""
        if not self.obstacles:
            return np.zeros((0, 4))
        return np.array(
            [np.concatenate([o.vertices.min(axis=0), o.vertices.max(axis=0)]) for o in self.obstacles]
        )


def _ground(xs: np.ndarray | None = None, ys: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ground polyline (default: flat, ``TERRAIN_LENGTH`` steps) and its line colours."""
    if xs is None:
        xs = np.arange(TERRAIN_LENGTH + 1, dtype=np.float64) * TERRAIN_STEP
    xs = np.asarray(xs, dtype=np.float64)
    ys = np.full_like(xs, TERRAIN_HEIGHT) if ys is None else np.asarray(ys, dtype=np.float64)
    ground = np.stack([xs, ys], axis=1)
    colors = np.array([_GROUND_LINE[i % 2] for i in range(len(xs) - 1)], dtype=np.float64).reshape(-1, 3)
    ground.setflags(write=False)
    colors.setflags(write=False)
    return ground, colors


def _paper_layout(width: float, spacing: float) -> tuple[list[float], list[float]]:
    """The original's generation loop on a flat track: the obstacle x positions (where each
    obstacle is laid, one per loop visit) and the ground's vertex x positions.

    The loop starts at the end of the start pad (recording that x twice: once for the pad, once
    on entering the loop), then alternates an obstacle (advancing ``width``) and grass
    (advancing ``spacing``) while ``x < TRACK_LENGTH``, recording x at the start of each pass;
    the ground ends at the last x recorded (the x that ended the loop is not)."""
    x = TERRAIN_STARTPAD * TERRAIN_STEP
    xs = [0.0, x]
    anchors = []
    obstacle = True
    while x < TRACK_LENGTH:
        xs.append(x)
        if obstacle:
            anchors.append(x)
            x += width
        else:
            x += spacing
        obstacle = not obstacle
    return anchors, xs


def _as_task(task: Any, d: int) -> np.ndarray:
    arr = np.array(task, dtype=np.float64)
    if arr.shape != (d,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"task must be {d} finite numbers; got {task!r}")
    arr.setflags(write=False)
    return arr


def _check_fidelity(fidelity: Any) -> str:
    if not isinstance(fidelity, str) or fidelity not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {list(FIDELITIES)}; got {fidelity!r}")
    return fidelity


def stump_track(task: Any, rng: Any = None, fidelity: str = "default") -> Track:
    """Stump Tracks: a flat track with stumps of random height after the start pad.

    Args:
        task: ``(mu_h, delta_s)``: mean stump height in terrain steps and spacing (the gap
            between one stump's right side and the next one's left side) in world units.
        rng: a ``numpy.random.Generator`` (or a seed for ``numpy.random.default_rng``).

    The first stump's left side is at the end of the start pad (``TERRAIN_STARTPAD *
    TERRAIN_STEP``); stumps are ``TERRAIN_STEP`` wide, ``max(delta_s, MIN_STUMP_GAP)`` apart,
    and each is ``max(MIN_STUMP_HEIGHT, N(mu_h, STUMP_HEIGHT_STD))`` terrain steps high, drawn in
    order from ``rng``; stumps are placed while their left side is before the end of the track.
    ``fidelity="paper"``: the original's layout (stump positions accumulated as its loop did,
    the ground's vertices at the loop's x positions, ending at the last one).
    """
    task_a = _as_task(task, 2)
    paper = _check_fidelity(fidelity) == "paper"
    rng = np.random.default_rng(rng)
    mu_h, spacing = float(task_a[0]), float(task_a[1])
    gap = max(spacing, MIN_STUMP_GAP)
    x0 = TERRAIN_STARTPAD * TERRAIN_STEP
    if paper:
        anchors, ground_xs = _paper_layout(TERRAIN_STEP, gap)
        lefts = np.array(anchors, dtype=np.float64)
    else:
        ground_xs = None
        lefts = x0 + np.arange(int((TRACK_LENGTH - x0) / (TERRAIN_STEP + gap)) + 1) * (TERRAIN_STEP + gap)
        lefts = lefts[lefts < TRACK_LENGTH]
    heights = np.maximum(MIN_STUMP_HEIGHT, rng.normal(mu_h, STUMP_HEIGHT_STD, size=lefts.size))
    y = TERRAIN_HEIGHT
    obstacles = []
    for left, h in zip(lefts.tolist(), heights.tolist()):
        top = y + h * TERRAIN_STEP
        right = left + TERRAIN_STEP
        v = np.array([(left, y), (right, y), (right, top), (left, top)], dtype=np.float64)
        v.setflags(write=False)
        obstacles.append(Obstacle(vertices=v, fill=_STUMP_FILL, kind="stump"))
    ground, colors = _ground(ground_xs)
    return Track(
        kind="stump",
        task=task_a,
        ground=ground,
        ground_colors=colors,
        obstacles=tuple(obstacles),
        length=float(ground[-1, 0]),
        details={"stump_heights": heights, "stump_lefts": lefts, "fidelity": fidelity},
    )


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of ``(n, 2)`` points (Andrew's monotone chain).

    Collinear and duplicate points are dropped; the result starts at the lowest-leftmost point.
    """
    pts = sorted(set(map(tuple, np.asarray(points, dtype=np.float64).tolist())))
    if len(pts) <= 2:
        return np.array(pts, dtype=np.float64)

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


def hexagon_vertices(offsets: np.ndarray, anchor_x: float, ground_y: float = TERRAIN_HEIGHT) -> np.ndarray:
    """The six vertices of a perturbed hexagon, in order, world units ``(6, 2)``.

    Args:
        offsets: ``(6, 2)`` non-negative offsets in terrain steps, one ``(dx, dy)`` per vertex of
            :data:`DEFAULT_HEXAGON`; the ``dy`` of vertices 0 and 5 is ignored (they stay on the
            ground).
        anchor_x: x of the default hexagon's centre on the ground, world units.
        ground_y: height of the ground line, world units.
    """
    off = np.asarray(offsets, dtype=np.float64).reshape(6, 2)
    v = DEFAULT_HEXAGON + off
    v[0, 1] = DEFAULT_HEXAGON[0, 1]
    v[5, 1] = DEFAULT_HEXAGON[5, 1]
    v *= TERRAIN_STEP
    v[:, 0] += anchor_x
    v[:, 1] += ground_y
    return v


def hexagon_track(task: Any, rng: Any = None, fidelity: str = "default") -> Track:
    """Hexagon Tracks: a flat track with perturbed hexagons after the start pad.

    Args:
        task: 12 numbers, read as 6 ``(dx, dy)`` vertex offsets in terrain steps (vertex order of
            :data:`DEFAULT_HEXAGON`). The ``dy`` of vertices 0 and 5 (task dims 1 and 11) do not
            move any vertex: they only set the obstacle's colour (the two distractor dims).
        rng: a ``numpy.random.Generator`` (or a seed for ``numpy.random.default_rng``).

    Hexagons are anchored every :data:`HEXAGON_SPACING` world units from the end of the start
    pad while the anchor is before the end of the track. For each, 12 offsets are drawn from
    ``N(task, HEXAGON_OFFSET_STD)`` and kept positive by taking their absolute value (a folded
    normal); the obstacle is the convex hull of the six perturbed vertices (every backend needs a
    convex polygon). Colour: ``(1, clip(dy0 / 3, 0, 1), clip(dy5 / 3, 0, 1))``.
    ``fidelity="paper"``: the offsets are ``N(task, 0.1)`` as drawn (no absolute value, as the
    original), and the ground follows the original's loop (vertices at each anchor and one unit
    after it, ending at the last x the loop recorded). The draws come from ``rng``, not from the
    original's global ``numpy.random``: for the original's own track of a (task, seed), see
    :func:`~teacher_student_env.envs.walkers.reference.original_hexagon_track`.
    """
    task_a = _as_task(task, 12)
    paper = _check_fidelity(fidelity) == "paper"
    rng = np.random.default_rng(rng)
    x0 = TERRAIN_STARTPAD * TERRAIN_STEP
    if paper:
        # the original advanced 1 unit past each hexagon's anchor, then 8 units of grass
        anchor_list, ground_xs = _paper_layout(1.0, HEXAGON_SPACING - 1.0)
        anchors = np.array(anchor_list, dtype=np.float64)
    else:
        ground_xs = None
        anchors = np.arange(x0, TRACK_LENGTH, HEXAGON_SPACING)
    draws = rng.normal(task_a.reshape(6, 2), HEXAGON_OFFSET_STD, size=(anchors.size, 6, 2))
    if not paper:
        draws = np.abs(draws)
    obstacles = []
    for anchor, off in zip(anchors.tolist(), draws):
        hull = convex_hull(hexagon_vertices(off, anchor))
        hull.setflags(write=False)
        fill = (1.0, float(np.clip(off[0, 1] / 3.0, 0.0, 1.0)), float(np.clip(off[5, 1] / 3.0, 0.0, 1.0)))
        obstacles.append(Obstacle(vertices=hull, fill=fill, kind="hexagon"))
    ground, colors = _ground(ground_xs)
    draws.setflags(write=False)
    return Track(
        kind="hexagon",
        task=task_a,
        ground=ground,
        ground_colors=colors,
        obstacles=tuple(obstacles),
        length=float(ground[-1, 0]),
        details={"hexagon_offsets": draws, "hexagon_anchors": anchors, "fidelity": fidelity},
    )


def make_track(
    ground: Any,
    obstacles: Any = (),
    task: Any = None,
    kind: str = "custom",
    friction: float = FRICTION,
) -> Track:
    """An explicit track from plain data, checked (ValueError naming the part at fault).

    Args:
        ground: the ground polyline, ``(n, 2)`` world units, ``n >= 2``, finite, x
            non-decreasing (repeated points are allowed: a paper track repeats the end of the
            start pad). The ground ends at its last x.
        obstacles: convex polygons, each ``(k, 2)`` world units with ``3 <= k <= 8`` vertices
            in any order (stored counter-clockwise, as their convex hull); a polygon that is not
            convex (or is degenerate) is refused.
        task: the task this track stands for (reported as ``info["task"]``), or None.
        kind: a label (``"stump"``, ``"hexagon"``, ``"custom"``).
        friction: friction coefficient of the ground and the obstacles, ``> 0``.

    The walker spawns at the middle of the standard start pad (x = 4.67) at the ground's height
    there, and finishes at :data:`FINISH_X`; keep the ground under the spawn point.
    """
    g = np.array(ground, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] != 2 or g.shape[0] < 2 or not np.all(np.isfinite(g)):
        raise ValueError(f"track ground must be an (n, 2) array of finite numbers, n >= 2; got shape {g.shape}")
    if np.any(np.diff(g[:, 0]) < 0.0):
        raise ValueError("track ground must have non-decreasing x (a polyline from left to right)")
    start_x = TERRAIN_STARTPAD * TERRAIN_STEP / 2.0
    if not g[0, 0] <= start_x <= g[-1, 0]:
        raise ValueError(f"track ground must span the spawn point x = {start_x:.4g}; got x in "
                         f"[{g[0, 0]:.4g}, {g[-1, 0]:.4g}]")
    if not (isinstance(friction, (int, float)) and math.isfinite(friction) and friction > 0):
        raise ValueError(f"track friction must be a finite number > 0; got {friction!r}")
    obs = []
    for i, poly in enumerate(obstacles):
        v = np.array(poly, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or not 3 <= v.shape[0] <= MAX_POLYGON_VERTICES \
                or not np.all(np.isfinite(v)):
            raise ValueError(f"track obstacle {i} must be a (k, 2) array of finite numbers with "
                             f"3 <= k <= {MAX_POLYGON_VERTICES}; got shape {v.shape}")
        hull = convex_hull(v)
        distinct = len(set(map(tuple, v.tolist())))
        if len(hull) < 3 or len(hull) != distinct:
            raise ValueError(f"track obstacle {i} must be a convex polygon with distinct vertices "
                             f"(no three collinear); got {v.tolist()}")
        hull.setflags(write=False)
        obs.append(Obstacle(vertices=hull, fill=_STUMP_FILL, kind=kind if kind != "custom" else "stump"))
    g.setflags(write=False)
    _, colors = _ground(g[:, 0], g[:, 1])
    task_a = np.zeros(0) if task is None else np.array(task, dtype=np.float64).reshape(-1)
    task_a.setflags(write=False)
    gy = float(np.interp(start_x, g[:, 0], g[:, 1]))
    return Track(
        kind=kind,
        task=task_a,
        ground=g,
        ground_colors=colors,
        obstacles=tuple(obs),
        friction=float(friction),
        ground_y=gy,
        start_x=start_x,
        length=float(g[-1, 0]),
        details={"explicit": True},
    )


def as_track(value: Any) -> Track:
    """A :class:`Track` from a Track (re-checked through :func:`make_track`) or a dict with
    keys ``ground``, ``obstacles`` and optionally ``task``, ``kind``, ``friction`` (plain data,
    e.g. read from JSON). Raises ValueError for anything else."""
    if isinstance(value, Track):
        checked = make_track(value.ground, value.obstacle_vertices, value.task, value.kind, value.friction)
        return Track(**{**checked.__dict__, "obstacles": tuple(
            Obstacle(vertices=c.vertices, fill=o.fill, outline=o.outline, kind=o.kind)
            for c, o in zip(checked.obstacles, value.obstacles)),
            "ground_colors": value.ground_colors if len(value.ground_colors) == len(value.ground) - 1
            else checked.ground_colors, "details": value.details})
    if isinstance(value, dict):
        unknown = set(value) - {"ground", "obstacles", "task", "kind", "friction"}
        if "ground" not in value or unknown:
            raise ValueError("a track dict needs 'ground' and takes 'obstacles', 'task', 'kind', "
                             f"'friction'; got keys {sorted(value)}")
        return make_track(value["ground"], value.get("obstacles", ()), value.get("task"),
                          value.get("kind", "custom"), value.get("friction", FRICTION))
    raise ValueError(f"a track must be a Track or a dict with 'ground' and 'obstacles'; got {type(value).__name__}")
