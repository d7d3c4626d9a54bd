"""The Box2D physics backend (``pip install 'teacher-student-env[box2d]'``): the only module that
imports Box2D.

Implements :class:`~teacher_student_env.envs.walkers.backend.PhysicsWorld` (read its module
docstring for the contract). Choices specific to Box2D:

- solver iterations: 180 velocity and 60 position iterations per step (as gymnasium's
  BipedalWalker);
- the ground polyline is one static chain shape (no seams between its edges); all obstacles
  are convex polygon fixtures of one static body;
- walker fixtures carry their body index as ``userData``; static fixtures carry ``None``, which
  is how contacts tell them apart without touching the collision filter;
- lidar rays are cast in a second Box2D world holding only a copy of the static geometry, so
  the ray callback never sees (and never has to skip) the walker's own fixtures;
- contacts are counted per walker body in a contact listener (begin +1, end -1), so a body
  touching the ground and an obstacle at once stays in contact until it leaves both;
- axis-aligned boxes centred on their body (the legs) are made with ``SetAsBox``, as the
  original and gymnasium do (the same polygon, vertex order and centroid to the bit);
- joints get the spec's reference angle (the hips' -0.05 and +0.05, as pybox2d sets them in
  the original).

Paper fidelity (``description.fidelity == "paper"``) builds the world as the original did, so
that the same track and actions give the original's numbers: each obstacle a static body, then
each ground segment a static body with one edge shape (in the original's order), the hull
before the legs and the joints in leg order, a contact flag per body set by any beginning
contact and cleared by any ending one, and rays cast in the world itself, ending at the first
static fixture Box2D reports (the callback terminates the ray there, as the original's
``return 0``: for a ray crossing several fixtures that is the first one met in the broad-phase
tree's traversal, not necessarily the closest).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

try:
    import Box2D
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        "the Box2D walker backend needs the Box2D package: "
        "pip install 'teacher-student-env[box2d]'"
    ) from exc

import itertools

from .backend import PhysicsWorld, WorldDescription

__all__ = ["POSITION_ITERATIONS", "VELOCITY_ITERATIONS", "Box2DWorld"]

#: Box2D velocity solver iterations per step
VELOCITY_ITERATIONS: int = 6 * 30
#: Box2D position solver iterations per step
POSITION_ITERATIONS: int = 2 * 30


class _ContactCounter(Box2D.b2ContactListener):
    """Counts, per walker body, the static fixtures it touches; latches hull contacts."""

    def __init__(self, n_bodies: int, hull: int) -> None:
        super().__init__()
        self.counts = [0] * n_bodies
        self.hull = hull
        self.hull_hit = False

    def BeginContact(self, contact):
        i = contact.fixtureA.userData
        if i is None:
            i = contact.fixtureB.userData
            if i is None:
                return
        self.counts[i] += 1
        if i == self.hull:
            self.hull_hit = True

    def EndContact(self, contact):
        i = contact.fixtureA.userData
        if i is None:
            i = contact.fixtureB.userData
            if i is None:
                return
        if self.counts[i] > 0:
            self.counts[i] -= 1


class _ContactFlags(Box2D.b2ContactListener):
    """The original's listener: a body's flag is set when any of its contacts begins and
    cleared when any ends (so a body leaving one of two touching fixtures reads no contact);
    hull contacts latch for the episode."""

    def __init__(self, n_bodies: int, hull: int) -> None:
        super().__init__()
        self.counts = [0] * n_bodies  # 0 or 1: the flags, read as counts by Box2DWorld
        self.hull = hull
        self.hull_hit = False
        self.latched = False

    def BeginContact(self, contact):
        i = contact.fixtureA.userData
        if i is None:
            i = contact.fixtureB.userData
            if i is None:
                return
        self.counts[i] = 1
        if i == self.hull:
            self.hull_hit = self.latched = True

    def EndContact(self, contact):
        i = contact.fixtureA.userData
        if i is None:
            i = contact.fixtureB.userData
            if i is None:
                return
        self.counts[i] = 0


class _FirstReported(Box2D.b2RayCastCallback):
    """The original's lidar callback: skip walker fixtures (continue the ray unclipped), stop
    the ray at the first static fixture reported."""

    def __init__(self) -> None:
        super().__init__()
        self.fraction = 1.0

    def ReportFixture(self, fixture, point, normal, fraction):
        if fixture.userData is not None:
            return 1.0
        self.fraction = fraction
        return 0.0


def _polygon(vertices: np.ndarray):
    """A Box2D polygon: ``SetAsBox`` for an axis-aligned box centred on the origin (as the
    original's legs), ``Set`` (convex hull) otherwise."""
    v = np.asarray(vertices, dtype=np.float64)
    hx, hy = float(v[1, 0]), float(v[2, 1])
    box = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    if v.shape == (4, 2) and hx > 0 and hy > 0 and np.array_equal(v, box):
        return Box2D.b2PolygonShape(box=(hx, hy))
    return Box2D.b2PolygonShape(vertices=[tuple(p) for p in v.tolist()])


def _chain_points(ground: np.ndarray) -> list[tuple[float, float]]:
    """The ground polyline without points closer than Box2D's linear slop (0.005) to the one
    kept before them (a chain shape refuses them; a paper track repeats the start pad's end)."""
    pts: list[tuple[float, float]] = []
    for x, y in np.asarray(ground, dtype=np.float64).tolist():
        if pts and (x - pts[-1][0]) ** 2 + (y - pts[-1][1]) ** 2 <= 0.005**2:
            continue
        pts.append((x, y))
    return pts


class _ClosestHit(Box2D.b2RayCastCallback):
    """Ray callback keeping the closest hit (used in the static-only ray world)."""

    def __init__(self) -> None:
        super().__init__()
        self.fraction = 1.0

    def ReportFixture(self, fixture, point, normal, fraction):
        self.fraction = fraction
        return fraction  # clip the ray here: later reports are closer


class Box2DWorld(PhysicsWorld):
    """A Box2D world built from a :class:`WorldDescription` (see ``backend.py``)."""

    name = "box2d"

    def __init__(self, description: WorldDescription) -> None:
        super().__init__(description)
        track, morph = description.track, description.morphology
        self._dt = float(description.dt)
        world = Box2D.b2World(gravity=tuple(description.gravity), doSleep=True)
        self._world = world

        paper = description.fidelity == "paper"
        self._paper = paper
        if paper:
            self._add_static_paper(world, track)
            self._ray_world = world  # the original cast its rays in the world itself
        else:
            self._add_static(world, track)
            # Rays see static geometry only: cast them in a second world that holds nothing
            # else, so that Box2D never reports the walker's own fixtures to the Python callback.
            self._ray_world = Box2D.b2World(gravity=(0.0, 0.0), doSleep=True)
            self._add_static(self._ray_world, track)

        sx, sy = float(description.spawn[0]), float(description.spawn[1])
        bodies: list = [None] * len(morph.bodies)
        # paper: the hull first, then the legs (the original's order of creation, which sets
        # Box2D's body and proxy order, hence its solver order and its ray reports)
        order = list(range(len(morph.bodies)))
        if paper:
            order.remove(morph.hull)
            order.insert(0, morph.hull)
        for i in order:
            spec = morph.bodies[i]
            bodies[i] = world.CreateDynamicBody(
                position=(sx + spec.offset[0], sy + spec.offset[1]),
                angle=float(spec.angle),
                fixtures=Box2D.b2FixtureDef(
                    shape=_polygon(spec.vertices),
                    density=spec.density,
                    friction=spec.friction,
                    restitution=spec.restitution,
                    categoryBits=spec.category,
                    maskBits=spec.mask,
                    userData=i,
                ),
            )
        self._bodies = bodies
        self._hull = bodies[morph.hull]

        joints = []
        for spec in morph.joints:
            joints.append(
                world.CreateJoint(
                    Box2D.b2RevoluteJointDef(
                        bodyA=bodies[spec.body_a],
                        bodyB=bodies[spec.body_b],
                        localAnchorA=tuple(spec.anchor_a),
                        localAnchorB=tuple(spec.anchor_b),
                        referenceAngle=float(spec.reference_angle),
                        enableMotor=True,
                        enableLimit=True,
                        maxMotorTorque=0.0,
                        motorSpeed=0.0,
                        lowerAngle=spec.lower,
                        upperAngle=spec.upper,
                    )
                )
            )
        self._joints = joints
        self._sensor_bodies = [leg.contact_body for leg in morph.legs]

        listener = _ContactFlags if paper else _ContactCounter
        self._contacts = listener(len(bodies), morph.hull)
        world.contactListener = self._contacts
        self._ray = _FirstReported() if paper else _ClosestHit()
        fx, fy = description.initial_force
        if fx or fy:
            self._hull.ApplyForceToCenter((float(fx), float(fy)), True)

    @staticmethod
    def _add_static(world, track) -> None:
        """The ground (one chain shape) and the obstacles (one static body of polygons)."""
        ground = world.CreateStaticBody()
        ground.CreateFixture(
            Box2D.b2FixtureDef(
                shape=Box2D.b2ChainShape(vertices_chain=_chain_points(track.ground)),
                friction=track.friction,
                restitution=0.0,
                categoryBits=0x0001,
                maskBits=0xFFFF,
            )
        )
        if track.obstacles:
            obstacles = world.CreateStaticBody()
            for ob in track.obstacles:
                obstacles.CreateFixture(
                    Box2D.b2FixtureDef(
                        shape=Box2D.b2PolygonShape(vertices=[tuple(v) for v in ob.vertices.tolist()]),
                        friction=track.friction,
                        restitution=0.0,
                        categoryBits=0x0001,
                        maskBits=0xFFFF,
                    )
                )

    @staticmethod
    def _add_static_paper(world, track) -> None:
        """The original's static bodies: one per obstacle (left to right), then one per ground
        segment, each with one edge shape (zero-length segments included, as it made them)."""
        for ob in track.obstacles:
            world.CreateStaticBody(
                fixtures=Box2D.b2FixtureDef(
                    shape=Box2D.b2PolygonShape(vertices=[tuple(v) for v in ob.vertices.tolist()]),
                    friction=track.friction,
                    categoryBits=0x0001,
                )
            )
        pts = [tuple(p) for p in track.ground.tolist()]
        for a, b in itertools.pairwise(pts):
            world.CreateStaticBody(
                fixtures=Box2D.b2FixtureDef(
                    shape=Box2D.b2EdgeShape(vertices=[a, b]),
                    friction=track.friction,
                    categoryBits=0x0001,
                )
            )

    # -- hot path -------------------------------------------------------------------------
    def step(self, motor_speeds: Sequence[float], max_torques: Sequence[float]) -> None:
        for joint, speed, torque in zip(self._joints, motor_speeds, max_torques):
            joint.motorSpeed = speed
            joint.maxMotorTorque = torque
        contacts = self._contacts
        contacts.hull_hit = self._paper and contacts.latched
        self._world.Step(self._dt, VELOCITY_ITERATIONS, POSITION_ITERATIONS)

    def hull_state(self) -> tuple[float, float, float, float, float, float]:
        hull = self._hull
        x, y = hull.position
        vx, vy = hull.linearVelocity
        return (x, y, hull.angle, vx, vy, hull.angularVelocity)

    def joint_states(self) -> list[float]:
        out = []
        for joint in self._joints:
            out.append(joint.angle)
            out.append(joint.speed)
        return out

    def leg_contacts(self) -> list[bool]:
        counts = self._contacts.counts
        return [counts[i] > 0 for i in self._sensor_bodies]

    def hull_contact(self) -> bool:
        c = self._contacts
        return c.hull_hit or c.counts[c.hull] > 0

    def cast_rays(
        self, origin: tuple[float, float], offsets: Sequence[tuple[float, float]]
    ) -> list[float]:
        ray = self._ray
        cast = self._ray_world.RayCast
        ox, oy = origin
        out = []
        for dx, dy in offsets:
            ray.fraction = 1.0
            cast(ray, (ox, oy), (ox + dx, oy + dy))
            out.append(ray.fraction)
        return out

    # -- rendering and tests ----------------------------------------------------------------
    def body_poses(self) -> np.ndarray:
        return np.array([(b.position[0], b.position[1], b.angle) for b in self._bodies])

    def obstacle_contact(self) -> bool:
        """A touching contact between a walker body and a static polygon (the obstacles are
        polygons; the ground is edges or a chain), read from the world's contact list."""
        for c in self._world.contacts:
            if not c.touching:
                continue
            a, b = c.fixtureA, c.fixtureB
            for f, g in ((a, b), (b, a)):
                if f.body.type == Box2D.b2_staticBody and f.shape.type == Box2D.b2Shape.e_polygon \
                        and g.body.type != Box2D.b2_staticBody:
                    return True
        return False

    def set_body_state(
        self,
        index: int,
        position: tuple[float, float] | None = None,
        angle: float | None = None,
        velocity: tuple[float, float] | None = None,
        angular_velocity: float | None = None,
    ) -> None:
        body = self._bodies[index]
        if position is not None or angle is not None:
            pos = tuple(body.position) if position is None else (float(position[0]), float(position[1]))
            body.transform = (pos, body.angle if angle is None else float(angle))
        if velocity is not None:
            body.linearVelocity = (float(velocity[0]), float(velocity[1]))
        if angular_velocity is not None:
            body.angularVelocity = float(angular_velocity)
        body.awake = True

    def close(self) -> None:
        world = getattr(self, "_world", None)
        if world is not None:
            world.contactListener = None
            self._world = None
            self._ray_world = None
