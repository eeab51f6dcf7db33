"""The `env` section of a run's config: which task, which level or variant of it, how many envs.

`EnvConfig.resolved()` validates it: the task id becomes its canonical form (an unknown id lists
the valid ones), an unknown level lists the task's levels, a variant field a task kind does not
have is refused, and the fields left to derive are filled.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

from cpp_mujoco.envs.spec import spawn_rules

DEFAULT_ACTION_REPEAT = 2   # dm_control tasks (DreamerV3's DMC setting)


@dataclass
class EnvConfig:
    task: str = "HarvestLog-v0"
    """A cpp_mujoco task (short or full id) or dmc/<domain>-<task>."""
    num_envs: int = 1
    """Envs stepped together (a gymnasium vector env)."""
    vector: Literal["sync", "async"] = "sync"
    """Gymnasium vector env kind: "sync" steps the envs in this process, "async" in one spawned
    subprocess each."""
    level: str | None = None
    """cpp_mujoco tasks: the task's level, easy | medium | hard (docs/decisions.md "Levels: easy, medium,
    hard"), which sets the spawn rule and time limit; None: the task itself (hard, which resolves to None)."""
    max_episode_steps: int | None = None
    """Override the level's time limit (a curriculum stage, tests)."""
    spawn_distance: list | None = None
    """cpp_mujoco tasks: [min, max] m from the nearest target at spawn, replacing the level's rule, or
    a list of such ranges, one drawn per episode (docs/decisions.md "`spawn_distance` mixtures");
    None: the task's own rule."""
    action_repeat: int | None = None
    """dmc only (default 2)."""
    dmc_bins: int | None = None
    """dmc only: None: the suite's continuous actions; n: a Discrete space of n bins per action
    dimension (docs/decisions.md "dmc actions: continuous, or discretised on request")."""

    def __post_init__(self):
        if self.num_envs < 1:
            raise ValueError(f"env.num_envs must be >= 1, got {self.num_envs}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError(f"env.max_episode_steps must be >= 1, got {self.max_episode_steps}")
        if self.dmc_bins is not None and self.dmc_bins < 2:
            raise ValueError(f"env.dmc_bins must be >= 2 (or None: continuous actions), got {self.dmc_bins}")

    @property
    def is_dmc(self) -> bool:
        return self.task.startswith("dmc/")

    def resolved(self) -> "EnvConfig":
        """Validated, with the canonical task id and every derivable field filled."""
        cfg = dataclasses.replace(self, task=canonical_task(self.task))
        if cfg.is_dmc:
            if cfg.spawn_distance is not None:
                raise ValueError(f"env.spawn_distance changes where a forager spawns; dmc tasks have none ({cfg.task})")
            if cfg.level is not None:
                raise ValueError(f"env.level picks one of a cpp_mujoco task's levels; dmc tasks have none ({cfg.task})")
            if cfg.action_repeat is None:
                cfg.action_repeat = DEFAULT_ACTION_REPEAT
        else:
            if cfg.action_repeat is not None:
                raise ValueError(f"env.action_repeat is a dm_control setting; {cfg.task} steps at its own 20 Hz")
            if cfg.dmc_bins is not None:
                raise ValueError(f"env.dmc_bins is a dm_control setting; {cfg.task} has Discrete actions of its own")
            if cfg.level is not None:
                cfg.level = _checked_level(cfg.task, cfg.level)
        if cfg.spawn_distance is not None:
            ranges = [[r.min_target_distance, r.max_target_distance] for r in spawn_rules(cfg.spawn_distance)]
            cfg.spawn_distance = ranges[0] if len(ranges) == 1 else ranges
        return cfg


def _checked_level(task: str, level: str) -> str | None:
    """`level` if `task` has it, None for the task itself (`hard`: one spelling of the default)."""
    from cpp_mujoco.envs.registration import get_spec
    from cpp_mujoco.envs.spec import DEFAULT_LEVEL

    try:
        get_spec(task).at_level(level)
    except ValueError as e:
        raise ValueError(f"env.level: {e}") from None
    return None if level == DEFAULT_LEVEL else level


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
    """`HarvestLog-v0` for `cpp_mujoco/HarvestLog-v0`, `dmc-cartpole-swingup` for a dmc task."""
    return task.split("/", 1)[1] if task.startswith("cpp_mujoco/") else task.replace("/", "-")
