"""The teacher registry: built-in names, user teachers, lazy entries, errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import baselines
from baselines import TeacherRegistry
from teacher_student_env import Teacher, make_task_space
from teacher_student_env.serialization import from_json, to_json


class CornerTeacher(Teacher):
    """A user's teacher: always proposes the low corner shifted by ``offset``."""

    name = "corner"

    def __init__(self, task_space, *, seed=None, return_bounds=None, offset: float = 0.0, **kw):
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **kw)
        if not 0.0 <= offset <= 1.0:
            raise ValueError(f"offset must be in [0, 1]; got {offset}")
        self.offset = offset
        self.total = 0.0

    def _sample(self):
        return self.task_space.low + self.offset * (self.task_space.high - self.task_space.low)

    def _update(self, task, r):
        self.total += r

    def _get_state(self):
        return {"total": self.total}

    def _set_state(self, state):
        self.total = float(state["total"])


SPACE = make_task_space([0, 0], [2, 4])


def test_builtin_names():
    # other engineers may register more (e.g. rl-teacher); the five baselines are always there
    assert {"random", "oracle", "riac", "covar-gmm", "alp-gmm"} <= set(baselines.names())
    assert baselines.names() == sorted(baselines.names())


@pytest.mark.parametrize("name", ["random", "oracle", "riac", "covar-gmm", "alp-gmm"])
def test_make_builds_each_baseline(name):
    t = baselines.make(name, SPACE)
    assert isinstance(t, Teacher) and t.name == name and t.seed == 0
    task = t.sample_task()
    assert task.shape == (2,) and np.all(task >= SPACE.low) and np.all(task <= SPACE.high)
    t.update(task, 0.5)
    # same name, same seed: the same first tasks
    np.testing.assert_array_equal(
        baselines.make(name, SPACE, seed=4).sample_task(), baselines.make(name, SPACE, seed=4).sample_task()
    )


def test_make_passes_hyperparameters_and_normalises_names():
    t = baselines.make("ALP_GMM", SPACE, seed=1, fit_rate=100, random_task_ratio=0.3)
    assert t.fit_rate == 100 and t.random_task_ratio == 0.3 and t.seed == 1
    with pytest.raises(ValueError, match="bogus"):
        baselines.make("alp-gmm", SPACE, bogus=1)
    with pytest.raises(ValueError, match="fit_rate"):
        baselines.make("alp-gmm", SPACE, fit_rate=0)


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="alp-gmm.*riac|riac.*alp-gmm"):
        baselines.make("alp-gmn", SPACE)
    with pytest.raises(ValueError):
        baselines.make("", SPACE)


def test_user_subclass_works_like_a_baseline():
    reg = baselines.default_registry
    try:
        baselines.register("corner", CornerTeacher)
        assert "corner" in baselines.names()
        t = baselines.make("corner", SPACE, seed=3, offset=0.5)
        np.testing.assert_array_equal(t.sample_task(), [1.0, 2.0])
        t.update_many(t.sample_tasks(4), [1.0, 2.0, 3.0, 4.0])
        u = baselines.make("corner", SPACE, offset=0.5)
        u.load_state_dict(from_json(to_json(t.state_dict())))
        assert u.total == 10.0 and u.n_updates == 4
        with pytest.raises(ValueError, match="already registered"):
            baselines.register("corner", CornerTeacher)
        baselines.register("corner", CornerTeacher, overwrite=True)
    finally:
        if "corner" in reg:
            reg.unregister("corner")
    assert "corner" not in baselines.names()


def test_register_rejects_non_teachers():
    reg = TeacherRegistry()
    with pytest.raises(TypeError, match="Teacher"):
        reg.register("x", dict)
    with pytest.raises(ValueError, match="module:Class|module"):
        reg.register("x", "no_colon_here")
    assert reg.names() == []


def test_lazy_entries_import_on_first_use():
    reg = TeacherRegistry({"mine": "test_registry:CornerTeacher", "missing": "no_such_module_xyz:T"})
    assert reg.names() == ["mine", "missing"]
    assert reg.teacher_class("mine") is CornerTeacher
    assert reg.make("mine", SPACE, offset=1.0).sample_task().tolist() == [2.0, 4.0]
    with pytest.raises(ImportError, match="missing"):
        reg.make("missing", SPACE)
    reg.register("notteacher", "numpy:ndarray")
    with pytest.raises(TypeError, match="not a Teacher"):
        reg.teacher_class("notteacher")


def test_import_baselines_is_light():
    code = (
        "import sys, baselines; "
        "heavy = [m for m in ('torch', 'sklearn', 'baselines.alp_gmm', 'matplotlib') if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_variant_is_a_spec_with_keyword_defaults():
    """A spec (issue 26's ``"plr"``, issue 31's registry): an entry point and keyword
    defaults, not a subclass; the caller's hyperparameters win, and the instance carries the
    spec's name."""
    reg = TeacherRegistry()
    reg.register("corner", CornerTeacher)
    far_spec = reg.register("far", CornerTeacher, kwargs={"offset": 1.0}, paper="p", knowledge=("threshold",))
    reg.add(baselines.TeacherSpec("plr", "baselines.plr:RobustPLR", kwargs="baselines.plr:PLR_DEFAULTS"))
    assert reg.names() == ["corner", "far", "plr"] and reg.spec("FAR") is far_spec
    assert far_spec.is_variant and far_spec.knowledge == ("threshold",) and far_spec.class_name == "CornerTeacher"
    far = reg.make("far", SPACE)
    assert type(far) is CornerTeacher and far.name == "far" and far.offset == 1.0
    assert reg.make("far", SPACE, offset=0.5).offset == 0.5
    assert reg.make("corner", SPACE).name == CornerTeacher.name
    d = reg.defaults("far")
    d["offset"] = 9.0
    assert reg.defaults("far") == {"offset": 1.0} and reg.defaults("corner") == {}
    assert reg.defaults("plr")["replay_prob"] == 0.85
    with pytest.raises(TypeError, match="kwargs"):
        reg.register("bad", CornerTeacher, kwargs=[1])
    with pytest.raises(TypeError, match="knowledge"):
        reg.register("bad", CornerTeacher, knowledge="threshold")
    assert "bad" not in reg
    reg.register("far", CornerTeacher, overwrite=True)  # re-registered without defaults
    assert reg.defaults("far") == {} and reg.make("far", SPACE).name == CornerTeacher.name
    assert reg.unregister("far").name == "far" and "far" not in reg
    with pytest.raises(ValueError, match="unknown teacher"):
        reg.unregister("far")


def test_the_old_register_keywords_warn_and_still_work():
    """``register(..., cls=, defaults=)`` were the names before the specs: they keep working
    for one release, with a DeprecationWarning that points at the caller."""
    reg = TeacherRegistry()
    with pytest.warns(DeprecationWarning, match="defaults") as caught:
        reg.register("far", CornerTeacher, defaults={"offset": 1.0})
    assert caught[0].filename == __file__
    with pytest.warns(DeprecationWarning, match="cls"):
        reg.register("near", cls=CornerTeacher)
    assert reg.make("far", SPACE).offset == 1.0 and reg.make("near", SPACE).offset == 0.0
    with pytest.raises(TypeError, match="not both"), pytest.warns(DeprecationWarning):
        reg.register("x", CornerTeacher, kwargs={}, defaults={})
    try:
        with pytest.warns(DeprecationWarning, match="defaults") as caught:
            baselines.register("far-test", CornerTeacher, defaults={"offset": 1.0})
        assert caught[0].filename == __file__
        assert baselines.make("far-test", SPACE).offset == 1.0
    finally:
        baselines.default_registry.unregister("far-test")


def test_every_teacher_class_is_importable_from_baselines():
    """Issue 31: ``baselines.<Class>`` works for every built-in spec's entry point (it was
    a second hand-kept table; ``baselines.RLTeacher`` raised AttributeError)."""
    for s in baselines.BUILTIN_TEACHERS:
        if s.extra == "torch":
            pytest.importorskip("torch")
        assert getattr(baselines, s.class_name) is baselines.teacher_class(s.name)
    light = {s.class_name for s in baselines.BUILTIN_TEACHERS if not s.extra} | {"ACCEL"}
    heavy = {s.class_name for s in baselines.BUILTIN_TEACHERS if s.extra}
    assert light <= set(baselines.__all__) and not heavy & set(baselines.__all__)
    with pytest.raises(AttributeError, match="Nope"):
        baselines.Nope  # noqa: B018


def test_specs_declare_exactly_the_knowledge_their_constructors_take():
    """The teacher tables print each spec's ``knowledge``: it must be what the constructor
    takes among the knowledge parameters, so the tables cannot drift from the code."""
    from baselines.registry import BUILTIN_TEACHERS, KNOWLEDGE_PARAMETERS

    for s in BUILTIN_TEACHERS:
        if s.extra == "torch":
            pytest.importorskip("torch")
        params = set(baselines.teacher_class(s.name).param_names())
        assert set(s.knowledge) <= params, s.name
        assert set(s.knowledge) == params & set(KNOWLEDGE_PARAMETERS), s.name
        assert set(baselines.default_registry.defaults(s.name)) <= params, s.name


def test_the_teacher_tables_of_the_docs_are_generated_from_the_specs():
    """Issue 31: the README's and docs/teachers.md's teacher tables are
    ``baselines.teacher_table()`` (the hand-kept ones went stale: "Random, Oracle, RIAC,
    Covar-GMM, ALP-GMM" for 22 teachers). To refresh them after adding a teacher:
    ``python -c "from baselines.registry import replace_table, teacher_table; import pathlib; [p.write_text(replace_table(p.read_text(), teacher_table())) for p in map(pathlib.Path, ['README.md', 'docs/teachers.md'])]"``."""
    from pathlib import Path

    from baselines.registry import (
        BUILTIN_TEACHERS,
        TABLE_BEGIN,
        TABLE_END,
        replace_table,
        teacher_table,
    )

    root = Path(__file__).resolve().parents[2]
    table = teacher_table()
    assert all(f"| `{s.name}` |" in table for s in BUILTIN_TEACHERS)
    for rel in ("README.md", "docs/teachers.md"):
        text = (root / rel).read_text()
        assert TABLE_BEGIN in text and TABLE_END in text, rel
        assert replace_table(text, table) == text, f"{rel}: the teacher table is stale (see this test's docstring)"
    with pytest.raises(ValueError, match="markers"):
        replace_table("no table here", table)


def test_the_names_shown_in_the_docs_are_current():
    """The README's and teachers.md's ``baselines.names()`` comment: its first five names and
    its count are what the built-in registry gives."""
    from pathlib import Path

    from baselines.registry import BUILTIN_TEACHERS

    names = TeacherRegistry(BUILTIN_TEACHERS).names()
    shown = f"# {names[:5]!r}"[:-1] + f", ...] ({len(names)}, sorted)"
    root = Path(__file__).resolve().parents[2]
    for rel in ("README.md", "docs/teachers.md"):
        assert shown in (root / rel).read_text(), rel


def test_the_knowledge_arguments_come_in_one_order():
    """Issue 31: every teacher takes its knowledge arguments in the order of
    ``KNOWLEDGE_PARAMETERS`` (success threshold, failure threshold, initial, target, new-level
    distribution); CURROT and SPDL had the distributions before the threshold."""
    from baselines.registry import BUILTIN_TEACHERS, KNOWLEDGE_PARAMETERS

    for s in BUILTIN_TEACHERS:
        if s.extra == "torch":
            pytest.importorskip("torch")
        names = baselines.teacher_class(s.name).param_names()
        knowledge = [n for n in names if n in KNOWLEDGE_PARAMETERS and n != "direction"]
        assert knowledge == [k for k in KNOWLEDGE_PARAMETERS if k in knowledge], s.name
