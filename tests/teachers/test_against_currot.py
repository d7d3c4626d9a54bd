"""Cross-checks against psclklnk/currot's teachers, on recorded data.

The reference's code was run outside the project (a scratch venv; see the "Reference
cross-checks" section of ``benchmarks/RESULTS.md``) on recorded (task, return) streams; its
outputs are stored in ``tests/data/reference_currot/`` (data, not code) and ours are computed
here on the same streams.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

from baselines import ACL
from teacher_student_env import make_task_space

DATA = Path(__file__).resolve().parents[1] / "data" / "reference_currot"


def _load(name: str) -> dict:
    with gzip.open(DATA / name, "rt") as f:
        return json.load(f)


@pytest.mark.parametrize("n_bins", ["10", "50"])
def test_acl_bandit_probabilities_equal_the_references_on_a_recorded_stream(n_bins):
    data = _load("acl.json.gz")
    run = data["runs"][n_bins]
    t = ACL(make_task_space(run["low"], run["high"]), seed=0, n_bins=run["n_bins"], eta=data["eta"],
            eps=data["eps"])
    expected = run["reference_probabilities"]
    checked = 0
    for i, (task, r) in enumerate(zip(run["tasks"], run["returns"]), 1):
        t.update(np.array(task), r)
        if str(i) in expected:
            ref = np.array(expected[str(i)])
            np.testing.assert_allclose(t.probabilities(), ref, rtol=1e-9, atol=1e-15)
            checked += 1
    assert checked == len(expected) >= 2
    # the stream teaches the bandit something: far from uniform at the end
    assert ref.max() > 10 / t.n_arms


def test_vds_weights_the_unexplored_tasks_as_the_reference_does():
    """On one-step episodes (the reference's TD target is then the return, ours' Monte-Carlo
    target the same) where only x < 0.4 was played, the reference's candidate weights rise
    towards the unexplored end (x-fifths, mean over its 5 seeds: 0.08, 0.09, 0.11, 0.24, 0.48).
    Ours must rise the same way and put at least as much mass on the last fifth as the
    reference's lowest seed; ours concentrates somewhat more (benchmarks/RESULTS.md)."""
    from baselines import VDS

    data = _load("vds.json.gz")
    ref = np.array([r["mass_per_fifth"] for r in data["reference"]])
    t = VDS(make_task_space(data["low"], data["high"]), seed=0, update_interval=data["update_interval"],
            replay_size=1000)
    t.update_many(np.array(data["tasks"]), np.array(data["returns"]))
    x, w = t.candidates[:, 0], t.likelihoods
    ours = np.array([w[(x >= a) & (x < b)].sum() for a, b in zip(np.arange(0, 1, 0.2), np.arange(0.2, 1.2, 0.2))])
    assert np.all(np.diff(ref.mean(axis=0))[1:] > 0)  # the reference's own shape, as recorded
    assert ours[4] > ours[3] > ours[2] > max(ours[0], ours[1])
    assert ours[4] >= ref[:, 4].min() and ours[:2].sum() <= ref[:, :2].sum(axis=1).max()


def _w2(a: np.ndarray, b: np.ndarray) -> float:
    """The 2-Wasserstein distance between two equal-size point sets (an optimal assignment)."""
    from scipy.optimize import linear_sum_assignment

    d = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    rows, cols = linear_sum_assignment(d)
    return float(np.sqrt(d[rows, cols].mean()))


def test_currot_particles_stay_as_close_to_the_references_as_its_own_seeds_are():
    """The reference's CurrOT recorded a stream of 40 updates of 20 episodes on the point mass
    (sampled by itself, seed 0) and replayed it with two other seeds. Fed the same stream from
    the same initial particles, ours waits at the first update as the reference does (the mean
    estimated performance, 3.35, is below delta = 4), and afterwards its particle set is as far
    from the reference's seed-0 set as the reference's own other seeds are, plus 0.5."""
    from baselines import CURROT
    from teacher_student_env.distributions import SampleSet
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv, gate_task_space

    data = _load("currot.json.gz")
    space = gate_task_space(None)
    init = np.array(data["init"])
    t = CURROT(space, seed=0, initial_distribution=SampleSet(space, init),
               target_distribution=PointMassGateEnv.target_distribution(space), success_threshold=4.0,
               epsilon=0.5, update_interval=20, wait_until_threshold=True, n_samples=100)
    # start from the reference's exact particles (ours draws its initial particles from the set)
    state = t.state_dict()
    state["algorithm"]["particles"] = init.copy()
    t.load_state_dict(state)
    ref = {s: {int(k): np.array(v) for k, v in p.items()} for s, p in data["particles"].items()}
    for k, batch in enumerate(data["batches"][:20], 1):  # updates 1-20 (40 are recorded)
        t.update_many(np.array(batch["contexts"]), np.array(batch["returns"]))
        if k == 1:
            np.testing.assert_allclose(t.particles(), ref["0"][1], atol=1e-7)
            np.testing.assert_allclose(ref["1"][1], ref["0"][1], atol=1e-7)
        elif k in ref["0"]:
            own = max(_w2(ref[s][k], ref["0"][k]) for s in ("1", "2"))
            assert _w2(t.particles(), ref["0"][k]) <= own + 0.5, k
            np.testing.assert_allclose(t.particles().mean(axis=0), ref["0"][k].mean(axis=0), atol=0.6)


def test_spdl_updates_match_the_references_on_a_recorded_stream():
    """currot's SelfPacedTeacherV2 (point-mass settings) recorded batches of 20 tasks it sampled
    and their (synthetic) values, and its Gaussian after each update. Ours, fed the same batches,
    takes the same first-phase steps (to KL < 1e-6: the same optimum of the same problem,
    trust-constr there, SLSQP here). The first second-phase step goes towards one of the two
    target modes (x = -3 or +3), a choice the sampled KL estimates make (different draws): the
    step must have the reference's length, with the same gate width and standard deviations."""
    from baselines import SPDL
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv, gate_task_space

    data = _load("spdl.json.gz")
    space = gate_task_space(None)
    t = SPDL(space, seed=0, initial_distribution=PointMassGateEnv.initial_distribution(space),
             target_distribution=PointMassGateEnv.target_distribution(space), success_threshold=4.0,
             update_interval=20, max_kl=0.25, std_lower_bound=[0.2, 0.1875], kl_threshold=8000.0,
             use_value_fn=False)
    updates = data["updates"]
    assert [u["phase2"] for u in updates] == [False, False, True]
    for rec in updates[:2]:
        t.update_many(np.array(rec["contexts"]), np.array(rec["values"]))
        assert _gauss_kl(np.array(rec["mean"]), np.array(rec["cov"]), t.mean(), t.covariance()) < 1e-6
    before = t.mean()
    t.update_many(np.array(updates[2]["contexts"]), np.array(updates[2]["values"]))
    ref_mean, ref_cov = np.array(updates[2]["mean"]), np.array(updates[2]["cov"])
    np.testing.assert_allclose(abs(t.mean()[0] - before[0]), abs(ref_mean[0] - before[0]), rtol=0.05)
    np.testing.assert_allclose(t.mean()[1], ref_mean[1], atol=0.05)
    np.testing.assert_allclose(np.sqrt(np.diag(t.covariance())), np.sqrt(np.diag(ref_cov)), rtol=0.05)


def _gauss_kl(m0: np.ndarray, c0: np.ndarray, m1: np.ndarray, c1: np.ndarray) -> float:
    """KL(N(m0, c0) || N(m1, c1))."""
    inv = np.linalg.inv(c1)
    dm = m1 - m0
    return float(0.5 * (np.trace(inv @ c0) + dm @ inv @ dm - m0.shape[0]
                        + np.log(np.linalg.det(c1) / np.linalg.det(c0))))
