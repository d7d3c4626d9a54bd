"""``tse render RUN_DIR``: the trained student of a ``tse train`` run on chosen tasks, as a GIF
or an MP4.

The run's last checkpoint is loaded and the student plays one deterministic episode per task
(no learning), seeded as ``tse evaluate`` seeds its test episodes (the student's
``eval_seed`` plus the task's index in the test set, or in ``--tasks``), so each return
printed is the one the evaluation counts. Frames go one task after the other into one file,
each captioned with its task and return. ``.gif`` needs pillow (extra ``plot``); ``.mp4``
needs an ``ffmpeg`` program (or ``imageio`` with ``imageio-ffmpeg``), else a clear error.

Examples::

    tse render runs/x                                  # 3 tasks of the test set -> runs/x/render.gif
    tse render runs/x --tasks "0.5,3;2.5,1" --out st.gif
    tse render runs/x --n 5 --max-steps 2000 --every 4 --out runs/x/walk.mp4
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

HELP = "render the trained student of a tse train run on chosen tasks (GIF or MP4)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = __doc__.split("Examples::", 1)[1]
    p.add_argument("run_dir", type=Path, help="a directory written by tse train")
    p.add_argument("--tasks", default=None,
                   help="tasks to play: 'a,b;c,d' or JSON '[[a, b], [c, d]]' (default: --n tasks "
                        "of the run's test set)")
    p.add_argument("--n", type=int, default=3, help="test-set tasks when --tasks is not given (3)")
    p.add_argument("--out", type=Path, default=None,
                   help="output file, .gif or .mp4 (default RUN_DIR/render.gif)")
    p.add_argument("--max-steps", type=int, default=400,
                   help="steps shown per episode at most (default 400; the return is of them)")
    p.add_argument("--every", type=int, default=2, help="keep every k-th frame (default 2)")
    p.add_argument("--fps", type=float, default=25.0, help="frames per second of the file (25)")
    p.add_argument("--device", default=None, help="student device (default: the run's)")


def parse_tasks(text: str) -> list[list[float]]:
    """``"0.5,3;2,1"`` or ``"[[0.5, 3], [2, 1]]"`` -> ``[[0.5, 3.0], [2.0, 1.0]]``."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        try:
            value = [[float(x) for x in row.split(",")] for row in text.split(";") if row.strip()]
        except ValueError:
            raise ValueError(f"--tasks must look like '0.5,3;2,1' or '[[0.5, 3], [2, 1]]'; "
                             f"got {text!r}") from None
    if isinstance(value, (int, float)) or (value and not isinstance(value[0], list)):
        value = [value] if isinstance(value, list) else [[value]]
    if not value:
        raise ValueError("--tasks holds no task")
    from teacher_student_env.checks import check_real_array

    # JSON strings or bools ([["0.5", "3"]]) are refused, not parsed: TypeError
    arr = check_real_array("--tasks", value)
    if arr.ndim != 2:
        raise ValueError(f"--tasks must be rows of numbers; got {text!r}")
    return arr.tolist()


def load_trained_student(run_dir: Path, device: str | None = None) -> tuple[Any, Any, Any, Any]:
    """``(student, loaded run, test set, checkpoint)`` of a ``tse train`` run: the student
    built from the run's spec and restored from its last checkpoint (:func:`~teacher_student_env.
    run.load_run`)."""
    import dataclasses

    from teacher_student_env.run import build_run, load_run

    loaded = load_run(run_dir)
    spec = loaded.spec
    if spec.env is None:
        raise ValueError(f"{run_dir} is a run of your own objects: render its student yourself "
                         "(teacher_student_env.video.record_episode)")
    if spec.student == "toy":
        raise ValueError(f"{run_dir} is a toy-space run: its student plays no environment to render")
    if loaded.checkpoint is None:
        raise ValueError(f"{run_dir} has no checkpoint yet")
    if device is not None and device != spec.device:
        built = build_run(dataclasses.replace(spec, device=device))
        loaded = load_run(run_dir, teacher=built.teacher, student=built.student)
    student = loaded.student
    test_set = loaded.test_set
    if test_set is None:
        test_set = build_run(spec).test_set
    if test_set is None:
        raise ValueError(f"{run_dir} has no test set: give --tasks")
    return student, loaded, test_set, loaded.checkpoint


def _render_env(student: Any):
    """The student's env made again with ``render_mode="rgb_array"`` (from its gymnasium spec)."""
    import gymnasium as gym

    env_spec = getattr(getattr(student, "env", None), "spec", None)
    if env_spec is None:
        raise ValueError("the student's env has no gymnasium spec to remake it with rendering")
    return gym.make(env_spec, render_mode="rgb_array")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from teacher_student_env.checks import check_int
    from teacher_student_env.spaces import check_tasks, dim_names
    from teacher_student_env.video import (
        VIDEO_SUFFIXES,
        caption,
        mp4_writer,
        record_episode,
        write_animation,
    )

    out = args.out if args.out is not None else args.run_dir / "render.gif"
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"--out must end in .gif or .mp4; got {str(out)!r}")
    if out.suffix.lower() == ".mp4" and mp4_writer() is None:  # say so before rendering
        raise ValueError("writing .mp4 needs ffmpeg: install an ffmpeg program or "
                         "'pip install imageio imageio-ffmpeg'; or write a .gif")
    from teacher_student_env.checks import check_float

    check_int("--max-steps", args.max_steps, 1)
    check_int("--every", args.every, 1)
    check_float("--fps", args.fps, 0.0, 100.0, lo_open=True)  # before any episode is played
    rows = parse_tasks(args.tasks) if args.tasks is not None else None  # its syntax, before loading
    if rows is None:
        check_int("--n", args.n, 1)
    student, _, test_set, ckpt = load_trained_student(args.run_dir, args.device)
    space = student.task_space
    if rows is not None:
        tasks = check_tasks(np.asarray(rows), space, "--tasks")
        index = list(range(len(tasks)))
    else:
        n = check_int("--n", args.n, 1, len(test_set))
        index = sorted({int(i) for i in np.linspace(0, len(test_set) - 1, n).round()})
        tasks = test_set.tasks[index]
    names = dim_names(space)
    env = _render_env(student)
    frames: list[np.ndarray] = []
    try:
        for i, task in zip(index, tasks):
            shot, ret, steps = record_episode(
                env, lambda obs: student.act(obs, deterministic=True), task,
                seed=int(student.eval_seed) + i, max_steps=args.max_steps, every=args.every)
            label = ", ".join(f"{k}={v:.2f}" for k, v in zip(names, task))
            text = f"{label}\nreturn {ret:.1f} in {steps} steps"
            print(f"task {i}: {label}: return {ret:.2f} in {steps} steps")
            frames += [caption(f, text) for f in shot]
    finally:
        env.close()
    write_animation(frames, out, fps=args.fps)
    print(f"{len(frames)} frames of {len(tasks)} episode(s) from {ckpt.name} -> {out}")
    return 0
