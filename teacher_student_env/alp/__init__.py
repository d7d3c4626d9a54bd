"""Absolute learning progress (ALP): the nearest earlier task's return, found fast.

==================  =================================================================
module              what
==================  =================================================================
``alp.nearest``     :class:`NearestNeighbourALP`, one history (a k-d tree; ALP-GMM, the
                    loop's ``"alp"`` teacher reward, the figures)
``alp.vector``      :class:`VectorNearestALP`, ``B`` histories at once (uniform grids;
                    the vectorised teacher envs)
``alp._numba``      the same grid search compiled (optional ``[fast]`` extra)
==================  =================================================================

ALP of a new pair (task ``p``, return ``r``) is ``|r - r_old|``, ``r_old`` the return of the
nearest earlier task (Euclidean; the first task gets 0). ``teacher_student_env.vector_alp``
still imports, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

from .nearest import NearestNeighbourALP
from .vector import VectorNearestALP

__all__ = ["NearestNeighbourALP", "VectorNearestALP"]
