"""Teacher speed: episodes per second of each baseline with a trivial fake student.

Each row plays ``--episodes`` episodes of the CTS loop on the 2-D unit task space with a fake
student whose return is a cheap function of the task (about a microsecond), so the numbers
are the teachers' own cost plus the loop's:

* ``sequential``: ``sample_task()`` / student / ``update()`` per episode;
* ``batched``: ``sample_tasks(h)`` / student on the batch / ``update_many()`` with
  ``h = sampling_horizon()`` (the tasks left from the current distribution; 1,024 for Random,
  whose horizon is unlimited), the same algorithm as the sequential loop;
* ``toy``: the sequential loop with the real 2-D toy student (``ToyStudent(2, 10)``, the
  reference space of Appendix A) instead of the fake one: the "2-D toy loop" of issue 15's
  targets (ADR >= 2,000, SPDL, GoalGAN and Setter-Solver >= 300 episodes per CPU second).

Teachers that take knowledge get the toy's declared knowledge
(:func:`teacher_student_env.knowledge.toy_knowledge`: success threshold 0.765, the
origin-corner initial distribution, the uniform target; TeachMyAgent's high level) under the
per-teacher ``KWARGS`` below.

Reference, measured in the same run: the GMM teachers with ``gmm_backend="sklearn"``
(scikit-learn's ``GaussianMixture`` refits, one thread), on ``--sklearn-episodes`` episodes
(their refits take seconds). ``eps/s`` is wall-clock, ``cpu eps/s`` uses the process's CPU
time (steadier on a shared machine); the table gives the median of ``--repeats`` runs and
the ratios to the reference and to this project's targets (issue 2: ALP-GMM and Covar-GMM
7,000, RIAC 4,000, Random 100,000 through batched calls; issue 15, on CPU time: ADR 2,000,
SPDL 300 (its optimisation amortised over its 40-episode interval), GoalGAN and Setter-Solver
300, their network training amortised over their update intervals, with the original's
network sizes and training schedules; torch limited to one thread inside their updates;
issue 16, on CPU time on the toy loop: CURROT, Robust PLR, ACCEL and SFL 1,000, CURROT's
optimisation amortised over its update interval).

On the toy loop a task the teacher marks for evaluation only (``teacher.last_task_eval_only``:
Robust PLR's and ACCEL's new tasks, SFL's rollouts) is played with ``ToyStudent.evaluate`` (no
learning), as the training driver plays it. SFL runs with probing rounds that fit the budget
(200 candidates x 5 rollouts, then 2,000 training episodes: the toy experiment files'
setting); its defaults (5,000 x 10 rollouts) probe for 50,000 episodes first.

    OMP_NUM_THREADS=1 python -m benchmarks.teacher_speed
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

TEACHERS = ("random", "oracle", "riac", "covar-gmm", "alp-gmm", "adr", "spdl", "goal-gan",
            "setter-solver", "currot", "robust-plr", "accel", "sfl")
TARGETS = {"alp-gmm": 7000.0, "covar-gmm": 7000.0, "riac": 4000.0, "random": 100000.0,
           "adr": 2000.0, "spdl": 300.0, "goal-gan": 300.0, "setter-solver": 300.0,
           "currot": 1000.0, "robust-plr": 1000.0, "accel": 1000.0, "sfl": 1000.0}
#: Targets on CPU time (issues 15 and 16) rather than wall time.
CPU_TARGETS = ("adr", "spdl", "goal-gan", "setter-solver", "currot", "robust-plr", "accel",
               "sfl")
LOOPS = ("sequential", "batched", "toy")
#: the fake student succeeds (return 0.5 and more) only in part of the lower-left strip
KWARGS: dict[str, dict[str, Any]] = {
    "oracle": {"success_threshold": 0.5},
    "goal-gan": {"success_threshold": 0.5},
    "setter-solver": {"success_threshold": 0.5},
    "sfl": {"n_candidates": 200, "n_rollouts": 5, "n_to_save": 20, "update_interval": 2000},
}


def student_return(task: np.ndarray) -> float:
    """Fake student: progress in the lower-left corner, a constant elsewhere (about 1 us)."""
    return 0.9 * task[1] if task[0] < 0.3 else 0.2


def student_returns(tasks: np.ndarray) -> np.ndarray:
    return np.where(tasks[:, 0] < 0.3, 0.9 * tasks[:, 1], 0.2)


#: Teachers also timed with noisy returns: GoalGAN trains only when some task's success rate
#: over its 2 rollouts is intermediate, which a deterministic student never gives, so its
#: plain row measures sampling only; the noisy row has it train at every interval.
NOISY = {"goal-gan": 0.3}


def teacher_kwargs(name: str, space: Any) -> dict[str, Any]:
    """``KWARGS[name]`` over the toy's declared knowledge (kept where the teacher takes it)."""
    import baselines
    from teacher_student_env.knowledge import toy_knowledge
    from teacher_student_env.run.builder import teacher_params_for

    return teacher_params_for(name, baselines.teacher_class(name), toy_knowledge(space),
                              KWARGS.get(name, {}))


def run(name: str, episodes: int, loop: str, seed: int = 0, noise: float = 0.0,
        **kwargs: Any) -> tuple[float, float]:
    """Wall and CPU seconds of ``episodes`` episodes (``noise``: std of Gaussian noise added
    to the fake student's returns, from a generator seeded with ``seed``)."""
    import baselines
    from teacher_student_env import make_task_space

    space = make_task_space([0, 0], [1, 1])
    teacher = baselines.make(name, space, seed=seed, **{**teacher_kwargs(name, space), **kwargs})
    rng = np.random.default_rng(seed)
    toy = None
    if loop == "toy":
        from teacher_student_env.toy import ToyStudent

        toy = ToyStudent(2, 10, seed=seed)
    w0, c0 = time.perf_counter(), time.process_time()
    if toy is not None:
        sample, update, play, evaluate = teacher.sample_task, teacher.update, toy.run_episode, toy.evaluate
        for _ in range(episodes):
            task = sample()
            if teacher.last_task_eval_only:
                update(task, float(evaluate(task[None])[0]))
            else:
                update(task, play(task))
    elif loop == "sequential":
        sample, update = teacher.sample_task, teacher.update
        if noise:
            for _ in range(episodes):
                task = sample()
                update(task, student_return(task) + noise * rng.standard_normal())
        else:
            for _ in range(episodes):
                task = sample()
                update(task, student_return(task))
    else:
        done = 0
        while done < episodes:
            h = teacher.sampling_horizon()
            n = min(1024 if h is None else h, episodes - done)
            tasks = teacher.sample_tasks(n)
            returns = student_returns(tasks)
            if noise:
                returns = returns + noise * rng.standard_normal(n)
            teacher.update_many(tasks, returns)
            done += n
    return time.perf_counter() - w0, time.process_time() - c0


def fit_times(repeats: int = 5) -> list[tuple[str, float, float]]:
    """CPU ms of one refit (k = 2..10, 250 points) per backend, on ALP-GMM-like
    (task, ALP) and Covar-GMM-like (task, time, return) data; median of ``repeats``."""
    from baselines.gmm import fit_mixtures

    rng = np.random.default_rng(0)
    t = rng.random((250, 2))
    alp_data = np.c_[t, np.where(t[:, 0] < 0.3, np.abs(rng.normal(0.3, 0.1, 250)), 0.0)]
    time_ = np.arange(250) / 250
    covar_data = np.c_[t, time_, np.where(t[:, 1] < 0.5, time_, 0.2)]
    out = []
    for label, X in (("(task, ALP), D=3", alp_data), ("(task, time, return), D=4", covar_data)):
        ms = {}
        for backend in ("numpy", "sklearn"):
            runs = []
            for r in range(repeats):
                c0 = time.process_time()
                fit_mixtures(X, range(2, 11), np.random.default_rng(r), backend=backend)
                runs.append(1e3 * (time.process_time() - c0))
            ms[backend] = statistics.median(runs)
        out.append((label, ms["numpy"], ms["sklearn"]))
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teachers", default=",".join(TEACHERS))
    p.add_argument("--episodes", type=int, default=20000)
    p.add_argument("--sklearn-episodes", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    import warnings

    # Robust PLR / ACCEL without a student value: the documented return-based score (once per
    # teacher, i.e. per repeat: not news here)
    warnings.filterwarnings("ignore", message=".*no value estimate.*", category=UserWarning)
    print("| refit data (250 points, k = 2..10) | numpy backend, CPU ms | sklearn backend, CPU ms | speed-up |")
    print("|---|---|---|---|")
    for label, a, b in fit_times():
        print(f"| {label} | {a:.1f} | {b:.1f} | {b / a:.1f}x |")
    print(flush=True)
    names = [n.strip() for n in args.teachers.split(",") if n.strip()]
    rows = []
    for name in names:
        for loop in LOOPS:
            ref = None
            if name in ("alp-gmm", "covar-gmm") and args.sklearn_episodes > 0 and loop != "toy":
                w, c = run(name, args.sklearn_episodes, loop, gmm_backend="sklearn")
                ref = (args.sklearn_episodes / w, args.sklearn_episodes / c)
                rows.append((f"{name} [sklearn]", loop, args.sklearn_episodes, *ref, None, None))
            for noise in (0.0, NOISY[name]) if name in NOISY and loop != "toy" else (0.0,):
                walls, cpus = [], []
                for r in range(args.repeats):
                    w, c = run(name, args.episodes, loop, seed=r, noise=noise)
                    walls.append(args.episodes / w)
                    cpus.append(args.episodes / c)
                eps, ceps = statistics.median(walls), statistics.median(cpus)
                label = f"{name} [noisy returns]" if noise else name
                rows.append((label, loop, args.episodes, eps, ceps, ref, TARGETS.get(name)))
                print(f"  {label:10s} {loop:10s} {eps:10,.0f} eps/s", flush=True)
    print()
    head = "| teacher | loop | episodes | eps/s | cpu eps/s | vs sklearn backend (cpu) | target | vs target |"
    print(head)
    print("|---|---|---|---|---|---|---|---|")
    for name, loop, n, eps, ceps, ref, target in rows:
        vs_ref = f"{ceps / ref[1]:.1f}x" if ref else "-"
        base = name.split(" ")[0]
        on_cpu = base in CPU_TARGETS
        tgt = f"{target:,.0f}{' (cpu)' if on_cpu else ''}" if target else "-"
        vs_t = f"{(ceps if on_cpu else eps) / target:.2f}" if target else "-"
        print(f"| {name} | {loop} | {n:,} | {eps:,.0f} | {ceps:,.0f} | {vs_ref} | {tgt} | {vs_t} |")


if __name__ == "__main__":
    main()
