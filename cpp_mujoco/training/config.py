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
recipe may be "auto": "cpu" on a CPU, "paper" on CUDA. The agent sizes are recipes too (debug,
small, cpu, paper set `agent.*` keys; the section's defaults are cpu's), and `agent_config(name)`
gives one's agent section outside a run.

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

from cpp_mujoco.affordance.predictor import SCORE_RANGE, check_style
from cpp_mujoco.agent.agent import resolve_precision
from cpp_mujoco.agent.config import AgentConfig, drop_legacy
from cpp_mujoco.agent.config import RUNTIME_FIELDS as AGENT_RUNTIME_FIELDS
from cpp_mujoco.agents import REGISTRY, AgentSpec
from cpp_mujoco.core.config import flatten, from_dict, set_path, to_dict
from cpp_mujoco.cpp.stack import CognitionConfig
from cpp_mujoco.envs.config import EnvConfig, short_task
from cpp_mujoco.ls_imagine.long_term import LSImagineConfig
from cpp_mujoco.training.replay import ReplayConfig

# Fields a resumed run may change without being refused: they do not change what is learned.
RUNTIME_FIELDS = ("run.steps", "run.logdir", "run.device", "run.eval_every", "run.eval_episodes",
                  "run.checkpoint_every", "run.log_every", "run.video_every", "run.progress", "run.keep_checkpoints",
                  "run.threads", "run.view", "env.vector", *(f"agent.{k}" for k in AGENT_RUNTIME_FIELDS))


@dataclass
class RunConfig:
    """The `run` section. Its defaults are the `cpu` recipe's budget."""

    agent: str = "cpp"
    """A registered agent name (cpp_mujoco.agents.REGISTRY), or module:name."""
    steps: int = 100_000
    """Env steps in total (summed over envs)."""
    seed: int = 0
    """The run's seed: the agent's initial weights and draws, the envs' training seeds."""
    logdir: str | None = None
    """The run directory; None: runs/<task>-<agent>-<seed>."""
    device: str = "auto"
    """auto | cpu | cuda | cuda:N."""
    threads: int = 0
    """Torch CPU threads; 0: auto (half the cores, at least 1)."""
    progress: bool = True
    """A tqdm progress bar."""
    view: bool = False
    """Serve the live viewer page during training (train --view)."""
    train_ratio: float = 16.0
    """Replayed steps per env step (DreamerV3's definition)."""
    prefill: int = 2_500
    """Uniform-random env steps before training starts."""
    eval_every: int = 10_000
    """Env steps between evaluations (0: never)."""
    eval_episodes: int = 10
    """Episodes per evaluation (held-out seeds)."""
    checkpoint_every: int = 5_000
    """Env steps between checkpoints."""
    keep_checkpoints: int = 2
    """Checkpoints kept (the newest and the previous good one)."""
    log_every: int = 500
    """Env steps between metric writes."""
    video_every: int = 10_000
    """Env steps between open-loop prediction PNGs (0: never)."""
    init_from: str | None = None
    """A run or checkpoint whose agent (networks, optimisers) this run starts from: a curriculum
    stage (docs/decisions.md "`init_from`")."""
    init_replay: bool = False
    """Also carry init_from's replay (rehearsal, docs/decisions.md "`init_replay`")."""

    def __post_init__(self):
        REGISTRY.resolve(self.agent)   # refuses an unknown name, listing the valid ones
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
    """A run's whole configuration (module docstring)."""

    recipes: list[str] = field(default_factory=list)
    """The named recipes it was built from, in order (the agent's variant recipes last)."""
    derived: list[str] = field(default_factory=list)
    """What `resolve` derived, as "key = value: why" (printed by `train --print-config`)."""
    run: RunConfig = field(default_factory=RunConfig)
    """The agent's name, budget, seed, schedule of evaluations and checkpoints."""
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    """The replay buffer (`cpp_mujoco.training.replay`)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """The task, its level or variant, the vector env (`cpp_mujoco.envs.config`)."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """The DreamerV3 core's sizes and optimisers (`cpp_mujoco.agent.config`)."""
    ls_imagine: LSImagineConfig | None = None
    """LS-Imagine's parts, for the agents whose spec has or switches on the section; else None."""
    cpp: CognitionConfig | None = None
    """CPP's cognition modules (Table 5 and the rest), for the CPP agents; else None."""

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        if "run" not in data:
            raise ValueError("this config has no 'run' section: it was saved by an older version, whose flat "
                             "config cannot be read; use the commit it was trained with")
        if isinstance(data.get("agent"), dict):   # a run saved before the sizes were recipes
            data = {**data, "agent": drop_legacy(data["agent"])}
        return from_dict(cls, data)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=True))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))


SECTIONS = tuple(f.name for f in dataclasses.fields(TrainConfig) if f.name not in ("recipes", "derived"))


# -- recipes ------------------------------------------------------------------------------------
def _shared_recipe_dir():
    return resources.files("cpp_mujoco").joinpath("recipes")


def recipe_names(spec: AgentSpec | None = None) -> tuple[str, ...]:
    """The shared recipes shipped with the package (and "auto"), plus `spec`'s own."""
    shared = sorted(f.name[:-5] for f in _shared_recipe_dir().iterdir() if f.name.endswith(".yaml"))
    return ("auto", *shared, *(spec.recipe_names() if spec else ()))


def load_recipe(name: str, spec: AgentSpec | None = None) -> dict[str, Any]:
    """A recipe's settings as dotted keys (`run.steps`, `agent.world_model.rssm.deter`, ...): a
    shared recipe, or one of `spec`'s own (an agent's recipe may not set `run.*`)."""
    names = recipe_names(spec)
    if name not in names or name == "auto":
        owners = [s.name for s in REGISTRY.specs() if name in s.recipe_names()]
        hint = f" ({name!r} is a recipe of {', '.join(owners)})" if owners else ""
        raise ValueError(f"unknown recipe {name!r}{hint}; valid recipes: {', '.join(names)}")
    own = spec is not None and name in spec.recipe_names()
    path = spec.recipe_dir / f"{name}.yaml" if own else _shared_recipe_dir().joinpath(f"{name}.yaml")
    settings = flatten(yaml.safe_load(path.read_text()) or {})
    bad = sorted(k for k in settings if k.partition(".")[0] not in SECTIONS or "." not in k)
    if bad:
        raise ValueError(f"recipe {name!r}: keys {bad} do not name a section's field ({', '.join(SECTIONS)})")
    if own and any(k.startswith("run.") for k in settings):
        raise ValueError(f"recipe {name!r} of agent {spec.name!r} sets run.* keys; an agent's recipes configure "
                         f"its sections only")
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


def apply_settings(section: Any, name: str, settings: Mapping[str, Any]) -> Any:
    """`section` (the config of section `name`) with the settings under `name.` applied, each
    type-checked."""
    prefix = name + "."
    for key, value in settings.items():
        if key.startswith(prefix):
            section = set_path(section, key[len(prefix):].split("."), value, key)
    return section


def _sections(spec: AgentSpec, env: EnvConfig, settings: Mapping[str, Any]) -> set[str]:
    """The optional sections this run has: the agent's own, those its switches turn on."""
    for key, want in spec.fixed.items():
        if settings.get(key, want) != want:
            raise ValueError(f"{key}={settings[key]!r}: agent {spec.name} requires {key}={want!r}")
    present = set(spec.sections) | {sec for sec, key in spec.switches.items() if settings.get(key) is True}
    if "ls_imagine" in present and env.is_dmc:
        raise ValueError(f"{spec.name} with LS-Imagine's parts needs an affordance model, which dmc tasks do not "
                         f"have ({env.task}); train dreamerv3 there")
    return present


def _cognition(env: EnvConfig, ls: LSImagineConfig, settings: Mapping[str, Any]) -> tuple[CognitionConfig, list[str]]:
    """Table 5 with the affordance score in r^c rescaled to [0, 1] by the range of the run's
    affordance net on its task, for UMPR (docs/decisions.md "UMPR scaled to our signals") and,
    under `cpp.pacc=calibrated` (the default), for PACC with Eq. 15's reward-weighted memory term
    (docs/decisions.md "PACC calibration"); then the `cpp.*` settings (an ablation recipe's too).
    Returns the section and what was derived, with why."""
    cog = CognitionConfig()
    score_range = SCORE_RANGE[ls.affordance_labels][short_task(env.task)]
    why = f"the {ls.affordance_labels} affordance net's score range on {short_task(env.task)}"
    cog.regulator.score_range = score_range
    derived = [f"cpp.regulator.score_range = {list(score_range)}: {why} (UMPR)"]
    if settings.get("cpp.pacc", cog.pacc) == "calibrated":
        cog.score_range = score_range
        cog.memory.progress_similarity = "reward_weighted"
        derived += [f"cpp.score_range = {list(score_range)}: {why} (cpp.pacc=calibrated)",
                    "cpp.memory.progress_similarity = reward_weighted: cpp.pacc=calibrated"]
    derived = [d for d in derived if d.partition(" = ")[0] not in settings]   # a setting given wins
    return apply_settings(cog, "cpp", settings), derived


def _refuse_absent(overrides: Mapping[str, Any], section: str, what: str, allowed: set[str] = frozenset()) -> None:
    """An override of a section the run does not have is refused (a recipe's is not: recipes may
    hold settings for several agents, and each run takes the sections it has)."""
    keys = sorted(k for k in overrides if k.startswith(section + ".") and k not in allowed)
    if keys:
        raise ValueError(f"{section}.* configures {what} (got {', '.join(keys)})")


def _agent_name(recipes: list[str], overrides: Mapping[str, Any]) -> str:
    """run.agent from the overrides, else the last shared recipe that sets it, else the default."""
    name = RunConfig.agent
    for recipe in recipes:
        name = load_recipe(recipe).get("run.agent", name)
    return str(overrides.get("run.agent", name))


def _recipe_settings(names: Iterable[str], spec: AgentSpec | None) -> dict[str, Any]:
    """The settings of recipes applied in order (a later one wins)."""
    settings: dict[str, Any] = {}
    for name in names:
        settings.update(load_recipe(name, spec))
    return settings


def agent_recipe_settings(agent: str) -> dict[str, Any]:
    """The settings of the recipes an agent name adds (a variant's: `cpp_no_dmis` -> no_dmis.yaml)."""
    spec, recipes = REGISTRY.resolve(agent)
    return _recipe_settings(recipes, spec)


# The recipes that set the agent's network sizes and batch; each sets the same agent.* keys.
SIZE_RECIPES = ("debug", "small", "cpu", "paper")


def _agent_section(settings: Mapping[str, Any]) -> tuple[AgentConfig, list[str]]:
    """AgentConfig's defaults (the cpu sizes) with the `agent.*` settings and every head's MLP
    written out (`WorldModelConfig.with_head_mlps`), and what was derived, with why."""
    if "agent.preset" in settings:
        raise ValueError(f"agent.preset={settings['agent.preset']!r}: the agent sizes are recipes now; name one "
                         f"with --preset or --configs ({', '.join(SIZE_RECIPES)}) instead")
    agent = apply_settings(AgentConfig(), "agent", settings)
    wm = agent.world_model
    bare = [h.name for h in wm.heads if h.mlp is None]
    derived = [f"agent.world_model.heads[{', '.join(bare)}].mlp = {to_dict(wm.decoder_mlp)}: "
               f"agent.world_model.decoder_mlp (HeadConfig.mlp=null)"] if bare else []
    return dataclasses.replace(agent, world_model=wm.with_head_mlps()), derived


def agent_config(recipe: str) -> AgentConfig:
    """The agent section of a recipe on its own (a size recipe: debug, small, cpu, paper), for code
    that needs an agent of those sizes outside a run (tests, benchmarks, `parameter_counts`):
    what `resolve(recipes=[recipe]).agent` holds before the run fills in its fields (seed 0 here,
    device "auto", a precision of "auto" left unresolved)."""
    return _agent_section(load_recipe(recipe))[0]


def resolve(overrides: Mapping[str, Any] | None = None, recipes: Iterable[str] = ("auto",)) -> TrainConfig:
    """The validated config of `recipes` (in order; the agent's variant recipes after them) and
    then `overrides` (dotted keys to values). What it derives is listed in `TrainConfig.derived`."""
    overrides = dict(overrides or {})
    for key in overrides:
        check_override_key(key)
    recipes = list(recipes)
    device = detect_device(str(overrides.get("run.device", "auto")))
    derived = [] if "run.device" in overrides else [f"run.device = {device}: run.device=auto"]
    if recipes and recipes[0] == "auto":
        recipes[0] = "paper" if device.startswith("cuda") else "cpu"
    shared = [r for r in recipes if r in recipe_names()]
    spec, variant_recipes = REGISTRY.resolve(_agent_name(shared, overrides))
    recipes += [r for r in variant_recipes if r not in recipes]
    settings = _recipe_settings(recipes, spec)
    settings.update(overrides)
    settings["run.device"] = device

    run = apply_settings(RunConfig(), "run", settings)
    if run.init_replay and not run.init_from:
        raise ValueError("run.init_replay=true carries the replay of init_from's checkpoint; set run.init_from too")
    env = apply_settings(EnvConfig(), "env", settings).resolved()
    replay = apply_settings(ReplayConfig(), "replay", settings).resolved(run.steps)
    agent, more = _agent_section(settings)
    derived += more
    agent = dataclasses.replace(agent, seed=run.seed, device=device)
    precision = resolve_precision(agent.precision, torch.device(device))
    if precision != agent.precision:
        derived.append(f"agent.precision = {precision}: agent.precision=auto on {device}")
    agent = dataclasses.replace(agent, precision=precision)

    sections = _sections(spec, env, settings)
    ls = cog = None
    if "ls_imagine" in sections:
        ls = apply_settings(LSImagineConfig(), "ls_imagine", settings)
        check_style(ls.affordance_labels, env.task)
    else:
        _refuse_absent(overrides, "ls_imagine", f"LS-Imagine's parts; this {run.agent} run has none",
                       allowed=set(spec.switches.values()))
    if "cpp" in sections:
        cog, more = _cognition(env, ls, settings)
        derived += more
    else:
        _refuse_absent(overrides, "cpp", f"CPP's cognition modules; agent {run.agent!r} has none")
    if run.logdir is None:
        run.logdir = str(Path("runs") / f"{short_task(env.task)}-{REGISTRY.label(run.agent, recipes)}-{run.seed}")
        derived.append(f"run.logdir = {run.logdir}: runs/<task>-<agent>-<seed>")
    return TrainConfig(recipes=recipes, derived=derived, run=run, replay=replay, env=env, agent=agent,
                       ls_imagine=ls, cpp=cog)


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
    skip = {"recipes", "derived", *RUNTIME_FIELDS}
    out = []
    for path in sorted(set(a) | set(b)):
        if path in skip:
            continue
        old, now = a.get(path, "<missing>"), b.get(path, "<missing>")
        if old != now:
            out.append(f"{path} (saved {old!r}, now {now!r})")
    return out
