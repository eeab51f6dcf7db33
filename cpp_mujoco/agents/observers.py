"""The observers the built-in agents share: the run's affordance observer."""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium as gym

from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.ls_imagine.observer import AffordanceObserver

if TYPE_CHECKING:
    from cpp_mujoco.training.config import TrainConfig


def affordance_observer(cfg: TrainConfig, obs_space: gym.spaces.Dict, labels: bool) -> AffordanceObserver:
    """The run's affordance observer: its task's shipped U-Net, intrinsic reward and, with `labels`,
    jump labels by the run's LS-Imagine section (cap delta_max, gate zoomed_std) and, for CPP, its
    gate's spread (`cpp.regulator.jump_gate_spread`)."""
    core, ls = cfg.agent, cfg.ls_imagine
    device = cfg.run.device if cfg.run.device.startswith("cuda") else "cpu"
    return AffordanceObserver(cfg.env.task, cfg.env.num_envs, obs_space["rgb"].shape,
                              predictor=AffordancePredictor.load(device=device, labels=ls.affordance_labels),
                              gamma=float(core.behavior.gamma), labels=labels,
                              max_steps=int(ls.delta_max), zoomed_std=ls.zoomed_std,
                              intrinsic_scale=ls.intrinsic_scale, intrinsic_reward=ls.intrinsic_reward,
                              intrinsic_sigma=ls.intrinsic_sigma,
                              gate_spread="score" if cfg.cpp is None else cfg.cpp.regulator.jump_gate_spread)
