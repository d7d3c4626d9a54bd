"""Training runs: one typed spec, one builder, a short driver with callbacks, run directories.

>>> from teacher_student_env.run import RunSpec, train, load_run
>>> spec = RunSpec(env="toy", teacher="random", total_steps=200, eval_every=100)
>>> spec.student, spec.test_set
('toy', {'kind': 'cubes'})
>>> RunSpec.from_dict(spec.to_dict()) == spec
True

``train(spec, "runs/x")`` builds the run with :func:`build_run` and drives it
(:mod:`.driver`); ``train(spec, "runs/x", callbacks=[MyCallback()])`` adds yours
(:mod:`.callbacks`); ``load_run("runs/x")`` reads it back (:mod:`.load`). The application
layer: it may import ``baselines``; the core never imports it.
"""

from .builder import Run, build_run, teacher_params_for
from .callbacks import (
    Callback,
    Checkpointer,
    Evaluation,
    JsonlLogger,
    Progress,
    ProgressFile,
    Snapshots,
    TensorBoard,
)
from .context import EpisodeRecord, RunContext
from .driver import RunResult, train
from .files import (
    episode_steps,
    iter_records,
    latest_checkpoint,
    load_student_state,
    read_jsonl,
    save_student_state,
)
from .load import LoadedRun, load_run
from .lock import RunLocked
from .spec import ENVS, WALKER_ENVS, RunSpec, component_seeds, parse_test_set

__all__ = [
    "ENVS",
    "WALKER_ENVS",
    "Callback",
    "Checkpointer",
    "EpisodeRecord",
    "Evaluation",
    "JsonlLogger",
    "LoadedRun",
    "Progress",
    "ProgressFile",
    "Run",
    "RunContext",
    "RunLocked",
    "RunResult",
    "RunSpec",
    "Snapshots",
    "TensorBoard",
    "build_run",
    "component_seeds",
    "episode_steps",
    "iter_records",
    "latest_checkpoint",
    "load_run",
    "load_student_state",
    "parse_test_set",
    "read_jsonl",
    "save_student_state",
    "teacher_params_for",
    "train",
]
