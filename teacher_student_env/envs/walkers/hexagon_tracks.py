"""Hexagon Tracks (Portelas et al. 2019, Section 4.3 and Appendix C): a 12-D task.

``gymnasium.make("teacher_student_env/HexagonTracks-v0", walker="quadruped")`` (the paper
pairs it with the quadruped; every walker works). The task is 6 ``(dx, dy)`` offsets in terrain
steps, one per vertex of the default hexagon, default bounds ``[0, 4]`` each. Dims 1 and 11
(``dy`` of the two vertices on the ground) move nothing and only colour the obstacles: the
paper's two distractor dimensions. See
:func:`~teacher_student_env.envs.walkers.tracks.hexagon_track` for the generation rule, and
:func:`~teacher_student_env.envs.walkers.reference.original_hexagon_track` for the original's
track of a (task, seed) (pass it as ``reset(options={"track": ...})`` in ``fidelity="paper"``).
"""

from __future__ import annotations

import numpy as np

from .tracks import Track, hexagon_track
from .walker_env import WalkerTrackEnv

__all__ = ["HexagonTracksEnv"]


class HexagonTracksEnv(WalkerTrackEnv):
    """Hexagon Tracks; ``task_bounds`` is a ``(12, 2)`` override. Bounds must be non-negative."""

    default_bounds = tuple((0.0, 4.0) for _ in range(12))
    dim_names = tuple(f"{axis}{i}" for i in range(6) for axis in ("dx", "dy"))
    #: larger offsets make harder obstacles (the two colour dimensions change nothing)
    oracle_direction = (1.0,) * 12
    #: TeachMyAgent's initial distribution for Hexagon Tracks: variance 0.01 on [0, 4]
    knowledge_std_fraction = 0.025

    def _make_track(self, task: np.ndarray, rng: np.random.Generator) -> Track:
        return hexagon_track(task, rng, self.fidelity)
