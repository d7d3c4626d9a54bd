"""The RL-trained teacher: training improves it, it restores exactly, respects bounds, any d."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("torchrl")

import baselines
from baselines.rl_teacher import (
    DEFAULT_CHECKPOINT,
    SHIPPED_CHECKPOINTS,
    RLTeacher,
    WindowPolicy,
    load_checkpoint,
    save_checkpoint,
)
from baselines.rl_teacher_training import evaluate_policy, train_rl_teacher
from teacher_student_env import make_task_space
from teacher_student_env.loop import CTSLoop
from teacher_student_env.serialization import from_json, to_json
from teacher_student_env.toy import ToyStudent

SMALL = {"groups": [(2, 0, (6,))], "num_students": 64, "budget_range": (300, 600),
         "window": 8, "hidden": 32, "rollout_len": 16, "minibatch_size": 512}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A short, seeded training run (about 10 s) and its checkpoint."""
    path = tmp_path_factory.mktemp("rl") / "teacher.pt"
    policy, summary = train_rl_teacher(seed=0, total_steps=60_000, checkpoint=str(path),
                                       log=None, **SMALL)
    return policy, summary, path


def test_short_training_improves_the_teachers_return(trained):
    import torch

    policy, _, _ = trained
    torch.manual_seed(0)
    untrained = WindowPolicy(window=SMALL["window"], hidden=SMALL["hidden"])
    kw = {"n_dims": 2, "cubes_per_dim": 6, "budget": 400, "num_students": 32, "seed": 7}
    before = evaluate_policy(untrained, **kw)
    after = evaluate_policy(policy, **kw)
    # the untrained policy wastes most tasks on locked cubes (1 cube in 36 is open at first);
    # the trained one has learnt where learning starts and to stay where tasks still count
    assert after["reward_per_step"] > before["reward_per_step"] + 0.1, (before, after)
    assert after["percent_mastered"] > before["percent_mastered"]


def test_training_is_deterministic_given_a_seed():
    import torch

    kw = {**SMALL, "num_students": 32}
    policy, summary = train_rl_teacher(seed=1, total_steps=4_000, log=None, log_every=2, **kw)
    again, summary2 = train_rl_teacher(seed=1, total_steps=4_000, log=None, log_every=2, **kw)
    for a, b in zip(policy.state_dict().values(), again.state_dict().values()):
        assert torch.equal(a, b)
    assert np.array_equal(np.asarray(summary["curve"]), np.asarray(summary2["curve"]),
                          equal_nan=True)


def _play(teacher, student, n):
    tasks = []
    for _ in range(n):
        task = teacher.sample_task()
        teacher.update(task, student.run_episode(task))
        tasks.append(task)
    return np.asarray(tasks)


def test_saved_and_loaded_teacher_proposes_the_same_tasks(trained, tmp_path):
    policy, _, path = trained
    # the checkpoint reloads to the same weights (weights_only torch state + JSON config)
    loaded, cfg = load_checkpoint(path)
    assert cfg["window"] == SMALL["window"] and json.loads(path.with_suffix(".json").read_text())
    for a, b in zip(policy.state_dict().values(), loaded.state_dict().values()):
        assert np.array_equal(a.numpy(), b.numpy())
    # two teachers from the checkpoint with one seed propose the same tasks
    space = ToyStudent(1, 5).task_space
    t1 = RLTeacher(space, seed=3, checkpoint=str(path), max_episodes=300)
    t2 = RLTeacher(space, seed=3, checkpoint=str(path), max_episodes=300)
    s1, s2 = ToyStudent(1, 5), ToyStudent(1, 5)
    assert np.array_equal(_play(t1, s1, 40), _play(t2, s2, 40))
    # a restored teacher (plain-data state through JSON) continues identically
    state = from_json(to_json(t1.state_dict()))
    t3 = RLTeacher(space, seed=99, checkpoint=str(path), max_episodes=300)
    t3.load_state_dict(state)
    s3 = ToyStudent(1, 5)
    s3.load_state_dict(s1.state_dict())
    assert np.array_equal(_play(t1, s1, 40), _play(t3, s3, 40))
    # deterministic mode ignores the seed
    d1 = RLTeacher(space, seed=1, checkpoint=str(path), deterministic=True)
    d2 = RLTeacher(space, seed=2, checkpoint=str(path), deterministic=True)
    assert np.array_equal(_play(d1, ToyStudent(1, 5), 20), _play(d2, ToyStudent(1, 5), 20))


@pytest.mark.parametrize("d", [1, 3, 7])
def test_trained_teacher_respects_bounds_in_any_dimension(trained, d):
    _, _, path = trained
    rng = np.random.default_rng(d)
    low = rng.uniform(-10, 0, d)
    high = low + rng.uniform(0.1, 5, d)
    space = make_task_space(low, high)
    teacher = RLTeacher(space, seed=0, checkpoint=str(path), max_episodes=100)
    for i in range(60):
        task = teacher.sample_task()
        assert task.shape == (d,) and np.all(task >= low) and np.all(task <= high)
        teacher.update(task, float(rng.uniform(-1, 2)))  # returns outside [0, 1] too
    many = teacher.sample_tasks(200)
    assert many.shape == (200, d) and np.all(many >= low) and np.all(many <= high)
    assert not np.all(many == many[0])  # it samples, it does not repeat one point


def test_observation_matches_the_loops_observation(trained):
    """The teacher's own window gives the policy what CTSLoop's observation holds."""
    _, _, path = trained
    space = make_task_space([0, -1], [2, 1])
    teacher = RLTeacher(space, seed=0, checkpoint=str(path), max_episodes=50, return_bounds=(-1, 3))
    loop = CTSLoop(space, teacher_reward="return", history=teacher.window, max_episodes=50,
                   return_bounds=(-1, 3))
    loop.reset()
    rng = np.random.default_rng(0)
    for _ in range(12):
        obs = loop.observation()
        assert np.allclose(teacher.observation(), obs, atol=1e-6)
        task = teacher.sample_task()
        r = float(rng.uniform(-1, 3))
        teacher.update(task, r)
        loop.record(task, r)


def test_bad_arguments_are_rejected(trained, tmp_path):
    _, _, path = trained
    space = make_task_space([0], [1])
    with pytest.raises(ValueError, match="max_episodes"):
        RLTeacher(space, checkpoint=str(path), max_episodes=0)
    with pytest.raises(ValueError, match="does not exist"):
        RLTeacher(space, checkpoint=str(tmp_path / "missing.pt"))
    with pytest.raises(ValueError, match="reward"):
        train_rl_teacher(reward="nope", total_steps=1)
    # a checkpoint whose config does not fit its weights
    bad = tmp_path / "bad.pt"
    save_checkpoint(bad, WindowPolicy(window=4, hidden=16), {})
    cfg = json.loads(bad.with_suffix(".json").read_text())
    cfg["hidden"] = 8
    bad.with_suffix(".json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="do not match"):
        load_checkpoint(bad)


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="no shipped checkpoint yet")
def test_default_checkpoint_through_the_registry():
    student = ToyStudent(2, 5)
    teacher = baselines.make("rl-teacher", student.task_space, seed=0, max_episodes=5000)
    assert isinstance(teacher, RLTeacher)
    _play(teacher, student, 5000)
    # the shipped teacher masters most of the 5 x 5 reference space within 5,000 episodes
    # (Random's median: 16%, benchmarks/RESULTS.md, issue 19)
    assert student.percent_mastered() > 40.0


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="no shipped checkpoint yet")
def test_teacher_contract_with_the_default_checkpoint():
    """The checks every baseline passes (bounds, reproducibility, exact restore, batched
    updates, bad input leaves the state unchanged)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from _teacher_contract import (
        check_bad_inputs,
        check_batched,
        check_bounds,
        check_reproducible,
        check_round_trip,
    )

    def make(space, seed=None, **kw):
        kw.setdefault("max_episodes", 500)
        return RLTeacher(space, seed=seed, **kw)

    check_bounds(make, 100)
    check_reproducible(make, 60)
    check_round_trip(make, 37, 40)
    check_batched(make, 100, [1, 9, 10, 55, 25])
    check_bad_inputs(make, 30, other=lambda space, seed=None: baselines.make("random", space, seed=seed),
                     truncate=("tasks", "returns"))


def test_bounded_scale_option():
    import torch

    policy = WindowPolicy(window=4, hidden=16, max_scale=0.5)
    with torch.no_grad():
        for shift in (-50.0, 0.0, 50.0):
            for p in policy.head[-1].parameters():
                p.fill_(shift)
            _, scale = policy(torch.rand(5, 4, 3) * 2 - 1, torch.rand(5, 4), torch.ones(5, 4),
                              torch.rand(5, 1))
            assert torch.all(scale >= policy.min_scale) and torch.all(scale <= 0.5)
    with pytest.raises(ValueError, match="max_scale"):
        WindowPolicy(window=4, hidden=16, max_scale=1e-4)


def test_mirrored_training_spaces_show_the_teacher_its_own_frame():
    from baselines.rl_teacher_training import ToyTrainingGroup

    g = ToyTrainingGroup(6, 2, 1, (4,), window=4, budget_range=(50, 50), reward="zpd",
                         rng=np.random.default_rng(0), mirror=True, stagger=False)
    assert set(np.unique(g.flip)) <= {-1.0, 1.0} and np.any(g.flip < 0)
    a = np.tile([-0.95, -0.95, 0.3], (6, 1))  # the teacher's low corner
    rew, _ = g.step(a)
    np.testing.assert_allclose(g.obs()["tasks"][:, -1], a, atol=1e-6)  # its own action back
    # the student played the mirrored task: only sub-envs not mirrored on x0, x1 got reward
    plain = np.all(g.flip[:, :2] > 0, axis=1)
    np.testing.assert_array_equal(rew > 0, plain)


@pytest.mark.parametrize("name, sha256, student_kw, recorded", [
    # v1: the first default (issue 16), tasks recorded before the profile checkpoints
    ("rl-teacher-v1", "a1ceb6f77455c0883a2667305ce7704e55a6d461709934fb457a5b67ab98fcd3",
     {"n_dims": 2, "cubes_per_dim": 10},
     [[0.6105291834789124, 0.1527231592799866], [0.5517941211700705, 0.0007151315232986066],
      [0.0, 0.0]]),
    # v2: issue 19's first profile-mixture default, tasks recorded while it was the default
    ("rl-teacher-v2", "21278e6eeb1273e83b3a00e5e25ee45a4dabe570026ffd573252b710e1e8f074",
     {"n_dims": 2, "cubes_per_dim": 5, "profile": "mirrored", "seed": 0},
     [[1.0, 0.0], [1.0, 0.0], [0.5730073877037176, 0.0]]),
])
def test_earlier_checkpoints_are_kept_and_propose_the_tasks_they_always_did(
        name, sha256, student_kw, recorded):
    """``rl-teacher-v1`` and ``rl-teacher-v2`` are the earlier defaults, byte for byte (earlier
    results stay reproducible): the same weights file, no uniform tasks, and the same tasks."""
    import hashlib

    shipped = baselines.spec(name).kwargs["checkpoint"]
    assert hashlib.sha256(SHIPPED_CHECKPOINTS[shipped].read_bytes()).hexdigest() == sha256
    student = ToyStudent(**student_kw)
    teacher = baselines.make(name, student.task_space, seed=3, max_episodes=1000)
    assert type(teacher) is RLTeacher and teacher.name == name
    assert teacher.random_task_ratio == 0.0
    seen = []
    for i in range(40):
        task = teacher.sample_task()
        teacher.update(task, student.run_episode(task))
        if i in (0, 1, 39):
            seen.append(task)
    np.testing.assert_allclose(seen, recorded, rtol=0, atol=1e-6)


def test_profile_training_group_normalises_returns_and_reads_zpd_from_the_student():
    """Under a profile mixture the policy sees [0, 1] returns whatever the return range,
    and the zpd reward follows the student's counts (noise and raw scale do not matter)."""
    from baselines.rl_teacher_training import ToyTrainingGroup
    from teacher_student_env.toy.profiles import ProfileDistribution, SkillProfile

    prof = SkillProfile(name="w", return_range=(-150.0, 350.0), noise=0.1, unlock_count=5)
    g = ToyTrainingGroup(4, 2, 0, (3,), window=8, budget_range=(40, 40), reward="zpd",
                         rng=np.random.default_rng(0), stagger=False,
                         profiles=ProfileDistribution((prof,)))
    corner = np.full((4, 2), -0.99)  # the origin cube: open from the start
    rewards = [g.step(corner)[0] for _ in range(8)]
    # 6 counted tasks bring the cube to mastery (unlock_count + 1), then it stops counting
    np.testing.assert_array_equal(np.stack(rewards)[:, 0], [1, 1, 1, 1, 1, 1, 0, 0])
    obs = g.obs()
    r = obs["returns"][0]
    # normalised: (count / max_count) + noise, not -150..350
    assert np.all(np.abs(r) < 2.0) and r[-1] > 0.5
    far = np.full((4, 2), 0.99)  # a locked cube (3 x 3 grid, only the origin's row is open)
    rew, _ = g.step(far)
    assert np.all(rew == 0)


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="no shipped checkpoint yet")
def test_default_checkpoint_saved_and_loaded_proposes_the_same_tasks(tmp_path):
    policy, cfg = load_checkpoint(None)
    path = tmp_path / "copy.pt"
    save_checkpoint(path, policy, {k: v for k, v in cfg.items()
                                   if k not in ("format", "window", "hidden", "min_scale",
                                                "max_scale")})
    space = make_task_space([0, 0, 0], [1, 2, 3])
    rng = np.random.default_rng(0)
    runs = []
    for ck in (None, str(path)):
        teacher = RLTeacher(space, seed=11, checkpoint=ck, max_episodes=500)
        tasks = []
        for _ in range(30):
            tasks.append(teacher.sample_task())
            teacher.update(tasks[-1], float(rng.uniform()))
        rng = np.random.default_rng(0)
        runs.append(np.asarray(tasks))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.is_file(), reason="no shipped checkpoint yet")
def test_default_teacher_leaves_the_low_corner_on_a_mirrored_space():
    """Trained over skill profiles, the default searches when the low corner gives nothing:
    on mirrored students (learning starts at another corner) its tasks 200-400 are away from
    the low-corner cube and some of them count. rl-teacher-v1 stays in that cube (share 1.0,
    no task counted)."""
    for seed in range(4):
        student = ToyStudent(2, 5, profile="mirrored", seed=seed)
        teacher = baselines.make("rl-teacher", student.task_space, seed=seed, max_episodes=5000)
        tasks, returns = [], []
        for _ in range(400):
            task = teacher.sample_task()
            returns.append(student.run_episode(task))
            teacher.update(task, returns[-1])
            tasks.append(task)
        low = np.all(np.asarray(tasks)[200:] < 0.2, axis=1)  # the low-corner cube (5 per dim)
        assert low.mean() < 0.5, (seed, low.mean())
        assert np.count_nonzero(returns) > 0, seed


def test_random_task_ratio_comes_from_the_checkpoint_and_plays_uniform_tasks(tmp_path):
    """The ratio a checkpoint was trained with is the teacher's default; the share of uniform
    tasks follows it; a bad ratio is refused; training records it."""
    _, summary = train_rl_teacher(seed=2, total_steps=2_048, log=None,
                                  random_task_ratio=0.5, checkpoint=str(tmp_path / "r.pt"),
                                  **{**SMALL, "num_students": 32})
    assert summary["config"]["random_task_ratio"] == 0.5
    space = make_task_space([0, 0], [1, 1])
    teacher = RLTeacher(space, seed=0, checkpoint=str(tmp_path / "r.pt"), max_episodes=100)
    assert teacher.random_task_ratio == 0.5
    assert RLTeacher(space, checkpoint=str(tmp_path / "r.pt"), random_task_ratio=0.0
                     ).random_task_ratio == 0.0
    assert baselines.make("rl-teacher-v1", space).random_task_ratio == 0.0  # trained without it
    with pytest.raises(ValueError, match="random_task_ratio"):
        RLTeacher(space, checkpoint=str(tmp_path / "r.pt"), random_task_ratio=1.5)
    # a deterministic policy proposes one point; with the ratio, half the tasks are elsewhere
    det = RLTeacher(space, seed=0, checkpoint=str(tmp_path / "r.pt"), deterministic=True)
    mode = RLTeacher(space, seed=0, checkpoint=str(tmp_path / "r.pt"), deterministic=True,
                     random_task_ratio=0.0).sample_task()
    one = np.array([det.sample_task() for _ in range(400)])
    away = np.any(one != mode, axis=1).mean()
    many = det.sample_tasks(400)
    assert 0.4 < away < 0.6 and 0.4 < np.any(many != mode, axis=1).mean() < 0.6
    assert np.all(one >= 0) and np.all(one <= 1)


def test_training_group_plays_uniform_tasks_at_the_ratio():
    from baselines.rl_teacher_training import ToyTrainingGroup

    g = ToyTrainingGroup(256, 2, 0, (5,), window=4, budget_range=(50, 50), reward="zpd",
                         rng=np.random.default_rng(0), stagger=False, random_task_ratio=0.25)
    action = np.full((256, 2), -0.9)
    g.step(action)
    last = g.obs()["tasks"][:, -1]  # the task each sub-env played, normalised
    moved = np.any(np.abs(last - action) > 1e-6, axis=1)
    np.testing.assert_array_equal(moved, g.explored)
    assert 0.15 < g.explored.mean() < 0.35


def test_amplified_returns_and_widening_keep_the_policy_and_round_trip(tmp_path):
    """A policy widened to read amplified returns computes what it computed before (so an
    older checkpoint can be fine-tuned with the new input), and its checkpoint says so."""
    import torch

    from baselines.rl_teacher import amplified_returns, widen_return_features

    r = torch.tensor([-1.0, 0.0, 0.01, 0.1, 1.0])
    np.testing.assert_allclose(amplified_returns(r).numpy(), [-1.0, 0.0, 0.150, 0.519, 1.0],
                               atol=2e-3)
    torch.manual_seed(0)
    narrow = WindowPolicy(window=4, hidden=16, max_scale=1.0)
    with torch.no_grad():  # non-zero weights everywhere, so a misplaced column would show
        for p in narrow.parameters():
            p.add_(0.1 * torch.randn_like(p))
    wide = widen_return_features(narrow, 2)
    assert wide.return_features == 2 and narrow.return_features == 1
    g = torch.Generator().manual_seed(1)
    x = (torch.rand(6, 4, 3, generator=g) * 2 - 1, torch.rand(6, 4, generator=g) * 0.05,
         (torch.rand(6, 4, generator=g) > 0.2).float(), torch.rand(6, 1, generator=g))
    for a, b in zip(narrow(*x), wide(*x)):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6)
    with torch.no_grad():  # the new channel is an input: once trained, it changes the output
        wide.att_entry.weight[:, 1].add_(1.0)
    assert not torch.allclose(narrow(*x)[0], wide(*x)[0])
    save_checkpoint(tmp_path / "w.pt", wide, {})
    loaded, cfg = load_checkpoint(tmp_path / "w.pt")
    assert cfg["return_features"] == 2 and loaded.return_features == 2
    for a, b in zip(wide(*x), loaded(*x)):
        torch.testing.assert_close(a, b)
    with pytest.raises(ValueError, match="return_features"):
        WindowPolicy(window=4, hidden=16, return_features=3)
    with pytest.raises(ValueError, match="narrow"):
        widen_return_features(wide, 1)


def test_search_head_starts_as_the_ratio_and_its_switch_plays_uniform_tasks(tmp_path):
    """A search head added to a policy starts as that policy with a constant 0.2 share of
    uniform tasks; the teacher's uniform share follows the switch; the training group plays
    a positive switch as a uniform task; the checkpoint round-trips; training keeps it."""
    import torch

    from baselines.rl_teacher import add_search_head
    from baselines.rl_teacher_training import ToyTrainingGroup

    torch.manual_seed(0)
    base = WindowPolicy(window=4, hidden=16, max_scale=1.0)
    policy = add_search_head(base)
    x = (torch.rand(3, 4, 2) * 2 - 1, torch.rand(3, 4), torch.ones(3, 4), torch.rand(3, 1))
    (loc0, scale0), (loc, scale) = base(*x), policy(*x)
    assert loc.shape == (3, 3) and scale.shape == (3, 3)
    torch.testing.assert_close(loc[:, :2], loc0, rtol=0, atol=0)
    torch.testing.assert_close(scale[:, :2], scale0, rtol=0, atol=0)
    p = torch.distributions.Normal(0.0, 1.0).cdf(loc[:, 2])
    torch.testing.assert_close(p, torch.full((3,), 0.2), rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="already"):
        add_search_head(policy)
    path = tmp_path / "s.pt"
    save_checkpoint(path, policy, {})
    space = make_task_space([0, 0], [1, 1])
    teacher = RLTeacher(space, seed=0, checkpoint=str(path), deterministic=True)
    assert teacher.policy.search_head and teacher.snapshot()["search_prob"] == pytest.approx(0.2)
    # deterministic: the policy's mean, the switch included (s < 0: never searches)
    mode = teacher.snapshot()["mode"]
    assert np.all(teacher.sample_tasks(50) == mode)
    # sampling: the switch fires at its probability (a tiny Gaussian scale shows which fired)
    with torch.no_grad():
        policy.search.bias.fill_(0.0)  # p = 0.5
    save_checkpoint(path, policy, {})
    sampler = RLTeacher(space, seed=0, checkpoint=str(path))
    sampler.policy.min_scale = 0.0
    sampler.policy.max_scale = 1e-9
    mode = sampler.snapshot()["mode"]
    tasks = np.array([sampler.sample_task() for _ in range(400)])
    searched = np.any(np.abs(tasks - mode) > 1e-6, axis=1)
    assert 0.4 < searched.mean() < 0.6
    assert 0.4 < np.any(np.abs(sampler.sample_tasks(400) - mode) > 1e-6, axis=1).mean() < 0.6
    # the training group: a switch above 0 replaces the task, below 0 plays it
    g = ToyTrainingGroup(64, 2, 0, (5,), window=4, budget_range=(50, 50), reward="zpd",
                         rng=np.random.default_rng(0), stagger=False)
    act = np.zeros((64, 3))
    act[:, :2] = -0.9
    act[::2, 2] = 1.0  # every other sub-env searches
    g.step(act)
    moved = np.any(np.abs(g.obs()["tasks"][:, -1] - (-0.9)) > 1e-6, axis=1)
    np.testing.assert_array_equal(moved, np.arange(64) % 2 == 0)
    # training from the checkpoint keeps the head (and records it)
    _, summary = train_rl_teacher(seed=0, total_steps=1_024, log=None, init_checkpoint=str(path),
                                  checkpoint=str(tmp_path / "t.pt"),
                                  **{**SMALL, "window": 4, "num_students": 32})
    assert summary["config"]["search_head"] is True
    assert load_checkpoint(tmp_path / "t.pt")[0].search_head


def test_profile_mixture_upweights_a_challenge_without_changing_the_profiles():
    from baselines.rl_teacher_training import profile_mixture

    plain = profile_mixture(256)
    heavy = profile_mixture(256, upweight={"rugged": 3.0})
    assert plain.profiles == heavy.profiles
    rugged = np.array([p.rugged for p in heavy.profiles])
    w = np.asarray(heavy.weights)
    np.testing.assert_array_equal(w, np.where(rugged, 3.0, 1.0))
    with pytest.raises(ValueError, match="unknown challenge"):
        profile_mixture(8, upweight={"bumpy": 2.0})
    with pytest.raises(ValueError, match="upweight"):
        profile_mixture(8, upweight={"rugged": 0.0})


def test_stop_after_follows_the_longer_schedule():
    """``stop_after`` ends a run part-way along the schedule of ``total_steps`` (how the v2
    snapshot is reproduced by a command): its curve is the full run's first part, and it is
    not the same as a shorter schedule."""
    import torch

    kw = {**SMALL, "num_students": 32, "rollout_len": 8, "log": None, "seed": 4,
          "log_every": 1}  # 256 steps an iteration
    _, full = train_rl_teacher(total_steps=2048, **kw)
    stopped, part = train_rl_teacher(total_steps=2048, stop_after=768, **kw)
    short, _ = train_rl_teacher(total_steps=768, **kw)
    assert part["config"]["stop_after"] == 768 and len(part["curve"]) == 3
    assert part["steps_done"] == 768 and full["steps_done"] == 2048
    np.testing.assert_array_equal(np.asarray(part["curve"]), np.asarray(full["curve"][:3]))
    with pytest.raises(ValueError, match="stop_after"):
        train_rl_teacher(total_steps=2048, stop_after=0, **kw)
    assert not all(torch.equal(a, b) for a, b in zip(stopped.state_dict().values(),
                                                    short.state_dict().values()))


def test_the_versions_are_specs_and_the_old_classes_are_deprecated():
    """Issue 31: ``rl-teacher-v1`` / ``-v2`` are specs over RLTeacher (``checkpoint="v1"``,
    ``"v2"``); the old subclasses build the same teacher with a warning, and a state they wrote
    (``checkpoint=None`` then meant theirs) loads into the spec's teacher."""
    from baselines.rl_teacher import RLTeacherV1, RLTeacherV2

    space = make_task_space([0, 0], [1, 1])
    for name, old_cls in (("rl-teacher-v1", RLTeacherV1), ("rl-teacher-v2", RLTeacherV2)):
        new = baselines.make(name, space, seed=5, max_episodes=100)
        with pytest.warns(DeprecationWarning, match=name):
            old = old_cls(space, seed=5, max_episodes=100)
        state = old.state_dict()
        state["teacher"], state["params"]["checkpoint"] = old_cls.__name__, None  # as written before
        first = new.sample_task()
        np.testing.assert_array_equal(old.sample_task(), first)
        fresh = baselines.make(name, space, seed=0, max_episodes=100)
        fresh.load_state_dict(state)
        np.testing.assert_array_equal(fresh.sample_task(), first)
    assert RLTeacher(space, checkpoint="v1").config == RLTeacher(space, checkpoint=str(SHIPPED_CHECKPOINTS["v1"])).config



def test_budget_is_max_episodes_and_the_old_name_warns():
    """Issue 31: the RL teacher's budget has the views' name, ``max_episodes``; ``budget`` works
    for one release with a DeprecationWarning, and a state written with it loads."""
    space = make_task_space([0, 0], [1, 1])
    new = RLTeacher(space, seed=2, max_episodes=300)
    with pytest.warns(DeprecationWarning, match="max_episodes"):
        old = RLTeacher(space, seed=2, budget=300)
    assert old.get_params() == new.get_params() and "budget" not in new.get_params()
    with pytest.warns(DeprecationWarning):
        assert old.budget == 300
    state = new.state_dict()
    state["params"]["budget"] = state["params"].pop("max_episodes")
    fresh = RLTeacher(space, seed=0, max_episodes=300)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.sample_task(), new.sample_task())
