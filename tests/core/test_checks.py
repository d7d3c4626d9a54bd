"""Argument checks live in one module (teacher_student_env.checks) and follow gymnasium:
TypeError for a wrong type, ValueError for a wrong value, the argument named in both."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from _views_helpers import PM_ID, short_point_mass

from baselines import ALPGMM, RIAC, OracleTeacher, RandomTeacher
from teacher_student_env import checks
from teacher_student_env.envs.policy_student import PolicyStudent
from teacher_student_env.envs.teacher_env import TeacherEnv
from teacher_student_env.envs.teacher_student import TeacherStudentEnv
from teacher_student_env.evaluation import TestSet
from teacher_student_env.spaces import make_task_space
from teacher_student_env.toy import ToyStudent, VectorToyStudent
from teacher_student_env.toy.teacher_env import ToyTeacherEnv, VectorToyTeacherEnv

ROOT = Path(__file__).resolve().parents[2]
SPACE = make_task_space([0.0, 0.0], [1.0, 1.0])

SEEDED = {
    "ToyStudent": lambda seed: ToyStudent(seed=seed),
    "VectorToyStudent": lambda seed: VectorToyStudent(num_students=2, seed=seed),
    "ToyTeacherEnv": lambda seed: ToyTeacherEnv(seed=seed),
    "VectorToyTeacherEnv": lambda seed: VectorToyTeacherEnv(2, seed=seed),
    "TeacherEnv": lambda seed: TeacherEnv(ToyStudent(), max_episodes=10, seed=seed),
    "TeacherStudentEnv": lambda seed: TeacherStudentEnv(short_point_mass, seed=seed),
    "PolicyStudent": lambda seed: PolicyStudent(PM_ID, lambda obs: np.zeros(2), seed=seed),
    "TestSet.uniform": lambda seed: TestSet.uniform(SPACE, n=3, seed=seed),
    "RandomTeacher": lambda seed: RandomTeacher(SPACE, seed=seed),
    "ALPGMM": lambda seed: ALPGMM(SPACE, seed=seed),
    "RIAC": lambda seed: RIAC(SPACE, seed=seed),
    "OracleTeacher": lambda seed: OracleTeacher(SPACE, seed=seed),
}


@pytest.mark.parametrize("name", sorted(SEEDED))
def test_every_seeded_object_checks_its_seed_the_same_way(name):
    make = SEEDED[name]
    for bad in (1.5, "3", True):
        with pytest.raises(TypeError, match="seed must be a non-negative int or None"):
            make(bad)
    with pytest.raises(ValueError, match="seed must be a non-negative int or None"):
        make(-1)
    make(0)
    make(np.int64(3))
    make(None)


def test_seed_check_is_written_once():
    """No module re-implements the seed or int checks inline: no ``isinstance(seed, int...)``
    outside checks.py, and no private ``_check_int`` / ``_check_seed`` helpers."""
    offenders = []
    for path in sorted((ROOT / "teacher_student_env").rglob("*.py")) + sorted(
            (ROOT / "baselines").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel == "teacher_student_env/checks.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "isinstance" and len(node.args) == 2
                    and isinstance(node.args[0], ast.Name) and node.args[0].id == "seed"
                    and "int" in ast.unparse(node.args[1])):
                offenders.append(f"{rel}:{node.lineno}: isinstance(seed, ...)")
            if isinstance(node, ast.FunctionDef) and node.name in {"_check_int", "_check_seed",
                                                                   "_check_pos_int"}:
                offenders.append(f"{rel}:{node.lineno}: {node.name}")
    assert offenders == []


def test_numeric_array_refuses_what_would_be_coerced():
    """``checks.numeric_array`` (issue 31: it was ``spaces._numeric_array``, imported across
    packages): numbers pass as float64; strings, bools and objects are a TypeError."""
    np.testing.assert_array_equal(checks.numeric_array([1, 2.5], "x"), [1.0, 2.5])
    assert checks.numeric_array(np.arange(3), "x").dtype == np.float64
    for bad in ("1.5", ["0.5"], [True, 0.5], [None], {"a": 1}):
        with pytest.raises(TypeError, match="x must be an array of numbers"):
            checks.numeric_array(bad, "x")


@pytest.mark.parametrize(
    "call, error",
    [
        (lambda: checks.check_int("k", 2.0, 1), TypeError),
        (lambda: checks.check_int("k", True, 0), TypeError),
        (lambda: checks.check_int("k", 0, 1), ValueError),
        (lambda: checks.check_int("k", 5, 1, 4), ValueError),
        (lambda: checks.check_float("x", "0.5", 0, 1), TypeError),
        (lambda: checks.check_float("x", float("nan"), 0, 1), ValueError),
        (lambda: checks.check_float("x", 0.0, 0, 1, lo_open=True), ValueError),
        (lambda: checks.check_int_range("k", "many", 1), TypeError),
        (lambda: checks.check_int_range("k", (3, 2), 1), ValueError),
        (lambda: checks.check_vector("v", ["a", "b"], 2), TypeError),
        (lambda: checks.check_vector("v", [1.0, 2.0, 3.0], 2), ValueError),
        (lambda: checks.check_choice("c", "z", ("a", "b")), ValueError),
    ],
)
def test_type_versus_value_errors(call, error):
    with pytest.raises(error, match=r"^(k|x|v|c)(\[\d\])? must"):
        call()


def test_checks_return_plain_values():
    assert type(checks.check_int("k", np.int32(3), 1)) is int
    assert checks.check_seed(np.uint8(7)) == 7 and checks.check_seed(None) is None
    with pytest.raises(TypeError, match="seed must be a non-negative int; got None"):
        checks.check_seed(None, allow_none=False)
    assert checks.check_float("x", np.float32(0.5), 0, 1) == 0.5
    assert checks.check_int_range("k", 4, 1) == (4, 4)
    assert checks.check_vector("v", 2, 3) == (2.0, 2.0, 2.0)
