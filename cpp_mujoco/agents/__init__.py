"""The agents: one spec each (`spec.AgentSpec`) and the one registry that reads them.

    dreamerv3    dreamerv3.py   the core (plain DreamerV3; `--configs intrinsic`)
    ls_imagine   ls_imagine.py  LS-Imagine
    cpp          cpp.py         CPP, with the ablations cpp_no_pacc / cpp_no_dmis / cpp_no_umpr
                                (recipes/cpp/no_*.yaml)

`REGISTRY` holds the built-in specs in the paper's order; `register(spec)` adds one from outside
(see `spec`'s docstring for `module:name`). `build(cfg, obs_space, act_space)` is what training,
evaluation and the viewer call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import gymnasium as gym

from cpp_mujoco.core.interfaces import Built, Observer

from . import cpp, dreamerv3, ls_imagine
from .spec import AgentSpec, Registry, Variant

if TYPE_CHECKING:
    from cpp_mujoco.training.config import TrainConfig

REGISTRY = Registry()
for _spec in (dreamerv3.SPEC, ls_imagine.SPEC, cpp.SPEC):
    REGISTRY.register(_spec)
register = REGISTRY.register


def build(cfg: TrainConfig, obs_space: gym.spaces.Dict, act_space: gym.Space) -> Built:
    """The run's agent and observers, by its spec's builder."""
    spec, _ = REGISTRY.resolve(cfg.run.agent)
    return spec.build(cfg, obs_space, act_space)


def agent_obs_space(obs_space: gym.spaces.Dict, observers: list[Observer]) -> gym.spaces.Dict:
    """The env's observation space plus the observers' extra keys (what the agent is built with)."""
    spaces = dict(obs_space.spaces)
    for o in observers:
        spaces.update(o.obs_spaces())
    return gym.spaces.Dict(spaces)


__all__ = ["AgentSpec", "Variant", "Registry", "REGISTRY", "register", "build", "agent_obs_space"]
