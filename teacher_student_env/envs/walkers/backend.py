"""THE CONTRACT between the walker env and its physics backends (Box2D, pymunk, ...).

A backend is a subclass of :class:`PhysicsWorld` in its own module (the only module that
imports its engine), listed in :data:`BACKENDS`. The env builds one world per episode from a
:class:`WorldDescription` (plain data from ``tracks.py`` and ``bodies.py``), then calls
:meth:`PhysicsWorld.step` once per env step and reads the sensors. The env alone computes the
observation normalisation, the reward, the termination and the info; a backend never does.

Units and conventions (every backend must follow them)
------------------------------------------------------
- Length in world units (1 unit = 30 pixels; ``tracks.SCALE``), time in seconds, mass =
  density x area, gravity ``(0, -10)`` units/s^2, one step = ``1 / 50`` s.
- x to the right (the walking direction), y up; angles in radians, counter-clockwise positive.
- A body's *position* is the origin of its local frame (the frame of ``BodySpec.vertices``),
  not its centre of mass; its *linear velocity* is the velocity of its centre of mass (as in
  Box2D and pymunk); angular velocity in rad/s.
- A joint's *angle* is ``angle(body_b) - angle(body_a) - reference_angle`` (the joint spec's
  reference angle: the hips' is their upper leg's spawn angle, -0.05 or +0.05, as pybox2d sets
  it in the original and gymnasium; the knees' is 0), its *speed* ``omega(body_b) -
  omega(body_a)``. Its motor drives the speed towards the given target with at most the given
  torque; limits keep ``lower <= angle <= upper`` (relative to the reference angle).
- Collisions: only categories in each other's masks collide (walker bodies collide with the
  ground and the obstacles, never with each other). The ground polyline is a chain of static
  edges; each obstacle is one static convex polygon. All static geometry has friction
  ``track.friction`` and restitution 0.
- Contacts: a leg's contact is ``True`` when its ``contact_body`` touches static geometry
  (ground or obstacle) after the step. The hull contact is ``True`` when the hull touched static
  geometry at any time during the last step or touches it after it.
- Rays see static geometry only (never walker bodies). A ray's reading is the fraction in
  ``[0, 1]`` of the segment ``origin -> origin + offset`` before its *closest* hit, 1.0 if none.
- ``description.initial_force`` acts on the hull's centre of mass during the first step only.
- ``description.fidelity == "paper"``: build and sense as the original did where the engine
  allows it: static geometry as one body per obstacle then one edge body per ground segment
  (no chain), the hull created before the legs, a leg contact flag set when any contact begins
  and cleared when any ends (the original's listener, not a count), and rays ending at the
  first static fixture the engine reports (not necessarily the closest). A backend that cannot
  reproduce one of these says so in its docstring.

Backends are looked up by name with :func:`get_backend`; the registry :data:`BACKENDS` maps a
name to ``"module:ClassName"``, imported on first use.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .bodies import Morphology
from .tracks import FPS, Track

__all__ = ["BACKENDS", "PhysicsWorld", "WorldDescription", "backend_names", "get_backend"]

#: backend name -> "module:class" (a read-only mapping; add a backend by adding a line here)
BACKENDS = MappingProxyType(
    {
        "box2d": "teacher_student_env.envs.walkers.box2d_backend:Box2DWorld",
        "pymunk": "teacher_student_env.envs.walkers.pymunk_backend:PymunkWorld",
    }
)

_EXTRAS = {"box2d": "box2d", "pymunk": "pymunk"}


@dataclass(frozen=True)
class WorldDescription:
    """Everything a backend needs to build a world (plain data, no engine types).

    Attributes:
        track: the terrain and obstacles (``tracks.Track``).
        morphology: the walker (``bodies.Morphology``).
        spawn: world position of the hull's origin at spawn; body ``i`` starts at
            ``spawn + bodies[i].offset`` with angle ``bodies[i].angle``, at rest.
        initial_force: force ``(fx, fy)`` on the hull's centre of mass during the first step.
        gravity: ``(gx, gy)``, world units/s^2.
        dt: seconds per step.
        fidelity: ``"default"`` or ``"paper"`` (see the module docstring).
    """

    track: Track
    morphology: Morphology
    spawn: tuple[float, float]
    initial_force: tuple[float, float] = (0.0, 0.0)
    gravity: tuple[float, float] = (0.0, -10.0)
    dt: float = 1.0 / FPS
    fidelity: str = "default"


class PhysicsWorld(ABC):
    """One simulated episode's world, built from a :class:`WorldDescription` in ``__init__``.

    Indices: bodies follow ``morphology.bodies``, joints ``morphology.joints``, legs
    ``morphology.legs``. Methods are called on the hot path once per step: keep them lean
    (return Python floats and lists, avoid per-call allocations of engine objects).
    """

    #: the registry name of the backend, e.g. ``"box2d"``
    name: str = "abstract"

    def __init__(self, description: WorldDescription) -> None:
        self.description = description

    @abstractmethod
    def step(self, motor_speeds: Sequence[float], max_torques: Sequence[float]) -> None:
        """Set each joint's motor target speed (rad/s, signed) and maximum torque (>= 0), then
        advance the world by ``description.dt`` seconds."""

    @abstractmethod
    def hull_state(self) -> tuple[float, float, float, float, float, float]:
        """``(x, y, angle, vx, vy, omega)`` of the hull (position of its origin, velocity of its
        centre of mass)."""

    @abstractmethod
    def joint_states(self) -> list[float]:
        """``[angle_0, speed_0, angle_1, speed_1, ...]`` for every joint, in joint order."""

    @abstractmethod
    def leg_contacts(self) -> list[bool]:
        """Per leg, whether its contact body touches the ground or an obstacle now."""

    @abstractmethod
    def hull_contact(self) -> bool:
        """Whether the hull touched the ground or an obstacle during the last step, or does now."""

    @abstractmethod
    def cast_rays(
        self, origin: tuple[float, float], offsets: Sequence[tuple[float, float]]
    ) -> list[float]:
        """For each offset, the fraction in ``[0, 1]`` of the segment ``origin ->
        origin + offset`` before the closest static hit (1.0 if none; paper fidelity: the first
        static hit the engine reports)."""

    @abstractmethod
    def body_poses(self) -> np.ndarray:
        """``(n_bodies, 3)`` float64 array of ``(x, y, angle)`` per body (rendering)."""

    @abstractmethod
    def set_body_state(
        self,
        index: int,
        position: tuple[float, float] | None = None,
        angle: float | None = None,
        velocity: tuple[float, float] | None = None,
        angular_velocity: float | None = None,
    ) -> None:
        """Test and debugging hook: teleport body ``index`` and/or set its velocities (``None``
        leaves a quantity unchanged). Not used by the env itself."""

    def obstacle_contact(self) -> bool:
        """Whether any walker body touches an obstacle (not the ground) now. Optional (the
        replay checks of ``reference`` use it): a backend that cannot tell raises
        NotImplementedError."""
        raise NotImplementedError(f"the {self.name} backend does not report obstacle contacts")

    def close(self) -> None:
        """Release the engine's resources (the world is not used afterwards)."""


def backend_names() -> tuple[str, ...]:
    """The registered backend names."""
    return tuple(BACKENDS)


def get_backend(name: str) -> type[PhysicsWorld]:
    """The :class:`PhysicsWorld` subclass registered as ``name``.

    Raises ValueError for an unknown name (listing the allowed ones), ImportError naming the
    extra to install when the engine is missing.
    """
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}; got {name!r}")
    module_name, class_name = BACKENDS[name].split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise ValueError(
                f"backend {name!r} is registered but its module {module_name} is not available "
                "in this version"
            ) from None
        raise ImportError(
            f"the {name!r} backend needs {exc.name}: pip install "
            f"'teacher-student-env[{_EXTRAS.get(name, name)}]'"
        ) from exc
    return getattr(module, class_name)
