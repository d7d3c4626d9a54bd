"""Where each teacher's episodes go on the toy (issue 27 item 8): the share of tasks played in a
locked cube (reward 0, nothing learnt), in an unlocked cube still below mastery (productive:
each such task moves a cube towards unlocking its neighbours or mastery) and in a mastered
cube (surplus practice), and, for ALP-GMM, the mean ALP it computed for each kind of task
(sampled from its 250-pair window at each refit).

    python -m benchmarks.toy_diagnosis --profiles reference,rotated --seeds 3 --episodes 20000
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import baselines
from teacher_student_env.toy import ToyStudent


def diagnose(teacher_name: str, profile: str, seed: int, episodes: int, cubes: int = 10,
             irrelevant: int = 0, kwargs: dict | None = None) -> dict:
    toy = ToyStudent(2, cubes, irrelevant, seed=seed, profile=profile)
    kw = {"success_threshold": 0.5} if teacher_name == "oracle" else {}
    kw.update(kwargs or {})
    t = baselines.make(teacher_name, toy.task_space, seed=seed, **kw)
    kinds = np.zeros(episodes, dtype=np.int8)  # 0 locked / off-grid, 1 productive, 2 surplus
    alp_by_kind: list[list[float]] = [[], [], []]
    u = toy.profile.unlock_count
    t0 = time.process_time()
    for e in range(episodes):
        x = t.sample_task()
        if not toy.is_unlocked(x[None])[0]:
            kinds[e] = 0
        else:
            kinds[e] = 1 if toy.counts(x[None])[0] < u + 1 else 2
        t.update(x, toy.run_episode(x))
        if teacher_name == "alp-gmm" and (e + 1) % 250 == 0:
            win = t.window_data()
            last = kinds[e + 1 - win["alp"].shape[0]: e + 1]
            for k in range(3):
                alp_by_kind[k].extend(win["alp"][last == k].tolist())
    out = {"teacher": teacher_name, "profile": profile, "seed": seed, "episodes": episodes,
           "mastered": toy.percent_mastered(), "unlocked": toy.percent_unlocked(),
           "locked_share": float((kinds == 0).mean()), "productive_share": float((kinds == 1).mean()),
           "surplus_share": float((kinds == 2).mean()), "cpu_s": time.process_time() - t0}
    if teacher_name == "alp-gmm":
        out["mean_alp"] = [float(np.mean(a)) if a else None for a in alp_by_kind]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--teachers", default="random,riac,covar-gmm,alp-gmm,cell-lp")
    ap.add_argument("--profiles", default="reference,rotated")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=20000)
    ap.add_argument("--out", default=None, help="JSON-lines file for the records")
    a = ap.parse_args()
    rows = []
    for prof in a.profiles.split(","):
        for name in a.teachers.split(","):
            recs = [diagnose(name, prof, s, a.episodes) for s in range(a.seeds)]
            rows.extend(recs)
            med = {k: float(np.median([r[k] for r in recs]))
                   for k in ("mastered", "locked_share", "productive_share", "surplus_share")}
            alp = ""
            if name == "alp-gmm":
                alp = " mean ALP (locked, productive, surplus): " + ", ".join(
                    f"{np.mean([r['mean_alp'][k] for r in recs if r['mean_alp'][k] is not None]):.3f}"
                    for k in range(3))
            print(f"{prof:10s} {name:10s} mastered {med['mastered']:5.1f}  locked "
                  f"{100 * med['locked_share']:4.1f}%  productive {100 * med['productive_share']:4.1f}%  "
                  f"surplus {100 * med['surplus_share']:4.1f}%{alp}", flush=True)
    if a.out:
        with open(a.out, "w") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in rows)


if __name__ == "__main__":
    main()
