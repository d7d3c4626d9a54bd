"""Stump Tracks (Portelas et al. 2019, Section 4.3): task ``(mu_h, delta_s)``.

``gymnasium.make("teacher_student_env/StumpTracks-v0", walker="default", backend="box2d")``.
The task is the mean stump height ``mu_h`` (terrain steps, default bounds ``[0, 3]``) and the
stump spacing ``delta_s`` (world units, default bounds ``[0, 6]``); see
:func:`~teacher_student_env.envs.walkers.tracks.stump_track` for the generation rule and
:mod:`~teacher_student_env.envs.walkers.walker_env` for observation, reward and termination.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .tracks import Track, stump_track
from .walker_env import WalkerTrackEnv

__all__ = ["StumpTracksEnv"]


class StumpTracksEnv(WalkerTrackEnv):
    """Stump Tracks; ``task_bounds`` may widen the space (e.g. ``[[0, 4], [0, 6]]``, the paper's
    unfeasibility study). Bounds must be non-negative."""

    default_bounds = ((0.0, 3.0), (0.0, 6.0))
    dim_names = ("stump_height", "stump_spacing")
    #: the paper's expert curriculum: from low stumps far apart to high stumps close together
    oracle_direction = (1.0, -1.0)

    @classmethod
    def easy_distribution(cls, task_space: Any) -> Any:
        """ACCEL's new levels: dcd's easy stump heights, [0, 0.4], any spacing
        (:func:`teacher_student_env.knowledge.stump_tracks_easy_distribution`)."""
        from ...knowledge import stump_tracks_easy_distribution

        return stump_tracks_easy_distribution(task_space)

    def _make_track(self, task: np.ndarray, rng: np.random.Generator) -> Track:
        return stump_track(task, rng, self.fidelity)
