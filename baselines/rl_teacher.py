"""An RL-trained teacher: a torch policy over the teacher's observation window, as a ``Teacher``.

The policy was trained with torchrl (PPO, see :mod:`baselines.rl_teacher_training` and
``docs/rl_teacher.md``) on the vectorised toy teacher env over toy spaces drawn at random.
:class:`RLTeacher` keeps its own history of ``(task, return)`` updates, builds from it the
observation the teacher env would give (the last ``window`` normalised tasks and returns, and
the fraction of the budget used), runs the policy and proposes the task it outputs.

The network, :class:`WindowPolicy`, is shared across task dimensions: every dimension is
encoded by the same per-dimension encoder (its ``window`` coordinates plus the shared returns),
the encodings are pooled (mean and max over dimensions, DeepSets-style), and the same head
gives each dimension its action distribution. So one checkpoint works for a task space of any
dimension ``d >= 1``; it proposes ``clip(loc + scale * eps, -1, 1)`` in ``[-1, 1]^d`` (a
Gaussian clipped to the box: unlike a TanhNormal, its scale keeps the same meaning next to the
box's faces, where the toy space's learning starts), mapped affinely onto the task space. The
location of every dimension is an attention-weighted mix of the window's task coordinates, with weights that depend on the returns only,
so they are the same for all dimensions: the policy can copy or blend whole earlier tasks.

torch is imported by this module only; ``import baselines`` does not import torch.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from baselines._value_fn import UnitsMixin
from baselines.rl_teacher_config import RETURN_MAPS
from teacher_student_env.checks import check_float, renamed_argument
from teacher_student_env.distributions import as_distribution
from teacher_student_env.knowledge import is_uniform_target
from teacher_student_env.spaces import denormalise_task, normalise_task
from teacher_student_env.teacher import MAX_ABS_RETURN, Teacher
from teacher_student_env.units import check_unit

try:
    import torch
    from torch import nn
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "the RL teacher needs torch: pip install 'teacher-student-env[torchrl]'"
    ) from exc

__all__ = [
    "ADAPTIVE_SHARE",
    "DEFAULT_CHECKPOINT",
    "FLOOR_BIN",
    "MASTERY_CHECKPOINT",
    "MASTERY_LEVEL",
    "RETURN_FEATURES",
    "RETURN_MAPS",
    "SHIPPED_CHECKPOINTS",
    "V1_CHECKPOINT",
    "V2_CHECKPOINT",
    "MasteryRLTeacher",
    "RLTeacher",
    "RLTeacherV1",
    "RLTeacherV2",
    "WindowPolicy",
    "WindowValue",
    "add_search_head",
    "amplified_returns",
    "floored_mastery_returns",
    "load_checkpoint",
    "mastery_returns",
    "parse_observation",
    "save_checkpoint",
    "widen_return_features",
    "window_features",
]

#: The checkpoint shipped with the package (its config sits beside it as ``.json``).
DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "checkpoints" / "rl_teacher_default.pt"
#: The first shipped checkpoint (issue 16: trained on reference-shaped toy spaces only), kept
#: byte-identical so that earlier results stay reproducible (teacher name ``rl-teacher-v1``).
V1_CHECKPOINT = DEFAULT_CHECKPOINT.with_name("rl_teacher_v1.pt")
#: The second shipped default (issue 19's first profile-mixture policy: v1 fine-tuned for
#: 6.35M steps), byte-identical (teacher name ``rl-teacher-v2``).
V2_CHECKPOINT = DEFAULT_CHECKPOINT.with_name("rl_teacher_v2.pt")
#: The shipped checkpoints by name: ``checkpoint="v1"`` is :data:`V1_CHECKPOINT` (the
#: registry's ``rl-teacher-v1`` and ``-v2`` are specs over :class:`RLTeacher` with these).
#: The checkpoint of :class:`MasteryRLTeacher` (issue 30: trained over the profile mixture plus
#: calibrated student models, on returns mapped by :func:`mastery_returns`; teacher name
#: ``rl-teacher-mastery``).
MASTERY_CHECKPOINT = DEFAULT_CHECKPOINT.with_name("rl_teacher_mastery.pt")
SHIPPED_CHECKPOINTS: dict[str, Path] = {"default": DEFAULT_CHECKPOINT, "v1": V1_CHECKPOINT,
                                        "v2": V2_CHECKPOINT, "mastery": MASTERY_CHECKPOINT}

# RETURN_MAPS (imported above from the torch-free config module): how a checkpoint's policy
# was shown the returns (its config's ``return_map``): ``"bounds"`` (v1, v2, default): scaled
# by ``return_bounds`` onto [0, 1]; ``"mastery"``: then mapped by :func:`mastery_returns`, so
# that the declared success threshold reads as the toy's mastery.
#: The toy space's mastery in its own returns (its declared ``success_threshold``, 0.765: a task
#: in a cube that already holds more than 75 of its 100 tasks): where :func:`mastery_returns`
#: puts a success threshold.
MASTERY_LEVEL = 0.765
#: ``MasteryRLTeacher(random_task_ratio=ADAPTIVE_SHARE)``: the share of uniform tasks follows the window
ADAPTIVE_SHARE = "adaptive"


#: Bin width, in scaled returns, of the failed returns' counts behind the failure floor.
FLOOR_BIN = 1e-3


def floored_mastery_returns(scaled: np.ndarray | float, threshold: float, floor: float,
                            clip: bool = True) -> np.ndarray:
    """As :func:`mastery_returns`, but below ``threshold`` the map starts at ``floor`` (scaled,
    in [0, threshold)): ``[floor, threshold] -> [0, 0.765]``; anything below ``floor`` -> 0
    with ``clip``, else the same line continued (negative); above the threshold unchanged.
    With ``floor == 0`` it is :func:`mastery_returns` (clipped at 0 with ``clip``). Same shape
    as ``scaled``."""
    u = np.asarray(scaled, dtype=np.float64)
    t, f = float(threshold), float(floor)
    if not 0.0 <= f < t:
        raise ValueError(f"the failure floor must lie in [0, threshold={t:g}); got {f!r}")
    above = mastery_returns(np.maximum(u, t), t)
    below = MASTERY_LEVEL * ((np.maximum(u - f, 0.0) if clip else u - f) / (t - f))
    return np.where(u < t, below, above)


def mastery_returns(scaled: np.ndarray | float, threshold: float) -> np.ndarray:
    """Returns already scaled by ``return_bounds`` (so mostly in [0, 1]), mapped piecewise
    linearly so that ``threshold`` (the success threshold, scaled the same way, in (0, 1))
    lands at :data:`MASTERY_LEVEL`: ``[0, threshold] -> [0, 0.765]`` and ``[threshold, 1] ->
    [0.765, 1]``, continued linearly outside [0, 1]. With ``threshold == MASTERY_LEVEL`` it is
    the identity (the toy space). Same shape as ``scaled``."""
    u = np.asarray(scaled, dtype=np.float64)
    t = float(threshold)
    if not 0.0 < t < 1.0:
        raise ValueError(f"the scaled success threshold must lie in (0, 1) (inside return_bounds); got {t!r}")
    if t == MASTERY_LEVEL:
        return u.copy()
    below = MASTERY_LEVEL * u / t
    above = MASTERY_LEVEL + (1.0 - MASTERY_LEVEL) * (u - t) / (1.0 - t)
    return np.where(u <= t, below, above)

CONFIG_FORMAT = 1


def _mlp(n_in: int, hidden: int, n_out: int, layers: int = 2) -> nn.Sequential:
    mods: list[nn.Module] = []
    last = n_in
    for _ in range(layers):
        mods += [nn.Linear(last, hidden), nn.ReLU()]
        last = hidden
    mods.append(nn.Linear(last, n_out))
    return nn.Sequential(*mods)


#: Return features the networks can read: 1 = the returns only (every shipped checkpoint);
#: 2 = also :func:`amplified_returns`, in which the first counted tasks of a cube (returns of
#: about 0.01) read 0.15 (an option that did not help, kept for the ablation).
RETURN_FEATURES = (1, 2)
#: Returns this small are amplified to about 0.15 by :func:`amplified_returns`.
AMPLIFY_SCALE = 0.01


def amplified_returns(returns: torch.Tensor) -> torch.Tensor:
    """``sign(r) log(1 + |r| / 0.01) / log(101)``: 0 -> 0, 0.01 -> 0.15, 0.1 -> 0.52, 1 -> 1,
    monotone (same shape as ``returns``)."""
    return torch.sign(returns) * torch.log1p(returns.abs() / AMPLIFY_SCALE) / math.log1p(
        1.0 / AMPLIFY_SCALE)


def _return_channels(returns: torch.Tensor, features: int) -> list[torch.Tensor]:
    return [returns] if features == 1 else [returns, amplified_returns(returns)]


class _DimEncoder(nn.Module):
    """Per-dimension encoder with pooling over dimensions (shared by policy and value)."""

    def __init__(self, window: int, hidden: int, return_features: int = 1) -> None:
        super().__init__()
        if return_features not in RETURN_FEATURES:
            raise ValueError(f"return_features must be one of {RETURN_FEATURES}; "
                             f"got {return_features!r}")
        self.window = int(window)
        self.hidden = int(hidden)
        self.return_features = int(return_features)
        self.enc = _mlp((2 + self.return_features) * self.window + 1, hidden, hidden)

    def forward(
        self, tasks: torch.Tensor, returns: torch.Tensor, valid: torch.Tensor, budget: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        # tasks (..., H, d); returns, valid (..., H); budget (..., 1)
        d = tasks.shape[-1]
        per_dim = tasks.transpose(-1, -2)  # (..., d, H)
        # (..., (1 + F) H + 1): returns (F channels), valid, budget
        shared = torch.cat([*_return_channels(returns, self.return_features), valid, budget],
                           dim=-1)
        shared = shared.unsqueeze(-2).expand(*shared.shape[:-1], d, shared.shape[-1])
        e = self.enc(torch.cat([per_dim, shared], dim=-1))  # (..., d, hidden)
        pooled = torch.cat([e.mean(dim=-2), e.amax(dim=-2)], dim=-1)  # (..., 2 hidden)
        return e, pooled


class WindowPolicy(nn.Module):
    """Policy network over the teacher's window; works for any task dimension ``d``.

    Inputs (float32 tensors, any leading batch shape ``...``):
    ``tasks`` ``(..., H, d)`` normalised tasks in [-1, 1] (oldest first, zero where invalid);
    ``returns`` ``(..., H)`` returns (scaled, about [0, 1]); ``valid`` ``(..., H)`` 1 where the
    window entry exists; ``budget`` ``(..., 1)`` fraction of the budget used, in [0, 1].
    Outputs ``loc`` and ``scale`` ``(..., d)`` of a Gaussian in the normalised box; the
    proposed point is the sample clipped to [-1, 1]^d. With ``search_head=True`` both have
    one more entry, ``(..., d + 1)``: a switch ``z ~ N(s, 1)`` whose location ``s`` comes
    from the pooled context; when ``z > 0`` the teacher plays a uniform task instead of the
    Gaussian's point (the policy decides when to search the whole box). The switch starts
    at a constant probability ``search_prob`` (zero weights).
    """

    def __init__(
        self, window: int = 16, hidden: int = 64, min_scale: float = 1e-3,
        max_scale: float | None = None, return_features: int = 1, search_head: bool = False,
        search_prob: float = 0.2,
    ) -> None:
        super().__init__()
        self.window = int(window)
        self.min_scale = float(min_scale)
        self.max_scale = None if max_scale is None else float(max_scale)
        if self.max_scale is not None and not self.max_scale > self.min_scale:
            raise ValueError(f"max_scale must be above min_scale={min_scale}; got {max_scale}")
        self.encoder = _DimEncoder(window, hidden, return_features)
        self.return_features = self.encoder.return_features
        # attention logits per window entry from (return features, valid, age) and the pooled
        # context (split first layer: the context part is computed once per sample, not per entry)
        att = max(8, hidden // 2)
        self.att_entry = nn.Linear(2 + self.return_features, att)
        self.att_ctx = nn.Linear(2 * hidden + 1, att, bias=False)
        self.att_out = nn.Linear(att, 1)
        self.head = _mlp(3 * hidden, hidden, 2)
        self.register_buffer("age", torch.linspace(-1.0, 1.0, self.window))
        self.search_head = bool(search_head)
        if self.search_head:  # the "search" switch: its own output, from the pooled context
            p0 = check_float("search_prob", search_prob, 0.0, 1.0, lo_open=True, hi_open=True)
            self.search = nn.Linear(2 * hidden + 1, 1)
            with torch.no_grad():  # starts as a constant switch probability p0 (Phi(bias) = p0)
                self.search.weight.zero_()
                self.search.bias.fill_(math.sqrt(2.0) * float(torch.erfinv(
                    torch.tensor(2.0 * p0 - 1.0))))
        with torch.no_grad():
            self.head[-1].bias.copy_(torch.tensor([0.0, 0.0]))

    def forward(
        self, tasks: torch.Tensor, returns: torch.Tensor, valid: torch.Tensor, budget: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        e, pooled = self.encoder(tasks, returns, valid, budget)
        ctx = self.att_ctx(torch.cat([pooled, budget], dim=-1)).unsqueeze(-2)  # (..., 1, hidden)
        age = self.age.expand_as(returns)
        entry = self.att_entry(torch.stack(
            [*_return_channels(returns, self.return_features), valid, age], dim=-1))  # (..., H, att)
        logits = self.att_out(torch.relu(entry + ctx)).squeeze(-1)
        logits = logits.masked_fill(valid <= 0, -1e9)
        w = torch.softmax(logits, dim=-1) * (valid.amax(dim=-1, keepdim=True) > 0)  # (..., H)
        mix = (w.unsqueeze(-1) * tasks).sum(dim=-2)  # (..., d)
        d = tasks.shape[-1]
        out = self.head(
            torch.cat([e, pooled.unsqueeze(-2).expand(*pooled.shape[:-1], d, -1)], dim=-1)
        )
        loc = mix + out[..., 0]
        if self.max_scale is None:  # unbounded (the first checkpoints)
            scale = nn.functional.softplus(out[..., 1] - 1.0) + self.min_scale
        else:  # bounded: an entropy bonus cannot blow it up where nothing is left to learn
            span = self.max_scale - self.min_scale
            scale = self.min_scale + span * torch.sigmoid(out[..., 1] - 0.75)
        if self.search_head:  # one more action entry z ~ N(s, 1): z > 0 plays a uniform task
            z_loc = self.search(torch.cat([pooled, budget], dim=-1))
            loc = torch.cat([loc, z_loc], dim=-1)
            scale = torch.cat([scale, torch.ones_like(z_loc)], dim=-1)
        return loc, scale


class WindowValue(nn.Module):
    """Value network over the same inputs as :class:`WindowPolicy`; output ``(..., 1)``."""

    def __init__(self, window: int = 16, hidden: int = 64, return_features: int = 1) -> None:
        super().__init__()
        self.window = int(window)
        self.encoder = _DimEncoder(window, hidden, return_features)
        self.head = _mlp(2 * hidden + 1, hidden, 1)

    def forward(
        self, tasks: torch.Tensor, returns: torch.Tensor, valid: torch.Tensor, budget: torch.Tensor
    ) -> torch.Tensor:
        _, pooled = self.encoder(tasks, returns, valid, budget)
        return self.head(torch.cat([pooled, budget], dim=-1))


def window_features(
    tasks: np.ndarray, returns: np.ndarray, n: int, window: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The policy's window inputs from a history.

    ``tasks`` ``(m, d)`` normalised tasks and ``returns`` ``(m,)`` of the last ``m <= window``
    updates (oldest first) of ``n`` updates in all. Returns ``(tasks (H, d), returns (H,),
    valid (H,))`` float32 arrays, right-aligned (the newest entry last), zero-padded on the left.
    """
    m, d = tasks.shape
    out_t = np.zeros((window, d), np.float32)
    out_r = np.zeros(window, np.float32)
    out_v = np.zeros(window, np.float32)
    if m:
        out_t[window - m :] = tasks
        out_r[window - m :] = returns
        out_v[window - m :] = 1.0
    return out_t, out_r, out_v


def parse_observation(
    obs: np.ndarray, d: int, window: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split teacher observations (``(..., d + 2 + H (d + 2))``, the layout of
    :mod:`teacher_student_env.loop`) into the policy's inputs ``tasks (..., H, d)``,
    ``returns (..., H)``, ``valid (..., H)`` and ``budget (..., 1)`` (float32)."""
    obs = np.asarray(obs, dtype=np.float32)
    size = d + 2 + window * (d + 2)
    if obs.shape[-1] != size:
        raise ValueError(f"obs must have {size} entries for d={d}, window={window}; "
                         f"got shape {obs.shape}")
    rows = obs[..., d + 2 :].reshape(*obs.shape[:-1], window, d + 2)
    return (np.ascontiguousarray(rows[..., :d]), np.ascontiguousarray(rows[..., d]),
            np.ascontiguousarray(rows[..., d + 1]), np.ascontiguousarray(obs[..., d + 1 : d + 2]))


def save_checkpoint(path: str | Path, policy: WindowPolicy, config: dict[str, Any]) -> None:
    """Write ``policy``'s state dict to ``path`` (.pt) and ``config`` (plain data) beside it as .json."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cfg = dict(config)
    cfg.update({"format": CONFIG_FORMAT, "window": policy.window,
                "hidden": policy.encoder.hidden, "min_scale": policy.min_scale,
                "max_scale": policy.max_scale, "return_features": policy.return_features,
                "search_head": policy.search_head})
    state = {k: v.detach().clone().contiguous() for k, v in policy.state_dict().items()}
    tmp = path.with_suffix(".pt.tmp")
    torch.save(state, tmp)
    tmp.replace(path)
    path.with_suffix(".json").write_text(json.dumps(cfg, indent=1, sort_keys=True) + "\n")


def load_checkpoint(path: str | Path | None = None) -> tuple[WindowPolicy, dict[str, Any]]:
    """Load a policy from ``path`` (.pt, ``weights_only=True``) and its config (.json beside it).

    ``None`` loads :data:`DEFAULT_CHECKPOINT`. ValueError if a file is missing or inconsistent.
    """
    path = Path(DEFAULT_CHECKPOINT if path is None else path)
    cfg_path = path.with_suffix(".json")
    if not path.is_file():
        raise ValueError(f"checkpoint {str(path)!r} does not exist")
    if not cfg_path.is_file():
        raise ValueError(f"checkpoint config {str(cfg_path)!r} does not exist (a .json beside the .pt)")
    cfg = json.loads(cfg_path.read_text())
    if cfg.get("format") != CONFIG_FORMAT:
        raise ValueError(f"{cfg_path}: config format {cfg.get('format')!r} is not {CONFIG_FORMAT}")
    policy = WindowPolicy(window=cfg["window"], hidden=cfg["hidden"], min_scale=cfg["min_scale"],
                          max_scale=cfg.get("max_scale"),
                          return_features=cfg.get("return_features", 1),
                          search_head=bool(cfg.get("search_head", False)))
    state = torch.load(path, map_location="cpu", weights_only=True)
    try:
        policy.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(f"{path}: weights do not match the config {cfg_path.name}: {exc}") from None
    policy.eval()
    return policy, cfg


def widen_return_features(policy: WindowPolicy, return_features: int) -> WindowPolicy:
    """A copy of ``policy`` that reads ``return_features`` return channels and computes the
    same function: the weights of the added channels are zero. Used to fine-tune an older
    checkpoint with :func:`amplified_returns` as an input."""
    if return_features < policy.return_features:
        raise ValueError(f"cannot narrow return_features from {policy.return_features} "
                         f"to {return_features}")
    return _extended(policy, return_features, policy.search_head, 0.2)


def add_search_head(policy: WindowPolicy, search_prob: float = 0.2) -> WindowPolicy:
    """A copy of ``policy`` with the search switch (see :class:`WindowPolicy`), starting at
    the constant probability ``search_prob``: it plays what ``policy`` with
    ``RLTeacher(random_task_ratio=search_prob)`` plays, and training can then learn when to
    search. Used to fine-tune an older checkpoint."""
    if policy.search_head:
        raise ValueError("the policy already has a search head")
    return _extended(policy, policy.return_features, True, search_prob)


def _extended(policy: WindowPolicy, return_features: int, search_head: bool,
              search_prob: float) -> WindowPolicy:
    new = WindowPolicy(window=policy.window, hidden=policy.encoder.hidden,
                       min_scale=policy.min_scale, max_scale=policy.max_scale,
                       return_features=return_features, search_head=search_head,
                       search_prob=search_prob)
    old_state, state = policy.state_dict(), new.state_dict()
    h, f_old = policy.window, policy.return_features
    extra = return_features - f_old
    for key, value in old_state.items():
        if state[key].shape == value.shape:
            state[key] = value.clone()
        elif key == "encoder.enc.0.weight":  # columns: d coords (H), returns (F H), valid, budget
            w = torch.zeros_like(state[key])
            w[:, : (1 + f_old) * h] = value[:, : (1 + f_old) * h]
            w[:, (1 + f_old + extra) * h :] = value[:, (1 + f_old) * h :]
            state[key] = w
        elif key == "att_entry.weight":  # columns: return features, valid, age
            w = torch.zeros_like(state[key])
            w[:, :f_old] = value[:, :f_old]
            w[:, f_old + extra :] = value[:, f_old:]
            state[key] = w
        else:  # pragma: no cover - guarded by the architecture
            raise ValueError(f"cannot widen parameter {key!r} {tuple(value.shape)}")
    new.load_state_dict(state)
    new.train(policy.training)
    return new


class RLTeacher(Teacher):
    """A teacher whose proposals come from a policy trained with RL on toy spaces.

    Parameters
    ----------
    task_space:
        Any bounded 1-D Box (any dimension: the policy is shared across dimensions).
    seed:
        Seed of the teacher's generator (used for the policy's sampling noise).
    checkpoint:
        Path of a ``.pt`` written by :func:`save_checkpoint` (its ``.json`` config beside it),
        or the name of a shipped one (:data:`SHIPPED_CHECKPOINTS`: ``"default"``, ``"v1"``,
        ``"v2"``); ``None``: the class's :attr:`default_checkpoint` (the default checkpoint
        shipped in ``baselines/checkpoints``).
    deterministic:
        Propose the policy's mean (clipped to the box) instead of sampling.
    max_episodes:
        Number of student episodes the curriculum will last (the budget's name in every
        view): the policy observes the fraction ``n_updates / max_episodes`` (clipped to 1).
        ``None``: the checkpoint's ``default_budget``. ``budget``: its deprecated name.
    return_bounds:
        As for every teacher: returns are mapped onto [0, 1] before the policy sees them
        (the toy space's returns already are).
    random_task_ratio:
        Probability, in [0, 1], of proposing a uniform task instead of the policy's (as
        ALP-GMM's ``random_task_ratio``); the uniform task enters the history like any other,
        so the policy sees what it found. ``None``: the value the checkpoint was trained with
        (its config's ``random_task_ratio``; 0 for checkpoints trained without it: v1, v2).
    """

    name = "rl-teacher"
    #: states of the deprecated RLTeacherV1 / RLTeacherV2 (checkpoint None meant theirs) load here
    state_aliases = ("RLTeacherV1", "RLTeacherV2")
    deprecated_params: ClassVar[dict[str, str]] = {"budget": "max_episodes"}
    #: The checkpoint loaded when ``checkpoint`` is None.
    default_checkpoint: Path = DEFAULT_CHECKPOINT

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        checkpoint: str | None = None,
        deterministic: bool = False,
        max_episodes: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        random_task_ratio: float | None = None,
        budget: int | None = None,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        if checkpoint is not None and not isinstance(checkpoint, (str, Path)):
            raise ValueError(f"checkpoint must be a path or None; got {checkpoint!r}")
        self.checkpoint = None if checkpoint is None else str(checkpoint)
        self.deterministic = bool(deterministic)
        path = self.default_checkpoint if self.checkpoint is None else self.checkpoint
        self.policy, self.config = load_checkpoint(SHIPPED_CHECKPOINTS.get(str(path), path))
        self.return_map = str(self.config.get("return_map", "bounds"))
        if self.return_map not in RETURN_MAPS:
            raise ValueError(f"checkpoint {path}: return_map must be one of {RETURN_MAPS}; "
                             f"got {self.return_map!r}")
        if self.return_map == "mastery" and not isinstance(self, MasteryRLTeacher):
            raise ValueError(f"checkpoint {path} was trained on returns mapped by a success "
                             "threshold (return_map 'mastery'): load it with "
                             "baselines.make('rl-teacher-mastery', space, checkpoint=..., "
                             "success_threshold=...)")
        max_episodes = renamed_argument("RLTeacher", "budget", budget, "max_episodes", max_episodes)
        if max_episodes is None:
            max_episodes = int(self.config.get("default_budget", 20000))
        if (not isinstance(max_episodes, (int, np.integer)) or isinstance(max_episodes, bool)
                or max_episodes < 1):
            raise ValueError(f"max_episodes must be an int >= 1 (number of student episodes); "
                             f"got {max_episodes!r}")
        self.max_episodes = int(max_episodes)
        if random_task_ratio is None:
            random_task_ratio = float(self.config.get("random_task_ratio", 0.0))
        self.random_task_ratio = check_float("random_task_ratio", random_task_ratio, 0.0, 1.0)
        self.window = int(self.config["window"])
        d = self.task_space.shape[0]
        self._hist_tasks = np.zeros((0, d))  # normalised, the last `window` ones
        self._hist_returns = np.zeros(0)

    # ------------------------------------------------------------------ policy
    def observation(self) -> np.ndarray:
        """The teacher observation the CTS loop would give now (float32, layout of
        :mod:`teacher_student_env.loop`: last task, last return, budget fraction, window)."""
        d, h = self.task_space.shape[0], self.window
        t, r, v = window_features(self._hist_tasks, self._hist_returns, self.n_updates, h)
        out = np.zeros(d + 2 + h * (d + 2), np.float32)
        if self._hist_returns.size:
            out[:d] = self._hist_tasks[-1]
            out[d] = self._hist_returns[-1]
        out[d + 1] = min(self.n_updates / self.max_episodes, 1.0)
        rows = out[d + 2 :].reshape(h, d + 2)
        rows[:, :d], rows[:, d], rows[:, d + 1] = t, r, v
        return out

    def _dist_params(self) -> tuple[np.ndarray, np.ndarray]:
        t, r, v, b = parse_observation(self.observation(), self.task_space.shape[0], self.window)
        with torch.no_grad():
            loc, scale = self.policy(
                torch.from_numpy(t)[None], torch.from_numpy(r)[None],
                torch.from_numpy(v)[None], torch.from_numpy(b)[None],
            )
        return loc[0].double().numpy(), scale[0].double().numpy()

    def _to_task(self, action: np.ndarray) -> np.ndarray:
        return denormalise_task(np.clip(action, -1.0, 1.0), self.task_space)

    def _sample(self) -> np.ndarray:
        return self._sample_many(1)[0]

    def _uniform_share(self) -> float:
        """Probability that the next task is uniform instead of the policy's: the declared
        ``random_task_ratio`` (a subclass may derive it from the window)."""
        return self.random_task_ratio

    def _search_tasks(self, k: int) -> np.ndarray:
        """``k`` search tasks (the uniform share's), normalised to [-1, 1] per dimension,
        shape ``(k, d)``: uniform over the box (a subclass may search elsewhere)."""
        return self.rng.uniform(-1.0, 1.0, (k, self.task_space.shape[0]))

    def _sample_many(self, n: int) -> np.ndarray:
        """``n`` tasks from the current window (at most one policy forward). Draws only when
        needed, so that v1's and v2's streams are unchanged: for one task, the ratio's coin
        first (a uniform task then skips the forward); for several, the Gaussian noise of the
        policy's entries (none when deterministic), then the coins; then the uniform tasks."""
        d = self.task_space.shape[0]
        ratio = self._uniform_share()
        if n == 1 and ratio > 0.0 and self.rng.random() < ratio:
            return self._to_task(self._search_tasks(1))
        loc, scale = self._dist_params()
        if self.deterministic:
            out = np.repeat(loc[None], n, axis=0)
        else:
            out = loc + scale * self.rng.standard_normal((n, loc.shape[0]))
        uniform = np.zeros(n, dtype=bool)
        if self.policy.search_head:  # the policy's switch: z > 0 searches the whole box
            uniform = out[:, d] > 0.0
            out = out[:, :d]
        if n > 1 and ratio > 0.0:
            uniform |= self.rng.random(n) < ratio
        if uniform.any():
            out[uniform] = self._search_tasks(int(uniform.sum()))
        return self._to_task(out)

    # ------------------------------------------------------------------ learning (history only)
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        x = normalise_task(task, self.task_space)[None]
        self._hist_tasks = np.concatenate([self._hist_tasks, x])[-self.window :]
        self._hist_returns = np.append(self._hist_returns, episodic_return)[-self.window :]

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        x = normalise_task(tasks, self.task_space)
        self._hist_tasks = np.concatenate([self._hist_tasks, x])[-self.window :]
        self._hist_returns = np.concatenate([self._hist_returns, returns])[-self.window :]

    @classmethod
    def _upgrade_state(cls, state: dict[str, Any]) -> dict[str, Any]:
        shipped = {"RLTeacherV1": "v1", "RLTeacherV2": "v2"}.get(state["teacher"])
        params = state.get("params")
        if shipped and isinstance(params, dict) and params.get("checkpoint") is None:
            state = {**state, "params": {**params, "checkpoint": shipped}}
        return super()._upgrade_state(state)

    @property
    def budget(self) -> int:
        """Deprecated: :attr:`max_episodes`."""
        warnings.warn("RLTeacher.budget is deprecated; read max_episodes", DeprecationWarning, stacklevel=2)
        return self.max_episodes

    def _get_state(self) -> dict[str, Any]:
        return {"tasks": self._hist_tasks.copy(), "returns": self._hist_returns.copy()}

    def _set_state(self, state: dict[str, Any]) -> None:
        if set(state) != {"tasks", "returns"}:
            raise ValueError(f"algorithm state keys must be ['returns', 'tasks']; got {sorted(state)}")
        tasks = np.asarray(state["tasks"], dtype=np.float64)
        returns = np.asarray(state["returns"], dtype=np.float64)
        d = self.task_space.shape[0]
        if tasks.ndim != 2 or tasks.shape[1] != d or returns.shape != (tasks.shape[0],):
            raise ValueError(f"history shapes {tasks.shape} and {returns.shape} do not fit d={d}")
        if tasks.shape[0] > self.window:
            raise ValueError(f"history longer than the window ({tasks.shape[0]} > {self.window})")
        if not (np.all(np.isfinite(tasks)) and np.all(np.isfinite(returns))):
            raise ValueError("history tasks and returns must be finite")
        if np.any(np.abs(tasks) > 1.0 + 1e-9):
            raise ValueError("history tasks must be normalised tasks in [-1, 1]")
        if np.any(np.abs(returns) > MAX_ABS_RETURN):
            raise ValueError(f"history returns must lie in [-{MAX_ABS_RETURN:g}, {MAX_ABS_RETURN:g}]")
        self._hist_tasks, self._hist_returns = tasks, returns

    def snapshot(self) -> dict[str, Any]:
        loc, scale = self._dist_params()
        d = self.task_space.shape[0]
        out = {"kind": self.name, "mode": self._to_task(loc[:d]).tolist(),
               "scale": scale[:d].tolist(), "random_task_ratio": self._uniform_share()}
        if self.policy.search_head:  # probability that the next task is a uniform search
            out["search_prob"] = float(0.5 * (1.0 + math.erf(loc[d] / math.sqrt(2.0))))
        return out


class MasteryRLTeacher(UnitsMixin, RLTeacher):
    """An :class:`RLTeacher` told what return counts as a success (issue 30).

    The toy-trained policies read a (scaled) return as the toy's count of a cube: in (0, 0.765]
    a cube being learned (their reward: propose there), above it a mastered one. On another
    student that reading depends on ``return_bounds`` alone: on the point mass with a gate, the
    wide gates' returns (about 12 of the declared 0-20) read as "being learned" long after they
    are mastered, so the default checkpoint stays there. This teacher maps every return it
    receives by :func:`mastery_returns`, so that the env's ``success_threshold`` reads as the
    toy's mastery, and its checkpoint (``checkpoint="mastery"``, :data:`MASTERY_CHECKPOINT`) was
    trained on returns mapped the same way (toy spaces, whose threshold is their mastery, and
    calibrated students with a declared threshold). That checkpoint is kept (``checkpoint=
    "mastery"``), but the defaults are the shipped default's policy behind the map with a share
    of uniform tasks that follows the window (``random_task_ratio="adaptive"``: 50 % while under
    a quarter of the window reads as a task being learned, else 20 %): on a validation pool of
    toy profile draws (seed 2019, used for nothing else) it beat the trained ``"mastery"``
    checkpoint and every fixed share (0.1, 0.25, 0.5; ``benchmarks/rl_teacher_validation.py``).
    Told the env's ``target_distribution``, half of those search tasks come from it
    (``target_search_share``): the policy then follows the test tasks the student is learning.

    Parameters (beyond :class:`RLTeacher`'s)
    ----------------------------------------
    success_threshold:
        Raw episodic return (before ``return_bounds`` scaling, in ``success_threshold_unit``)
        above which an episode counts as a success: the env's declared knowledge (TeachMyAgent's
        *low* level), e.g. 4.0 (discounted) on the point mass with a gate, 230 on the walkers.
        Must lie strictly inside ``return_bounds``. ``None``: the returns are already on the
        toy's scale (mastery at 0.765 after ``return_bounds``), and nothing is remapped.
    success_threshold_unit:
        Its unit, ``"undiscounted"`` (default) or ``"discounted(gamma=g)"``; it must be the unit
        of the returns the teacher receives (declared by the run builder), else ValueError at the
        first update.
    checkpoint:
        As for :class:`RLTeacher`; ``None`` here is ``"default"`` (the shipped default's policy,
        trained without the map, runs behind it); ``"mastery"``: the checkpoint trained on
        mapped returns over profiles and calibrated students.
    random_task_ratio:
        As for :class:`RLTeacher` (a probability in [0, 1]), or ``"adaptive"``: the share follows
        the window, ``search_share`` while fewer than ``learning_fraction`` of the window's
        (mapped) returns read as a task being learned (in (0, 0.765)), else ``exploit_share``.
        ``None`` here is :attr:`default_random_task_ratio` (``"adaptive"``), not the
        checkpoint's trained value.
    search_share:
        Share of uniform tasks, in [0, 1], while the window shows little learning (0.5; only
        with ``random_task_ratio="adaptive"``).
    exploit_share:
        Share of uniform tasks, in [0, 1], once it shows learning (0.2; only when adaptive).
    learning_fraction:
        Fraction of the window's returns, in [0, 1], that must read as "being learned" for the
        teacher to switch from ``search_share`` to ``exploit_share`` (0.25; only when adaptive).
    failure_quantile:
        ``None`` (default): below the threshold the map is linear from the lower end of
        ``return_bounds`` (a scaled 0). A probability in (0, 1): the map starts at a *failure
        floor* instead, this quantile of the (scaled) failed returns received so far (those
        below the threshold, counted in bins of :data:`FLOOR_BIN`, clipped at the scaled 0):
        ``[floor, threshold] -> [0, 0.765]``, and a failure below the floor reads exactly 0,
        as an unlearned toy cube does. It tells a failure that shows nothing learned (a student
        that stays away from the goal) from one that nearly succeeds, whatever
        ``return_bounds`` declares. The window is re-read under the current floor.
    clip_below_floor:
        With a floor: ``True`` (default, as the floor was first tried) reads every failure
        below it as exactly 0; ``False`` continues the map's line below it, so such a failure
        reads negative, as a locked toy cube's noisy return does without a floor. On the skill
        profile ``noisy`` the clip is what breaks the teacher (76 % mastered without a floor, 0
        with the clipped one, 80 unclipped, seed 0): the locked cubes' negative returns, which
        the policy moves away from, all read 0.
    target_distribution:
        The env's declared ``target_distribution`` (the tasks the student is tested on; a task
        distribution or its dict, :mod:`teacher_student_env.distributions`), read only by the
        search share (below). ``None``, or the declaration that the goal is the whole box
        (:func:`teacher_student_env.knowledge.uniform_target`, the Gaussian with the uniform's
        moments that the toy and the walkers declare for SPDL and CURROT): every search task is
        uniform over the box, drawn exactly as without a target.
    target_search_share:
        Probability, in [0, 1], that a search task (one of the uniform share's) is drawn from
        ``target_distribution`` instead of uniformly (0.5; only with a target). The searched
        target tasks enter the window like any other, so the policy follows the ones that read
        as being learned. On the point mass with a gate (narrow gates at x = +-3) it lifts the
        final return from 2.86 to 6.03 at seeds 10-14; drawing every search task there (1.0)
        leaves three seeds of five on gates the student never passes (see ``benchmarks/RESULTS.md``).
    """

    name = "rl-teacher-mastery"
    default_checkpoint: Path = DEFAULT_CHECKPOINT
    #: The share of uniform tasks when ``random_task_ratio`` is None (the checkpoints were
    #: trained with 0.5): ``"adaptive"`` (search while the window shows little learning). A
    #: fixed 0.25 was chosen first on a validation pool of toy profile draws used for nothing
    #: else (``benchmarks/rl_teacher_validation.py``); the adaptive share beat it there and on
    #: every recorded testbed (see ``benchmarks/RESULTS.md``).
    default_random_task_ratio: float | str = ADAPTIVE_SHARE

    def __init__(self, task_space: spaces.Box, *, success_threshold: float | None = None,
                 success_threshold_unit: str = "undiscounted",
                 random_task_ratio: float | str | None = None, search_share: float = 0.5,
                 exploit_share: float = 0.2, learning_fraction: float = 0.25,
                 failure_quantile: float | None = None, clip_below_floor: bool = True,
                 target_distribution: Any = None, target_search_share: float = 0.5,
                 **hyperparameters: Any) -> None:
        if random_task_ratio is None:
            random_task_ratio = self.default_random_task_ratio
        adaptive = isinstance(random_task_ratio, str)
        if adaptive and random_task_ratio != ADAPTIVE_SHARE:
            raise ValueError(f"random_task_ratio must be a probability in [0, 1] or "
                             f"{ADAPTIVE_SHARE!r}; got {random_task_ratio!r}")
        self.search_share = check_float("search_share", search_share, 0.0, 1.0)
        self.exploit_share = check_float("exploit_share", exploit_share, 0.0, 1.0)
        self.learning_fraction = check_float("learning_fraction", learning_fraction, 0.0, 1.0)
        super().__init__(task_space, random_task_ratio=0.0 if adaptive else random_task_ratio,
                         **hyperparameters)
        if adaptive:
            self.random_task_ratio = ADAPTIVE_SHARE
        self.success_threshold_unit = check_unit("success_threshold_unit", success_threshold_unit)
        self.success_threshold = (None if success_threshold is None
                                  else check_float("success_threshold", success_threshold))
        if self.success_threshold is None:
            self._scaled_threshold = MASTERY_LEVEL
        else:
            t = float(self.scale_return(self.success_threshold))
            if not 0.0 < t < 1.0:
                raise ValueError(
                    f"success_threshold={self.success_threshold:g} must lie strictly inside "
                    f"return_bounds={self.return_bounds} (scaled: {t:g}, not in (0, 1))")
            self._scaled_threshold = t
        if failure_quantile is not None:
            failure_quantile = check_float("failure_quantile", failure_quantile, 0.0, 1.0,
                                           lo_open=True, hi_open=True)
        self.failure_quantile = failure_quantile
        if not isinstance(clip_below_floor, (bool, np.bool_)):
            raise TypeError(f"clip_below_floor must be a bool; got {clip_below_floor!r}")
        self.clip_below_floor = bool(clip_below_floor)
        if not self.clip_below_floor and failure_quantile is None:
            raise ValueError("clip_below_floor=False needs a failure floor (failure_quantile in (0, 1)); "
                             "without one there is nothing to read below")
        self.target_search_share = check_float("target_search_share", target_search_share, 0.0, 1.0)
        target = (None if target_distribution is None
                  else as_distribution(target_distribution, self.task_space, "target_distribution"))
        self.target_distribution = None if target is None else target.to_dict()
        #: the distribution searched, or None to search uniformly: no target, a share of 0, or a
        #: target declared as the whole box (the toy's, the walkers')
        self._target = (None if target is None or self.target_search_share == 0.0
                        or is_uniform_target(target, self.task_space) else target)
        #: with a floor: the window's returns before the map (scaled), and the failed returns'
        #: counts per bin of FLOOR_BIN over [0, threshold)
        self._hist_scaled = np.zeros(0)
        self._failure_counts = np.zeros(self._n_floor_bins(), dtype=np.int64)

    def _n_floor_bins(self) -> int:
        return 0 if self.failure_quantile is None else math.ceil(self._scaled_threshold / FLOOR_BIN)

    def failure_floor(self) -> float:
        """The failure floor now, as a scaled return in [0, threshold): the lower edge of the
        bin holding the ``failure_quantile`` of the failed returns so far (0 before the first
        failure; 0 too without a ``failure_quantile``)."""
        total = int(self._failure_counts.sum())
        if self.failure_quantile is None or total == 0:
            return 0.0
        k = int(np.searchsorted(np.cumsum(self._failure_counts), self.failure_quantile * total))
        return k * FLOOR_BIN

    def _search_tasks(self, k: int) -> np.ndarray:
        """``k`` search tasks, normalised, shape ``(k, d)``: uniform ones, of which each is
        replaced with probability ``target_search_share`` by a draw from the target (with a
        target and a share > 0; else uniform only, drawn as before the option existed)."""
        out = super()._search_tasks(k)
        if self._target is None:
            return out
        from_target = self.rng.random(k) < self.target_search_share
        if from_target.any():
            out[from_target] = normalise_task(self._target.sample(int(from_target.sum()), self.rng),
                                              self.task_space)
        return out

    def _uniform_share(self) -> float:
        """The declared share, or with ``"adaptive"`` the one the window asks for: the fraction
        of its mapped returns in (0, 0.765) (a task being learned) against ``learning_fraction``."""
        if self.random_task_ratio != ADAPTIVE_SHARE:
            return self.random_task_ratio
        r = self._hist_returns
        learning = float(((r > 0.0) & (r < MASTERY_LEVEL)).mean()) if r.size else 0.0
        return self.search_share if learning < self.learning_fraction else self.exploit_share

    def compared_units(self) -> dict[str, str]:
        """The returns are compared with the threshold: one unit (when a threshold is given)."""
        if self.success_threshold is None:
            return {}
        return {"the observed returns": self.returns_unit,
                "success_threshold": self.success_threshold_unit}

    def _mapped(self, scaled: np.ndarray) -> np.ndarray:
        self.check_units_once()
        return self._map(scaled)

    def _map(self, scaled: np.ndarray) -> np.ndarray:
        if self.failure_quantile is None:
            return mastery_returns(scaled, self._scaled_threshold)
        return floored_mastery_returns(scaled, self._scaled_threshold, self.failure_floor(),
                                       clip=self.clip_below_floor)

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        if self.failure_quantile is None:
            super()._update(task, float(self._mapped(np.array(episodic_return))))
        else:
            self._update_many(task[None], np.array([episodic_return]))

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        if self.failure_quantile is None:
            super()._update_many(tasks, self._mapped(returns))
            return
        # the floor after these returns, then the whole window re-read under it (the same as
        # one update at a time: each re-reads the window, the last under this floor)
        self._count_failures(returns[returns < self._scaled_threshold])
        self._hist_scaled = np.concatenate([self._hist_scaled, returns])[-self.window :]
        super()._update_many(tasks, returns)
        self._hist_returns = self._mapped(self._hist_scaled)

    def _count_failures(self, failed: np.ndarray) -> None:
        """Add failed (scaled) returns, in order, to the floor's counts per bin of FLOOR_BIN."""
        bins = np.clip((failed / FLOOR_BIN).astype(np.int64), 0, self._failure_counts.size - 1)
        self._failure_counts += np.bincount(bins, minlength=self._failure_counts.size)

    def _get_state(self) -> dict[str, Any]:
        state = super()._get_state()
        if self.failure_quantile is not None:
            state.update(scaled_returns=self._hist_scaled.copy(),
                         failure_counts=self._failure_counts.copy())
        return state

    def _set_state(self, state: dict[str, Any]) -> None:
        if self.failure_quantile is None:
            super()._set_state(state)
            return
        extra = {"scaled_returns", "failure_counts"}
        if not extra <= set(state):
            raise ValueError(f"algorithm state keys must be ['failure_counts', 'returns', "
                             f"'scaled_returns', 'tasks'] (failure_quantile is set); got {sorted(state)}")
        scaled = np.asarray(state["scaled_returns"], dtype=np.float64)
        counts = np.asarray(state["failure_counts"])
        if counts.shape != self._failure_counts.shape or counts.dtype.kind not in "iu" or np.any(counts < 0):
            raise ValueError(f"failure_counts must be {self._failure_counts.size} counts >= 0")
        base = {k: v for k, v in state.items() if k not in extra}
        super()._set_state(base)
        if scaled.shape != self._hist_returns.shape or not np.all(np.isfinite(scaled)):
            raise ValueError("scaled_returns must be finite and as long as the window's returns")
        self._hist_scaled, self._failure_counts = scaled, counts.astype(np.int64)
        if not np.allclose(self._map(scaled), self._hist_returns, rtol=0.0, atol=1e-12):
            raise ValueError("the window's returns are not its scaled returns under the failure floor")

    def snapshot(self) -> dict[str, Any]:
        out = super().snapshot()
        if self.failure_quantile is not None:
            out["failure_floor"] = self.failure_floor()
        return out

    @classmethod
    def _upgrade_state(cls, state: dict[str, Any]) -> dict[str, Any]:
        params = state.get("params")
        if isinstance(params, dict):
            # options saved before they existed, with the values that state was run under (before
            # the target search every search task was uniform, whatever the env declared)
            for key, added in (("failure_quantile", {"failure_quantile": None}),
                               ("clip_below_floor", {"clip_below_floor": True}),
                               ("target_search_share", {"target_distribution": None,
                                                        "target_search_share": 0.0})):
                if key not in params:
                    params = {**params, **added}
            state = {**state, "params": params}
        return super()._upgrade_state(state)


def _deprecated_variant(checkpoint: str):
    def __init__(self: RLTeacher, task_space: spaces.Box, **hyperparameters: Any) -> None:
        warnings.warn(f"baselines.rl_teacher.{type(self).__name__} is deprecated: use "
                      f"baselines.make('rl-teacher-{checkpoint}', ...), a spec over RLTeacher "
                      f"with checkpoint={checkpoint!r}", DeprecationWarning, stacklevel=2)
        RLTeacher.__init__(self, task_space, **{"checkpoint": checkpoint, **hyperparameters})
    return __init__


class RLTeacherV1(RLTeacher):
    """Deprecated: ``baselines.make("rl-teacher-v1")``, :class:`RLTeacher` with
    ``checkpoint="v1"`` (:data:`V1_CHECKPOINT`, trained on reference-shaped toy spaces); kept
    for one release, warns when built."""

    name = "rl-teacher-v1"
    __init__ = _deprecated_variant("v1")


class RLTeacherV2(RLTeacher):
    """Deprecated: ``baselines.make("rl-teacher-v2")``, :class:`RLTeacher` with
    ``checkpoint="v2"`` (:data:`V2_CHECKPOINT`, v1 fine-tuned over the skill-profile mixture);
    kept for one release, warns when built."""

    name = "rl-teacher-v2"
    __init__ = _deprecated_variant("v2")
