"""DreamerV3, the paper's baseline: the core agent (`cpp_mujoco.agent`). With the `intrinsic` recipe
(`ls_imagine.intrinsic_head=true`) it has LS-Imagine's intrinsic-reward head and the affordance
observer storing the intrinsic reward, no affordance channel and no jumps."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym

from cpp_mujoco.agent import Agent
from cpp_mujoco.core.interfaces import Built
from cpp_mujoco.ls_imagine.parts import intrinsic_agent

from .observers import affordance_observer
from .spec import AgentSpec

if TYPE_CHECKING:
    from cpp_mujoco.training.config import TrainConfig


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.Space) -> Built:
    if cfg.ls_imagine is None:
        return Built(Agent(obs_space, act_space, cfg.agent))
    observer = affordance_observer(cfg, obs_space, labels=False)
    return Built(intrinsic_agent(obs_space, act_space, cfg.agent, cfg.ls_imagine), [observer])


SPEC = AgentSpec(
    name="dreamerv3", title="DreamerV3", build=build, continuous=True,
    summary="DreamerV3 (plain; `--configs intrinsic` adds LS-Imagine's intrinsic reward)",
    switches={"ls_imagine": "ls_imagine.intrinsic_head"},
    recipe_dir=Path(__file__).parent / "recipes" / "dreamerv3")
