"""Experiment definitions: plain-data files expanded into runs ``(condition, seed)``.

An experiment file (JSON; the paper's studies ship in ``teacher_student_env/experiments/files/``,
found by name; any other file by its path) describes one study of the paper::

    {
      "name": "toy_space",                 # also the file's stem
      "kind": "toy" | "student",           # which runner executes a run
      "description": "...", "paper": "Appendix A, Figure 6",
      "metric": "percent_unlocked" | "percent_mastered",
      "teachers": ["random", "riac", ...], # registry names (baselines.names(), yours);
                                           # "registry": every registered teacher that can
                                           # be built for the experiment (toy kind)
      "seeds": 20,                         # seeds per condition at scale 1
      "defaults": {...},                   # merged (recursively) under every config
      "teacher_kwargs": {"*": {...}, "oracle": {...}},  # per teacher, over the env's presets
      "configs": [{"id": "reference", "group": "reference", ...}, ...]
    }

A *config* is an environment setting plus a budget; a *condition* is ``(config, teacher)``; a
*run* is ``(condition, seed)``. A teacher entry may carry a label after ``+``
(``"adr+high"``): the registry name is the part before it (:func:`registry_name`), and its
hyperparameters are ``teacher_kwargs["*"]`` updated by ``teacher_kwargs["adr"]`` updated by
``teacher_kwargs["adr+high"]``; this is how one file holds a teacher at several knowledge
levels (TeachMyAgent's no / low / high expert knowledge). Toy configs hold ``toy`` (``n_dims``, ``irrelevant_dims``,
``cubes_per_dim``) and ``budget`` (``episodes``, ``eval_every`` in episodes); student configs
hold ``env`` (``id``, ``kwargs``), ``student`` (``name``, ``kwargs``), ``test_set``
(``bounds``, ``n_tasks``, ``seed``) and ``budget`` (``total_steps``, ``eval_every`` in
environment steps). Both may give ``snapshot_episodes``: episode counts at which the teacher's
:meth:`~teacher_student_env.teacher.Teacher.snapshot` is saved for the figures.

``scale`` in (0, 1] shrinks a study for smaller machines: every budget (steps, episodes,
evaluation interval, snapshot episode counts) is multiplied by ``scale`` and rounded (at least
1), and the number of seeds becomes ``max(min(2, seeds), round(seeds * scale))`` (two seeds
at least, so that a standard error exists), unless ``seeds`` is given explicitly.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

__all__ = [
    "BenchRun",
    "Experiment",
    "experiment_files",
    "list_experiments",
    "load_experiment",
    "registry_name",
    "scale_seeds",
]

KINDS = ("toy", "student")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
#: Budget keys that are counts scaled by ``scale`` (episodes or environment steps).
_SCALED_BUDGET_KEYS = ("episodes", "total_steps", "eval_every", "checkpoint_every")


def _check_id(value: Any, what: str) -> str:
    if not isinstance(value, str) or not _ID_RE.match(value):
        raise ValueError(
            f"{what} must be a non-empty string of letters, digits and _ . + - "
            f"(used as a directory name); got {value!r}"
        )
    return value


def registry_name(teacher: str) -> str:
    """The registry name of a teacher entry: ``"adr+high"`` -> ``"adr"`` (no label: itself)."""
    return teacher.split("+", 1)[0]


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated recursively by ``over`` (new dicts; inputs unchanged)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def canonical_json(data: Any) -> str:
    """Deterministic JSON text (sorted keys, no spaces): the input of every checksum here."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def scale_count(value: int, scale: float) -> int:
    """``round(value * scale)``, at least 1."""
    return max(1, round(value * scale))


def scale_seeds(seeds: int, scale: float) -> int:
    """Seeds per condition at ``scale``: ``max(min(2, seeds), round(seeds * scale))``."""
    return max(min(2, seeds), round(seeds * scale))


@dataclass(frozen=True)
class BenchRun:
    """One run: a condition (config + teacher) and a seed, with its budget already scaled.

    ``config`` is the merged config dict (without ``id`` and ``budget``); ``budget`` holds
    integer counts (``episodes`` / ``total_steps``, ``eval_every``, optional
    ``checkpoint_every``); ``snapshot_episodes`` is sorted.
    """

    experiment: str
    kind: str
    config_id: str
    group: str
    teacher: str
    teacher_kwargs: dict[str, Any]
    config: dict[str, Any]
    budget: dict[str, int]
    seed: int
    metric: str
    snapshot_episodes: tuple[int, ...] = ()

    @property
    def condition_id(self) -> str:
        """``"<config_id>/<teacher>"``."""
        return f"{self.config_id}/{self.teacher}"

    @property
    def run_id(self) -> str:
        """``"<config_id>/<teacher>/seed_<seed>"``: also the run's directory under ``runs/``."""
        return f"{self.config_id}/{self.teacher}/seed_{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready)."""
        return {
            "experiment": self.experiment,
            "kind": self.kind,
            "config_id": self.config_id,
            "group": self.group,
            "teacher": self.teacher,
            "teacher_kwargs": copy.deepcopy(self.teacher_kwargs),
            "config": copy.deepcopy(self.config),
            "budget": dict(self.budget),
            "seed": int(self.seed),
            "metric": self.metric,
            "snapshot_episodes": list(self.snapshot_episodes),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BenchRun:
        """Inverse of :meth:`to_dict`; ValueError when keys are missing."""
        try:
            return cls(
                experiment=data["experiment"],
                kind=data["kind"],
                config_id=data["config_id"],
                group=data.get("group", data["config_id"]),
                teacher=data["teacher"],
                teacher_kwargs=dict(data.get("teacher_kwargs", {})),
                config=dict(data["config"]),
                budget={k: int(v) for k, v in data["budget"].items()},
                seed=int(data["seed"]),
                metric=data.get("metric", "percent_mastered"),
                snapshot_episodes=tuple(int(e) for e in data.get("snapshot_episodes", ())),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"run spec is missing or has a bad field: {exc}") from None

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict`: a result belongs to this run only
        when it carries the same fingerprint."""
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()

    def __hash__(self) -> int:  # dict fields make the default hash fail
        return hash(self.fingerprint())


@dataclass
class Experiment:
    """A study of the paper, as read from its data file (see the module docstring)."""

    name: str
    kind: str
    teachers: list[str]
    seeds: int
    configs: list[dict[str, Any]]
    metric: str = "percent_mastered"
    description: str = ""
    paper: str = ""
    teacher_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    source: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> Experiment:
        """Validate and build; ValueError naming the bad field."""
        if not isinstance(data, dict):
            raise TypeError(f"an experiment definition must be a JSON object; got {type(data).__name__}")
        where = f" in {source}" if source else ""
        for key in ("name", "kind", "teachers", "seeds", "configs"):
            if key not in data:
                raise ValueError(f"experiment definition{where} lacks the field {key!r}")
        name = _check_id(data["name"], "experiment name")
        kind = data["kind"]
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}; got {kind!r}{where}")
        teachers = [data["teachers"]] if data["teachers"] == "registry" else list(data["teachers"])
        if not teachers:
            raise ValueError(f"teachers must list at least one teacher{where}")
        for t in teachers:
            _check_id(t, "teacher name")
        seeds = data["seeds"]
        if not isinstance(seeds, int) or seeds < 1:
            raise ValueError(f"seeds must be an int >= 1; got {seeds!r}{where}")
        defaults = data.get("defaults", {})
        configs = []
        seen: set[str] = set()
        for raw in data["configs"]:
            cfg = deep_merge(defaults, raw)
            cid = _check_id(cfg.get("id"), "config id")
            if cid in seen:
                raise ValueError(f"config id {cid!r} appears twice{where}")
            seen.add(cid)
            budget = cfg.get("budget", {})
            need = "episodes" if kind == "toy" else "total_steps"
            if need not in budget or "eval_every" not in budget:
                raise ValueError(
                    f"config {cid!r}{where}: budget must give {need!r} and 'eval_every'"
                )
            for key in _SCALED_BUDGET_KEYS:
                if key in budget and (not isinstance(budget[key], int) or budget[key] < 1):
                    raise ValueError(
                        f"config {cid!r}{where}: budget {key} must be an int >= 1; "
                        f"got {budget[key]!r}"
                    )
            if kind == "toy" and "toy" not in cfg:
                raise ValueError(f"toy config {cid!r}{where} lacks the 'toy' settings")
            if kind == "student" and ("env" not in cfg or "test_set" not in cfg):
                raise ValueError(f"student config {cid!r}{where} needs 'env' and 'test_set'")
            configs.append(cfg)
        if not configs:
            raise ValueError(f"configs must hold at least one config{where}")
        tk = data.get("teacher_kwargs", {})
        if not isinstance(tk, dict) or not all(isinstance(v, dict) for v in tk.values()):
            raise ValueError(f"teacher_kwargs must map teacher names to dicts{where}")
        known = {
            "name", "kind", "teachers", "seeds", "configs", "defaults", "teacher_kwargs",
            "metric", "description", "paper",
        }
        return cls(
            name=name,
            kind=kind,
            teachers=teachers,
            seeds=seeds,
            configs=configs,
            metric=data.get("metric", "percent_unlocked" if kind == "toy" else "percent_mastered"),
            description=data.get("description", ""),
            paper=data.get("paper", ""),
            teacher_kwargs=tk,
            source=source,
            extra={k: v for k, v in data.items() if k not in known},
        )

    @property
    def config_ids(self) -> list[str]:
        return [c["id"] for c in self.configs]

    def kwargs_for(self, teacher: str) -> dict[str, Any]:
        """Hyperparameters of ``teacher`` here: ``teacher_kwargs["*"]`` updated by its
        registry name's entry, updated by its labelled entry (``"adr+high"``) if any."""
        out = deep_merge(self.teacher_kwargs.get("*", {}),
                         self.teacher_kwargs.get(registry_name(teacher), {}))
        if teacher != registry_name(teacher):
            out = deep_merge(out, self.teacher_kwargs.get(teacher, {}))
        return out

    def _registry_teachers(self, names: list[str]) -> list[str]:
        """``names`` with ``"registry"`` replaced by every registered teacher (registry
        order) that can be built for this experiment; the others are recorded with the reason
        in ``extra["skipped_teachers"]`` (e.g. a teacher that needs a target distribution,
        knowledge the toy space does not give)."""
        import baselines

        if self.kind != "toy":
            raise ValueError('teachers "registry" is supported for toy experiments only')
        from .toy_runs import usable_teachers

        ok, skipped = usable_teachers(baselines.names(), self.configs[0], self.kwargs_for)
        self.extra["skipped_teachers"] = skipped
        out: list[str] = []
        for n in names:
            out.extend(ok if n == "registry" else [n])
        return out

    def count_runs(self, scale: float = 1.0) -> int:
        """The number of runs at ``scale`` without building any teacher (``tse bench
        --list`` must start in under a second): ``"registry"`` counts every registered
        teacher, so for those experiments this is an upper bound of ``len(expand(scale))``,
        which leaves out a teacher that cannot be built (none of the built-in ones today)."""
        if "registry" not in self.teachers:
            return len(self.expand(scale))
        import baselines

        names = [t for t in self.teachers if t != "registry"] + baselines.names()
        return len(self.expand(scale, teachers=list(dict.fromkeys(names))))

    def expand(
        self,
        scale: float = 1.0,
        *,
        teachers: Sequence[str] | None = None,
        seeds: int | None = None,
        configs: Iterable[str] | None = None,
        evals: int | None = None,
    ) -> list[BenchRun]:
        """All runs at ``scale`` (see the module docstring), ordered config, teacher, seed.

        ``teachers`` replaces the file's list (any registered name, yours included);
        ``seeds`` overrides the scaled number of seeds; ``configs`` keeps only those ids;
        ``evals`` sets the number of evaluations per run (``eval_every = budget // evals``;
        evaluations of walkers cost 50 episodes each, which dominates a miniature).
        """
        if evals is not None and (not isinstance(evals, int) or evals < 1):
            raise ValueError(f"evals must be an int >= 1; got {evals!r}")
        if not isinstance(scale, (int, float)) or not (0 < scale <= 1) or math.isnan(scale):
            raise ValueError(f"scale must be in (0, 1]; got {scale!r}")
        if teachers is not None and not list(teachers):
            raise ValueError("teachers must name at least one teacher (None: the experiment's); "
                             "got an empty list")
        if configs is not None and not list(configs):
            raise ValueError("configs must name at least one config id (None: all); got an "
                             "empty list")
        # the registry's spelling: case-insensitive, "_" is "-" ("ALP_GMM" is "alp-gmm")
        names = [
            _check_id(t, "teacher name").strip().lower().replace("_", "-")
            for t in (teachers or self.teachers)
        ]
        if "registry" in names:
            names = self._registry_teachers(names)
        names = list(dict.fromkeys(names))
        if seeds is None:
            n_seeds = scale_seeds(self.seeds, scale)
        else:
            if not isinstance(seeds, int) or seeds < 1:
                raise ValueError(f"seeds must be an int >= 1; got {seeds!r}")
            n_seeds = seeds
        wanted = None if configs is None else list(configs)
        if wanted is not None:
            unknown = sorted(set(wanted) - set(self.config_ids))
            if unknown:
                raise ValueError(f"unknown config id(s) {unknown}; this experiment has {self.config_ids}")
        out: list[BenchRun] = []
        for cfg in self.configs:
            if wanted is not None and cfg["id"] not in wanted:
                continue
            budget = dict(cfg["budget"])
            for key in _SCALED_BUDGET_KEYS:
                if key in budget:
                    budget[key] = scale_count(budget[key], scale)
            total_key = "episodes" if self.kind == "toy" else "total_steps"
            if evals is not None:
                budget["eval_every"] = max(1, budget[total_key] // evals)
            budget["eval_every"] = min(budget["eval_every"], budget[total_key])
            snaps = sorted({scale_count(int(e), scale) for e in cfg.get("snapshot_episodes", [])})
            body = {
                k: v
                for k, v in cfg.items()
                if k not in ("id", "budget", "group", "snapshot_episodes")
            }
            for teacher in names:
                for seed in range(n_seeds):
                    out.append(
                        BenchRun(
                            experiment=self.name,
                            kind=self.kind,
                            config_id=cfg["id"],
                            group=cfg.get("group", cfg["id"]),
                            teacher=teacher,
                            teacher_kwargs=self.kwargs_for(teacher),
                            config=copy.deepcopy(body),
                            budget=budget,
                            seed=seed,
                            metric=self.metric,
                            snapshot_episodes=tuple(snaps),
                        )
                    )
        return out


def experiment_files() -> dict[str, Traversable]:
    """The experiment files shipped with the package (package data in
    ``teacher_student_env/experiments/files/``), by name (the file's stem)."""
    root = resources.files("teacher_student_env.experiments").joinpath("files")
    return {Path(f.name).stem: f for f in root.iterdir()
            if f.name.endswith(".json") and f.is_file()}


def list_experiments() -> list[str]:
    """Names of the experiments shipped with the package (``tse bench --list``)."""
    return sorted(experiment_files())


def load_experiment(name_or_path: str | Path) -> Experiment:
    """Load a shipped experiment by name (``"toy_space"``) or a JSON file by its path.

    A name is looked up among the package's files only (never in the working directory); a
    string ending in ``.json`` or naming an existing file is a path.
    """
    p = Path(name_or_path)
    if p.suffix == ".json" or p.is_file():
        if not p.is_file():
            raise ValueError(f"experiment file {p} does not exist")
        text, source = p.read_text(), str(p)
    else:
        shipped = experiment_files()
        if str(name_or_path) not in shipped:
            raise ValueError(
                f"unknown experiment {str(name_or_path)!r}; known: {sorted(shipped)} "
                "(or give the path of a JSON file)"
            )
        f = shipped[str(name_or_path)]
        text, source = f.read_text(), str(f)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: not valid JSON ({exc})") from None
    return Experiment.from_dict(data, source=source)
