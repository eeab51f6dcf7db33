"""CPP: LS-Imagine's parts with the phase- and memory-conditioned networks and the cognition stack
in the acting step (`cpp_mujoco.cpp.conditioning.cpp_agent`; the run's `cpp` section), and the
cognition observer, which wraps the affordance observer and labels by the agent's decisions. Its ablations are recipes
(recipes/cpp/*.yaml), reachable by their names: `--agent cpp_no_dmis` is
`--agent cpp --configs no_dmis`."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium as gym

from cpp_mujoco.core.interfaces import Built
from cpp_mujoco.cpp.conditioning import cpp_agent
from cpp_mujoco.cpp.observer import CognitionObserver

from .observers import affordance_observer
from .spec import AgentSpec, Variant

if TYPE_CHECKING:
    from cpp_mujoco.training.config import TrainConfig


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.Space) -> Built:
    affordance = affordance_observer(cfg, obs_space, labels=True)
    agent = cpp_agent(obs_space, act_space, cfg.agent, cfg.ls_imagine, cfg.cpp, cfg.env.num_envs,
                      agent_name=cfg.run.agent)
    return Built(agent, [CognitionObserver(affordance, agent.conditioner)])


SPEC = AgentSpec(
    name="cpp", title="CPP (Ours)", ablation_title="Full CPP", build=build,
    summary="CPP: LS-Imagine + PACC phases, DMIS memory, UMPR regulation (the default)",
    sections=("ls_imagine", "cpp"), fixed={"ls_imagine.intrinsic_head": True},
    recipe_dir=Path(__file__).parent / "recipes" / "cpp",
    variants=(Variant("cpp_no_pacc", ("no_pacc",), "w/o PACC"),
              Variant("cpp_no_dmis", ("no_dmis",), "w/o DMIS"),
              Variant("cpp_no_umpr", ("no_umpr",), "w/o UMPR")))
