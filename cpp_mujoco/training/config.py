"""Typed configuration of a training run, its defaults per preset and command-line overrides.

A run is described by one `TrainConfig`. Fields left `None` are filled by `resolve()` from the
agent preset and the device (the resolved config is what gets saved in the run's logdir as
`config.json` and compared on resume).

Overrides from the command line, two equivalent forms:
  flat flags         --task HarvestSand-v0 --steps 20000 --num-envs 2 ...  (the common fields)
  dotted --set       --set steps=20000 --set agent.world_model.rssm.deter=128
                     A dotted path starts with a config section:
                       agent.<path> (or agent_config.<path>)  the agent core
                                          (`cpp_mujoco.agent.config.AgentConfig`)
                       ls_imagine.<field>  LS-Imagine's settings (`agent.long_term.LSImagineConfig`;
                                          ls_imagine and the CPP agents)
                       cpp.<module>.<field>  CPP's cognition modules, Table 5 and the rest
                                          (`cognition.CognitionConfig`; the CPP agents)
                     any other key is a TrainConfig field. Values are parsed as YAML
                     scalars/lists (128, 3e-4, true, [1, 2]).
Every section is saved resolved in config.json and compared on resume like any other field.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cpp_mujoco.affordance.score import INTRINSIC_REWARDS, INTRINSIC_SCALE, SIGMA_FRAC
from cpp_mujoco.cpp.stack import CPP_AGENTS
from cpp_mujoco.envs.spec import spawn_rules
from cpp_mujoco.training.agents import AGENTS

TRAIN_PRESETS = ("auto", "debug", "cpu", "paper")

# Fields a resumed run may change without being refused (they do not change what is learned).
RUNTIME_FIELDS = ("steps", "logdir", "device", "eval_every", "eval_episodes", "checkpoint_every",
                  "log_every", "video_every", "progress", "vector", "keep_checkpoints", "threads", "view")

# Per-preset defaults for the run-level fields left None.
PRESET_DEFAULTS: dict[str, dict[str, Any]] = {
    "debug": dict(steps=2_000, prefill=200, eval_every=1_000, eval_episodes=2, checkpoint_every=500,
                  log_every=100, video_every=1_000),
    "cpu": dict(steps=100_000, prefill=2_500, eval_every=10_000, eval_episodes=10, checkpoint_every=5_000,
                log_every=500, video_every=10_000),
    "paper": dict(steps=1_000_000, prefill=2_500, eval_every=50_000, eval_episodes=20,
                  checkpoint_every=25_000, log_every=1_000, video_every=50_000),
}
MAX_REPLAY = 1_000_000


PACC_MODES = ("paper", "calibrated")  # TrainConfig.pacc


@dataclass
class TrainConfig:
    task: str = "HarvestLog-v0"           # a cpp_mujoco task (short or full id) or dmc/<domain>-<task>
    agent: str = "cpp"                    # one of training.agents.AGENTS
    preset: str = "auto"                  # debug | cpu | paper | auto (cpu on CPU, paper on CUDA)
    steps: int | None = None              # env steps in total (summed over envs)
    seed: int = 0
    num_envs: int = 1
    vector: str = "sync"                  # gymnasium vector env: sync | async
    logdir: str | None = None             # default runs/<task>-<agent>-<seed>
    train_ratio: float | None = None      # replayed steps per env step (default: the preset's)
    prefill: int | None = None            # uniform-random env steps before training starts
    replay_capacity: int | None = None    # steps kept in replay (default min(steps, 1e6))
    init_from: str | None = None          # a run or checkpoint whose agent (networks, optimisers) this run
                                          # starts from: a curriculum stage (docs/decisions.md "`init_from`")
    init_replay: bool = False             # with init_from: also start with that checkpoint's replay, so the
                                          # model keeps training on the earlier stage's episodes (rehearsal;
                                          # docs/decisions.md "`init_replay`")
    rewarded_fraction: float = 0.0        # share of each replay batch drawn around rewarded steps
                                          # (0: uniform, DreamerV3; docs/decisions.md "`rewarded_fraction`")
    rewarded_beta: float = 1.0            # importance-weight exponent for those batches (1: the world
                                          # model's losses stay those of uniform replay; 0: unweighted)
    eval_every: int | None = None         # env steps between evaluations (0: never)
    eval_episodes: int | None = None      # episodes per evaluation (held-out seeds)
    checkpoint_every: int | None = None   # env steps between checkpoints
    keep_checkpoints: int = 2             # checkpoints kept (the newest and the previous good one)
    log_every: int | None = None          # env steps between metric writes
    video_every: int | None = None        # env steps between open-loop prediction PNGs (0: never)
    max_episode_steps: int | None = None  # override the task's time limit (tests, quick checks)
    spawn_distance: list[float] | list[list[float]] | None = None  # cpp_mujoco tasks: [min, max] m
                                          # from the nearest target at spawn, replacing the task's rule
                                          # (an easier variant for diagnostics; docs/learning.md "Session
                                          # 6"), or a list of such ranges, one drawn per episode (a
                                          # mixture, docs/decisions.md); default: the task's
    action_repeat: int | None = None      # dmc only (default 2)
    dmc_bins: int = 3                     # dmc only: bins per action dimension (see docs/decisions.md)
    device: str = "auto"                  # auto | cpu | cuda | cuda:N
    threads: int = 0                      # torch CPU threads; 0: auto (half the cores, at least 1)
    progress: bool = True                 # tqdm progress bar
    view: bool = False                    # serve the live viewer page during training (train --view)
    intrinsic: bool | None = None         # dreamerv3 only: the affordance intrinsic reward ls_imagine gets
                                          # (default: on for cpp_mujoco tasks, off for dmc, which has no affordance model)
    intrinsic_scale: float = INTRINSIC_SCALE  # r_int = scale * s_t at a new best (DESIGN 4.2; docs/learning.md)
    intrinsic_reward: str = "gated"       # gated (DESIGN 4.2) | potential (scale * (gamma s_t - s_{t-1});
                                          # docs/decisions.md "Potential-based intrinsic reward")
    intrinsic_sigma: float = SIGMA_FRAC  # sigma (fraction of the frame) of the centre weighting of the score
                                          # the intrinsic reward is computed from; zoom, jumps and PACC keep
                                          # DESIGN's 0.5 (docs/decisions.md "`intrinsic_sigma`")
    affordance_labels: str = "reach"      # which shipped affordance nets: reach (unet.pt) | zoom
                                          # (virtual zoom-in labels; HarvestLog-v0 only so far)
    pacc: str = "paper"                   # cpp agents: paper (Table 5 on the raw score) | calibrated
                                          # (score rescaled by the net's SCORE_RANGE, reward-weighted
                                          # memory term; docs/decisions.md "PACC calibration")
    agent_config: dict[str, Any] = field(default_factory=dict)  # resolved AgentConfig as a dict
    ls_imagine: dict[str, Any] = field(default_factory=dict)    # resolved LSImagineConfig (ls_imagine, cpp*)
    cpp: dict[str, Any] = field(default_factory=dict)           # resolved CognitionConfig (cpp*)

    # -- helpers -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}; valid fields: {sorted(names)}")
        return cls(**data)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))

    def agent_core_config(self):
        """The agent-core AgentConfig of a resolved config."""
        from cpp_mujoco.agent.config import AgentConfig, from_dict

        return from_dict(AgentConfig, self.agent_config)

    def ls_imagine_config(self):
        """The LSImagineConfig of a resolved config (LS-Imagine's defaults where it has none)."""
        from cpp_mujoco.agent.config import from_dict
        from cpp_mujoco.ls_imagine.long_term import LSImagineConfig

        return from_dict(LSImagineConfig, self.ls_imagine)

    def cognition_config(self):
        """The CognitionConfig of a resolved config of a CPP agent."""
        from cpp_mujoco.cpp import CognitionConfig

        if self.agent not in CPP_AGENTS:
            raise ValueError(f"agent {self.agent!r} has no cognition config (only {', '.join(CPP_AGENTS)})")
        if not self.cpp:
            raise ValueError(f"this {self.agent} run's config has no 'cpp' section: it was saved before the "
                             f"section existed, by code that regulated and labelled differently; use the "
                             f"commit it was trained with")
        return CognitionConfig.from_dict(self.cpp)


# -- validation ---------------------------------------------------------------------------------
def validate_agent(name: str) -> None:
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; valid agents: {', '.join(AGENTS)}")


def validate_preset(name: str) -> None:
    if name not in TRAIN_PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {', '.join(TRAIN_PRESETS)}")


def canonical_task(task: str) -> str:
    """Validated task id: `cpp_mujoco/<Name>-v0` or `dmc/<domain>-<task>`."""
    if task.startswith("dmc/"):
        from cpp_mujoco.envs.dmc import validate_dmc_task

        return validate_dmc_task(task)
    from cpp_mujoco.envs.registration import get_spec

    try:
        return get_spec(task).id
    except ValueError as e:
        raise ValueError(f"{e}; or a dm_control pixel task dmc/<domain>-<task>, e.g. dmc/cartpole-swingup") from None


def short_task(task: str) -> str:
    return task.split("/", 1)[1] if task.startswith("cpp_mujoco/") else task.replace("/", "-")


# -- overrides ----------------------------------------------------------------------------------
def parse_value(text: str) -> Any:
    return yaml.safe_load(text) if text != "" else ""


def _check_type(hint: Any, value: Any, path: str) -> Any:
    """Coerce/verify a parsed override against a dataclass field's type hint."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _check_type(arg, value, path)
            except ValueError as e:
                errors.append(str(e))
        raise ValueError(errors[0] if errors else f"{path}: bad value {value!r}")
    if origin is typing.Literal:
        if value in typing.get_args(hint):
            return value
        raise ValueError(f"{path}: expected one of {', '.join(map(str, typing.get_args(hint)))}, got {value!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ValueError(f"{path}: expected true/false, got {value!r}")
    if hint in (int, float) and isinstance(value, str):
        # YAML 1.1 reads exponents without a dot (3e-4, 1e5) as strings.
        try:
            value = float(value)
        except ValueError:
            pass
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise ValueError(f"{path}: expected an integer, got {value!r}")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ValueError(f"{path}: expected a number, got {value!r}")
    if hint is str:
        return str(value)
    return value


# Config sections set by dotted paths: the section name, and the TrainConfig field that holds it.
SECTIONS = {"agent": "agent_config", "ls_imagine": "ls_imagine", "cpp": "cpp"}
_SECTION_ALIASES = {"agent_config": "agent"}


def apply_override(cfg: TrainConfig, overrides: dict[str, Any], key: str, value: Any) -> None:
    """Apply one `key=value`: TrainConfig fields directly; a section's dotted path (`agent.*`,
    `ls_imagine.*`, `cpp.*`) is collected in `overrides` for `resolve`."""
    head, dot, rest = key.partition(".")
    head = _SECTION_ALIASES.get(head, head)
    if dot and head in SECTIONS:
        overrides[f"{head}.{rest}"] = value
        return
    hints = typing.get_type_hints(TrainConfig)
    if key not in hints or key in SECTIONS.values():
        names = sorted(n for n in hints if n not in SECTIONS.values())
        raise ValueError(f"unknown config field {key!r}; valid fields: {', '.join(names)}, or a section's "
                         f"dotted path: agent.<path> (e.g. agent.world_model.rssm.deter), "
                         f"ls_imagine.<field> (e.g. ls_imagine.jump_threshold), cpp.<module>.<field> "
                         f"(e.g. cpp.regulator.lambda_u)")
    setattr(cfg, key, _check_type(hints[key], value, key))


def _set_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    """Functional update of a nested config dataclass along `path` (`full`: the whole dotted key,
    for messages)."""
    if not dataclasses.is_dataclass(obj):
        raise ValueError(f"{full}: {'.'.join(path)} is not a config section")
    hints = typing.get_type_hints(type(obj))
    name = path[0]
    if name not in hints:
        raise ValueError(f"unknown config field {full}; valid at this level: {', '.join(sorted(hints))}")
    if len(path) == 1:
        current = getattr(obj, name)
        if dataclasses.is_dataclass(current) or (isinstance(current, tuple) and
                                                 any(dataclasses.is_dataclass(v) for v in current)):
            raise ValueError(f"{full} is a section; set one of its fields instead")
        if isinstance(current, tuple) and not (value is None and type(None) in typing.get_args(hints[name])):
            # a tuple of numbers (one per phase, a range, ...): a list of the same length
            if not isinstance(value, list) or len(value) != len(current):
                raise ValueError(f"{full}: expected a list of {len(current)} values, got {value!r}")
            return dataclasses.replace(obj, **{name: tuple(_check_type(type(c), v, full)
                                                           for c, v in zip(current, value))})
        return dataclasses.replace(obj, **{name: _check_type(hints[name], value, full)})
    return dataclasses.replace(obj, **{name: _set_path(getattr(obj, name), path[1:], value, full)})


def _section_overrides(overrides: dict[str, Any], section: str) -> dict[str, Any]:
    prefix = section + "."
    return {k[len(prefix):]: v for k, v in overrides.items() if k.startswith(prefix)}


def detect_device(device: str) -> str:
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def default_cognition(cfg: TrainConfig):
    """The cognition stack of a CPP run before `cpp.*` overrides: Table 5 with `cfg.agent`'s
    ablation switch; UMPR's r^c on the affordance score rescaled by its net's range
    (docs/decisions.md "UMPR scaled to our signals"); for `pacc=calibrated` PACC's too, with the
    reward-weighted memory term of Eq. 15 (docs/decisions.md "PACC calibration")."""
    from cpp_mujoco.affordance.predictor import SCORE_RANGE
    from cpp_mujoco.cpp import CognitionConfig

    cog = CognitionConfig.for_agent(cfg.agent)
    cog.regulator.score_range = SCORE_RANGE[cfg.affordance_labels]
    if cfg.pacc == "calibrated":
        cog.score_range = SCORE_RANGE[cfg.affordance_labels]
        cog.memory.progress_similarity = "reward_weighted"
    return cog


def _resolve_section(cfg: TrainConfig, section: str, default: Any, overrides: dict[str, Any]) -> dict[str, Any]:
    """A section as a plain dict: its saved value (or `default`, None for an agent without it),
    then its dotted overrides."""
    from cpp_mujoco.agent.config import from_dict, to_dict

    mine = _section_overrides(overrides, section)
    if default is None:
        if mine:
            raise ValueError(f"{section}.* configures {'CPP' if section == 'cpp' else 'LS-Imagine'}; "
                             f"agent {cfg.agent!r} has no such section (got {', '.join(sorted(mine))})")
        return {}
    saved = getattr(cfg, SECTIONS[section])
    value = (from_dict(type(default), saved) if section != "cpp" else type(default).from_dict(saved)) \
        if saved else default
    for key, v in mine.items():
        value = _set_path(value, key.split("."), v, f"{section}.{key}")
    return to_dict(value)   # dataclasses.replace ran each edited section's own validation


def resolve(cfg: TrainConfig, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """Validate and fill every None field. Returns a new, fully concrete TrainConfig.
    `overrides`: dotted section paths (`agent.world_model.rssm.deter`, `ls_imagine.jump_threshold`,
    `cpp.regulator.lambda_u`) to their values, as `apply_override` collects them."""
    from cpp_mujoco.agent.config import AgentConfig, from_dict, preset, to_dict
    from cpp_mujoco.ls_imagine.long_term import LSImagineConfig

    overrides = overrides or {}
    unknown = sorted(k for k in overrides if k.partition(".")[0] not in SECTIONS)
    if unknown:
        raise ValueError(f"overrides must start with a section ({', '.join(SECTIONS)}); got {unknown}")

    cfg = dataclasses.replace(cfg)
    cfg.task = canonical_task(cfg.task)
    validate_agent(cfg.agent)
    validate_preset(cfg.preset)
    cfg.device = detect_device(cfg.device)
    if cfg.preset == "auto":
        cfg.preset = "paper" if cfg.device.startswith("cuda") else "cpu"
    if cfg.num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {cfg.num_envs}")
    if cfg.vector not in ("sync", "async"):
        raise ValueError(f"vector must be sync or async, got {cfg.vector!r}")
    # Agent core: the preset, then a saved/explicit agent_config, then agent.* overrides.
    agent_cfg = preset(cfg.preset)
    if cfg.agent_config:
        agent_cfg = from_dict(AgentConfig, cfg.agent_config)
    for key, value in _section_overrides(overrides, "agent").items():
        agent_cfg = _set_path(agent_cfg, key.split("."), value, f"agent.{key}")
    agent_cfg = dataclasses.replace(agent_cfg, seed=cfg.seed, device=cfg.device)
    for key, value in PRESET_DEFAULTS[cfg.preset].items():
        if getattr(cfg, key) is None:
            setattr(cfg, key, value)
    if cfg.train_ratio is None:
        cfg.train_ratio = float(agent_cfg.train_ratio)
    if cfg.replay_capacity is None:
        cfg.replay_capacity = int(min(max(cfg.steps, 1_000), MAX_REPLAY))
    if cfg.intrinsic is None:
        cfg.intrinsic = not cfg.task.startswith("dmc/")
    elif cfg.intrinsic and cfg.task.startswith("dmc/"):
        raise ValueError(f"intrinsic=true needs an affordance model, which dmc tasks do not have ({cfg.task}); "
                         f"set intrinsic=false or leave it unset")
    if cfg.init_replay and not cfg.init_from:
        raise ValueError("init_replay=true carries the replay of init_from's checkpoint; set init_from too")
    for name in ("rewarded_fraction", "rewarded_beta"):
        if not 0.0 <= getattr(cfg, name) <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {getattr(cfg, name)}")
    if not cfg.intrinsic_scale >= 0:
        raise ValueError(f"intrinsic_scale must be >= 0, got {cfg.intrinsic_scale}")
    if not cfg.intrinsic_sigma > 0:
        raise ValueError(f"intrinsic_sigma must be > 0, got {cfg.intrinsic_sigma}")
    if cfg.intrinsic_reward not in INTRINSIC_REWARDS:
        raise ValueError(f"unknown intrinsic_reward {cfg.intrinsic_reward!r}; valid: {', '.join(INTRINSIC_REWARDS)}")
    if not cfg.task.startswith("dmc/"):
        from cpp_mujoco.affordance.predictor import check_style

        check_style(cfg.affordance_labels, cfg.task)
    elif cfg.affordance_labels != "reach":
        raise ValueError(f"affordance_labels picks affordance nets, which dmc tasks do not have ({cfg.task})")
    if cfg.spawn_distance is not None:
        if cfg.task.startswith("dmc/"):
            raise ValueError(f"spawn_distance changes where a forager spawns; dmc tasks have none ({cfg.task})")
        ranges = [[r.min_target_distance, r.max_target_distance] for r in spawn_rules(cfg.spawn_distance)]
        cfg.spawn_distance = ranges[0] if len(ranges) == 1 else ranges
    if cfg.pacc not in PACC_MODES:
        raise ValueError(f"unknown pacc {cfg.pacc!r}; valid: {', '.join(PACC_MODES)}")
    if cfg.pacc != "paper" and cfg.agent not in CPP_AGENTS:
        raise ValueError(f"pacc={cfg.pacc!r} configures CPP's phase controller; agent {cfg.agent!r} has none")
    if cfg.task.startswith("dmc/") and cfg.action_repeat is None:
        cfg.action_repeat = 2
    if cfg.logdir is None:
        cfg.logdir = str(Path("runs") / f"{short_task(cfg.task)}-{cfg.agent}-{cfg.seed}")
    cfg.agent_config = to_dict(agent_cfg)
    uses_ls = cfg.agent == "ls_imagine" or cfg.agent in CPP_AGENTS
    cfg.ls_imagine = _resolve_section(cfg, "ls_imagine", LSImagineConfig() if uses_ls else None, overrides)
    cfg.cpp = _resolve_section(cfg, "cpp", default_cognition(cfg) if cfg.agent in CPP_AGENTS else None, overrides)
    return cfg


_FIELD_DEFAULTS = {f.name: f.default for f in dataclasses.fields(TrainConfig)
                   if f.default is not dataclasses.MISSING}


def with_defaults(saved: dict[str, Any]) -> dict[str, Any]:
    """A saved config dict with the top-level fields added after it was saved at their defaults
    (what they meant for that run)."""
    return {**_FIELD_DEFAULTS, **saved}


def config_diff(saved: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted paths (with both values) where two resolved config dicts differ in fields that
    matter for learning."""
    from cpp_mujoco.agent.config import RUNTIME_FIELDS as AGENT_RUNTIME_FIELDS
    from cpp_mujoco.agent.config import flatten

    skip = {*RUNTIME_FIELDS, *(f"agent_config.{k}" for k in AGENT_RUNTIME_FIELDS)}
    a, b = flatten(saved), flatten(new)
    out = []
    for path in sorted(set(a) | set(b)):
        if path in skip:
            continue
        # a top-level field added after a run was saved means its default for that run
        old, now = a.get(path, _FIELD_DEFAULTS.get(path, "<missing>")), b.get(path, "<missing>")
        if old != now:
            out.append(f"{path} (saved {old!r}, now {now!r})")
    return out
