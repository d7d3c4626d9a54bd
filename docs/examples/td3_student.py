"""Plug another torchrl agent into the teacher-student loop: a TD3 student.

The factory lives in the package, ``teacher_student_env.students.td3.make_td3_student`` (so
``tse train --student teacher_student_env.students.td3:make_td3_student`` and experiment files
reach it from an installed wheel); this script, which runs from a clone of the repository only
(``docs/examples/`` is not installed), trains it on a curriculum of PointMassReach tasks chosen
by ALP-GMM for 3,000 steps (about 2 CPU minutes on the project's 2-core machine)::

    python docs/examples/td3_student.py
"""

from __future__ import annotations

from teacher_student_env.students.td3 import make_td3_student

__all__ = ["make_td3_student"]

if __name__ == "__main__":
    import baselines
    from teacher_student_env.evaluation import TestSet, evaluate

    student = make_td3_student(
        "teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(64, 64),
        batch_size=128, random_steps=500, update_after=256, update_every=1,
    )
    teacher = baselines.make("alp-gmm", student.task_space, seed=0)
    test_set = TestSet.uniform(student.task_space, n=20, seed=0)
    print("before:", evaluate(student, test_set, threshold=50.0).mean_return)
    while student.total_steps < 3000:
        task = teacher.sample_task()
        teacher.update(task, student.run_episode(task))
    ev = evaluate(student, test_set, threshold=50.0)
    print(f"after: mean return {ev.mean_return:.1f}, {ev.percent_mastered:.0f}% mastered")
