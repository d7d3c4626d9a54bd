"""Callbacks of the training driver: what happens around the loop, one class per duty.

Interface (:class:`Callback`; override what you need, every method is optional)::

    on_run_start(ctx)                 the run directory is ready, the state restored
    on_episode_end(ctx, episode)      after teacher.update; episode: EpisodeRecord
    on_evaluation_start(ctx, n_tasks) an evaluation of n_tasks tasks begins
    on_evaluation(ctx, record)        an evaluation finished (the evals.jsonl record)
    on_checkpoint(ctx, path)          a checkpoint was written and made current
    on_run_end(ctx)                   the budget is spent (not called when the run fails)
    close(ctx)                        always called last (release files, bars, threads)
    state_dict() -> dict | None       plain data saved in every checkpoint (None: stateless)
    load_state_dict(state)            on resume, before on_run_start

``ctx`` is the :class:`~teacher_student_env.run.context.RunContext`: ``spec``, ``teacher``,
``student``, ``test_set``, ``threshold``, ``out_dir``, ``run_id``, ``steps``, ``episodes``,
``total_steps``, ``last_evaluation``, ``elapsed()`` and ``emit(event, *args)``.

Order: :func:`~teacher_student_env.run.train` calls the callbacks in the order
``JsonlLogger, [TensorBoard], [Progress], *yours, [Evaluation], Checkpointer``, and
``on_run_end`` / ``close`` in the reverse order. So on every episode your callbacks see the
episode before it is evaluated and checkpointed, every checkpoint holds the state of every
callback after the episode (and its evaluation), and the end-of-budget evaluation comes after
the final checkpoint (a run resumed with a larger budget continues as an uninterrupted one).
A callback's state is stored under its ``name`` (default: the class name; names must be
unique); a resumed run gives each callback the state saved under its name, if any.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import check_float, check_int
from ..evaluation import evaluate
from ..serialization import atomic_write_text, to_plain
from .context import EpisodeRecord, RunContext
from .files import JsonlLog, check_log_offset, write_checkpoint

__all__ = [
    "Callback",
    "Checkpointer",
    "EpisodeRecord",
    "Evaluation",
    "JsonlLogger",
    "Progress",
    "ProgressFile",
    "Snapshots",
    "TensorBoard",
]


_NEVER = 2**62  # a step count no budget reaches


class Callback:
    """Base class: every hook does nothing (see the module docstring)."""

    @property
    def name(self) -> str:
        return type(self).__name__

    def on_run_start(self, ctx: RunContext) -> None:
        pass

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        pass

    def on_evaluation_start(self, ctx: RunContext, n_tasks: int) -> None:
        pass

    def on_evaluation(self, ctx: RunContext, record: dict[str, Any]) -> None:
        pass

    def on_checkpoint(self, ctx: RunContext, path: Path) -> None:
        pass

    def on_run_end(self, ctx: RunContext) -> None:
        pass

    def close(self, ctx: RunContext) -> None:
        pass

    def state_dict(self) -> dict[str, Any] | None:
        return None

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


# ---------------------------------------------------------------------- logs
class JsonlLogger(Callback):
    """``episodes.jsonl`` and ``evals.jsonl``: one line per episode and per evaluation.

    Its state is the logs' byte offsets, taken after an fsync (so a checkpoint never points
    past what is on disk). On resume the logs are cut back to those offsets; a log shorter
    than its checkpoint says is refused (ValueError naming it), never padded.
    """

    name = "logs"

    def __init__(self) -> None:
        self._offsets = {"episodes": 0, "evals": 0}
        self._logs: dict[str, JsonlLog] = {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict):
            raise TypeError(f"the logs' state must be an object; got {type(state).__name__}")
        offsets = {}
        for key in ("episodes", "evals"):
            if key not in state:
                raise ValueError(f"{key} (the byte offset of {key}.jsonl) is missing")
            offsets[key] = check_int(key, state[key], 0)
        self._offsets = offsets

    def check_logs(self, out_dir: Path, steps: int, episodes: int,
                   evaluation: Evaluation | None) -> None:
        """Check, before anything is written, that the logs can be cut back to the restored
        offsets: each offset ends a line of a log at least that long; ``episodes.jsonl`` then
        holds exactly ``episodes`` lines, the last at that episode and step; ``evals.jsonl``
        ends with the evaluation the checkpoint recorded (empty without one). ValueError
        naming the log otherwise."""
        path = out_dir / "episodes.jsonl"
        last = check_log_offset(path, self._offsets["episodes"], lines=episodes)
        if last is not None and (last.get("episode"), last.get("step")) != (episodes, steps):
            raise ValueError(
                f"{path}: the last line before the checkpoint's offset is episode "
                f"{last.get('episode')!r} at step {last.get('step')!r}, but the checkpoint is at "
                f"episode {episodes}, step {steps}: the checkpoint does not match this log")
        path = out_dir / "evals.jsonl"
        last = check_log_offset(path, self._offsets["evals"])
        recorded = None if evaluation is None else evaluation.last
        found = None if last is None else (last.get("step"), last.get("episode"))
        wanted = None if recorded is None else (recorded.get("step"), recorded.get("episode"))
        if found != wanted:
            raise ValueError(
                f"{path}: the last evaluation before the checkpoint's offset is "
                f"{'none' if found is None else f'at step {found[0]!r}'}, but the checkpoint "
                f"recorded {'none' if wanted is None else f'one at step {wanted[0]!r}'}: the "
                "checkpoint does not match this log")

    def on_run_start(self, ctx: RunContext) -> None:
        for key, offset in self._offsets.items():
            path = ctx.out_dir / f"{key}.jsonl"
            size = path.stat().st_size if path.exists() else 0
            if size < offset:
                raise ValueError(
                    f"{path} holds {size} bytes but the checkpoint recorded {offset}: the log lost "
                    "lines written before the checkpoint; restore it or start a new run"
                )
            if size > offset:
                import os

                os.truncate(path, offset)
        self._logs = {k: JsonlLog(ctx.out_dir / f"{k}.jsonl") for k in self._offsets}

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        self._logs["episodes"].write(episode.to_dict())

    def on_evaluation(self, ctx: RunContext, record: dict[str, Any]) -> None:
        self._logs["evals"].write(record)

    def state_dict(self) -> dict[str, Any]:
        for log in self._logs.values():
            log.flush()
        return {k: log.offset() for k, log in self._logs.items()}

    def close(self, ctx: RunContext) -> None:
        for log in self._logs.values():
            log.close()
        self._logs = {}


# ---------------------------------------------------------------------- evaluation
class Evaluation(Callback):
    """Evaluate the student on the test set at step 0, each time the step counter passes a
    multiple of ``every`` (None: never in between), and at the end of the budget (unless the
    last evaluation was at that step). The record is emitted as ``on_evaluation``."""

    name = "evaluation"

    def __init__(self, every: int | None) -> None:
        self.every = None if every is None else check_int("eval_every", every, 1)
        self.next_eval = 0
        self.last: dict[str, Any] | None = None

    def state_dict(self) -> dict[str, Any]:
        return {"next_eval": self.next_eval, "last": self.last}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or "next_eval" not in state or "last" not in state:
            raise ValueError("the evaluation state needs next_eval and last")
        next_eval = check_int("next_eval", state["next_eval"], 0)
        last = state["last"]
        if last is not None and (not isinstance(last, dict) or type(last.get("step")) is not int):
            raise ValueError(f"last (the last evaluation) must be null or a record with an int "
                             f"step; got {last!r:.80}")
        self.next_eval = next_eval
        self.last = to_plain(last) if last is not None else None

    def evaluate_now(self, ctx: RunContext) -> dict[str, Any]:
        ctx.emit("on_evaluation_start", len(ctx.test_set))
        # a target-distribution test set asks for discounted returns and success rates
        gamma = ctx.test_set.params.get("gamma") if isinstance(ctx.test_set.params, dict) else None
        ev = evaluate(ctx.student, ctx.test_set, threshold=ctx.threshold, gamma=gamma).to_dict()
        record = {"step": ctx.steps, "episode": ctx.episodes, "time": ctx.elapsed(), **ev}
        self.last = record
        ctx.last_evaluation = record
        ctx.emit("on_evaluation", record)
        return record

    def _advance(self, steps: int) -> None:
        if self.every is None:
            self.next_eval = _NEVER
            return
        while self.next_eval <= steps:
            self.next_eval += self.every

    def on_run_start(self, ctx: RunContext) -> None:
        ctx.last_evaluation = self.last
        if ctx.steps == 0 and self.next_eval == 0:
            self.evaluate_now(ctx)
            self._advance(0)

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        if self.every is not None and ctx.steps >= self.next_eval:
            self.evaluate_now(ctx)
            self._advance(ctx.steps)

    def on_run_end(self, ctx: RunContext) -> None:
        if self.last is None or self.last["step"] != ctx.steps:
            self.evaluate_now(ctx)


# ---------------------------------------------------------------------- checkpoints
class Checkpointer(Callback):
    """A checkpoint each time the step counter passes a multiple of ``every``, and after the
    episode that spends the budget: teacher, student (with its replay buffer unless
    ``save_buffer=False``), counters and every stateful callback's state. Keeps the last
    ``keep`` checkpoints of this run."""

    name = "checkpoints"

    def __init__(self, every: int, *, keep: int = 2, save_buffer: bool = True) -> None:
        self.every = check_int("checkpoint_every", every, 1)
        self.keep = check_int("keep_checkpoints", keep, 1)
        self.save_buffer = bool(save_buffer)
        self.next_ckpt = self.every

    def state_dict(self) -> dict[str, Any]:
        return {"next_ckpt": self.next_ckpt}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or "next_ckpt" not in state:
            raise ValueError("the checkpointer's state needs next_ckpt")
        self.next_ckpt = check_int("next_ckpt", state["next_ckpt"], 1)

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        due = ctx.steps >= self.next_ckpt
        while self.next_ckpt <= ctx.steps:
            self.next_ckpt += self.every
        if due or ctx.steps >= ctx.total_steps:
            self.write(ctx)

    def write(self, ctx: RunContext) -> Path:
        state = {"steps": ctx.steps, "episodes": ctx.episodes, "elapsed": ctx.elapsed(),
                 "training_episodes": ctx.training_episodes, "callbacks": ctx.callback_states()}
        path = write_checkpoint(ctx.out_dir, ctx.run_id, ctx.teacher, ctx.student, state,
                                save_buffer=self.save_buffer, keep=self.keep)
        ctx.emit("on_checkpoint", path)
        return path


# ---------------------------------------------------------------------- snapshots
class Snapshots(Callback):
    """The teacher's :meth:`~teacher_student_env.teacher.Teacher.snapshot` after chosen episode
    counts (the curriculum over time, paper Figures 2, 7, 8).

    ``snapshots`` is a list of ``{"episode": e, "snapshot": plain data}``, the snapshot taken
    after ``e`` episodes (0: before the first), i.e. just before the next task is sampled. It
    is saved in checkpoints, so it survives a resume.
    """

    name = "snapshots"

    def __init__(self, episodes: Any) -> None:
        self.episodes = tuple(sorted({check_int("snapshot episode", int(e) if isinstance(e, float)
                                                else e, 0) for e in episodes}))
        self.snapshots: list[dict[str, Any]] = []

    def _take(self, ctx: RunContext) -> None:
        e = ctx.episodes
        if e in self.episodes and not any(s["episode"] == e for s in self.snapshots):
            self.snapshots.append({"episode": e, "snapshot": to_plain(ctx.teacher.snapshot())})

    def on_run_start(self, ctx: RunContext) -> None:
        self._take(ctx)

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        self._take(ctx)

    def state_dict(self) -> dict[str, Any]:
        return {"snapshots": self.snapshots}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.snapshots = to_plain(list(state["snapshots"]))


# ---------------------------------------------------------------------- tensorboard
class TensorBoard(Callback):
    """TensorBoard events under ``out_dir/tb``: training returns and lengths, evaluations,
    and histograms of the tasks per dimension (needs ``tensorboard``).

    A histogram covers the training tasks since the previous one; one is written at every
    evaluation, every ``histogram_every`` episodes (an int >= 1, default 1000) and at the run's
    end, so that a run without a test set gets them too and at most ``histogram_every`` tasks
    are ever held in memory. Tasks played since the last histogram of an interrupted run are
    not carried over to its resume.
    """

    name = "tensorboard"

    def __init__(self, *, histogram_every: int = 1000) -> None:
        self.histogram_every = check_int("histogram_every", histogram_every, 1)
        try:  # fail before the run directory is touched
            from torch.utils.tensorboard import SummaryWriter
        except ImportError as exc:
            raise ImportError(
                "tensorboard=True needs torch and tensorboard: pip install "
                "'teacher-student-env[torchrl]' tensorboard"
            ) from exc
        self._writer_cls = SummaryWriter
        self.writer = None
        self.tasks: list[np.ndarray] = []

    def on_run_start(self, ctx: RunContext) -> None:
        self.writer = self._writer_cls(log_dir=str(ctx.out_dir / "tb"), purge_step=ctx.steps or None)

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        self.writer.add_scalar("train/return", episode.episodic_return, episode.step)
        self.writer.add_scalar("train/episode_length", episode.length, episode.step)
        self.tasks.append(np.asarray(episode.task, dtype=np.float64))
        if len(self.tasks) >= self.histogram_every:
            self._write_histograms(ctx, episode.step)

    def _write_histograms(self, ctx: RunContext, step: int) -> None:
        """One histogram per task dimension of the buffered tasks (then emptied)."""
        from ..spaces import dim_names

        if not self.tasks:
            return
        arr = np.stack(self.tasks)
        space = getattr(ctx.teacher, "task_space", None)
        names = dim_names(space) if space is not None else tuple(f"p{i}" for i in range(arr.shape[1]))
        for i, dim in enumerate(names):
            self.writer.add_histogram(f"teacher/task_{dim}", arr[:, i], step)
        self.tasks.clear()

    def on_evaluation(self, ctx: RunContext, record: dict[str, Any]) -> None:
        step = record["step"]
        self.writer.add_scalar("eval/percent_mastered", record["percent_mastered"], step)
        self.writer.add_scalar("eval/mean_return", record["mean_return"], step)
        self._write_histograms(ctx, step)
        self.writer.flush()

    def on_run_end(self, ctx: RunContext) -> None:
        if self.writer is not None:
            self._write_histograms(ctx, ctx.steps)
            self.writer.flush()

    def close(self, ctx: RunContext) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


# ---------------------------------------------------------------------- progress
class Progress(Callback):
    """A progress bar of the steps actually run (tqdm when installed, else a line on stderr
    every 2 s). The bar stays live during evaluations: it says ``evaluating N tasks`` and its
    clock keeps ticking. When the last episode overshoots the budget, the total grows to the
    steps run."""

    name = "progress"

    def __init__(self, *, interval: float = 2.0, stream: Any = None) -> None:
        self.interval = check_float("interval", interval, 0.0, lo_open=True)
        self.stream = stream
        self.bar = None
        self._last_print = 0.0
        self._t0 = 0.0
        self._s0 = 0
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()
        self._mastered = "-"

    def on_run_start(self, ctx: RunContext) -> None:
        self._t0 = time.perf_counter()
        self._s0 = ctx.steps
        if ctx.last_evaluation is not None:
            self._mastered = f"{ctx.last_evaluation['percent_mastered']:.1f}%"
        try:
            from tqdm.auto import tqdm
        except ImportError:
            tqdm = None
        if tqdm is not None:
            self.bar = tqdm(total=ctx.total_steps, initial=ctx.steps, unit="step",
                            dynamic_ncols=True, smoothing=0.1, file=self.stream or sys.stderr)

    def _show(self, ctx: RunContext, phase: str = "", force: bool = False) -> None:
        steps = ctx.steps
        if self.bar is not None:
            self.bar.total = max(self.bar.total, steps)
            self.bar.set_postfix_str(
                f"episodes={ctx.episodes}, mastered={self._mastered}{', ' + phase if phase else ''}",
                refresh=False)
            self.bar.update(steps - self.bar.n)  # refreshes at most every mininterval
            if force:
                self.bar.refresh()
            return
        now = time.perf_counter()
        if not force and now - self._last_print < self.interval:
            return
        self._last_print = now
        total = max(ctx.total_steps, steps)
        speed = (steps - self._s0) / max(now - self._t0, 1e-9)
        print(
            f"step {steps}/{total} ({100.0 * steps / total:.1f}%) | episodes {ctx.episodes} | "
            f"mastered {self._mastered} | {speed:.0f} steps/s{' | ' + phase if phase else ''}",
            file=self.stream or sys.stderr, flush=True,
        )

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        self._show(ctx, force=ctx.steps >= ctx.total_steps)

    def on_evaluation_start(self, ctx: RunContext, n_tasks: int) -> None:
        phase = f"evaluating {n_tasks} tasks"
        self._show(ctx, phase, force=True)
        self._stop.clear()
        t0 = time.perf_counter()

        def tick() -> None:
            while not self._stop.wait(1.0 if self.bar is not None else self.interval):
                self._show(ctx, f"{phase} ({time.perf_counter() - t0:.0f} s)", force=True)

        self._ticker = threading.Thread(target=tick, name="tse-progress", daemon=True)
        self._ticker.start()

    def _stop_ticker(self) -> None:
        if self._ticker is not None:
            self._stop.set()
            self._ticker.join()
            self._ticker = None

    def on_evaluation(self, ctx: RunContext, record: dict[str, Any]) -> None:
        self._stop_ticker()
        self._mastered = f"{record['percent_mastered']:.1f}%"
        self._show(ctx, force=True)

    def close(self, ctx: RunContext) -> None:
        self._stop_ticker()
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class ProgressFile(Callback):
    """Report progress in ``out_dir/progress.json`` (atomically replaced, at most every
    ``interval`` seconds, and at each evaluation and at the end), for a driver that watches
    runs in other processes (``tse bench``): ``{"steps", "total_steps", "episodes",
    "steps_per_s" (this process), "eta_s", "phase" ("training", "evaluating", "done"),
    "updated" (Unix time)}``."""

    name = "progress-file"

    def __init__(self, interval: float = 2.0) -> None:
        self.interval = check_float("interval", interval, 0.0)
        self._last = 0.0
        self._t0 = 0.0
        self._s0 = 0

    def _write(self, ctx: RunContext, phase: str) -> None:
        import json

        now = time.perf_counter()
        self._last = now
        rate = (ctx.steps - self._s0) / max(now - self._t0, 1e-9)
        left = max(0, ctx.total_steps - ctx.steps)
        data = {"steps": ctx.steps, "total_steps": ctx.total_steps, "episodes": ctx.episodes,
                "steps_per_s": rate, "eta_s": (left / rate) if rate > 0 else None,
                "phase": phase, "updated": time.time()}
        atomic_write_text(ctx.out_dir / "progress.json", json.dumps(data))

    def on_run_start(self, ctx: RunContext) -> None:
        self._t0 = time.perf_counter()
        self._s0 = ctx.steps
        self._write(ctx, "training")

    def on_episode_end(self, ctx: RunContext, episode: EpisodeRecord) -> None:
        if time.perf_counter() - self._last >= self.interval:
            self._write(ctx, "training")

    def on_evaluation_start(self, ctx: RunContext, n_tasks: int) -> None:
        self._write(ctx, "evaluating")

    def on_evaluation(self, ctx: RunContext, record: dict[str, Any]) -> None:
        self._write(ctx, "training")

    def on_run_end(self, ctx: RunContext) -> None:
        self._write(ctx, "done")
