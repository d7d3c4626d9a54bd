"""``tse train-teacher``: train an RL teacher from a config file, with checkpoints and exact resume.

Examples::

    tse train-teacher teacher.toml --out runs/rlt          # keys: RLTeacherTrainingConfig fields
    tse train-teacher --out runs/rlt --resume              # continue runs/rlt where it stopped
    tse train-teacher teacher.toml --out runs/rlt --set total_steps=2000000 --set seed=3
    tse train-teacher teacher.toml --out runs/rlt --import my_students.py

A config (TOML or JSON) holds the fields of
:class:`baselines.rl_teacher_config.RLTeacherTrainingConfig`; the student families are a list
``students`` (``[[students]]`` tables in TOML), each with ``family`` = ``"toy"``,
``"profiles"``, ``"calibrated"`` or your vectorised student's factory as
``"module:callable"`` / ``"file.py:callable"``. See ``docs/rl_teacher.md``.

The run directory holds ``config.json`` (the resolved config), ``teacher.pt`` + ``teacher.json``
(the policy: ``baselines.make("rl-teacher", space, checkpoint="DIR/teacher.pt")``, or ``tse
bench ... --teacher-param checkpoint=DIR/teacher.pt``), ``state.pt`` + ``state.json`` (the
whole training state, written every ``--save-every`` iterations and at the end),
``progress.jsonl`` (one line per logged iteration) and ``summary.json`` at the end. A resume
continues from the last saved state exactly as the uninterrupted run would have; it refuses a
config that differs from the run's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

HELP = "train an RL teacher (PPO over student families) from a config file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = __doc__.split("Examples::", 1)[1]
    p.add_argument("config", nargs="?", type=Path, default=None,
                   help="training config (.toml or .json); optional with --resume")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a config field (value as JSON), e.g. total_steps=2000000")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE_OR_FILE",
                   help="a module or .py file to import first (repeatable)")
    p.add_argument("--save-every", type=int, default=10,
                   help="iterations between saved states (default 10; 0: only at the end)")
    p.add_argument("--log-every", type=int, default=10, help="iterations between progress lines")
    p.add_argument("--stop-after", type=int, default=None,
                   help="pause after this many teacher steps (resume later with --resume)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")


def _overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        name, sep, raw = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set: expected FIELD=VALUE; got {item!r}")
        try:
            out[name] = json.loads(raw)
        except ValueError:
            out[name] = raw  # a bare string, e.g. init_checkpoint=v2
    return out


def resolve_config(args: argparse.Namespace):
    """The run's :class:`~baselines.rl_teacher_config.RLTeacherTrainingConfig` (the file,
    then ``--set``; with ``--resume`` the run's own, which a given file must equal)."""
    from baselines.rl_teacher_config import RLTeacherTrainingConfig

    saved = args.out / "config.json"
    resuming = args.resume and saved.is_file()
    if args.config is None and not resuming:
        raise ValueError("give a config file (or --resume with a run directory that has config.json)")
    if args.config is not None:
        cfg = RLTeacherTrainingConfig.from_file(args.config)
        if args.overrides:
            cfg = RLTeacherTrainingConfig.from_dict({**cfg.to_dict(), **_overrides(args.overrides)})
    if resuming:
        run_cfg = RLTeacherTrainingConfig.from_dict(json.loads(saved.read_text()))
        if args.config is None:
            if args.overrides:
                raise ValueError("--set changes the config; a resume keeps the run's (give no --set)")
            return run_cfg, True
        if cfg != run_cfg:
            raise ValueError(f"--resume: the config differs from the run's in {cfg.differences(run_cfg)} "
                             f"({args.out / 'config.json'})")
        return run_cfg, True
    if saved.exists() and not args.resume:
        raise ValueError(f"{args.out} already holds a run (config.json); use --resume or another --out")
    return cfg, False


def _factories(cfg) -> dict[str, Any]:
    from teacher_student_env.run.user_modules import resolve_factory

    return {f.family: resolve_factory(f.family, "student family")
            for f in cfg.students if not f.is_toy and f.family != "calibrated"}


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.run.lock import LOCK_NAME, hold_lock
    from teacher_student_env.run.user_modules import import_user_modules
    from teacher_student_env.serialization import atomic_write_text

    if args.save_every < 0 or args.log_every < 1:
        raise ValueError("--save-every must be >= 0 and --log-every >= 1")
    import_user_modules(args.imports)
    cfg, resuming = resolve_config(args)
    args.out.mkdir(parents=True, exist_ok=True)
    with hold_lock(args.out / LOCK_NAME, f"run directory {args.out}"):
        from baselines.rl_teacher_training import RLTeacherTrainer

        progress = args.out / "progress.jsonl"

        def log(line: str) -> None:
            if not args.no_progress:
                print(f"[tse train-teacher] {line}", file=sys.stderr, flush=True)

        trainer = RLTeacherTrainer(cfg, log=log, log_every=args.log_every, factories=_factories(cfg))
        if resuming and (args.out / "state.json").is_file():
            trainer.load(args.out)
            log(f"resumed at {trainer.steps:,} of {cfg.total_steps:,} teacher steps")
        else:
            atomic_write_text(args.out / "config.json", json.dumps(cfg.to_dict(), indent=1) + "\n")
            atomic_write_text(progress, "")
        def flush_progress() -> None:  # the whole curve, so a resume never loses or repeats lines
            atomic_write_text(progress, "".join(
                json.dumps({"steps": r[0], "reward_per_step": r[1],
                            "episode_reward_per_step": _num(r[2]), "final_competence": _num(r[3]),
                            "finished_episodes": r[4]}) + "\n" for r in trainer.curve))

        until = None if args.stop_after is None else int(args.stop_after)
        step = max(1, args.save_every) * cfg.num_students * cfg.rollout_len
        while not trainer.done and (until is None or trainer.steps < until):
            target = trainer.steps + step if args.save_every else (until or trainer.end)
            if until is not None:
                target = min(target, until)
            trainer.run(until=target)
            trainer.save(args.out)
            flush_progress()
        trainer.save(args.out)
        flush_progress()
        if trainer.done:
            atomic_write_text(args.out / "summary.json", json.dumps(_plain(trainer.summary())) + "\n")
    state = "done" if trainer.done else "paused"
    print(f"{state}: {trainer.steps:,}/{cfg.total_steps:,} teacher steps in {trainer.seconds:.0f} s "
          f"-> {args.out / 'teacher.pt'}")
    return 0


def _num(x: float) -> float | None:
    return None if x != x else x  # noqa: PLR0124 (NaN: no finished episode yet)


def _plain(obj: Any) -> Any:
    if isinstance(obj, float):
        return _num(obj)
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj
