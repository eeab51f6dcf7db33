"""The CPP agents' cognition configs as their recipes make them, without a run's derivations (the
affordance score range): `CognitionConfig()` with the variant's recipe applied; and one env step of
the cognition and its observer in the training loop's order (`collect_step`)."""

import numpy as np

from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.cpp import CognitionConfig
from cpp_mujoco.training.config import agent_recipe_settings, apply_settings

CPP_NAMES = REGISTRY.family("cpp")   # cpp and its ablations


def cognition(agent: str = "cpp") -> CognitionConfig:
    return apply_settings(CognitionConfig(), "cpp", agent_recipe_settings(agent))


def collect_step(observer, cognition, step: dict, info: dict | None, index: int, replay) -> dict:
    """One env step in the training loop's order (`cpp_mujoco.core.interfaces`) with a stand-in
    for the networks: `observer.on_step`, the acting step's `cognition` (None: an agent without
    one) around `info` (the networks' embedding and prior predictions), `on_policy`, `on_added`.
    Returns the step's record and observer fields."""
    step.update(observer.on_step(step, {}))
    record = {}
    if cognition is not None:
        record = cognition.begin(step)
        info = {**info, "record": record}
        info.update(cognition.end(step, info))
        step.update(record)
    out = {**record, **observer.on_policy(step, info)}
    observer.on_added(np.array([index]), step, info, replay)
    return out
