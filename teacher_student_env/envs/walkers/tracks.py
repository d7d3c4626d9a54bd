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

Randomness: every random draw comes from the ``rng`` argument (a ``numpy.random.Generator``, or
anything ``numpy.random.default_rng`` accepts, e.g. an int seed), so the same task and the same
generator state give the same track.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_HEXAGON",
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
    "convex_hull",
    "hexagon_track",
    "hexagon_vertices",
    "stump_track",
]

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
        ground: the ground polyline, float64 ``(TERRAIN_LENGTH + 1, 2)``, points at
            ``x = i * TERRAIN_STEP``, ``y = TERRAIN_HEIGHT``; each segment is a static edge.
        ground_colors: RGB colour of each ground segment's line, ``(TERRAIN_LENGTH, 3)``.
        obstacles: the obstacles, left to right.
        friction: friction coefficient of the ground and the obstacles.
        ground_y: height of the ground line, world units.
        start_x: x of the walker's spawn point (middle of the start pad), world units.
        finish_x: x the hull must pass to finish, world units.
        length: x of the end of the track, world units.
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


def _ground() -> tuple[np.ndarray, np.ndarray]:
    xs = np.arange(TERRAIN_LENGTH + 1, dtype=np.float64) * TERRAIN_STEP
    ground = np.stack([xs, np.full_like(xs, TERRAIN_HEIGHT)], axis=1)
    colors = np.array([_GROUND_LINE[i % 2] for i in range(TERRAIN_LENGTH)], dtype=np.float64)
    ground.setflags(write=False)
    colors.setflags(write=False)
    return ground, colors


def _as_task(task: Any, d: int) -> np.ndarray:
    arr = np.array(task, dtype=np.float64)
    if arr.shape != (d,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"task must be {d} finite numbers; got {task!r}")
    arr.setflags(write=False)
    return arr


def stump_track(task: Any, rng: Any = None) -> Track:
    """Stump Tracks: a flat track with stumps of random height after the start pad.

    Args:
        task: ``(mu_h, delta_s)``: mean stump height in terrain steps and spacing (the gap
            between one stump's right side and the next one's left side) in world units.
        rng: a ``numpy.random.Generator`` (or a seed for ``numpy.random.default_rng``).

    The first stump's left side is at the end of the start pad (``TERRAIN_STARTPAD *
    TERRAIN_STEP``); stumps are ``TERRAIN_STEP`` wide, ``max(delta_s, MIN_STUMP_GAP)`` apart,
    and each is ``max(MIN_STUMP_HEIGHT, N(mu_h, STUMP_HEIGHT_STD))`` terrain steps high, drawn in
    order from ``rng``; stumps are placed while their left side is before the end of the track.
    """
    task_a = _as_task(task, 2)
    rng = np.random.default_rng(rng)
    mu_h, spacing = float(task_a[0]), float(task_a[1])
    gap = max(spacing, MIN_STUMP_GAP)
    x0 = TERRAIN_STARTPAD * TERRAIN_STEP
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
    ground, colors = _ground()
    return Track(
        kind="stump",
        task=task_a,
        ground=ground,
        ground_colors=colors,
        obstacles=tuple(obstacles),
        details={"stump_heights": heights, "stump_lefts": lefts},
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


def hexagon_track(task: Any, rng: Any = None) -> Track:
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
    """
    task_a = _as_task(task, 12)
    rng = np.random.default_rng(rng)
    x0 = TERRAIN_STARTPAD * TERRAIN_STEP
    anchors = np.arange(x0, TRACK_LENGTH, HEXAGON_SPACING)
    draws = np.abs(rng.normal(task_a.reshape(6, 2), HEXAGON_OFFSET_STD, size=(anchors.size, 6, 2)))
    obstacles = []
    for anchor, off in zip(anchors.tolist(), draws):
        hull = convex_hull(hexagon_vertices(off, anchor))
        hull.setflags(write=False)
        fill = (1.0, float(np.clip(off[0, 1] / 3.0, 0.0, 1.0)), float(np.clip(off[5, 1] / 3.0, 0.0, 1.0)))
        obstacles.append(Obstacle(vertices=hull, fill=fill, kind="hexagon"))
    ground, colors = _ground()
    draws.setflags(write=False)
    return Track(
        kind="hexagon",
        task=task_a,
        ground=ground,
        ground_colors=colors,
        obstacles=tuple(obstacles),
        details={"hexagon_offsets": draws, "hexagon_anchors": anchors},
    )
