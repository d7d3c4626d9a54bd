"""Issue 31's deprecation paths: the names users imported before the redesign still work for
one release, each with a DeprecationWarning, and give the very objects of the new places."""

from __future__ import annotations

import importlib
import sys

import pytest


@pytest.mark.parametrize(("old", "new", "names"), [
    ("teacher_student_env.toy_profiles", "teacher_student_env.toy.profiles",
     ["SkillProfile", "ProfileDistribution", "PROFILES", "get_profile"]),
    ("teacher_student_env.envs.vector_toy", "teacher_student_env.toy.teacher_env",
     ["VectorToyTeacherEnv", "ToyTeacherEnv"]),
    ("teacher_student_env.vector_alp", "teacher_student_env.alp.vector", ["VectorNearestALP"]),
])
def test_an_old_module_warns_and_re_exports_the_new_objects(old, new, names):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=new.rsplit(".", 1)[0].replace(".", r"\.")):
        mod = importlib.import_module(old)
    target = importlib.import_module(new)
    for name in names:
        assert getattr(mod, name) is getattr(target, name)


def test_the_toy_and_alp_packages_export_what_the_old_modules_did():
    from teacher_student_env import alp, toy

    assert toy.ToyStudent.__module__ == "teacher_student_env.toy.student"
    assert toy.VectorToyStudent.__module__ == "teacher_student_env.toy.vector"
    assert (toy.UNLOCK_COUNT, toy.MASTERED_COUNT, toy.MAX_COUNT) == (75, 75, 100)
    assert toy.VectorToyTeacherEnv.__module__ == "teacher_student_env.toy.teacher_env"
    from teacher_student_env import VectorToyTeacherEnv
    from teacher_student_env.envs import ToyTeacherEnv

    assert VectorToyTeacherEnv is toy.VectorToyTeacherEnv and ToyTeacherEnv is toy.ToyTeacherEnv
    assert alp.NearestNeighbourALP.__module__ == "teacher_student_env.alp.nearest"
    assert alp.VectorNearestALP.__module__ == "teacher_student_env.alp.vector"


def test_the_aec_env_budget_has_the_loops_names():
    """Issue 31: the budget is ``max_episodes`` / ``max_steps`` in every view (the AEC env
    said ``max_student_episodes`` / ``max_student_steps``: deprecated for one release)."""
    from teacher_student_env import TeacherStudentEnv

    env = TeacherStudentEnv("teacher_student_env/PointMassReach-v0", max_episodes=3, max_steps=50)
    assert (env.max_episodes, env.max_steps) == (3, 50) == (env.loop.max_episodes, env.loop.max_steps)
    with pytest.warns(DeprecationWarning, match="max_episodes") as caught:
        old = TeacherStudentEnv("teacher_student_env/PointMassReach-v0", max_student_episodes=3)
    assert caught[0].filename == __file__ and old.max_episodes == 3
    with pytest.warns(DeprecationWarning, match="max_steps"):
        assert old.max_student_steps is None
    with pytest.raises(TypeError, match="not both"), pytest.warns(DeprecationWarning):
        TeacherStudentEnv("teacher_student_env/PointMassReach-v0", max_episodes=2, max_student_episodes=3)
