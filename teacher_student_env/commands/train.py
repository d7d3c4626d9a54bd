"""``tse train``: run the CTS loop (teacher, student, env) into a run directory.

Example (the paper's Stump Tracks setting)::

    tse train --env stump-tracks --walker default --teacher alp-gmm --student sac \\
        --steps 2e6 --seed 0 --out runs/x     # SAC on a CPU: about 4 CPU hours (cluster work)
    tse train --config run.toml --seed 3 --out runs/y      # a spec file, flags override it
    tse train --out runs/x --resume --steps 4e6            # continue (and extend) runs/x
    tse train --import my_teachers.py --teacher mine --env toy --steps 2e4 --out runs/m
        # the toy space: 20,000 episodes in seconds
    tse train --env point-mass --student teacher_student_env.students.td3:make_td3_student \\
        --student-param hidden_sizes=[64,64] --steps 3000 --out runs/td3   # about 2 CPU minutes

Quick runs: ``--env point-mass`` (small parametric env, SAC) and ``--env toy`` (toy space,
``--student toy``). Hyperparameters: ``--teacher-param fit_rate=100``,
``--student-param batch_size=256`` (values are JSON: ``hidden_sizes=[64,64]``).

The spec (:class:`teacher_student_env.run.RunSpec`) is assembled from, lowest precedence
first: the defaults, the run's ``config.json`` (with ``--resume``), the ``--config`` file
(JSON or TOML, keys are RunSpec fields), and the flags given. A resume refuses any field that
defines the run and differs from the run's, naming it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ._setup import parse_bounds, parse_count, parse_params

HELP = "train a student with a teacher's curriculum (the CTS loop)"

#: flag dest -> RunSpec field, for the flags that map one to one
_DIRECT = {"env": "env", "walker": "walker", "backend": "backend", "teacher": "teacher",
           "student": "student", "seed": "seed", "test_set": "test_set",
           "threshold": "threshold", "device": "device", "threads": "num_threads",
           "num_envs": "num_envs"}
#: fields that depend on the env: dropped from a lower layer when a higher one changes env
_ENV_BOUND = ("walker", "backend", "task_bounds", "test_set", "student", "student_params")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from teacher_student_env.run import ENVS
    from teacher_student_env.student_configs import PPOConfig, SACConfig, hyperparameter_help

    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = (__doc__.split("Example (", 1)[1].split("\n", 1)[1]
                + "\n--student-param NAME=VALUE for --student sac (SACConfig; the paper's defaults):\n"
                + hyperparameter_help(SACConfig)
                + "\n\n--student-param NAME=VALUE for --student ppo (PPOConfig):\n"
                + hyperparameter_help(PPOConfig) + "\n")
    p.add_argument("--config", type=Path, default=None, metavar="FILE",
                   help="a run spec file (.json or .toml; keys are RunSpec fields); flags override it")
    p.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE_OR_FILE",
                   help="a module or .py file that registers your teacher or env (repeatable)")
    p.add_argument("--env", default=None,
                   help=f"environment: {', '.join(sorted(ENVS))} or a gymnasium id (default: stump-tracks)")
    p.add_argument("--walker", default=None, help="walker morphology: default, short, quadruped")
    p.add_argument("--backend", default=None, help="walker physics backend: box2d (default), pymunk")
    p.add_argument("--task-bounds", default=None,
                   help="task-space bounds, '[[0,4],[0,6]]' or '0:4,0:6'")
    p.add_argument("--teacher", default=None, help="teacher name in baselines (default: alp-gmm)")
    p.add_argument("--teacher-param", action="append", metavar="NAME=VALUE",
                   help="teacher hyperparameter (repeatable), e.g. fit_rate=100")
    p.add_argument("--student", default=None,
                   help="student: sac (default), ppo, toy (--env toy), or your own factory as "
                        "module:callable or file.py:callable, called as callable(env_factory, "
                        "seed=..., **student params), e.g. "
                        "teacher_student_env.students.td3:make_td3_student")
    p.add_argument("--student-param", action="append", metavar="NAME=VALUE",
                   help="student hyperparameter (repeatable), e.g. batch_size=256")
    p.add_argument("--steps", default=None,
                   help="budget in student steps, e.g. 2e6; the episode under way when the "
                        "budget is reached is finished, never cut, so a run plays up to one "
                        "episode more than the budget (a walker episode lasts up to 2,000 "
                        "steps: --steps 1000 can play 2,171)")
    p.add_argument("--seed", type=int, default=None,
                   help="run seed (default 0); teacher and student seeds derive from it")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--eval-every", default=None, help="steps between evaluations (default: steps/20)")
    p.add_argument("--checkpoint-every", default=None,
                   help="steps between checkpoints (default: eval-every; a resume keeps the run's)")
    p.add_argument("--test-set", default=None,
                   help="uniform:N (default uniform:50), grid:K, cubes (toy) or none")
    p.add_argument("--test-seed", type=int, default=None, help="seed of a uniform test set (default 0)")
    p.add_argument("--threshold", type=float, default=None,
                   help="mastery threshold (default: the env's, 230 for walkers)")
    p.add_argument("--device", default=None, help="student device: cpu (default) or cuda")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 1)")
    p.add_argument("--num-envs", type=int, default=None,
                   help="envs played at once, each on its own task (PPO only; default 1)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--no-buffer", action="store_true", help="checkpoint without the replay buffer")
    p.add_argument("--tensorboard", action="store_true", help="also write TensorBoard events")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def read_spec_file(path: Path) -> dict[str, Any]:
    """A spec file as a dict: ``.toml`` through ``tomllib``, anything else as JSON."""
    from teacher_student_env.serialization import read_config_file

    try:
        return read_config_file(path, "--config")
    except ValueError as exc:
        if "must hold a table" in str(exc):
            raise ValueError(f"--config {path}: must hold a table/object of RunSpec fields") from None
        raise


def _layer(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``; a changed env drops ``base``'s env-bound fields; params
    dicts merge key by key."""
    out = dict(base)
    if "env" in over and over["env"] != base.get("env"):
        for key in _ENV_BOUND:
            out.pop(key, None)
    for key, value in over.items():
        if key in ("teacher_params", "student_params", "env_kwargs") and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def _flag_fields(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for dest, name in _DIRECT.items():
        value = getattr(args, dest)
        if value is not None:
            out[name] = value
    if args.task_bounds is not None:
        out["task_bounds"] = parse_bounds(args.task_bounds)
    if args.steps is not None:
        out["total_steps"] = parse_count(args.steps, "--steps")
    if args.eval_every is not None:
        out["eval_every"] = parse_count(args.eval_every, "--eval-every")
    if args.checkpoint_every is not None:
        out["checkpoint_every"] = parse_count(args.checkpoint_every, "--checkpoint-every")
    if args.teacher_param:
        out["teacher_params"] = parse_params(args.teacher_param, "--teacher-param")
    if args.student_param:
        out["student_params"] = parse_params(args.student_param, "--student-param")
    return out


def spec_from_args(args: argparse.Namespace):
    """The :class:`~teacher_student_env.run.RunSpec` of the command line (see the module
    docstring for the precedence)."""
    from teacher_student_env.run import RunSpec, parse_test_set
    from teacher_student_env.run.driver import read_config

    fields: dict[str, Any] = {}
    resuming = args.resume and (args.out / "config.json").exists()
    if resuming:
        fields = dict(read_config(args.out)["spec"])
        fields["checkpoint_every"] = None  # unset: the run's is kept
    if args.config is not None:
        fields = _layer(fields, read_spec_file(args.config))
    flags = _flag_fields(args)
    if "env" in flags and flags["env"] != fields.get("env"):
        # a different env: flags name it by either spelling, compare normalised names
        try:
            same = RunSpec(env=flags["env"], total_steps=1).env == RunSpec(
                env=fields.get("env", "stump-tracks"), total_steps=1).env
        except (TypeError, ValueError):
            same = False
        if same:
            flags.pop("env")
    fields = _layer(fields, flags)
    if "total_steps" not in fields:
        raise ValueError("--steps is required (or total_steps in the --config file)")
    total = fields["total_steps"]
    if fields.get("eval_every") is None and not resuming and type(total) is int:
        # (any other total_steps is refused by RunSpec, naming the field)
        fields["eval_every"] = max(1, total // 20)
    if args.test_seed is not None:
        ts = parse_test_set(fields.get("test_set", "uniform:50"), fields.get("env"))
        if ts is None or ts["kind"] != "uniform":
            raise ValueError("--test-seed applies to a uniform test set only")
        fields["test_set"] = {**ts, "seed": args.test_seed}
    return RunSpec.from_dict(fields)


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.run import train
    from teacher_student_env.run.user_modules import import_user_modules

    import_user_modules(args.imports)
    spec = spec_from_args(args)
    result = train(spec, args.out, resume=args.resume, progress=not args.no_progress,
                   tensorboard=args.tensorboard, save_buffer=not args.no_buffer)
    ev = result.last_evaluation
    summary = f"{result.steps} steps, {result.episodes} episodes"
    if result.steps > spec.total_steps:  # the last episode is finished, never cut
        summary += f" (budget {spec.total_steps}: the last episode was played to its end)"
    if ev:
        summary += f", mean return {ev['mean_return']:.2f}, {ev['percent_mastered']:.1f}% mastered"
    print(f"done: {summary} -> {result.out_dir}", file=sys.stdout)
    return 0
