"""The pymunk physics backend (``pip install 'teacher-student-env[pymunk]'``): the only module
that imports pymunk (7.x).

Implements :class:`~teacher_student_env.envs.walkers.backend.PhysicsWorld` (read its module
docstring for the contract) from the same :class:`WorldDescription` as the Box2D backend, in the
same world units (so the same description gives the same terrain geometry). pymunk's types never
leave this module. ``docs/physics_backends.md`` lists the differences that remain between the two
engines; the settings chosen to make the walkers behave as on Box2D are:

- **Velocities before positions.** Chipmunk (pymunk's engine) moves the bodies with their *old*
  velocities at the start of a step and then solves the new velocities; Box2D solves the new
  velocities and then moves the bodies with them. Reporting pymunk's raw positions would make
  every angle and position one step (20 ms) late relative to its velocity, which is enough to
  topple a closed-loop walker. This backend therefore reports the pose the bodies will have at
  the start of the next step (``position + velocity x dt``, rotating about the centre of mass),
  which is exactly Box2D's order: contacts found at the pose the step started from, velocities
  solved, bodies moved. :meth:`PymunkWorld.set_body_state` applies the inverse, so a teleported
  body is reported where it was put.
- **Collision skin.** Box2D polygons and chain edges carry a skin of ``b2_polygonRadius`` (0.01
  units) each, so walker parts touch the ground and obstacles 0.02 units before their polygons
  do, and rest there. pymunk's shapes have no implicit skin: here each walker polygon gets a
  radius of :data:`SKIN` = 0.02 (the Minkowski sum of both Box2D skins, so every walker-static
  pair touches at exactly Box2D's distance) while the static geometry keeps the description's
  exact shapes, which the lidar then hits at the same points as Box2D's rays. Masses and inertias
  are Box2D's (density x polygon area, the skin carries no mass), set on the bodies directly.
- **Friction and restitution mixing.** Box2D mixes two fixtures' friction as ``sqrt(f1 f2)`` and
  restitution as ``max(r1, r2)``; pymunk multiplies both. Every shape gets ``sqrt(friction)``
  (products then equal Box2D's geometric mean for every pair), and static shapes get elasticity
  1 with walker parts their own restitution (the product then equals Box2D's maximum, since
  static geometry has restitution 0 by contract).
- **Solver.** :data:`ITERATIONS` solver iterations per step (Box2D uses 180 velocity and 60
  position iterations), :data:`COLLISION_SLOP` = Box2D's ``b2_linearSlop`` (0.005) of allowed
  overlap, :data:`COLLISION_BIAS` so that overlap is corrected within about one step (Box2D's
  position iterations fix it within the step), no damping, no sleeping.
- **Joints.** A Box2D motorised revolute joint with limits becomes a ``PivotJoint`` (the shared
  anchor), a ``RotaryLimitJoint`` (``lower <= angle(b) - angle(a) <= upper``) and a
  ``SimpleMotor`` whose ``rate`` is minus the target speed (pymunk's motor drives
  ``omega(a) - omega(b)`` towards ``rate``) and whose ``max_force`` is the torque limit.
- **Limit slop.** Box2D leaves a limit violation of up to :data:`ANGULAR_SLOP` (2 degrees)
  uncorrected and removes the rest with position iterations that give the bodies no velocity;
  pymunk pushes a violated limit back with a real velocity, which pumped a quadruped resting on
  its knee limits out of its rest. Before every step each limit's correction speed is capped:
  negligible within the slop, :data:`LIMIT_CORRECTION` of the excess per step beyond it.
- **Time of impact.** Box2D stops a body that would sink into static geometry during a step and
  begins its contact in that step; here the hull counts as touching when, at its reported pose,
  it is within :data:`TOI_DISTANCE` of static geometry (so a fast hull impact ends the episode
  at the same step as on Box2D).
- **Contacts.** One ``Space.on_collision`` handler for static geometry against anything counts,
  per walker body, the static shapes it touches (``begin`` +1, ``separate`` -1) and latches hull
  contacts during a step; the ground polyline's collinear runs are merged into single segments
  (Box2D uses one chain shape: no seams to catch a foot on).

Paper fidelity (``description.fidelity == "paper"``): the original's ground (one segment per
edge, seams included) and contact flags (set by any beginning contact, cleared by any ending
one); the original's spawn pose, whose open joints Box2D closes by position iterations, is
resolved as Box2D does it in its first two steps (:func:`box2d_joint_snap`, the time-of-impact
stop of the lower legs, then the knees closed against the ground), the first step's state
reported after the reset step and pymunk run from the second's. The lidar keeps the closest hit
(Box2D's first-reported fixture depends on its broad-phase tree).

On the hot path the backend calls the Chipmunk functions that pymunk's public API wraps (the
segment query, the body getters, the motor and limit setters) where the pymunk build exposes
them, and pymunk's public API otherwise; both give identical results.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence

import numpy as np

try:
    import pymunk
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        "the pymunk walker backend needs the pymunk package (7.x): "
        "pip install 'teacher-student-env[pymunk]'"
    ) from exc

from .backend import PhysicsWorld, WorldDescription
from .bodies import CATEGORY_GROUND

try:  # the C entry point behind Space.segment_query_first, without its per-call Python objects
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _lib

    _lib.cpSpaceSegmentQueryFirst  # noqa: B018 - probe that the function exists
except (ImportError, AttributeError):  # pragma: no cover - another pymunk build
    _ffi = _lib = None

__all__ = [
    "ANGULAR_SLOP",
    "COLLISION_BIAS",
    "COLLISION_SLOP",
    "ITERATIONS",
    "LIMIT_CORRECTION",
    "MAX_ANGULAR_CORRECTION",
    "SKIN",
    "SUBSTEPS",
    "TOI_DISTANCE",
    "PymunkWorld",
]

#: pymunk solver iterations per step (contacts and joints together); Box2D uses 180 velocity
#: iterations, and fewer here let a loaded walker buckle visibly faster or slower than on Box2D
ITERATIONS: int = 150
#: overlap the contact solver leaves alone, world units (Box2D's ``b2_linearSlop``)
COLLISION_SLOP: float = 0.005
#: fraction of a contact overlap left uncorrected after one second (pymunk's ``collision_bias``);
#: ``1e-20`` corrects about 60% of it per 1/50 s step, close to Box2D's position solver
COLLISION_BIAS: float = 1e-20
#: joint limits are not corrected within this much of their bounds, radians (Box2D's
#: ``b2_angularSlop``, 2 degrees); they still stop the joint
ANGULAR_SLOP: float = 2.0 / 180.0 * math.pi
#: the most a limit violation is corrected in one step, radians (``b2_maxAngularCorrection``)
MAX_ANGULAR_CORRECTION: float = 8.0 / 180.0 * math.pi
#: fraction of a limit's excess beyond the slop corrected per step
LIMIT_CORRECTION: float = 0.2
#: the correction speed inside the slop, rad/s: negligible, but non-zero so that pymunk keeps the
#: limit active
_RESTING_BIAS = 1e-9
#: pymunk's limits sit this far inside the description's (radians), so that a joint exactly at a
#: limit (the knees at spawn) has it active, as Box2D's inclusive test does
_LIMIT_INSET = 1e-9

#: a hull whose polygon ends a step closer than this to static geometry touches it in that step,
#: world units (Box2D's time-of-impact target, ``max(b2_linearSlop, 2 x b2_polygonRadius - 3 x
#: b2_linearSlop)``)
TOI_DISTANCE: float = 0.005

#: pymunk steps per env step (each of ``dt / SUBSTEPS`` seconds)
SUBSTEPS: int = 1
#: radius of the walker polygons: Box2D's skins of the walker polygon and of the static edge or
#: polygon together (``2 x b2_polygonRadius``), world units
SKIN: float = 0.02

#: collision type of the static collision shapes; walker body ``i`` has type ``_BODY_TYPE0 + i``
_STATIC_TYPE = 1
_BODY_TYPE0 = 2
_ALL = 0xFFFFFFFF


def _merged_runs(ground: np.ndarray) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The ground polyline as segments, runs of collinear consecutive edges merged into one."""
    pts = np.asarray(ground, dtype=np.float64)
    d = np.diff(pts, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    scale = np.hypot(d[:-1, 0], d[:-1, 1]) * np.hypot(d[1:, 0], d[1:, 1])
    bends = np.flatnonzero(np.abs(cross) > 1e-12 * scale) + 1  # interior points where it turns
    keep = np.concatenate(([0], bends, [len(pts) - 1]))
    p = [(float(x), float(y)) for x, y in pts[keep].tolist()]
    return list(itertools.pairwise(p))


def _mass_properties(vertices: np.ndarray, density: float) -> tuple[float, float, tuple[float, float]]:
    """Mass, moment of inertia about the centre of mass, and centre of mass (local frame) of a
    solid convex polygon of the given density (Box2D's: the skin carries no mass)."""
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * float(cross.sum())
    cx = float(((x + xn) * cross).sum()) / (6.0 * area)
    cy = float(((y + yn) * cross).sum()) / (6.0 * area)
    mass = density * abs(area)
    centred = [(float(a - cx), float(b - cy)) for a, b in vertices.tolist()]
    return mass, pymunk.moment_for_poly(mass, centred), (cx, cy)


#: Box2D's position-solver constants (b2Settings.h): linear slop, angular slop, most angular
#: correction per iteration, position iterations per step (as the walkers use them)
_B2_LINEAR_SLOP = 0.005
_B2_ANGULAR_SLOP = 2.0 / 180.0 * math.pi
_B2_MAX_ANGULAR_CORRECTION = 8.0 / 180.0 * math.pi
_B2_POSITION_ITERATIONS = 60
_B2_POLYGON_RADIUS = 0.01
_B2_BAUMGARTE = 0.2
_B2_MAX_LINEAR_CORRECTION = 0.2


def _box2d_island_joint_order(morph) -> list[int]:
    """The order in which Box2D's island solver visits the walker's joints when the hull is
    created first, then the leg bodies in order, then the joints in order (the original's
    creation order): a depth-first search from the last body created, over body lists and
    joint edges that Box2D keeps most recent first."""
    n = len(morph.bodies)
    created = [morph.hull] + [i for i in range(n) if i != morph.hull]
    edges: dict[int, list[int]] = {i: [] for i in range(n)}
    for j, spec in enumerate(morph.joints):
        edges[spec.body_a].insert(0, j)
        edges[spec.body_b].insert(0, j)
    seen_body, seen_joint, order = set(), set(), []
    for seed in reversed(created):
        if seed in seen_body:
            continue
        stack = [seed]
        seen_body.add(seed)
        while stack:
            b = stack.pop()
            for j in edges[b]:
                if j in seen_joint:
                    continue
                seen_joint.add(j)
                order.append(j)
                spec = morph.joints[j]
                other = spec.body_b if spec.body_a == b else spec.body_a
                if other not in seen_body:
                    seen_body.add(other)
                    stack.append(other)
    return order


def box2d_joint_snap(
    morph,
    poses: list[tuple[float, float, float]],
    fixed: Sequence[bool] | None = None,
    exact: bool = False,
    ground_y: float | None = None,
    resting: Sequence[bool] | None = None,
) -> list[tuple[float, float, float]]:
    """The poses Box2D 2.3's position iterations give walker bodies whose revolute joints are
    violated (the original's spawn: legs 16/30 off their anchors, knees outside their limits):
    ``b2RevoluteJoint::SolvePositionConstraints`` (the active limit, then the point
    constraint), joints in island order, until every joint is within the slops or after 60
    iterations. Positions only, as Box2D: it gives the bodies no velocity.

    Args:
        morph: the ``Morphology``; poses: ``(x, y, angle)`` of each body's origin, world units.
        fixed: per body, whether it stays put (treated as of infinite mass).
        exact: close the joints fully (no slops, up to 500 iterations, to 1e-9) instead of
            stopping where Box2D does.
        ground_y, resting: a flat ground's height, and per body whether it rests on it: each
            iteration first solves Box2D's contact position constraints (``b2_baumgarte``
            0.2, the skins' 0.02) at the two lowest vertices of every resting body, as
            ``b2ContactSolver::SolvePositionConstraints``.

    Returns the corrected ``(x, y, angle)`` per body.
    """
    masses = [_mass_properties(np.asarray(b.vertices, dtype=np.float64), float(b.density))
              for b in morph.bodies]
    still = list(fixed) if fixed is not None else [False] * len(masses)
    inv_m = [0.0 if f else 1.0 / m for (m, _, _), f in zip(masses, still)]
    inv_i = [0.0 if f else 1.0 / i for (_, i, _), f in zip(masses, still)]
    local_c = [c for _, _, c in masses]
    cx, cy, ang = [], [], []
    for (x, y, a), (lcx, lcy) in zip(poses, local_c):
        c, s = math.cos(a), math.sin(a)
        cx.append(x + c * lcx - s * lcy)
        cy.append(y + s * lcx + c * lcy)
        ang.append(a)
    joints = morph.joints
    states = []  # the limit state Box2D fixes at the start of the step
    for spec in joints:
        angle = ang[spec.body_b] - ang[spec.body_a] - spec.reference_angle
        states.append(-1 if angle <= spec.lower else (1 if angle >= spec.upper else 0))
    contact_points = []  # (body, local vertex relative to the centre of mass)
    if ground_y is not None and resting is not None:
        for i, rest in enumerate(resting):
            if not rest:
                continue
            c, s = math.cos(ang[i]), math.sin(ang[i])
            local = [(vx - local_c[i][0], vy - local_c[i][1])
                     for vx, vy in np.asarray(morph.bodies[i].vertices, dtype=np.float64).tolist()]
            local.sort(key=lambda v, c=c, s=s: s * v[0] + c * v[1])
            contact_points.extend((i, v) for v in local[:2])
    order = _box2d_island_joint_order(morph)
    slop, lin_ok, ang_ok = (0.0, 1e-9, 1e-9) if exact else (_B2_ANGULAR_SLOP, _B2_LINEAR_SLOP, _B2_ANGULAR_SLOP)
    for _ in range(500 if exact else _B2_POSITION_ITERATIONS):
        ok = True
        min_separation = 0.0
        for i, (lx, ly) in contact_points:
            c, s = math.cos(ang[i]), math.sin(ang[i])
            rx, ry = c * lx - s * ly, s * lx + c * ly
            separation = cy[i] + ry - ground_y - 2 * _B2_POLYGON_RADIUS
            min_separation = min(min_separation, separation)
            corr = min(max(_B2_BAUMGARTE * (separation + _B2_LINEAR_SLOP), -_B2_MAX_LINEAR_CORRECTION), 0.0)
            k = inv_m[i] + inv_i[i] * rx * rx  # normal (0, 1): cross(r, n) = rx
            if k > 0.0:
                impulse = -corr / k
                cy[i] += inv_m[i] * impulse
                ang[i] += inv_i[i] * rx * impulse
        ok = min_separation >= -3.0 * _B2_LINEAR_SLOP
        for j in order:
            spec, state = joints[j], states[j]
            a, b = spec.body_a, spec.body_b
            ma, mb, ia, ib = inv_m[a], inv_m[b], inv_i[a], inv_i[b]
            angular_error = 0.0
            if state != 0:
                c_ = ang[b] - ang[a] - spec.reference_angle
                if state < 0:
                    c_ -= spec.lower
                    angular_error = -c_
                    c_ = min(max(c_ + slop, -_B2_MAX_ANGULAR_CORRECTION), 0.0)
                else:
                    c_ -= spec.upper
                    angular_error = c_
                    c_ = min(max(c_ - slop, 0.0), _B2_MAX_ANGULAR_CORRECTION)
                impulse = -c_ / (ia + ib) if ia + ib > 0.0 else 0.0
                ang[a] -= ia * impulse
                ang[b] += ib * impulse
            ca, sa = math.cos(ang[a]), math.sin(ang[a])
            cb, sb = math.cos(ang[b]), math.sin(ang[b])
            lax, lay = spec.anchor_a[0] - local_c[a][0], spec.anchor_a[1] - local_c[a][1]
            lbx, lby = spec.anchor_b[0] - local_c[b][0], spec.anchor_b[1] - local_c[b][1]
            rax, ray = ca * lax - sa * lay, sa * lax + ca * lay
            rbx, rby = cb * lbx - sb * lby, sb * lbx + cb * lby
            ex = cx[b] + rbx - cx[a] - rax
            ey = cy[b] + rby - cy[a] - ray
            position_error = math.hypot(ex, ey)
            k11 = ma + mb + ia * ray * ray + ib * rby * rby
            k12 = -ia * rax * ray - ib * rbx * rby
            k22 = ma + mb + ia * rax * rax + ib * rbx * rbx
            det = k11 * k22 - k12 * k12
            det = 1.0 / det if det != 0.0 else 0.0
            px = -det * (k22 * ex - k12 * ey)
            py = -det * (k11 * ey - k12 * ex)
            cx[a] -= ma * px
            cy[a] -= ma * py
            ang[a] -= ia * (rax * py - ray * px)
            cx[b] += mb * px
            cy[b] += mb * py
            ang[b] += ib * (rbx * py - rby * px)
            ok = ok and position_error <= lin_ok and angular_error <= ang_ok
        if ok:
            break
    out = []
    for i, (lcx, lcy) in enumerate(local_c):
        c, s = math.cos(ang[i]), math.sin(ang[i])
        out.append((cx[i] - (c * lcx - s * lcy), cy[i] - (s * lcx + c * lcy), ang[i]))
    return out


#: Box2D's time-of-impact target (core shapes this far apart) and where its TOI position
#: solve leaves a polygon resting on an edge (``2 x b2_polygonRadius - b2_linearSlop``)
_B2_TOI_TARGET = 0.005
_B2_TOI_REST = 0.015


def _box2d_toi_stop(morph, start, end, track) -> list[tuple[float, float, float]]:
    """Box2D's continuous collision for the snap of the first step: a body whose move from
    ``start`` to ``end`` (poses of the origins; Box2D sweeps the centre of mass and the angle
    linearly) would bring it closer to the ground than the TOI target stops at the time of
    impact, and the TOI position solve lifts it to rest :data:`_B2_TOI_REST` above the ground.
    The ground is taken as the track's ground height under the body (the start pad is flat);
    other static geometry is not considered."""
    out = []
    for spec, (x0, y0, a0), (x1, y1, a1) in zip(morph.bodies, start, end):
        verts = np.asarray(spec.vertices, dtype=np.float64)
        _, _, (lcx, lcy) = _mass_properties(verts, float(spec.density))
        ground_y = float(np.interp(x1, track.ground[:, 0], track.ground[:, 1]))

        def pose(t, x0=x0, y0=y0, a0=a0, x1=x1, y1=y1, a1=a1, lcx=lcx, lcy=lcy):
            c0x = x0 + math.cos(a0) * lcx - math.sin(a0) * lcy
            c0y = y0 + math.sin(a0) * lcx + math.cos(a0) * lcy
            c1x = x1 + math.cos(a1) * lcx - math.sin(a1) * lcy
            c1y = y1 + math.sin(a1) * lcx + math.cos(a1) * lcy
            a = a0 + t * (a1 - a0)
            cx, cy = c0x + t * (c1x - c0x), c0y + t * (c1y - c0y)
            return (cx - (math.cos(a) * lcx - math.sin(a) * lcy),
                    cy - (math.sin(a) * lcx + math.cos(a) * lcy), a)

        def gap(p, verts=verts, ground_y=ground_y):
            c, s = math.cos(p[2]), math.sin(p[2])
            return float(min(p[1] + s * vx + c * vy for vx, vy in verts.tolist())) - ground_y

        if gap((x1, y1, a1)) >= _B2_TOI_TARGET:
            out.append((x1, y1, a1))
            continue
        lo, hi = 0.0, 1.0
        if gap((x0, y0, a0)) < _B2_TOI_TARGET:
            out.append((x1, y1, a1))  # touching from the start: no time of impact
            continue
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if gap(pose(mid)) < _B2_TOI_TARGET:
                hi = mid
            else:
                lo = mid
        px, py, pa = pose(lo)
        out.append((px, py + _B2_TOI_REST - gap((px, py, pa)), pa))
    return out


class PymunkWorld(PhysicsWorld):
    """A pymunk space built from a :class:`WorldDescription` (see ``backend.py`` and this
    module's docstring)."""

    name = "pymunk"

    def __init__(self, description: WorldDescription) -> None:
        super().__init__(description)
        self._dt = float(description.dt)
        self._substeps = int(SUBSTEPS)
        #: pymunk's own step; the reported pose is one of these ahead of the stored one
        self._h = self._dt / self._substeps
        space = pymunk.Space()
        space.gravity = (float(description.gravity[0]), float(description.gravity[1]))
        space.iterations = ITERATIONS
        space.collision_slop = COLLISION_SLOP
        space.collision_bias = COLLISION_BIAS
        space.damping = 1.0
        self._space = space
        self._paper = description.fidelity == "paper"
        self._add_static_geometry(description)
        self._add_walker(description)
        self._add_joints(description)
        self._add_contact_handlers(description)
        self._prepare_hull_probe(description)

    def _add_static_geometry(self, description: WorldDescription) -> None:
        """The ground and the obstacles: the description's exact shapes (the lidar sees them too)."""
        track, space = description.track, self._space
        static = space.static_body
        friction = math.sqrt(float(track.friction))
        # static elasticity 1: the product with a walker part's restitution is that restitution,
        # i.e. Box2D's max(r, 0) for static geometry of restitution 0
        static_filter = pymunk.ShapeFilter(categories=CATEGORY_GROUND, mask=_ALL)
        paper = self._paper
        shapes: list[pymunk.Shape] = []
        if paper:
            # the original's ground: one edge per segment, seams included (zero-length segments,
            # which Box2D never reports a contact or a ray hit for, are left out)
            pts = [(float(x), float(y)) for x, y in np.asarray(track.ground).tolist()]
            shapes.extend(pymunk.Segment(static, a, b, 0.0) for a, b in itertools.pairwise(pts) if a != b)
        else:
            runs = _merged_runs(track.ground)
            for i, (a, b) in enumerate(runs):
                segment = pymunk.Segment(static, a, b, 0.0)
                if len(runs) > 1:  # a bent ground: tell Chipmunk the neighbours (no seams, as a chain)
                    segment.set_neighbors(runs[i - 1][0] if i else a, runs[i + 1][1] if i + 1 < len(runs) else b)
                shapes.append(segment)
        shapes.extend(
            pymunk.Poly(static, [(float(x), float(y)) for x, y in ob.vertices.tolist()], radius=0.0)
            for ob in track.obstacles
        )
        for shape in shapes:
            shape.friction = friction
            shape.elasticity = 1.0
            shape.filter = static_filter
            shape.collision_type = _STATIC_TYPE
        space.add(*shapes)
        #: rays see the static categories only, never walker bodies
        self._ray_filter = pymunk.ShapeFilter(categories=_ALL, mask=CATEGORY_GROUND)
        #: cast rays through pymunk's C entry point (3x faster) when this pymunk build has it;
        #: ``Space.segment_query_first`` otherwise (same results)
        self._fast_rays = _lib is not None and hasattr(space, "_space")
        self._info = _ffi.new("cpSegmentQueryInfo *") if self._fast_rays else None


    def _add_walker(self, description: WorldDescription) -> None:
        """The walker's bodies: skinned polygons with Box2D's mass properties, at their spawn poses."""
        track, morph, space, paper = description.track, description.morphology, self._space, self._paper
        sx, sy = float(description.spawn[0]), float(description.spawn[1])
        poses = [(sx + float(b.offset[0]), sy + float(b.offset[1]), float(b.angle)) for b in morph.bodies]
        #: paper: the state reported after the first step (Box2D's), which pymunk does not step
        self._first_report: list[tuple[float, float, float, float, float, float]] | None = None
        if paper:
            # The original's pose has the legs off their anchors. Box2D's first step closes the
            # joints in its position iterations (no velocity) and its time-of-impact pass stops
            # the lower legs on the ground, leaving their knees open; the second step's position
            # iterations close those against the ground contacts (the knees bend). pymunk would
            # close all of it with real velocities: compute Box2D's result here, report the
            # first step's state after the first step, and let pymunk run from the second's.
            snapped = box2d_joint_snap(morph, poses)
            stopped = _box2d_toi_stop(morph, poses, snapped, track)
            resting = [a != b for a, b in zip(stopped, snapped)]
            ground_y = float(np.interp(sx, track.ground[:, 0], track.ground[:, 1]))
            fall = float(description.gravity[1]) * self._dt  # one step of gravity, at rest before
            self._first_report = [
                (x, y, a, 0.0, 0.0 if r else fall, 0.0) for (x, y, a), r in zip(stopped, resting)
            ]
            poses = box2d_joint_snap(morph, stopped, ground_y=ground_y, resting=resting)
        bodies: list[pymunk.Body] = []
        for i, spec in enumerate(morph.bodies):
            verts = np.asarray(spec.vertices, dtype=np.float64)
            mass, moment, cog = _mass_properties(verts, float(spec.density))
            body = pymunk.Body(mass, moment)
            body.center_of_gravity = cog
            body.angle = poses[i][2]
            body.position = poses[i][:2]
            poly = pymunk.Poly(body, [(float(x), float(y)) for x, y in verts.tolist()], radius=SKIN)
            poly.friction = math.sqrt(float(spec.friction))
            poly.elasticity = float(spec.restitution)
            poly.filter = pymunk.ShapeFilter(categories=int(spec.category), mask=int(spec.mask))
            poly.collision_type = _BODY_TYPE0 + i
            space.add(body, poly)
            bodies.append(body)
        self._bodies = bodies
        #: read body states through Chipmunk's getters (no Vec2d objects) when available
        self._fast_bodies = (
            self._fast_rays
            and all(hasattr(b, "_body") for b in bodies)
            and all(
                hasattr(_lib, f)
                for f in ("cpBodyGetPosition", "cpBodyGetVelocity", "cpBodyGetAngle",
                          "cpBodyGetAngularVelocity")
            )
        )
        self._hull_index = morph.hull
        self._hull = bodies[morph.hull]
        #: centre of mass of each body in its local frame (constant)
        self._cogs = [tuple(b.center_of_gravity) for b in bodies]


    def _add_joints(self, description: WorldDescription) -> None:
        """Each joint: a pivot, a rotary limit and a motor."""
        morph, space = description.morphology, self._space
        motors = []
        self._joint_bodies = []
        #: per joint: [limit, body a, body b, lower, upper, the max_bias last set]
        self._limits: list[list] = []
        #: per joint, its reference angle (the joint angle is b - a - reference)
        self._references = [float(spec.reference_angle) for spec in morph.joints]
        for spec in morph.joints:
            a, b = self._bodies[spec.body_a], self._bodies[spec.body_b]
            pivot = pymunk.PivotJoint(a, b, tuple(spec.anchor_a), tuple(spec.anchor_b))
            # limits on angle(b) - angle(a), i.e. shifted by the reference angle; a hair inside
            # the bounds: like Box2D, a joint exactly at a limit has it active
            lower = float(spec.lower) + float(spec.reference_angle)
            upper = float(spec.upper) + float(spec.reference_angle)
            limit = pymunk.RotaryLimitJoint(a, b, lower + _LIMIT_INSET, upper - _LIMIT_INSET)
            limit.error_bias = 0.0  # the correction speed is set per step (see _set_limit_bias)
            motor = pymunk.SimpleMotor(a, b, 0.0)
            motor.max_force = 0.0
            for c in (pivot, limit, motor):
                c.collide_bodies = False
            space.add(pivot, limit, motor)
            motors.append(motor)
            self._joint_bodies.append((spec.body_a, spec.body_b))
            self._limits.append([limit, a, b, lower, upper, None])
        self._motors = motors
        #: set motors and limits through Chipmunk's setters when available
        self._fast_joints = (
            self._fast_bodies
            and all(hasattr(c, "_constraint") for c in motors + [e[0] for e in self._limits])
            and all(
                hasattr(_lib, f)
                for f in ("cpSimpleMotorSetRate", "cpConstraintSetMaxForce", "cpConstraintSetMaxBias")
            )
        )
        self._sensor_bodies = [leg.contact_body for leg in morph.legs]


    def _add_contact_handlers(self, description: WorldDescription) -> None:
        """Contact counting of the walker's bodies against static geometry (the hull's hit, the legs' contacts)."""
        morph, space, paper = description.morphology, self._space, self._paper
        self._counts = [0] * len(self._bodies)
        self._hull_hit = False
        counts = self._counts
        hull_type = _BODY_TYPE0 + morph.hull

        # paper: the original's flags (set by any begin, cleared by any end) instead of counts
        add = 0 if paper else 1

        def begin(arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
            a, b = arbiter.shapes
            t = b.collision_type if a.collision_type == _STATIC_TYPE else a.collision_type
            if t >= _BODY_TYPE0:
                counts[t - _BODY_TYPE0] = counts[t - _BODY_TYPE0] * add + 1
                if t == hull_type:
                    self._hull_hit = True

        def separate(arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
            a, b = arbiter.shapes
            t = b.collision_type if a.collision_type == _STATIC_TYPE else a.collision_type
            if t >= _BODY_TYPE0 and counts[t - _BODY_TYPE0] > 0:
                counts[t - _BODY_TYPE0] = (counts[t - _BODY_TYPE0] - 1) * add

        space.on_collision(_STATIC_TYPE, None, begin=begin, separate=separate)


    def _prepare_hull_probe(self, description: WorldDescription) -> None:
        """The initial force, and the hull probe of :meth:`_hull_sinks_in` with its bounds."""
        track, morph = description.track, description.morphology
        fx, fy = description.initial_force
        if fx or fy:
            self._hull.apply_force_at_local_point((float(fx), float(fy)), self._hull.center_of_gravity)
        self._states: list[tuple[float, float, float, float, float, float]] | None = None
        #: the hull's polygon with a TOI_DISTANCE skin, posed by hand for _hull_sinks_in
        hull_spec = morph.bodies[morph.hull]
        self._hull_probe = pymunk.Poly(
            None, [(float(x), float(y)) for x, y in hull_spec.vertices.tolist()], radius=TOI_DISTANCE
        )
        self._hull_probe.filter = pymunk.ShapeFilter(
            categories=int(hull_spec.category), mask=int(hull_spec.mask)
        )
        self._hull_probe_hit: bool | None = None
        #: bounds for skipping the probe: the hull's reach around its origin, the ground's top,
        #: and the obstacles sorted by x_min: x_min, the running max of x_max, and y_max
        self._hull_reach = float(np.hypot(*hull_spec.vertices.T).max()) + TOI_DISTANCE
        self._ground_top = float(np.asarray(track.ground)[:, 1].max())
        spans = sorted(
            (float(o.vertices[:, 0].min()), float(o.vertices[:, 0].max()), float(o.vertices[:, 1].max()))
            for o in track.obstacles
        )
        self._obstacle_spans = (
            [sp[0] for sp in spans],
            list(itertools.accumulate((sp[1] for sp in spans), max)),
            [sp[2] for sp in spans],
        )


    # -- reported pose (see the module docstring: Box2D's order) ------------------------------
    def _raw_state(self, i: int) -> tuple[float, float, float, float, float, float]:
        """Body ``i``'s stored ``(x, y, angle, vx, vy, omega)`` (origin, centre-of-mass velocity)."""
        if self._fast_bodies:
            cb = self._bodies[i]._body
            p = _lib.cpBodyGetPosition(cb)
            v = _lib.cpBodyGetVelocity(cb)
            return (p.x, p.y, _lib.cpBodyGetAngle(cb), v.x, v.y, _lib.cpBodyGetAngularVelocity(cb))
        body = self._bodies[i]
        x, y = body.position
        vx, vy = body.velocity
        return (x, y, body.angle, vx, vy, body.angular_velocity)

    def _state(self, i: int) -> tuple[float, float, float, float, float, float]:
        """Body ``i``'s reported state: its origin and angle at the start of the next step, and
        its velocities."""
        x, y, a0, vx, vy, w = self._raw_state(i)
        dt = self._h
        cx, cy = self._cogs[i]
        a1 = a0 + w * dt
        if cx == 0.0 and cy == 0.0:
            return (x + vx * dt, y + vy * dt, a1, vx, vy, w)
        c0, s0 = math.cos(a0), math.sin(a0)
        c1, s1 = math.cos(a1), math.sin(a1)
        # world centre of mass now, moved by v dt, minus the rotated local centre of mass
        gx = x + c0 * cx - s0 * cy + vx * dt
        gy = y + s0 * cx + c0 * cy + vy * dt
        return (gx - (c1 * cx - s1 * cy), gy - (s1 * cx + c1 * cy), a1, vx, vy, w)

    def _all_states(self) -> list[tuple[float, float, float, float, float, float]]:
        states = self._states
        if states is None:
            states = self._states = [self._state(i) for i in range(len(self._bodies))]
        return states

    # -- hot path -------------------------------------------------------------------------------
    def step(self, motor_speeds: Sequence[float], max_torques: Sequence[float]) -> None:
        if self._first_report is not None:
            # paper: the first step is Box2D's, computed at construction (see __init__); the
            # motors, the initial force and pymunk's own first step act at the next call
            self._states = self._first_report
            self._first_report = None
            self._hull_hit = False
            self._hull_probe_hit = None
            for i in self._sensor_bodies:  # the legs the first step left on the ground
                shape = next(iter(self._bodies[i].shapes))
                touching = any(q.shape.collision_type == _STATIC_TYPE for q in self._space.shape_query(shape))
                self._counts[i] = 1 if touching else 0
            return
        if self._fast_joints:  # Chipmunk's setters, without pymunk's attribute checks
            set_rate, set_force = _lib.cpSimpleMotorSetRate, _lib.cpConstraintSetMaxForce
            for motor, speed, torque in zip(self._motors, motor_speeds, max_torques):
                c = motor._constraint
                set_rate(c, -float(speed))
                set_force(c, float(torque))
        else:
            for motor, speed, torque in zip(self._motors, motor_speeds, max_torques):
                motor.rate = -float(speed)
                motor.max_force = float(torque)
        self._hull_hit = False
        self._states = None
        self._hull_probe_hit = None
        space, h = self._space, self._h
        for _ in range(self._substeps):
            self._set_limit_bias(h)
            space.step(h)

    def _set_limit_bias(self, h: float) -> None:
        """Box2D-like limit correction: none within ``ANGULAR_SLOP`` of a limit (the limit still
        stops the joint), ``LIMIT_CORRECTION`` of the excess beyond it (at most
        ``MAX_ANGULAR_CORRECTION``) per step.

        pymunk's ``RotaryLimitJoint`` is active only while its limit is exceeded, and pushes the
        joint back at a real velocity proportional to the excess; left to that, a walker resting
        on its knee limits is pumped out of its rest and creeps. Here the limit's ``max_bias``
        (the cap on that velocity) is set before each step from the excess: a negligible but
        non-zero speed inside the slop (keeping the limit active), the Box2D correction beyond.
        """
        fast = self._fast_joints
        if fast:
            get_angle, set_max_bias = _lib.cpBodyGetAngle, _lib.cpConstraintSetMaxBias
        for entry in self._limits:
            limit, a, b, lower, upper, last = entry
            d = get_angle(b._body) - get_angle(a._body) if fast else b.angle - a.angle
            excess = lower - d if d < lower else (d - upper if d > upper else 0.0)
            if excess <= ANGULAR_SLOP:
                cap = _RESTING_BIAS
            else:
                cap = LIMIT_CORRECTION * min(excess - ANGULAR_SLOP, MAX_ANGULAR_CORRECTION) / h
            if cap != last:
                if fast:
                    set_max_bias(limit._constraint, cap)
                else:
                    limit.max_bias = cap
                entry[5] = cap

    def hull_state(self) -> tuple[float, float, float, float, float, float]:
        return self._all_states()[self._hull_index]

    def joint_states(self) -> list[float]:
        states = self._all_states()
        out = []
        for (ia, ib), ref in zip(self._joint_bodies, self._references):
            sa, sb = states[ia], states[ib]
            out.append(sb[2] - sa[2] - ref)
            out.append(sb[5] - sa[5])
        return out

    def leg_contacts(self) -> list[bool]:
        counts = self._counts
        return [counts[i] > 0 for i in self._sensor_bodies]

    def hull_contact(self) -> bool:
        if self._hull_hit or self._counts[self._hull_index] > 0:
            return True
        probe = self._hull_probe_hit
        if probe is None:
            probe = self._hull_probe_hit = self._hull_sinks_in()
        return probe

    def _static_top_near(self, x0: float, x1: float) -> float:
        """The highest static point with x in ``[x0, x1]`` (a bound: whole obstacles count)."""
        top = self._ground_top
        lefts, reach_right, tops = self._obstacle_spans
        i = bisect.bisect_left(reach_right, x0)  # every obstacle before i ends left of x0
        while i < len(lefts) and lefts[i] <= x1:
            top = max(top, tops[i])
            i += 1
        return top

    def _hull_sinks_in(self) -> bool:
        """Box2D's time-of-impact rule for the hull: whether, at the reported pose, the hull's
        polygon comes closer than ``TOI_DISTANCE`` to static geometry (Box2D stops it there and
        begins the contact within the step; pymunk would find it at the next step)."""
        x, y, a = self._all_states()[self._hull_index][:3]
        reach = self._hull_reach
        if y - reach > self._static_top_near(x - reach, x + reach):
            return False  # nothing static within reach of the hull: skip the query
        c, s = math.cos(a), math.sin(a)
        probe = self._hull_probe
        probe.update(pymunk.Transform(a=c, b=s, c=-s, d=c, tx=x, ty=y))
        return bool(self._space.shape_query(probe))

    def cast_rays(
        self, origin: tuple[float, float], offsets: Sequence[tuple[float, float]]
    ) -> list[float]:
        ox, oy = float(origin[0]), float(origin[1])
        flt = self._ray_filter
        out = []
        if self._fast_rays:
            # the same chipmunk call as Space.segment_query_first, minus the Python result objects
            query, space, info, null = _lib.cpSpaceSegmentQueryFirst, self._space._space, self._info, _ffi.NULL
            for dx, dy in offsets:
                hit = query(space, (ox, oy), (ox + dx, oy + dy), 0.0, flt, info)
                alpha = 1.0 if hit == null else info.alpha
                out.append(alpha if alpha > 0.0 else self._ray_from_inside(ox, oy, dx, dy))
            return out
        query = self._space.segment_query_first
        for dx, dy in offsets:
            hit = query((ox, oy), (ox + dx, oy + dy), 0.0, flt)
            alpha = 1.0 if hit is None else hit.alpha
            out.append(alpha if alpha > 0.0 else self._ray_from_inside(ox, oy, dx, dy))
        return out

    def _ray_from_inside(self, ox: float, oy: float, dx: float, dy: float) -> float:
        """A ray starting inside an obstacle: like Box2D, ignore the shapes that contain the
        origin (pymunk reports a hit at fraction 0 for them) and return the closest other hit."""
        space = self._space
        best = 1.0
        for hit in space.segment_query((ox, oy), (ox + dx, oy + dy), 0.0, self._ray_filter):
            if hit.alpha < best and hit.shape.point_query((ox, oy)).distance >= 0.0:
                best = hit.alpha
        return best

    # -- rendering and tests ----------------------------------------------------------------
    def body_poses(self) -> np.ndarray:
        return np.array([st[:3] for st in self._all_states()], dtype=np.float64)

    def set_body_state(
        self,
        index: int,
        position: tuple[float, float] | None = None,
        angle: float | None = None,
        velocity: tuple[float, float] | None = None,
        angular_velocity: float | None = None,
    ) -> None:
        body = self._bodies[index]
        x, y, a = self._all_states()[index][:3]
        if position is not None:
            x, y = float(position[0]), float(position[1])
        if angle is not None:
            a = float(angle)
        vx, vy = body.velocity if velocity is None else (float(velocity[0]), float(velocity[1]))
        w = body.angular_velocity if angular_velocity is None else float(angular_velocity)
        # store the pose one step back along the new velocity, so that the reported pose (one
        # step ahead, see _pose) is the requested one
        dt = self._h
        cx, cy = self._cogs[index]
        c1, s1 = math.cos(a), math.sin(a)
        gx = x + c1 * cx - s1 * cy - vx * dt
        gy = y + s1 * cx + c1 * cy - vy * dt
        a0 = a - w * dt
        c0, s0 = math.cos(a0), math.sin(a0)
        body.angle = a0  # the angle first: setting it turns the body about its centre of mass
        body.position = (gx - (c0 * cx - s0 * cy), gy - (s0 * cx + c0 * cy))
        body.velocity = (vx, vy)
        body.angular_velocity = w
        self._space.reindex_shapes_for_body(body)
        self._states = None
        self._hull_probe_hit = None

    def close(self) -> None:
        self._space = None
        self._bodies = []
        self._motors = []
