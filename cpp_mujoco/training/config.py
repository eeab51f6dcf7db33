"""A run's configuration: one tree of typed sections, built from named recipes and overrides.

    TrainConfig
      recipes     the named recipes it was built from, in order (e.g. ["cpu", "shaped", "stage_close"])
      run         RunConfig (below): the agent's name, budget, seed, schedule of evals and checkpoints
      replay      ReplayConfig (cpp_mujoco.training.replay)
      env         EnvConfig (cpp_mujoco.envs.config): the task, its variant, the vector env
      agent       AgentConfig (cpp_mujoco.agent.config): the DreamerV3 core
      ls_imagine  LSImagineConfig (cpp_mujoco.ls_imagine.long_term), for the agents that use
                  LS-Imagine's parts (ls_imagine, the CPP agents, dreamerv3 with the intrinsic reward);
                  else None
      cpp         CognitionConfig (cpp_mujoco.cpp.stack), Table 5 and the rest; CPP agents only

`resolve(overrides, recipes)` builds one: the sections' defaults, then each named recipe in order
(YAML files shipped in cpp_mujoco/recipes/, combined like DreamerV3's `--configs`: a later one
wins), then the overrides, each a dotted `section.field[.sub]` key applied with its type checked;
each section is then validated by its own package, and the derived fields are filled. The first
recipe may be "auto": "cpu" on a CPU, "paper" on CUDA. `agent.preset` names the agent sizes
(`cpp_mujoco.agent.config.preset`) that the section starts from before its other keys apply.

The resolved tree is saved as the run's config.json and compared on resume (`config_diff`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

import torch
import yaml

from cpp_mujoco.agent.agent import resolve_precision
from cpp_mujoco.agent.config import PRESETS, AgentConfig, preset
from cpp_mujoco.agent.config import RUNTIME_FIELDS as AGENT_RUNTIME_FIELDS
from cpp_mujoco.core.config import flatten, from_dict, set_path, to_dict
from cpp_mujoco.cpp.stack import CPP_AGENTS, CognitionConfig
from cpp_mujoco.envs.config import EnvConfig, short_task
from cpp_mujoco.ls_imagine.long_term import LSImagineConfig
from cpp_mujoco.training.agents import AGENTS
from cpp_mujoco.training.replay import ReplayConfig

# Fields a resumed run may change without being refused: they do not change what is learned.
RUNTIME_FIELDS = ("run.steps", "run.logdir", "run.device", "run.eval_every", "run.eval_episodes",
                  "run.checkpoint_every", "run.log_every", "run.video_every", "run.progress", "run.keep_checkpoints",
                  "run.threads", "run.view", "env.vector", *(f"agent.{k}" for k in AGENT_RUNTIME_FIELDS))
LS_AGENTS = ("ls_imagine", *CPP_AGENTS)   # the agents built on LS-Imagine's long-term branch


@dataclass
class RunConfig:
    """The `run` section. Its defaults are the `cpu` recipe's budget."""

    agent: str = "cpp"                    # one of cpp_mujoco.training.agents.AGENTS
    steps: int = 100_000                  # env steps in total (summed over envs)
    seed: int = 0
    logdir: str | None = None             # default runs/<task>-<agent>-<seed>
    device: str = "auto"                  # auto | cpu | cuda | cuda:N
    threads: int = 0                      # torch CPU threads; 0: auto (half the cores, at least 1)
    progress: bool = True                 # tqdm progress bar
    view: bool = False                    # serve the live viewer page during training (train --view)
    train_ratio: float = 16.0             # replayed steps per env step (DreamerV3's definition)
    prefill: int = 2_500                  # uniform-random env steps before training starts
    eval_every: int = 10_000              # env steps between evaluations (0: never)
    eval_episodes: int = 10               # episodes per evaluation (held-out seeds)
    checkpoint_every: int = 5_000         # env steps between checkpoints
    keep_checkpoints: int = 2             # checkpoints kept (the newest and the previous good one)
    log_every: int = 500                  # env steps between metric writes
    video_every: int = 10_000             # env steps between open-loop prediction PNGs (0: never)
    # A run or checkpoint whose agent (networks, optimisers) this run starts from: a curriculum
    # stage (docs/decisions.md "`init_from`"); with init_replay also its replay (rehearsal,
    # docs/decisions.md "`init_replay`").
    init_from: str | None = None
    init_replay: bool = False

    def __post_init__(self):
        if self.agent not in AGENTS:
            raise ValueError(f"unknown agent {self.agent!r}; valid agents: {', '.join(AGENTS)}")
        for name in ("steps", "prefill", "eval_every", "eval_episodes", "checkpoint_every", "log_every",
                     "video_every", "threads"):
            if getattr(self, name) < 0:
                raise ValueError(f"run.{name} must be >= 0, got {getattr(self, name)}")
        if self.keep_checkpoints < 1:
            raise ValueError(f"run.keep_checkpoints must be >= 1, got {self.keep_checkpoints}")
        if not self.train_ratio > 0:
            raise ValueError(f"run.train_ratio must be > 0, got {self.train_ratio}")


@dataclass
class TrainConfig:
    recipes: list[str] = field(default_factory=list)
    run: RunConfig = field(default_factory=RunConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    agent: AgentConfig = field(default_factory=lambda: preset("cpu"))
    ls_imagine: LSImagineConfig | None = None
    cpp: CognitionConfig | None = None

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        if "run" not in data:
            raise ValueError("this config has no 'run' section: it was saved by an older version, whose flat "
                             "config cannot be read; use the commit it was trained with")
        return from_dict(cls, data)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))


SECTIONS = tuple(f.name for f in dataclasses.fields(TrainConfig) if f.name != "recipes")


# -- recipes ------------------------------------------------------------------------------------
def recipe_names() -> tuple[str, ...]:
    """The named recipes shipped with the package (and "auto")."""
    files = resources.files("cpp_mujoco").joinpath("recipes").iterdir()
    return ("auto", *sorted(f.name[:-5] for f in files if f.name.endswith(".yaml")))


def load_recipe(name: str) -> dict[str, Any]:
    """A recipe's settings as dotted keys (`run.steps`, `agent.world_model.rssm.deter`, ...)."""
    names = recipe_names()
    if name not in names or name == "auto":
        raise ValueError(f"unknown recipe {name!r}; valid recipes: {', '.join(names)}")
    data = yaml.safe_load(resources.files("cpp_mujoco").joinpath("recipes", f"{name}.yaml").read_text()) or {}
    settings = flatten(data)
    bad = sorted(k for k in settings if k.partition(".")[0] not in SECTIONS or "." not in k)
    if bad:
        raise ValueError(f"recipe {name!r}: keys {bad} do not name a section's field ({', '.join(SECTIONS)})")
    return settings


# -- building a config --------------------------------------------------------------------------
def detect_device(device: str) -> str:
    if device != "auto":
        return device
    return "cuda" if torch.cuda.is_available() else "cpu"


def check_override_key(key: str) -> None:
    """Refuse a key that names no section, saying which one a bare field belongs to."""
    head, dot, _ = key.partition(".")
    if dot and head in SECTIONS:
        return
    owners = [s for s, cls in (("run", RunConfig), ("replay", ReplayConfig), ("env", EnvConfig))
              if key in {f.name for f in dataclasses.fields(cls)}]
    hint = f"; did you mean {owners[0]}.{key}?" if owners else ""
    raise ValueError(f"unknown config key {key!r}: keys start with a section ({', '.join(SECTIONS)}), e.g. "
                     f"run.steps, env.task, agent.world_model.rssm.deter, ls_imagine.jump_threshold, "
                     f"cpp.regulator.lambda_u{hint}")


def _apply(section: Any, name: str, settings: Mapping[str, Any]) -> Any:
    prefix = name + "."
    for key, value in settings.items():
        if key.startswith(prefix):
            section = set_path(section, key[len(prefix):].split("."), value, key)
    return section


def _uses_ls_imagine(run: RunConfig, env: EnvConfig, settings: Mapping[str, Any]) -> bool:
    if run.agent in LS_AGENTS:
        if settings.get("ls_imagine.intrinsic_head", True) is not True:
            raise ValueError(f"ls_imagine.intrinsic_head=false: {run.agent} learns the affordance intrinsic "
                             f"reward; only dreamerv3 may go without it")
        return True
    # dreamerv3 is plain DreamerV3, the paper's baseline; the `intrinsic` recipe
    # (ls_imagine.intrinsic_head=true) adds LS-Imagine's affordance intrinsic reward
    wanted = settings.get("ls_imagine.intrinsic_head", False)
    if wanted and env.is_dmc:
        raise ValueError(f"ls_imagine.intrinsic_head=true needs an affordance model, which dmc tasks do not have "
                         f"({env.task}); leave it unset")
    return bool(wanted)


def _cognition(run: RunConfig, env: EnvConfig, ls: LSImagineConfig, settings: Mapping[str, Any]) -> CognitionConfig:
    """Table 5 with the agent's ablation switch; the affordance score in r^c rescaled to [0, 1] by
    the range of the run's affordance net on its task, for UMPR (docs/decisions.md "UMPR scaled to
    our signals") and, under `cpp.pacc=calibrated` (the default), for PACC with Eq. 15's
    reward-weighted memory term (docs/decisions.md "PACC calibration"); then the `cpp.*` settings."""
    from cpp_mujoco.affordance.predictor import SCORE_RANGE

    cog = CognitionConfig.for_agent(run.agent)
    score_range = SCORE_RANGE[ls.affordance_labels][short_task(env.task)]
    cog.regulator.score_range = score_range
    if settings.get("cpp.pacc", cog.pacc) == "calibrated":
        cog.score_range = score_range
        cog.memory.progress_similarity = "reward_weighted"
    return _apply(cog, "cpp", settings)


def _refuse_absent(overrides: Mapping[str, Any], section: str, what: str, allowed: set[str] = frozenset()) -> None:
    """An override of a section the run does not have is refused (a recipe's is not: recipes may
    hold settings for several agents, and each run takes the sections it has)."""
    keys = sorted(k for k in overrides if k.startswith(section + ".") and k not in allowed)
    if keys:
        raise ValueError(f"{section}.* configures {what} (got {', '.join(keys)})")


def resolve(overrides: Mapping[str, Any] | None = None, recipes: Iterable[str] = ("auto",)) -> TrainConfig:
    """The validated config of `recipes` (in order) and then `overrides` (dotted keys to values)."""
    overrides = dict(overrides or {})
    for key in overrides:
        check_override_key(key)
    recipes = list(recipes)
    device = detect_device(str(overrides.get("run.device", "auto")))
    if recipes and recipes[0] == "auto":
        recipes[0] = "paper" if device.startswith("cuda") else "cpu"
    settings: dict[str, Any] = {}
    for name in recipes:
        settings.update(load_recipe(name))
    settings.update(overrides)
    settings["run.device"] = device

    run = _apply(RunConfig(), "run", settings)
    if run.init_replay and not run.init_from:
        raise ValueError("run.init_replay=true carries the replay of init_from's checkpoint; set run.init_from too")
    env = _apply(EnvConfig(), "env", settings).resolved()
    replay = _apply(ReplayConfig(), "replay", settings).resolved(run.steps)
    size = settings.pop("agent.preset", "cpu")
    if size not in PRESETS:
        raise ValueError(f"unknown agent.preset {size!r}; valid: {', '.join(PRESETS)}")
    agent = dataclasses.replace(_apply(preset(size), "agent", settings), seed=run.seed, device=device)
    agent = dataclasses.replace(agent, precision=resolve_precision(agent.precision, torch.device(device)))

    ls = None
    if _uses_ls_imagine(run, env, settings):
        if env.is_dmc:
            raise ValueError(f"{run.agent} needs an affordance model, which dmc tasks do not have ({env.task}); "
                             f"train dreamerv3 there")
        ls = _apply(LSImagineConfig(), "ls_imagine", settings)
        from cpp_mujoco.affordance.predictor import check_style

        check_style(ls.affordance_labels, env.task)
    else:
        _refuse_absent(overrides, "ls_imagine", f"LS-Imagine's parts; this {run.agent} run has none",
                       allowed={"ls_imagine.intrinsic_head"})
    cog = None
    if run.agent in CPP_AGENTS:
        cog = _cognition(run, env, ls, settings)
    else:
        _refuse_absent(overrides, "cpp", f"CPP's cognition modules; agent {run.agent!r} has none")
    if run.logdir is None:
        run.logdir = str(Path("runs") / f"{short_task(env.task)}-{run.agent}-{run.seed}")
    return TrainConfig(recipes=recipes, run=run, replay=replay, env=env, agent=agent, ls_imagine=ls, cpp=cog)


def with_overrides(cfg: TrainConfig, overrides: Mapping[str, Any]) -> TrainConfig:
    """A resolved config (e.g. a trained run's) with dotted overrides applied to its sections, each
    type-checked and validated by its section. Unlike `resolve`, nothing is derived again (a
    changed `cpp.pacc` does not re-derive the score range)."""
    out = copy.deepcopy(cfg)
    for key, value in overrides.items():
        check_override_key(key)
        section, _, rest = key.partition(".")
        if getattr(out, section) is None:
            raise ValueError(f"{key}: this {out.run.agent} run has no {section} section")
        setattr(out, section, set_path(getattr(out, section), rest.split("."), value, key))
    return out


def config_diff(saved: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted paths (with both values) where two resolved configs differ in fields that matter for
    learning. `saved` is read with today's defaults for fields added since it was written."""
    a = flatten(TrainConfig.from_dict(saved).to_dict())
    b = flatten(new)
    skip = {"recipes", *RUNTIME_FIELDS}
    out = []
    for path in sorted(set(a) | set(b)):
        if path in skip:
            continue
        old, now = a.get(path, "<missing>"), b.get(path, "<missing>")
        if old != now:
            out.append(f"{path} (saved {old!r}, now {now!r})")
    return out
