"""The agent registry: one builder per agent name, `build(cfg, obs_space, act_space) -> Built`.

`AGENTS` is the project's one list of agent names (the paper's order). The interfaces a builder
returns (`Built`, `Observer`) are in `cpp_mujoco.core.interfaces`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import gymnasium as gym

from cpp_mujoco.core.interfaces import Built, Observer

if TYPE_CHECKING:   # the registry is imported by config.py, which validates agent names with it
    from cpp_mujoco.training.config import TrainConfig


def _build_dreamerv3(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """Plain DreamerV3, the paper's baseline (no ls_imagine section). With the `intrinsic` recipe
    (`ls_imagine.intrinsic_head=true`): the core with LS-Imagine's intrinsic-reward head and the
    affordance observer storing only the intrinsic reward, no affordance channel, no jumps."""
    from cpp_mujoco.agent import Agent

    if cfg.ls_imagine is None:
        return Built(Agent(obs_space, act_space, cfg.agent))
    from cpp_mujoco.ls_imagine.agent import VariantConfig, make_agent

    observer = affordance_observer(cfg, obs_space, labels=False)
    agent = make_agent("dreamerv3", obs_space, act_space,
                       VariantConfig(core=cfg.agent, ls=cfg.ls_imagine, intrinsic_head=True))
    return Built(agent, [observer])


def affordance_observer(cfg: TrainConfig, obs_space: gym.spaces.Dict, labels: bool):
    """The run's affordance observer: its task's shipped U-Net, intrinsic reward and, with `labels`,
    jump labels by the run's LS-Imagine section (cap delta_max, gate zoomed_std)."""
    from cpp_mujoco.affordance.predictor import AffordancePredictor
    from cpp_mujoco.ls_imagine.observer import AffordanceObserver

    core, ls = cfg.agent, cfg.ls_imagine
    device = cfg.run.device if cfg.run.device.startswith("cuda") else "cpu"
    return AffordanceObserver(cfg.env.task, cfg.env.num_envs, obs_space["rgb"].shape,
                              predictor=AffordancePredictor.load(device=device, labels=cfg.ls_imagine.affordance_labels),
                              gamma=float(core.behavior.gamma), labels=labels,
                              max_steps=int(ls.delta_max), zoomed_std=ls.zoomed_std,
                              intrinsic_scale=cfg.ls_imagine.intrinsic_scale, intrinsic_reward=cfg.ls_imagine.intrinsic_reward,
                              intrinsic_sigma=cfg.ls_imagine.intrinsic_sigma)


def _build_ls_imagine(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """LS-Imagine: the variant agent (affordance channel, long-term branch, mixed imagination) and
    the affordance observer (maps, zoom, intrinsic reward, jump labels written back into replay)."""
    from cpp_mujoco.ls_imagine.agent import make_agent

    observer = affordance_observer(cfg, obs_space, labels=True)
    agent = make_agent("ls_imagine", obs_space, act_space, _variant_config(cfg))
    return Built(agent, [observer])


def _variant_config(cfg: TrainConfig):
    """The agent core and the run's LS-Imagine section (ls_imagine and the CPP agents)."""
    from cpp_mujoco.ls_imagine.agent import VariantConfig

    return VariantConfig(core=cfg.agent, ls=cfg.ls_imagine)


def _build_cpp(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    """CPP (and its ablations, by `cfg.run.agent`): `CPPAgent` (LS-Imagine + φ-conditioned world model,
    [φ, c]-conditioned actor-critic, w_explore entropy scaling) and the cognition observer, which
    wraps the affordance observer and a `CognitionBatch` (the run's `cpp` config section)."""
    from cpp_mujoco.cpp.agent import make_cpp_agent
    from cpp_mujoco.cpp.observer import CognitionObserver

    affordance = affordance_observer(cfg, obs_space, labels=True)
    agent = make_cpp_agent(cfg.run.agent, obs_space, act_space, _variant_config(cfg))
    observer = CognitionObserver(affordance, cfg.env.num_envs, agent.embed_dim, int(act_space.n),
                                 cfg.cpp)
    return Built(agent, [observer])


AGENT_BUILDERS: dict[str, Callable[["TrainConfig", gym.spaces.Dict, gym.spaces.Discrete], Built]] = {
    "dreamerv3": _build_dreamerv3,
    "ls_imagine": _build_ls_imagine,
    "cpp": _build_cpp,
    "cpp_no_pacc": _build_cpp,
    "cpp_no_dmis": _build_cpp,
    "cpp_no_umpr": _build_cpp,
}
AGENTS = tuple(AGENT_BUILDERS)   # the agent names, in the paper's order


def agent_obs_space(obs_space: gym.spaces.Dict, observers: list[Observer]) -> gym.spaces.Dict:
    spaces = dict(obs_space.spaces)
    for o in observers:
        spaces.update(o.obs_spaces())
    return gym.spaces.Dict(spaces)


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.spaces.Discrete) -> Built:
    if cfg.run.agent not in AGENT_BUILDERS:
        raise ValueError(f"unknown agent {cfg.run.agent!r}; valid agents: {', '.join(AGENTS)}")
    return AGENT_BUILDERS[cfg.run.agent](cfg, obs_space, act_space)
