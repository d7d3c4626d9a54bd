"""The paper's walker environments (Stump Tracks, Hexagon Tracks) over pluggable physics backends.

- ``tracks``: backend-neutral terrain and obstacles from (task, seed);
- ``bodies``: backend-neutral walker morphologies (``default``, ``short``, ``quadruped``);
- ``backend``: the contract a physics backend implements, and the backend registry;
- ``box2d_backend``: the Box2D backend (the only module importing Box2D);
- ``walker_env``, ``stump_tracks``, ``hexagon_tracks``: the gymnasium envs;
- ``rendering``: pygame drawing shared by every backend;
- ``reference``: replaying the original implementation's recorded rollouts (paper fidelity), its gaits
  and its tracks rebuilt from (task, seed).

Importing this package imports no physics engine.
"""

from .backend import BACKENDS, PhysicsWorld, WorldDescription, backend_names, get_backend
from .bodies import FIDELITIES, WALKERS, Morphology, make_morphology
from .tracks import Track, hexagon_track, make_track, stump_track

__all__ = [
    "BACKENDS",
    "FIDELITIES",
    "WALKERS",
    "Morphology",
    "PhysicsWorld",
    "Track",
    "WorldDescription",
    "backend_names",
    "get_backend",
    "hexagon_track",
    "make_morphology",
    "make_track",
    "stump_track",
]
