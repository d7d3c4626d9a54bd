"""Skill profiles of the toy student: each profile's defining property, exact batch =
sequential play, vector rows = their scalar twins, plain-data round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest

from teacher_student_env.toy import ToyStudent, VectorToyStudent
from teacher_student_env.toy.profiles import (
    PROFILES,
    ProfileDistribution,
    SkillProfile,
    get_profile,
    hash_normal,
)

K = 5  # cubes per dimension: small spaces keep the tests fast


def cube_task(cube, k=K, d=None):
    """A task at the centre of cube ``cube`` (indices), padded with 0.5 to ``d`` dims."""
    c = (np.asarray(cube, dtype=float) + 0.5) / k
    if d is not None and d > c.size:
        c = np.concatenate([c, np.full(d - c.size, 0.5)])
    return c


def all_cube_tasks(k=K, n=2, d=None):
    grid = np.stack(np.meshgrid(*([np.arange(k)] * n), indexing="ij"), -1).reshape(-1, n)
    return np.stack([cube_task(c, k, d) for c in grid])


def mixed_tasks(rng, n, d, k=K):
    """Mostly tasks from a few cubes (so cubes unlock), some uniform ones."""
    centres = rng.integers(0, k, (6, d))
    pick = centres[rng.integers(0, 6, n)]
    out = (pick + rng.uniform(0.05, 0.95, (n, d))) / k
    uni = rng.random(n) < 0.3
    out[uni] = rng.random((uni.sum(), d))
    return np.clip(out, 0, 1)


def practise_everything(student, rounds=3, per_cube=None):
    """Play every cube many times in index-sum order (a patient, exhaustive teacher)."""
    n, k = student.n_dims, student.cubes_per_dim
    d = student.task_space.shape[0]
    per_cube = per_cube or student.profile.max_count
    tasks = all_cube_tasks(k, n, d)
    order = np.argsort(np.floor(tasks[:, :n] * k).sum(axis=1), kind="stable")
    for _ in range(rounds):
        for t in tasks[order]:
            student.run_episodes(np.repeat(t[None], per_cube, axis=0))


@pytest.mark.parametrize("name", list(PROFILES))
def test_batch_equals_sequential_and_vector_rows_equal_scalar_twins(name):
    prof = get_profile(name)
    if name == "forgetting":
        prof = SkillProfile(name="forgetting-short", forget_every=150)
    d = 4 if name == "permuted" else 2
    irr = d - 2
    rng = np.random.default_rng(7)
    tasks = mixed_tasks(rng, 600, d)
    seq = ToyStudent(2, K, irr, seed=3, profile=prof)
    bat = ToyStudent(2, K, irr, seed=3, profile=prof)
    r_seq = np.array([seq.run_episode(t) for t in tasks])
    r_bat = np.concatenate([bat.run_episodes(tasks[:250]), bat.run_episodes(tasks[250:])])
    np.testing.assert_array_equal(r_seq, r_bat)
    assert seq.percent_mastered() == bat.percent_mastered()
    assert seq.percent_unlocked() == bat.percent_unlocked()
    # vector rows: row b is ToyStudent(seed=structure_seeds[b], profile=...)
    B = 3
    seeds = np.array([3, 11, 12])
    vec = VectorToyStudent(B, 2, K, irr, profiles=[prof, "reference", prof], structure_seeds=seeds)
    twins = [ToyStudent(2, K, irr, seed=int(s), profile=p)
             for s, p in zip(seeds, [prof, "reference", prof])]
    vt = np.stack([mixed_tasks(np.random.default_rng(b), 600, d) for b in range(B)], axis=1)
    for t in range(600):
        r_vec = vec.run_episodes_batch(vt[t])
        r_twin = [tw.run_episode(vt[t, b]) for b, tw in enumerate(twins)]
        np.testing.assert_array_equal(r_vec, r_twin)
    np.testing.assert_array_equal(vec.percent_mastered(), [tw.percent_mastered() for tw in twins])
    np.testing.assert_array_equal(vec.percent_unlocked(), [tw.percent_unlocked() for tw in twins])
    probe = np.stack([all_cube_tasks(K, 2, d)] * B)
    np.testing.assert_array_equal(vec.evaluate(probe), np.stack([tw.evaluate(probe[0]) for tw in twins]))
    # student(b) is the same student; its state continues exactly
    copy = vec.student(2)
    more = mixed_tasks(rng, 200, d)
    np.testing.assert_array_equal(copy.run_episodes(more), twins[2].run_episodes(more))


@pytest.mark.parametrize("name", list(PROFILES))
def test_state_dict_round_trips_through_json_and_continues(name):
    d = 4 if name == "permuted" else 2
    rng = np.random.default_rng(1)
    a = ToyStudent(2, K, d - 2, seed=5, profile=name)
    a.run_episodes(mixed_tasks(rng, 300, d))
    state = json.loads(json.dumps(a.state_dict(), default=lambda x: x.tolist()))
    b = ToyStudent(2, K, d - 2, seed=99)  # another seed and profile: the state decides
    b.load_state_dict(state)
    assert b.profile == a.profile
    more = mixed_tasks(rng, 300, d)
    np.testing.assert_array_equal(a.run_episodes(more), b.run_episodes(more))
    # the vector student too
    v = VectorToyStudent(2, 2, K, d - 2, seed=0, profiles=[name, "mirrored"])
    v.run_episodes_batch(np.stack([more[0], more[1]]))
    w = VectorToyStudent(2, 2, K, d - 2, seed=1)
    w.load_state_dict(json.loads(json.dumps(v.state_dict(), default=lambda x: x.tolist())))
    for t in more[:100]:
        np.testing.assert_array_equal(v.run_episodes_batch(np.stack([t, t])),
                                      w.run_episodes_batch(np.stack([t, t])))


def test_reference_profile_is_the_papers_toy():
    rng = np.random.default_rng(0)
    tasks = mixed_tasks(rng, 2000, 2, k=10)
    plain, ref = ToyStudent(2, 10), ToyStudent(2, 10, profile="reference", seed=4)
    np.testing.assert_array_equal(plain.run_episodes(tasks), ref.run_episodes(tasks))


def test_start_anywhere_starts_at_random_cubes_and_spreads_all_around():
    starts = set()
    for seed in range(6):
        s = ToyStudent(2, K, seed=seed, profile="start-anywhere")
        unlocked = np.flatnonzero(s.is_unlocked(all_cube_tasks()))
        assert unlocked.size == 2  # two start cubes
        starts.update(unlocked.tolist())
        # practising a start cube unlocks all its neighbours, below it too
        c = np.unravel_index(unlocked[0], (K, K))
        s.run_episodes(np.repeat(cube_task(c)[None], 75, axis=0))
        around = [(c[0] + i, c[1] + j) for i in (-1, 0, 1) for j in (-1, 0, 1)
                  if 0 <= c[0] + i < K and 0 <= c[1] + j < K]
        assert s.is_unlocked(np.stack([cube_task(a) for a in around])).all()
    assert len(starts) > 4 and starts != {0}


def test_mirrored_first_learnable_cube_is_at_the_mirrored_corner():
    for seed in range(5):
        s = ToyStudent(2, K, seed=seed, profile="mirrored")
        mirror = s._structure.mirror
        corner = np.where(mirror, K - 1, 0)
        assert mirror.any()
        assert s.is_unlocked(cube_task(corner)[None])[0]
        assert s.percent_unlocked() == 100 / K**2  # that cube only
        assert not s.is_unlocked(cube_task([0, 0])[None])[0]
        # its neighbour towards the centre unlocks after 75 tasks there
        s.run_episodes(np.repeat(cube_task(corner)[None], 75, axis=0))
        inward = np.where(mirror, K - 2, 1)
        assert s.is_unlocked(cube_task(inward)[None])[0]


def test_permuted_puts_the_relevant_dimensions_elsewhere():
    moved = 0
    for seed in range(6):
        s = ToyStudent(2, K, irrelevant_dims=4, seed=seed, profile="permuted")
        rel = s._structure.relevant
        moved += not np.array_equal(rel, [0, 1])
        base = np.full(6, 0.1)
        other = [i for i in range(6) if i not in rel]
        t = base.copy()
        t[other] = 0.9  # the irrelevant ones change nothing
        assert s.is_unlocked(np.stack([base, t])).all()
        t = base.copy()
        t[rel[0]] = 0.9  # a relevant one moves the task to a locked cube
        assert not s.is_unlocked(t[None])[0]
    assert moved >= 4


def test_mostly_unfeasible_share_never_unlocks_and_returns_the_floor():
    s = ToyStudent(2, 10, seed=0, profile="mostly-unfeasible")
    practise_everything(s, rounds=2)
    tasks = all_cube_tasks(10)
    unlocked = s.is_unlocked(tasks)
    assert unlocked.mean() == pytest.approx(0.2)  # all of the feasible 20%, none beyond
    assert s.percent_mastered() == pytest.approx(20.0)
    assert (s.run_episodes(tasks[~unlocked]) == 0.0).all()
    # walker-scale floor with the same layout
    w = ToyStudent(2, 10, seed=0, profile=SkillProfile(unfeasible_share=0.8,
                                                        return_range=(-150, 350)))
    assert (w.run_episodes(tasks[~unlocked]) == -150.0).all()


def test_mostly_trivial_starts_mostly_mastered():
    s = ToyStudent(2, 10, seed=0, profile="mostly-trivial")
    assert s.percent_mastered() == pytest.approx(80.0)
    practise_everything(s, rounds=2)
    assert s.percent_mastered() == pytest.approx(100.0)


def test_forgetting_student_loses_its_competence_at_the_reset():
    prof = SkillProfile(name="f", forget_every=500)
    s = ToyStudent(2, K, seed=0, profile=prof)
    s.run_episodes(np.repeat(cube_task([0, 0])[None], 499, axis=0))
    assert s.percent_mastered() > 0 and s.percent_unlocked() > 100 / K**2
    s.run_episode(cube_task([0, 0]))  # the 500th episode: then everything is forgotten
    assert s.percent_mastered() == 0.0 and s.percent_unlocked() == 100 / K**2
    assert s.run_episode(cube_task([0, 0])) == 0.01  # counting again from the first task
    assert get_profile("forgetting").forget_every > 0


def test_rugged_unlock_order_differs_from_the_neighbour_order():
    differs = 0
    for seed in range(5):
        s = ToyStudent(2, K, seed=seed, profile="rugged")
        tasks = all_cube_tasks()
        start = np.flatnonzero(s.is_unlocked(tasks))
        assert start.size == 1
        s.run_episodes(np.repeat(tasks[start], 75, axis=0))
        new = np.flatnonzero(s.is_unlocked(tasks))
        c0 = np.array(np.unravel_index(start[0], (K, K)))
        cs = np.array(np.unravel_index(new, (K, K))).T
        upper = (cs - c0 >= 0).all(axis=1) & (cs - c0 <= 1).all(axis=1)
        differs += not upper.all()
    assert differs >= 4


def test_noisy_returns_carry_noise_of_the_given_scale():
    s = ToyStudent(2, K, seed=0, profile="noisy")
    clean = ToyStudent(2, K, seed=0)
    tasks = np.repeat(cube_task([0, 0])[None], 3000, axis=0)
    diff = s.run_episodes(tasks) - clean.run_episodes(tasks)
    assert diff.std() == pytest.approx(0.2, rel=0.1) and abs(diff.mean()) < 0.02
    z = hash_normal(np.full(20000, 5, dtype=np.uint64), np.arange(20000, dtype=np.uint64))
    assert abs(z.mean()) < 0.03 and z.std() == pytest.approx(1.0, rel=0.03)


@pytest.mark.parametrize(("name", "count"), [("slow", 150), ("fast", 25)])
def test_slow_and_fast_learners_need_that_many_practice_episodes(name, count):
    s = ToyStudent(2, K, seed=0, profile=name)
    s.run_episodes(np.repeat(cube_task([0, 0])[None], count - 1, axis=0))
    assert not s.is_unlocked(cube_task([1, 1])[None])[0]
    s.run_episode(cube_task([0, 0]))
    assert s.is_unlocked(cube_task([1, 1])[None])[0]
    assert s.percent_mastered() == 0.0
    s.run_episode(cube_task([0, 0]))
    assert s.percent_mastered() == 100 / K**2


def test_walker_scale_returns_span_the_walkers_range_with_threshold_230():
    prof = get_profile("walker-scale")
    assert prof.success_threshold == pytest.approx(230.0)
    s = ToyStudent(2, K, seed=0, profile=prof)
    r = s.run_episodes(np.repeat(cube_task([0, 0])[None], 120, axis=0))
    assert r.min() >= -150 and r.max() == pytest.approx(350.0)
    assert s.run_episode(cube_task([4, 4])) == -150.0  # locked: the floor
    # mastered (more than 75 tasks) exactly when the return reaches 230
    np.testing.assert_array_equal(r >= 230 - 1e-9, np.arange(1, 121) > 75)


def test_profile_and_distribution_are_plain_data():
    for p in PROFILES.values():
        assert SkillProfile.from_dict(json.loads(json.dumps(p.to_dict()))) == p
    dist = ProfileDistribution(("reference", "mirrored", PROFILES["rugged"].to_dict()),
                               (1.0, 2.0, 1.0))
    again = ProfileDistribution.from_dict(json.loads(json.dumps(dist.to_dict())))
    assert again == dist
    rng = np.random.default_rng(0)
    names = [dist.sample(rng).name for _ in range(4000)]
    assert names.count("mirrored") / 4000 == pytest.approx(0.5, abs=0.03)
    with pytest.raises(ValueError, match="unknown profile"):
        get_profile("nope")
    with pytest.raises(ValueError, match="unfeasible_share"):
        SkillProfile(unfeasible_share=1.5)
    with pytest.raises(ValueError, match="weights"):
        ProfileDistribution(("reference",), (-1.0,))


def test_vector_teacher_env_draws_profiles_per_sub_env_and_episode():
    from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

    dist = ProfileDistribution(("reference", "mirrored", "rugged", "walker-scale"))
    B, budget = 8, 40

    def run(seed):
        env = VectorToyTeacherEnv(B, cubes_per_dim=K, max_episodes=budget, profiles=dist,
                                  autoreset_mode="same_step", seed=seed)
        _, info = env.reset()
        names = [info["profile"].tolist()]
        rng = np.random.default_rng(0)
        rewards, returns, twins = [], [], []
        # the sub-envs' students are ToyStudents with the drawn profile and layout seed
        twins = [env.students.student(b) for b in range(B)]
        for t in range(2 * budget):
            _, r, _, trunc, info = env.step(rng.uniform(-1, 1, (B, 2)))
            rewards.append(r)
            returns.append(info["episode_return"])
            if t < budget:
                expect = [tw.run_episode(info["task"][b]) for b, tw in enumerate(twins)]
                np.testing.assert_array_equal(info["episode_return"], expect)
            if trunc.any():
                names.append(info["profile"].tolist())
        return names, np.array(returns)

    names, returns = run(3)
    names2, returns2 = run(3)
    assert names == names2
    np.testing.assert_array_equal(returns, returns2)
    flat = [n for row in names for n in row]
    assert len(set(flat)) == 4  # all four drawn across sub-envs
    assert names[0] != names[1]  # and again at each sub-env's new episode
    assert returns.min() == -150.0  # walker-scale students return raw walker-like returns


@pytest.mark.parametrize("name", ["mirrored", "start-anywhere", "permuted", "rugged", "rotated",
                                  "uneven", "rotated-uneven"])
def test_declared_easy_tasks_are_where_this_student_starts(name):
    """The expert's initial distribution follows the profile's layout: each component's mean
    lies in one of the student's start cubes (before, every profile got the paper toy's origin
    corner, which a mirrored or start-anywhere student cannot learn from)."""
    from teacher_student_env.toy import ToyStudent

    for seed in range(4):
        s = ToyStudent(n_dims=2, cubes_per_dim=5, irrelevant_dims=2 if name == "permuted" else 0,
                       seed=seed, profile=name)
        dist = s.teacher_defaults(s.task_space)["*"]["initial_distribution"]
        means = np.clip(np.asarray(dist["means"]), 0.0, 1.0 - 1e-9)
        starts = set(s._structure.starts.tolist())
        assert len(means) == len(starts)
        assert set(s._latent_keys(means)) == starts
    ref = ToyStudent(n_dims=2, cubes_per_dim=5, seed=0)
    assert ref.teacher_defaults(ref.task_space) == ToyStudent.teacher_defaults(ref.task_space)


# ---------------------------------------------------------------------- rotated and uneven grids
def grid_curriculum(student, rng, n_tasks, per_cube=120, uniform=0.25):
    """Tasks that walk the student's latent cubes in index-sum order (``per_cube`` tasks
    uniform inside each, mapped back through the layout: uneven boundaries, mirror, rotation,
    permuted columns), mixed with uniform tasks, so that cubes unlock on any grid."""
    from teacher_student_env.toy.profiles import bfs_order, unrotate_pairs

    st, k, n = student._structure, student.cubes_per_dim, student.n_dims
    d = student.task_space.shape[0]
    edges = st.edges if st.edges is not None else np.tile(np.arange(1, k) / k, (n, 1))
    lo_e = np.concatenate([np.zeros((n, 1)), edges], axis=1)
    hi_e = np.concatenate([edges, np.ones((n, 1))], axis=1)
    out = []
    for latent in bfs_order(n, k).tolist():
        idx = np.asarray([(latent // k**i) % k for i in range(n)])
        idx[st.mirror] = k - 1 - idx[st.mirror]
        lo, hi = lo_e[np.arange(n), idx], hi_e[np.arange(n), idx]
        u = lo + rng.uniform(0.02, 0.98, (per_cube, n)) * (hi - lo)
        x = u if st.rot is None else np.clip(unrotate_pairs(u, *st.rot), 0.0, 1.0)
        t = rng.random((per_cube, d))
        t[:, st.relevant] = x
        out.append(t)
        if sum(len(o) for o in out) >= n_tasks:
            break
    tasks = np.concatenate(out)[:n_tasks]
    uni = rng.random(n_tasks) < uniform
    tasks[uni] = rng.random((int(uni.sum()), d))
    return tasks


NEW_LAYOUTS = {
    "rotated": (2, 0, "rotated"),
    "uneven": (2, 0, "uneven"),
    "rotated-uneven": (2, 0, "rotated-uneven"),
    # 3 relevant of 5 dims (odd last axis unrotated), mirrored, noisy, half-uneven, 45 degrees
    "combined": (3, 2, SkillProfile(name="combined", rotation=45.0, uneven=0.5, mirror=True,
                                    permuted=True, noise=0.1)),
}


@pytest.mark.parametrize("name", list(NEW_LAYOUTS))
def test_rotated_and_uneven_grids_batch_sequential_and_vector_rows_agree(name):
    """On grids where cubes do unlock: batch = sequential play, vector rows (mixed with a
    reference row and another seed) = their scalar twins, evaluate too, and boundaries hit
    exactly (tasks on an uneven boundary) stay consistent."""
    n, irr, prof = NEW_LAYOUTS[name]
    d = n + irr
    seeds = [3, 11, 12]
    profs = [prof, "reference", prof]
    twins = [ToyStudent(n, K, irr, seed=s, profile=p) for s, p in zip(seeds, profs)]
    m = 2000
    streams = [grid_curriculum(ToyStudent(n, K, irr, seed=s, profile=prof),
                               np.random.default_rng(s), m) for s in seeds]
    st = twins[0]._structure
    if st.edges is not None:  # tasks exactly on boundaries
        on_edge = np.random.default_rng(0).random((20, d))
        on_edge[:, st.relevant] = st.edges[np.arange(n), np.arange(20)[:, None] % (K - 1)]
        if st.rot is None:
            streams[0][100:120] = on_edge
    seq = ToyStudent(n, K, irr, seed=3, profile=prof)
    r_seq = np.array([seq.run_episode(t) for t in streams[0]])
    bat = ToyStudent(n, K, irr, seed=3, profile=prof)
    r_bat = np.concatenate([bat.run_episodes(streams[0][:900]), bat.run_episodes(streams[0][900:])])
    np.testing.assert_array_equal(r_seq, r_bat)
    assert seq.n_unlocked >= 6 and seq.n_mastered >= 3  # the stream does exercise the grid
    vec = VectorToyStudent(3, n, K, irr, profiles=profs, structure_seeds=np.array(seeds))
    vt = np.stack(streams, axis=1)
    for t in range(m):
        np.testing.assert_array_equal(vec.run_episodes_batch(vt[t]),
                                      [tw.run_episode(vt[t, b]) for b, tw in enumerate(twins)])
    np.testing.assert_array_equal(vec.percent_mastered(), [tw.percent_mastered() for tw in twins])
    np.testing.assert_array_equal(vec.percent_unlocked(), [tw.percent_unlocked() for tw in twins])
    np.testing.assert_array_equal(twins[0].run_episodes(np.zeros((0, d))), [])
    probe = np.stack([np.random.default_rng(5).random((400, d))] * 3)
    np.testing.assert_array_equal(vec.evaluate(probe),
                                  np.stack([tw.evaluate(probe[0]) for tw in twins]))
    copy = vec.student(2)
    more = grid_curriculum(copy, np.random.default_rng(9), 300)
    np.testing.assert_array_equal(copy.run_episodes(more), twins[2].run_episodes(more))


def test_rotated_grid_boundaries_are_not_axis_aligned_and_every_cube_is_reachable():
    """At 30 degrees: a task's cube is that of its latent point 0.5 + s R (x - 0.5)
    (s = cos + sin); stepping along a task axis changes both latent indices, stepping along
    the rotated axis only one; tasks whose latent point leaves the grid (1 - 1/s^2 = 46% of
    the plane) return the floor and count nothing; yet a patient teacher masters every cube."""
    s = ToyStudent(2, 10, seed=0, profile="rotated")
    th = np.radians(30.0)
    scale = np.cos(th) + np.sin(th)
    rot = scale * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    x = np.random.default_rng(0).random((20000, 2))
    u = 0.5 + (x - 0.5) @ rot.T
    off = ((u < 0) | (u > 1)).any(axis=1)
    assert abs(off.mean() - (1 - 1 / scale**2)) < 0.01
    keys = np.asarray(s._latent_keys(x))
    np.testing.assert_array_equal(keys == -1, off)
    iu = np.minimum(np.floor(u[~off] * 10), 9).astype(int)
    np.testing.assert_array_equal(keys[~off], iu[:, 0] + 10 * iu[:, 1])
    # along the task axis x0 both latent indices change; along R^T e0 only the first
    line = np.stack([np.linspace(0.3, 0.7, 200), np.full(200, 0.5)], axis=1)
    k_line = np.asarray(s._latent_keys(line))
    assert len(set(k_line % 10)) > 1 and len(set(k_line // 10)) > 1
    along = 0.5 + np.outer(np.linspace(-0.25, 0.25, 200), rot[0] / scale**2) + [0, 0.0123]
    k_along = np.asarray(s._latent_keys(along))
    assert len(set(k_along % 10)) > 1 and len(set(k_along // 10)) == 1
    # off the grid: the floor, nothing counted, even next to the unlocked start cube
    far = x[off][:50]
    before = s.state_dict()
    assert np.all(s.run_episodes(far) == 0.0)
    after = s.state_dict()
    np.testing.assert_array_equal(before["counts"], after["counts"])
    # every latent cube has tasks: the curriculum masters all 100
    rng = np.random.default_rng(1)
    s.run_episodes(grid_curriculum(s, rng, 100 * 100, per_cube=100, uniform=0.0))
    assert s.percent_mastered() == 100.0


def test_uneven_boundaries_have_random_offsets_and_widths_and_keep_the_other_draws():
    """uneven=1: each axis's inner boundaries are sorted uniforms (per seed), so widths vary
    widely (some cubes thin); a task on a boundary belongs to the upper cube; uneven=0.5 is
    midway to the regular grid; the other layout draws (mirror, starts, noise) do not move."""
    widths = []
    for seed in range(6):
        s = ToyStudent(2, 10, seed=seed, profile="uneven")
        e = s._structure.edges
        assert e.shape == (2, 9) and np.all(np.diff(e, axis=1) > 0) and 0 < e.min() and e.max() < 1
        w = np.diff(np.concatenate([np.zeros((2, 1)), e, np.ones((2, 1))], axis=1), axis=1)
        widths.append(w)
        # a task exactly on boundary j of axis 0 is in cube j + 1 there
        t = np.array([[e[0, 3], 0.0], [np.nextafter(e[0, 3], 0), 0.0]])
        np.testing.assert_array_equal(np.asarray(s._latent_keys(t)) % 10, [4, 3])
    widths = np.asarray(widths)
    assert widths.min() < 0.03 and widths.max() > 0.2  # regular: all 0.1
    assert not np.allclose(widths[0], widths[1])
    half = ToyStudent(2, 10, seed=0, profile=SkillProfile(uneven=0.5))._structure.edges
    full = ToyStudent(2, 10, seed=0, profile="uneven")._structure.edges
    np.testing.assert_allclose(half, 0.5 * np.arange(1, 10) / 10 + 0.5 * full)
    plain = ToyStudent(2, 10, seed=4, profile=SkillProfile(mirror=True, noise=0.1))._structure
    both = ToyStudent(2, 10, seed=4, profile=SkillProfile(mirror=True, noise=0.1, uneven=1.0,
                                                         rotation=20.0))._structure
    np.testing.assert_array_equal(plain.mirror, both.mirror)
    np.testing.assert_array_equal(plain.starts, both.starts)
    assert plain.noise_seed == both.noise_seed
    with pytest.raises(ValueError):
        SkillProfile(rotation=90.0)
    with pytest.raises(ValueError):
        SkillProfile(uneven=1.5)
    with pytest.raises(TypeError):
        SkillProfile(rotation="30")


def test_toy_validity_experiment_poses_the_new_structures():
    """The toy_validity study (issue 27 item 8) runs the paper's teachers, the Oracle and
    Cell-LP (5 and 7 cells) on the reference toy, the rotated / uneven grids and 10 irrelevant
    dimensions; every configuration builds a student whose layout is the one named."""
    from teacher_student_env.experiments import load_experiment

    exp = load_experiment("toy_validity")
    runs = exp.expand(1.0)
    assert {"random", "riac", "covar-gmm", "alp-gmm", "cell-lp", "cell-lp+7"} <= set(exp.teachers)
    assert {r.teacher_kwargs.get("n_cells") for r in runs if r.teacher == "cell-lp+7"} == {7}
    seen = {}
    for r in runs:
        toy = r.config["toy"]
        s = ToyStudent(toy["n_dims"], toy["cubes_per_dim"], toy["irrelevant_dims"], seed=0,
                       profile=toy.get("profile"))
        seen[r.config_id] = (s.profile.rotation, s.profile.uneven, s.irrelevant_dims)
    assert seen["reference"] == (0.0, 0.0, 0)
    assert seen["rotated"] == (30.0, 0.0, 0) and seen["uneven"] == (0.0, 1.0, 0)
    assert seen["disguised-10"] == (30.0, 1.0, 10)
    assert {v[2] for v in seen.values()} == {0, 10}
