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

    def __init__(self, task_space, *, seed=None, reward_bounds=None, offset: float = 0.0, **kw):
        super().__init__(task_space, seed=seed, reward_bounds=reward_bounds, **kw)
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
        reg._entries.pop("corner", None)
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
    """A spec (issue 26's ``"plr"``): an entry point and keyword defaults, not a subclass; the
    caller's hyperparameters win, and the instance carries the spec's name."""
    reg = TeacherRegistry({"corner": CornerTeacher},
                          {"far": (CornerTeacher, {"offset": 1.0}),
                           "plr": ("baselines.plr:RobustPLR", "baselines.plr:PLR_DEFAULTS")})
    assert reg.names() == ["corner", "far", "plr"]
    far = reg.make("far", SPACE)
    assert type(far) is CornerTeacher and far.name == "far" and far.offset == 1.0
    assert reg.make("far", SPACE, offset=0.5).offset == 0.5
    assert reg.make("corner", SPACE).name == CornerTeacher.name
    d = reg.defaults("far")
    d["offset"] = 9.0
    assert reg.defaults("far") == {"offset": 1.0} and reg.defaults("corner") == {}
    assert reg.defaults("plr")["replay_prob"] == 0.85
    with pytest.raises(TypeError, match="defaults"):
        reg.register("bad", CornerTeacher, defaults=[1])
    reg.register("far", CornerTeacher, overwrite=True)  # re-registered without defaults
    assert reg.defaults("far") == {} and reg.make("far", SPACE).name == CornerTeacher.name
