"""Gymnasium ids of the library's environments (registered when the package is imported).

Entry points are strings, so registering imports no physics engine. Each id lives in the
``teacher_student_env/`` namespace: ``gymnasium.make("teacher_student_env/StumpTracks-v0")``
after ``import teacher_student_env`` (or ``gymnasium.make("teacher_student_env:teacher_student_env/StumpTracks-v0")``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS", "register_envs"]

#: id -> (entry point, extra keyword arguments of ``register``)
ENV_IDS: dict[str, tuple[str, dict]] = {
    "teacher_student_env/PointMassReach-v0": (
        "teacher_student_env.envs.point_mass:PointMassReachEnv",
        {},
    ),
    "teacher_student_env/PointMassGate-v0": (
        "teacher_student_env.envs.point_mass_gate:PointMassGateEnv",
        {"vector_entry_point": "teacher_student_env.envs.point_mass_gate_vector:PointMassGateVectorEnv"},
    ),
    "teacher_student_env/ToyTeacher-v0": (
        "teacher_student_env.toy.teacher_env:ToyTeacherEnv",
        {"vector_entry_point": "teacher_student_env.toy.teacher_env:VectorToyTeacherEnv"},
    ),
    "teacher_student_env/StumpTracks-v0": (
        "teacher_student_env.envs.walkers.stump_tracks:StumpTracksEnv",
        {"max_episode_steps": 2000,
         "vector_entry_point": "teacher_student_env.envs.parametric_vector:stump_tracks_vector"},  # the env also truncates itself at 2000 steps
    ),
    "teacher_student_env/HexagonTracks-v0": (
        "teacher_student_env.envs.walkers.hexagon_tracks:HexagonTracksEnv",
        {"max_episode_steps": 2000,
         "vector_entry_point": "teacher_student_env.envs.parametric_vector:hexagon_tracks_vector"},  # the env also truncates itself at 2000 steps
    ),
}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` that gymnasium does not know yet (idempotent)."""
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, **kwargs)
