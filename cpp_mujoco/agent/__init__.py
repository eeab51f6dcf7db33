"""The DreamerV3 agent core (PyTorch), independent of the environment and of the layers above it
(`cpp_mujoco.ls_imagine`, `cpp_mujoco.cpp`).

    from cpp_mujoco.agent import Agent, AgentConfig
    agent = Agent(env.observation_space, env.action_space, AgentConfig())   # the cpu sizes
    action, state, info = agent.policy(obs, state)      # obs: dict of (B, ...) + "is_first"
    metrics = agent.train(batch)                         # batch: dict of (B, T, ...), see agent.py
"""

from .agent import Agent, Imagination, Parts, PolicyState, parameter_counts, resolve_device
from .behavior import ActorCritic, ReturnNormalizer, Trajectory, lambda_return
from .config import (
                     AgentConfig,
                     BehaviorConfig,
                     ConvConfig,
                     HeadConfig,
                     MLPConfig,
                     OptimConfig,
                     RSSMConfig,
                     WorldModelConfig,
                     default_heads,
                     from_dict,
                     to_dict,
)
from .rssm import RSSM, Latent
from .world_model import WorldModel

__all__ = ["Agent", "Imagination", "Parts", "PolicyState", "parameter_counts", "resolve_device", "ActorCritic", "ReturnNormalizer",
           "Trajectory", "lambda_return", "AgentConfig", "BehaviorConfig", "ConvConfig",
           "HeadConfig", "MLPConfig", "OptimConfig", "RSSMConfig", "WorldModelConfig", "default_heads",
           "from_dict", "to_dict", "RSSM", "Latent", "WorldModel"]
