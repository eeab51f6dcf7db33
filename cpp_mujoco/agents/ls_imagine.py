"""LS-Imagine: the core with the long-term branch and mixed imagination
(`cpp_mujoco.ls_imagine.parts.ls_imagine_agent`), fed by the affordance observer (maps, zoom,
intrinsic reward, jump labels written back into replay)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium as gym

from cpp_mujoco.core.interfaces import Built
from cpp_mujoco.ls_imagine.parts import ls_imagine_agent

from .observers import affordance_observer
from .spec import AgentSpec

if TYPE_CHECKING:
    from cpp_mujoco.training.config import TrainConfig


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.Space) -> Built:
    observer = affordance_observer(cfg, obs_space, labels=True)
    return Built(ls_imagine_agent(obs_space, act_space, cfg.agent, cfg.ls_imagine), [observer])


SPEC = AgentSpec(
    name="ls_imagine", title="LS-Imagine", build=build,
    summary="LS-Imagine: affordance maps, long-term branch, mixed imagination",
    sections=("ls_imagine",), fixed={"ls_imagine.intrinsic_head": True})
