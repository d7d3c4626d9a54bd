"""Issue 30: the RL teacher told the success threshold (``rl-teacher-mastery``) and its training
on returns mapped the same way (``return_map = "mastery"``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("torchrl")

import baselines
from baselines.rl_teacher import (
    MASTERY_CHECKPOINT,
    MASTERY_LEVEL,
    MasteryRLTeacher,
    RLTeacher,
    floored_mastery_returns,
    mastery_returns,
)
from baselines.rl_teacher_config import RLTeacherTrainingConfig, StudentFamily
from baselines.rl_teacher_students import StudentGroup, make_calibrated_block
from teacher_student_env import make_task_space
from teacher_student_env.toy import ToyStudent
from teacher_student_env.units import discounted

GATE = make_task_space([-4.0, 0.5], [4.0, 8.0])


def test_the_map_puts_the_threshold_at_the_toys_mastery_and_keeps_the_ends():
    u = np.array([-0.1, 0.0, 0.1, 0.2, 0.6, 1.0, 1.2])
    m = mastery_returns(u, 0.2)
    np.testing.assert_allclose(m[[1, 3, 5]], [0.0, MASTERY_LEVEL, 1.0])
    assert np.all(np.diff(m) > 0)  # monotone, continued linearly outside [0, 1]
    # the toy's own threshold: exactly the identity (its checkpoints' inputs do not move)
    np.testing.assert_array_equal(mastery_returns(u, MASTERY_LEVEL), u)
    for bad in (0.0, 1.0, -0.5, float("nan")):
        with pytest.raises(ValueError, match="success threshold"):
            mastery_returns(u, bad)


def test_the_teacher_sees_returns_mapped_by_the_declared_threshold():
    t = MasteryRLTeacher(GATE, seed=0, checkpoint="default", return_bounds=(0.0, 20.0),
                         success_threshold=4.0)
    for ret in (0.5, 4.0, 12.0):
        t.update(t.sample_task(), ret)
    # 0.5 / 20 = 0.025 -> 0.0956; the threshold -> 0.765; a wide gate's 12 -> 0.8825
    np.testing.assert_allclose(t.state_dict()["algorithm"]["returns"],
                               [0.025 * MASTERY_LEVEL / 0.2, MASTERY_LEVEL, 0.8825])


def test_without_a_threshold_it_is_the_rl_teacher_with_that_checkpoint():
    """``success_threshold=None``: the toy's scale, no remapping: the same tasks exactly as the
    default rl-teacher playing the same fixed share of uniform tasks (the checkpoint's is 0.5)."""
    student_a, student_b = ToyStudent(2, 6, seed=4), ToyStudent(2, 6, seed=4)
    a = RLTeacher(student_a.task_space, seed=9, max_episodes=500, random_task_ratio=0.25)
    b = MasteryRLTeacher(student_b.task_space, seed=9, max_episodes=500, random_task_ratio=0.25)
    assert RLTeacher(student_a.task_space).random_task_ratio == 0.5
    for _ in range(60):
        ta, tb = a.sample_task(), b.sample_task()
        np.testing.assert_array_equal(ta, tb)
        a.update(ta, student_a.run_episode(ta))
        b.update(tb, student_b.run_episode(tb))


def test_bad_thresholds_and_units_are_refused_by_name():
    with pytest.raises(ValueError, match="strictly inside return_bounds"):
        MasteryRLTeacher(GATE, checkpoint="default", return_bounds=(0.0, 20.0), success_threshold=25.0)
    with pytest.raises(ValueError, match="success_threshold"):
        MasteryRLTeacher(GATE, checkpoint="default", return_bounds=(0.0, 20.0), success_threshold=float("nan"))
    t = MasteryRLTeacher(GATE, seed=0, checkpoint="default", return_bounds=(0.0, 20.0),
                         success_threshold=4.0, success_threshold_unit=discounted(0.95))
    t.declare_units(returns="undiscounted", check=False)  # a student declaring other returns
    with pytest.raises(ValueError, match="success_threshold"):
        t.update(t.sample_task(), 3.0)
    assert t.n_updates == 0  # refused before anything was recorded


def _mastery_checkpoint(tmp_path):
    """A copy of the default checkpoint whose config says it was trained with the map."""
    import shutil

    from baselines.rl_teacher import DEFAULT_CHECKPOINT

    pt = tmp_path / "m.pt"
    shutil.copy(DEFAULT_CHECKPOINT, pt)
    cfg = json.loads(DEFAULT_CHECKPOINT.with_suffix(".json").read_text())
    cfg["return_map"] = "mastery"
    pt.with_suffix(".json").write_text(json.dumps(cfg))
    return pt


def test_a_mastery_checkpoint_refuses_the_plain_rl_teacher(tmp_path):
    pt = _mastery_checkpoint(tmp_path)
    with pytest.raises(ValueError, match="rl-teacher-mastery"):
        RLTeacher(GATE, checkpoint=str(pt))
    t = MasteryRLTeacher(GATE, checkpoint=str(pt), return_bounds=(0.0, 20.0), success_threshold=4.0)
    assert t.return_map == "mastery"
    bad = tmp_path / "b.pt"
    bad.write_bytes(pt.read_bytes())
    bad.with_suffix(".json").write_text(json.dumps({**json.loads(pt.with_suffix(".json").read_text()),
                                                    "return_map": "log"}))
    with pytest.raises(ValueError, match="return_map"):
        MasteryRLTeacher(GATE, checkpoint=str(bad))


def test_the_spec_declares_its_knowledge_and_the_run_builder_passes_the_threshold():
    s = baselines.spec("rl-teacher-mastery")
    assert s.knowledge == ("success_threshold", "target_distribution") and s.class_name == "MasteryRLTeacher"
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv
    from teacher_student_env.knowledge import teacher_params_for

    declared = PointMassGateEnv.teacher_defaults(GATE)
    params = teacher_params_for("rl-teacher-mastery", MasteryRLTeacher, declared, {})
    assert params["success_threshold"] == 4.0 and params["return_bounds"] == (0.0, 20.0)
    assert params["success_threshold_unit"] == discounted(0.95)
    assert params["target_distribution"] == declared["*"]["target_distribution"]
    # the plain RL teacher takes no threshold: its records do not move
    assert "success_threshold" not in teacher_params_for("rl-teacher", RLTeacher, declared, {})


@pytest.mark.skipif(not MASTERY_CHECKPOINT.is_file(), reason="no mastery checkpoint shipped")
def test_the_shipped_mastery_checkpoint_loads_and_restores_exactly():
    # the defaults: the default checkpoint (trained without the map) behind it
    default = baselines.make("rl-teacher-mastery", GATE, return_bounds=(0.0, 20.0), success_threshold=4.0)
    assert default.return_map == "bounds" and default.random_task_ratio == "adaptive"
    t = baselines.make("rl-teacher-mastery", GATE, seed=2, return_bounds=(0.0, 20.0),
                       success_threshold=4.0, max_episodes=2000, checkpoint="mastery")
    assert t.return_map == "mastery" and t.config["training"]["return_map"] == "mastery"
    rng = np.random.default_rng(0)
    for _ in range(20):
        t.update(t.sample_task(), float(rng.uniform(0, 15)))
    clone = baselines.make("rl-teacher-mastery", GATE, seed=99, return_bounds=(0.0, 20.0),
                           success_threshold=4.0, max_episodes=2000, checkpoint="mastery")
    clone.load_state_dict(t.state_dict())
    for _ in range(10):
        a, b = t.sample_task(), clone.sample_task()
        np.testing.assert_array_equal(a, b)
        r = float(rng.uniform(0, 15))
        t.update(a, r)
        clone.update(b, r)


# ---------------------------------------------------------------------- training side
def test_the_config_needs_a_threshold_for_every_non_toy_family_under_the_map():
    cal = {"family": "calibrated", "n_dims": 2}
    with pytest.raises(ValueError, match=r"students\[1\] have none"):
        RLTeacherTrainingConfig(return_map="mastery", students=({"family": "profiles"}, cal))
    with pytest.raises(ValueError, match="return_map"):
        RLTeacherTrainingConfig(return_map="clipped")
    with pytest.raises(ValueError, match="non-toy"):
        StudentFamily("profiles", success_threshold=0.5)
    with pytest.raises(ValueError, match="strictly inside"):
        StudentFamily("calibrated", return_bounds=(0.0, 20.0), success_threshold=20.0)
    c = RLTeacherTrainingConfig(return_map="mastery",
                                students=({"family": "profiles"}, {**cal, "success_threshold": 4.0}))
    assert RLTeacherTrainingConfig.from_dict(c.to_dict()) == c


def test_the_group_shows_the_policy_mapped_returns_and_rewards_the_mastered_share():
    factory = lambda num_students, seed: make_calibrated_block(
        num_students=num_students, seed=seed, n_dims=2, spread=0.0, success_threshold=4.0)
    kw = {"num_students": 4, "block_size": 4, "window": 4, "budget_range": (50, 50),
          "reward": "competence", "stagger": False, "return_bounds": (0.0, 20.0)}
    plain = StudentGroup(factory, rng=np.random.default_rng(0), **kw)
    mapped = StudentGroup(factory, rng=np.random.default_rng(0), success_threshold=4.0, **kw)
    a = np.tile([0.0, 0.9], (4, 1))  # central, wide gates: easy from the start
    rp, _ = plain.step(a)
    rm, _ = mapped.step(a)
    np.testing.assert_array_equal(rp, rm)  # the reward is the student's, not the map's
    u = plain.obs()["returns"][:, -1]
    np.testing.assert_allclose(mapped.obs()["returns"][:, -1], mastery_returns(u, 0.2), atol=1e-6)
    # the competence is the share of anchors whose expected return reaches the threshold
    blk = plain.blocks[0]
    c_thr = (4.0 - blk.params.return_low) / (blk.params.return_high - blk.params.return_low)
    np.testing.assert_allclose(blk.competence(), (blk.student.competence_grid >= c_thr).mean(axis=1))


def test_training_with_the_map_writes_it_into_the_checkpoint(tmp_path):
    from baselines.rl_teacher_training import train_rl_teacher

    cfg = RLTeacherTrainingConfig(
        return_map="mastery", total_steps=2048, num_students=32, window=4, hidden=8,
        rollout_len=8, minibatch_size=128, budget_range=(40, 80),
        students=({"family": "toy", "n_dims": 1, "cubes": [4]},
                  {"family": "calibrated", "n_dims": 1, "block_size": 8, "success_threshold": 4.0}))
    train_rl_teacher(cfg, checkpoint=str(tmp_path / "t.pt"), log=None)
    saved = json.loads((tmp_path / "t.json").read_text())
    assert saved["return_map"] == "mastery" and saved["training"]["return_map"] == "mastery"
    with pytest.raises(ValueError, match="rl-teacher-mastery"):
        baselines.make("rl-teacher", GATE, checkpoint=str(tmp_path / "t.pt"))
    t = baselines.make("rl-teacher-mastery", GATE, checkpoint=str(tmp_path / "t.pt"),
                       return_bounds=(0.0, 20.0), success_threshold=4.0)
    assert GATE.contains(t.sample_task().astype(np.float32))


def test_a_state_of_other_defaults_is_refused_not_continued_under_new_ones():
    """A state saved under earlier defaults (the trained checkpoint at 0.5; the fixed 0.25) does
    not load into a teacher built with the defaults (the adaptive share): it fails by name
    instead of silently continuing under another policy."""
    new = MasteryRLTeacher(GATE, seed=0, return_bounds=(0.0, 20.0), success_threshold=4.0)
    before = new.state_dict()
    for kwargs in ({"checkpoint": "mastery", "random_task_ratio": 0.5}, {"random_task_ratio": 0.25}):
        old = MasteryRLTeacher(GATE, seed=0, return_bounds=(0.0, 20.0), success_threshold=4.0,
                               **kwargs)
        old.update(old.sample_task(), 3.0)
        with pytest.raises(ValueError, match="random_task_ratio|checkpoint"):
            new.load_state_dict(old.state_dict())
    after = new.state_dict()
    assert after["params"] == before["params"] and after["n_updates"] == before["n_updates"] == 0
    assert after["algorithm"]["returns"].size == 0


# ---------------------------------------------------------------------- benchmark instruments
def test_the_ablation_variants_pin_what_they_name():
    """The registered ablations differ from the teacher in what their names say only: the
    earlier defaults (trained checkpoint at 0.5 uniform; fixed 0.25) stay buildable for their
    recorded rows."""
    pytest.importorskip("benchmarks.rl_teacher_ablations")
    import benchmarks.rl_teacher_ablations  # noqa: F401  (registers the variants)

    kw = {"return_bounds": (0.0, 20.0), "success_threshold": 4.0}
    base = baselines.make("rl-teacher-mastery", GATE, **kw)
    got = {name: baselines.make(name, GATE, **kw) for name in (
        "rl-teacher-mastery-trained", "rl-teacher-mastery-trained-checkpoint",
        "rl-teacher-mastery-ratio-0.5", "rl-teacher-mastery-default-checkpoint",
        "rl-teacher-mastery-fixed-0.25", "rl-teacher-mastery-adaptive")}
    assert (base.return_map, base.random_task_ratio, base.target_search_share) == ("bounds", "adaptive", 0.5)
    # the variants recorded before the target search pin uniform search, and nothing else
    assert got["rl-teacher-mastery-adaptive"].get_params() == {**base.get_params(), "target_search_share": 0.0}
    assert all(t.target_search_share == 0.0 for t in got.values())
    no_policy = baselines.make("rl-teacher-mastery-no-policy", GATE, **kw)
    assert (no_policy.random_task_ratio, no_policy.target_search_share) == (1.0, 0.25)
    assert (got["rl-teacher-mastery-fixed-0.25"].return_map,
            got["rl-teacher-mastery-fixed-0.25"].random_task_ratio) == ("bounds", 0.25)
    assert (got["rl-teacher-mastery-trained"].return_map, got["rl-teacher-mastery-trained"].random_task_ratio) == ("mastery", 0.5)
    assert got["rl-teacher-mastery-trained-checkpoint"].random_task_ratio == "adaptive"
    assert got["rl-teacher-mastery-trained-checkpoint"].return_map == "mastery"
    for name in ("rl-teacher-mastery-ratio-0.5", "rl-teacher-mastery-default-checkpoint"):
        assert (got[name].return_map, got[name].random_task_ratio) == ("bounds", 0.5)


def test_the_validation_table_chooses_the_highest_mean_over_the_draws():
    from benchmarks.rl_teacher_validation import table
    from teacher_student_env.experiments.toy_runs import ToyConfig

    configs = [("a", ToyConfig(n_dims=2, cubes_per_dim=5, episodes=100)),
               ("b", ToyConfig(n_dims=2, cubes_per_dim=7, episodes=100))]
    from dataclasses import asdict

    def rec(v, cid, value):
        c = dict(configs)[cid]
        return {"variant": v, "config": asdict(c), "seed": 0, "episode": c.episodes,
                "percent_mastered": value}

    records = [rec("random", "a", 10), rec("random", "b", 10), rec("alp-gmm", "a", 30),
               rec("alp-gmm", "b", 5), rec("x@0.1", "a", 50), rec("x@0.1", "b", 0),
               rec("x@0.5", "a", 20), rec("x@0.5", "b", 40)]
    text, chosen = table(records, configs)
    assert chosen == "x@0.5"  # mean 30 against 25; random and alp-gmm are not candidates
    assert "x@0.1: >= Random on 1/2, > ALP-GMM on 1/2" in text


def test_the_adaptive_share_searches_until_the_window_shows_learning():
    """The default share (``"adaptive"``): ``search_share`` while under ``learning_fraction`` of
    the window's mapped returns lie in (0, 0.765), ``exploit_share`` from then on; the snapshot
    reports the share in force; a fixed share stays fixed."""
    t = MasteryRLTeacher(GATE, seed=0, return_bounds=(0.0, 20.0), success_threshold=4.0,
                         max_episodes=100)
    assert t._uniform_share() == 0.5  # empty window: search
    for _ in range(16):
        t.update(t.sample_task(), 10.0)  # above the threshold: mastered, not being learned
    assert t._uniform_share() == 0.5 and t.snapshot()["random_task_ratio"] == 0.5
    for i in range(4):
        t.update(t.sample_task(), 2.0)  # scaled 0.1 -> mapped below 0.765: being learned
        assert t._uniform_share() == (0.2 if i == 3 else 0.5)  # 4 of 16 = a quarter
    assert t.snapshot()["random_task_ratio"] == 0.2
    assert t.random_task_ratio == "adaptive"  # the declared share is left as it was
    fixed = MasteryRLTeacher(GATE, seed=0, return_bounds=(0.0, 20.0), success_threshold=4.0,
                             random_task_ratio=0.25, search_share=0.9)
    for _ in range(16):
        fixed.update(fixed.sample_task(), 2.0)
    assert fixed._uniform_share() == 0.25


def test_the_adaptive_share_changes_the_tasks_as_declared():
    """The share in force is the one played: with search_share=1 every task of an empty or
    unpromising window is uniform (no policy call), and with exploit_share=0 and a window that
    shows learning none is (the same seed draws other tasks)."""
    kw = {"return_bounds": (0.0, 20.0), "success_threshold": 4.0, "max_episodes": 100}
    calls = []

    class Spy(MasteryRLTeacher):
        def _dist_params(self):
            calls.append(1)
            return super()._dist_params()

    t = Spy(GATE, seed=1, search_share=1.0, exploit_share=0.0, **kw)
    for _ in range(16):
        t.update(t.sample_task(), 10.0)
    assert calls == []  # all uniform while nothing reads as being learned
    for _ in range(16):
        t.update(t.sample_task(), 2.0)
    assert len(calls) >= 12  # once learning shows, the policy proposes (exploit_share 0)


@pytest.mark.parametrize("kwargs, name", [
    ({"random_task_ratio": "sometimes"}, "random_task_ratio"),
    ({"random_task_ratio": 1.5}, "random_task_ratio"),
    ({"search_share": -0.1}, "search_share"),
    ({"exploit_share": float("nan")}, "exploit_share"),
    ({"learning_fraction": 2.0}, "learning_fraction"),
])
def test_bad_shares_are_refused_by_name(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MasteryRLTeacher(GATE, return_bounds=(0.0, 20.0), success_threshold=4.0, **kwargs)


def test_the_validation_variants_name_fixed_and_adaptive_shares():
    from benchmarks.rl_teacher_validation import VARIANTS, parse_variants, variant_name

    assert variant_name("default", 0.25) == "default@0.25"
    assert variant_name("default", "adaptive") == "default@adaptive"
    assert variant_name("default", "adaptive", 0.5) == "default@adaptive+floor-0.5"
    assert ("default", "adaptive") in VARIANTS and ("default", "adaptive", 0.5) in VARIANTS
    assert parse_variants("default@adaptive+floor-0.25") == (("default", "adaptive", 0.25),)
    assert parse_variants("default@adaptive, mastery@0.5") == (("default", "adaptive"), ("mastery", 0.5))
    with pytest.raises(SystemExit, match="default@0.3"):
        parse_variants("default@0.3")
    # an ablation runs as registered; an unknown rl-teacher-mastery-* name is refused by name
    assert parse_variants("rl-teacher-mastery-target-search") == (("registered", "rl-teacher-mastery-target-search"),)
    with pytest.raises(SystemExit, match="rl-teacher-mastery-nope"):
        parse_variants("rl-teacher-mastery-nope")


# ---------------------------------------------------------------------- the failure floor
FLOOR_KW = {"return_bounds": (0.0, 20.0), "success_threshold": 4.0, "max_episodes": 200}


def test_the_floored_map_reads_failures_below_the_floor_as_nothing_learned():
    u = np.array([-0.1, 0.0, 0.03, 0.05, 0.1, 0.2, 0.6, 1.0])
    m = floored_mastery_returns(u, 0.2, 0.05)
    np.testing.assert_allclose(m[:4], 0.0)  # below the floor and at it: 0
    np.testing.assert_allclose(m[4], MASTERY_LEVEL * 0.05 / 0.15)  # linear from the floor
    np.testing.assert_allclose(m[5:], mastery_returns(u[5:], 0.2))  # above: unchanged
    np.testing.assert_allclose(floored_mastery_returns(u, 0.2, 0.0), np.maximum(mastery_returns(u, 0.2), 0))
    for bad in (-0.01, 0.2, 0.3):
        with pytest.raises(ValueError, match="failure floor"):
            floored_mastery_returns(u, 0.2, bad)


def test_the_failure_floor_is_the_quantile_of_the_failed_returns_and_rereads_the_window():
    """Failures at 0.6 (nothing learned) and 3.6 (nearly there; threshold 4): with the median as
    the floor, 0.6 reads 0, 3.6 reads as a task being learned, a success as before; without a
    floor 0.6 reads as being learned too. The window is re-read when the floor moves."""
    plain = MasteryRLTeacher(GATE, seed=0, **FLOOR_KW)
    t = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, **FLOOR_KW)
    assert t.failure_floor() == 0.0
    t.update(t.sample_task(), 3.6)  # one failure: the floor is its bin's lower edge
    assert t.failure_floor() == pytest.approx(0.18)
    for ret in (0.6, 0.6, 0.6, 10.0):
        t.update(t.sample_task(), ret)
        plain.update(plain.sample_task(), ret)
    assert t.failure_floor() == pytest.approx(0.03)  # 3 of 4 failures at 0.6 (scaled 0.03)
    got = t.state_dict()["algorithm"]["returns"]
    # the first 3.6 read 0 when it came (the floor was its own bin), now re-read under 0.03
    np.testing.assert_allclose(got, [MASTERY_LEVEL * (0.18 - 0.03) / (0.2 - 0.03), 0, 0, 0,
                                     mastery_returns(0.5, 0.2)])
    assert np.all(plain.state_dict()["algorithm"]["returns"][:3] > 0)  # no floor: "learning"
    assert t.snapshot()["failure_floor"] == pytest.approx(0.03)
    # the adaptive share reads the floored window: one of five being learned (< a quarter)
    assert t._uniform_share() == 0.5 and plain._uniform_share() == 0.2


def test_a_floored_batch_is_the_same_as_one_update_at_a_time_and_restores_exactly():
    rng = np.random.default_rng(3)
    a = MasteryRLTeacher(GATE, seed=5, failure_quantile=0.25, **FLOOR_KW)
    b = MasteryRLTeacher(GATE, seed=5, failure_quantile=0.25, **FLOOR_KW)
    for _ in range(6):
        tasks = a.sample_tasks(7)
        b.sample_tasks(7)
        rets = rng.choice([0.5, 0.7, 2.0, 3.7, 9.0], size=7)
        a.update_many(tasks, rets)
        for x, r in zip(tasks, rets):
            b.update(x, float(r))
    sa, sb = a.state_dict(), b.state_dict()
    for key in ("returns", "scaled_returns", "failure_counts"):
        np.testing.assert_allclose(sa["algorithm"][key], sb["algorithm"][key], rtol=0, atol=1e-12)
    c = MasteryRLTeacher(GATE, seed=99, failure_quantile=0.25, **FLOOR_KW)
    c.load_state_dict(json.loads(json.dumps(sa, default=lambda v: v.tolist())))
    for _ in range(20):
        x, y = a.sample_task(), c.sample_task()
        np.testing.assert_array_equal(x, y)
        r = float(rng.choice([0.5, 3.7, 9.0]))
        a.update(x, r)
        c.update(y, r)
    assert a.failure_floor() == c.failure_floor()


def test_bad_floors_and_corrupt_floor_states_are_refused_by_name():
    for bad in (0.0, 1.0, -0.2, float("nan")):
        with pytest.raises(ValueError, match="failure_quantile"):
            MasteryRLTeacher(GATE, failure_quantile=bad, **FLOOR_KW)
    t = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, **FLOOR_KW)
    for ret in (0.6, 3.6, 10.0):
        t.update(t.sample_task(), ret)
    good = t.state_dict()
    fresh = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, **FLOOR_KW)
    for key, value, match in (
            ("failure_counts", -good["algorithm"]["failure_counts"], "failure_counts"),
            ("failure_counts", good["algorithm"]["failure_counts"][:5], "failure_counts"),
            ("scaled_returns", good["algorithm"]["scaled_returns"] + 0.01, "failure floor"),
            ("scaled_returns", good["algorithm"]["scaled_returns"][:1], "scaled_returns")):
        bad = {**good, "algorithm": {**good["algorithm"], key: value}}
        with pytest.raises(ValueError, match=match):
            fresh.load_state_dict(bad)
        assert fresh.n_updates == 0 and fresh.state_dict()["algorithm"]["returns"].size == 0
    missing = {**good, "algorithm": {k: v for k, v in good["algorithm"].items() if k != "failure_counts"}}
    with pytest.raises(ValueError, match="failure_counts"):
        fresh.load_state_dict(missing)
    # a floored state does not continue in a teacher without the floor, nor the reverse
    plain = MasteryRLTeacher(GATE, seed=0, **FLOOR_KW)
    with pytest.raises(ValueError, match="failure_quantile"):
        plain.load_state_dict(good)
    with pytest.raises(ValueError, match="failure_quantile"):
        fresh.load_state_dict(plain.state_dict())


def test_a_state_saved_before_the_floor_existed_loads_as_one_without_it():
    t = MasteryRLTeacher(GATE, seed=0, **FLOOR_KW)
    t.update(t.sample_task(), 3.0)
    old = t.state_dict()
    old = {**old, "params": {k: v for k, v in old["params"].items() if k != "failure_quantile"}}
    u = MasteryRLTeacher(GATE, seed=0, **FLOOR_KW)
    u.load_state_dict(old)
    np.testing.assert_array_equal(u.sample_task(), t.sample_task())


def test_the_point_mass_validation_runs_other_seeds_than_the_record():
    from benchmarks.rl_teacher_point_mass_validation import main, shifted_experiment

    runs = shifted_experiment(10).expand(1.0, teachers=["rl-teacher-mastery"], seeds=5)
    assert [r.seed for r in runs] == [10, 11, 12, 13, 14]
    assert runs[0].run_id == "gate/rl-teacher-mastery/seed_10"
    with pytest.raises(SystemExit, match="record"):
        main(["--teachers", "rl-teacher-mastery", "--first-seed", "3", "--out", "unused"])


def test_the_validation_pools_noisy_twin_is_the_same_draws_with_noise():
    from benchmarks.rl_teacher_validation import validation_configs
    from teacher_student_env.toy.profiles import SkillProfile

    plain, noisy = validation_configs(4), validation_configs(4, 0.2)
    assert [c + "+noise" for c, _ in plain] == [c for c, _ in noisy]
    for (_, a), (_, b) in zip(plain, noisy):
        pa, pb = SkillProfile.coerce(a.profile), SkillProfile.coerce(b.profile)
        assert pa.noise == 0.0 and pb.noise == 0.2  # the pool has no noise of its own
        assert {**pa.to_dict(), "name": "", "noise": 0.0} == {**pb.to_dict(), "name": "", "noise": 0.0}
        assert (a.n_dims, a.cubes_per_dim, a.irrelevant_dims, a.episodes) == (
            b.n_dims, b.cubes_per_dim, b.irrelevant_dims, b.episodes)
    for bad in (-0.1, float("nan")):
        with pytest.raises(SystemExit, match="--noise"):
            validation_configs(2, bad)


def test_otsu_separation_tells_two_modes_from_one():
    from benchmarks.rl_teacher_failure_modes import failed_scaled, otsu_separation

    rng = np.random.default_rng(0)
    two = np.concatenate([rng.normal(0.03, 0.005, 3000), rng.normal(0.17, 0.01, 1000)])
    eta, cut = otsu_separation(two)
    assert eta > 0.9  # the cut separates the modes
    assert (two[:3000] <= cut).mean() > 0.99 and (two[3000:] > cut).all()
    eta_one, _ = otsu_separation(rng.normal(0.2, 0.05, 20000))
    assert abs(eta_one - 2 / np.pi) < 0.02  # one Gaussian: 2/pi
    assert otsu_separation(np.full(10, 0.3))[0] == 0.0
    np.testing.assert_allclose(failed_scaled([0.0, 2.0, 5.0, 20.0], (0.0, 20.0), 4.0), [0.0, 0.1])


def test_the_initial_floor_counts_the_first_failures_only_and_restores_exactly():
    pytest.importorskip("benchmarks.rl_teacher_ablations")
    from benchmarks.rl_teacher_ablations import InitialFloor

    kw = {"return_bounds": (0.0, 20.0), "success_threshold": 4.0, "max_episodes": 400}
    t = baselines.make("rl-teacher-mastery-initial-floor", GATE, seed=1, **kw)
    assert isinstance(t, InitialFloor) and t.failure_quantile == 0.5
    for _ in range(InitialFloor.initial_failures):
        t.update(t.sample_task(), 0.6)  # the untrained student's failures
    floor = t.failure_floor()
    assert floor == pytest.approx(0.03)
    for _ in range(200):
        t.update(t.sample_task(), 3.6)  # later, nearly passing: counted no more
    assert t.failure_floor() == floor and int(t._failure_counts.sum()) == InitialFloor.initial_failures
    assert t.state_dict()["algorithm"]["returns"][-1] > 0.0  # 3.6 reads as being learned
    u = baselines.make("rl-teacher-mastery-initial-floor", GATE, seed=9, **kw)
    u.load_state_dict(json.loads(json.dumps(t.state_dict(), default=lambda v: v.tolist())))
    for _ in range(10):
        x, y = t.sample_task(), u.sample_task()
        np.testing.assert_array_equal(x, y)
        t.update(x, 0.6)
        u.update(y, 0.6)


def test_without_the_clip_a_failure_below_the_floor_reads_negative():
    """``clip_below_floor=False``: the floored map's line continues below the floor (a failure
    there reads negative, as a locked noisy toy cube's return does); at and above the floor the
    two maps agree. It needs a floor, and states saved before it existed load as clipped."""
    u = np.array([-0.1, 0.0, 0.03, 0.05, 0.1, 0.2, 0.6])
    clipped = floored_mastery_returns(u, 0.2, 0.05)
    line = floored_mastery_returns(u, 0.2, 0.05, clip=False)
    np.testing.assert_allclose(line[:3], MASTERY_LEVEL * (u[:3] - 0.05) / 0.15)
    assert np.all(line[:3] < 0) and np.all(clipped[:3] == 0)
    np.testing.assert_array_equal(line[3:], clipped[3:])
    t = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, clip_below_floor=False, **FLOOR_KW)
    c = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, **FLOOR_KW)
    for ret in (0.6, 3.6, 0.2, 0.6):  # the median failure (0.6) is the floor
        for te in (t, c):
            te.update(te.sample_task(), ret)
    got, want = t.state_dict()["algorithm"]["returns"], c.state_dict()["algorithm"]["returns"]
    assert got[2] < 0 and want[2] == 0  # the 0.2 below the floor
    np.testing.assert_allclose(got[[0, 1, 3]], want[[0, 1, 3]])
    with pytest.raises(ValueError, match="clip_below_floor=False needs a failure floor"):
        MasteryRLTeacher(GATE, clip_below_floor=False, **FLOOR_KW)
    with pytest.raises(TypeError, match="clip_below_floor"):
        MasteryRLTeacher(GATE, failure_quantile=0.5, clip_below_floor="no", **FLOOR_KW)
    old = c.state_dict()
    old = {**old, "params": {k: v for k, v in old["params"].items() if k != "clip_below_floor"}}
    fresh = MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, **FLOOR_KW)
    fresh.load_state_dict(old)  # a clipped floor's state, from before the option
    with pytest.raises(ValueError, match="clip_below_floor"):
        MasteryRLTeacher(GATE, seed=0, failure_quantile=0.5, clip_below_floor=False,
                         **FLOOR_KW).load_state_dict(old)


def test_the_search_share_draws_half_its_tasks_from_a_declared_target_and_restores_exactly():
    """Told the point mass's target (narrow gates at x = +-3), half of the search share's tasks
    come from it (``target_search_share=0.5``; 1.0 all of them); the policy's tasks are its
    own. Without a target, or with ``target_search_share=0``, the search is uniform. A restored
    state continues exactly; a bad share is refused by name."""
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    target = PointMassGateEnv.target_distribution(GATE).to_dict()
    near = {}
    teachers = {share: MasteryRLTeacher(GATE, seed=3, target_distribution=target,
                                        target_search_share=share, **FLOOR_KW) for share in (1.0, 0.5, 0.0)}
    teachers[None] = MasteryRLTeacher(GATE, seed=3, **FLOOR_KW)
    for share, t in teachers.items():
        x = np.array([t.sample_task() for _ in range(1000)])  # empty window: a 50 % search share
        near[share] = float(np.mean((np.abs(np.abs(x[:, 0]) - 3.0) < 0.1) & (x[:, 1] < 0.6)))
    assert 0.4 < near[1.0] < 0.6 and 0.15 < near[0.5] < 0.35 and near[0.0] < 0.02 and near[None] < 0.02
    default = MasteryRLTeacher(GATE, seed=3, target_distribution=target, **FLOOR_KW)
    assert default.target_search_share == 0.5
    for _ in range(30):
        default.update(default.sample_task(), 0.6)
    again = MasteryRLTeacher(GATE, seed=8, target_distribution=target, **FLOOR_KW)
    again.load_state_dict(json.loads(json.dumps(default.state_dict(), default=lambda v: v.tolist())))
    np.testing.assert_array_equal(default.sample_tasks(64), again.sample_tasks(64))
    with pytest.raises(ValueError, match="target_search_share"):
        MasteryRLTeacher(GATE, target_distribution=target, target_search_share=1.5, **FLOOR_KW)


def test_a_target_declared_as_the_whole_box_is_searched_as_without_a_target():
    """The toy and the walkers declare ``uniform_target`` (the uniform's moments, for SPDL and
    CURROT), which means the whole box: told it, the teacher draws task for task what it draws
    told no target, so the toy's and the walkers' records do not move."""
    from teacher_student_env.distributions import GaussianMixture
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv
    from teacher_student_env.knowledge import is_uniform_target, toy_knowledge, uniform_target

    toy = ToyStudent(2, 5, seed=0)
    walker = make_task_space([0.0, 0.0], [3.0, 6.0])
    assert is_uniform_target(uniform_target(walker), walker)
    assert is_uniform_target(uniform_target(walker).to_dict(), walker)
    assert not is_uniform_target(PointMassGateEnv.target_distribution(GATE), GATE)
    u = uniform_target(walker)
    shifted = GaussianMixture.gaussian(walker, u.means[0] + 0.1, std=np.sqrt(np.diag(u.covariances[0])))
    assert not is_uniform_target(shifted, walker)
    from teacher_student_env.envs.walkers.walker_env import WalkerTrackEnv

    walker_target = WalkerTrackEnv.teacher_defaults(walker)["*"]["target_distribution"]
    assert is_uniform_target(walker_target, walker)
    for space, target, kw in (
            (toy.task_space, toy_knowledge(toy.task_space)["*"]["target_distribution"], {"max_episodes": 300}),
            (walker, walker_target, {"return_bounds": (-150.0, 350.0), "success_threshold": 230.0,
                                     "max_episodes": 300})):
        told = MasteryRLTeacher(space, seed=5, target_distribution=target, **kw)
        blind = MasteryRLTeacher(space, seed=5, **kw)
        ret = np.random.default_rng(1)
        lo, hi = kw.get("return_bounds", (0.0, 1.0))
        for i in range(60):
            if i % 3:
                x, y = told.sample_task(), blind.sample_task()
                np.testing.assert_array_equal(x, y)
                r = float(ret.uniform(lo, hi))
                told.update(x, r)
                blind.update(y, r)
            else:
                x, y = told.sample_tasks(8), blind.sample_tasks(8)
                np.testing.assert_array_equal(x, y)
                r = ret.uniform(lo, hi, 8)
                told.update_many(x, r)
                blind.update_many(y, r)


def test_a_state_saved_before_the_target_search_is_refused_by_the_defaults():
    """A state saved before the option existed searched uniformly: it loads into a teacher
    that searches uniformly, and is refused, by name, by the defaults told a target."""
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    target = PointMassGateEnv.target_distribution(GATE).to_dict()
    old = MasteryRLTeacher(GATE, seed=0, target_search_share=0.0, **FLOOR_KW)
    old.update(old.sample_task(), 3.0)
    state = old.state_dict()
    state = {**state, "params": {k: v for k, v in state["params"].items()
                                 if k not in ("target_distribution", "target_search_share")}}
    MasteryRLTeacher(GATE, seed=1, target_search_share=0.0, **FLOOR_KW).load_state_dict(state)
    with pytest.raises(ValueError, match="target_search_share"):
        MasteryRLTeacher(GATE, seed=1, target_distribution=target, **FLOOR_KW).load_state_dict(state)
