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
  touching the ground and an obstacle at once stays in contact until it leaves both.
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

        self._add_static(world, track)
        # Rays see static geometry only: cast them in a second world that holds nothing else,
        # so that Box2D never reports the walker's own fixtures to the Python callback.
        self._ray_world = Box2D.b2World(gravity=(0.0, 0.0), doSleep=True)
        self._add_static(self._ray_world, track)

        sx, sy = float(description.spawn[0]), float(description.spawn[1])
        bodies = []
        for i, spec in enumerate(morph.bodies):
            body = world.CreateDynamicBody(
                position=(sx + spec.offset[0], sy + spec.offset[1]),
                angle=float(spec.angle),
                fixtures=Box2D.b2FixtureDef(
                    shape=Box2D.b2PolygonShape(vertices=[tuple(v) for v in spec.vertices.tolist()]),
                    density=spec.density,
                    friction=spec.friction,
                    restitution=spec.restitution,
                    categoryBits=spec.category,
                    maskBits=spec.mask,
                    userData=i,
                ),
            )
            bodies.append(body)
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
                        referenceAngle=0.0,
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

        self._contacts = _ContactCounter(len(bodies), morph.hull)
        world.contactListener = self._contacts
        self._ray = _ClosestHit()
        fx, fy = description.initial_force
        if fx or fy:
            self._hull.ApplyForceToCenter((float(fx), float(fy)), True)

    @staticmethod
    def _add_static(world, track) -> None:
        """The ground (one chain shape) and the obstacles (one static body of polygons)."""
        ground = world.CreateStaticBody()
        ground.CreateFixture(
            Box2D.b2FixtureDef(
                shape=Box2D.b2ChainShape(vertices_chain=[tuple(p) for p in track.ground.tolist()]),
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

    # -- hot path -------------------------------------------------------------------------
    def step(self, motor_speeds: Sequence[float], max_torques: Sequence[float]) -> None:
        for joint, speed, torque in zip(self._joints, motor_speeds, max_torques):
            joint.motorSpeed = speed
            joint.maxMotorTorque = torque
        contacts = self._contacts
        contacts.hull_hit = False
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
