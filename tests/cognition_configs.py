"""The CPP agents' cognition configs as their recipes make them, without a run's derivations (the
affordance score range): `CognitionConfig()` with the variant's recipe applied."""

from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.cpp import CognitionConfig
from cpp_mujoco.training.config import agent_recipe_settings, apply_settings

CPP_NAMES = REGISTRY.family("cpp")   # cpp and its ablations


def cognition(agent: str = "cpp") -> CognitionConfig:
    return apply_settings(CognitionConfig(), "cpp", agent_recipe_settings(agent))
