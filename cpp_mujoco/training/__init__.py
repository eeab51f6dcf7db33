"""Training: the run config and its recipes, numpy replay, vector-env driver, run loop, checkpoints, logging.

    from cpp_mujoco.training import resolve, train
    report = train(resolve({"env.task": "HarvestLog-v0", "run.steps": 2000}, recipes=["debug"]))

Submodules are imported lazily so that `cpp_mujoco.training.<module>` stays cheap to import.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TrainConfig", "resolve", "train", "Trainer"]


def __getattr__(name: str) -> Any:
    if name in ("TrainConfig", "resolve"):
        from cpp_mujoco.training import config

        return getattr(config, name)
    if name in ("train", "Trainer"):
        from cpp_mujoco.training import loop

        return getattr(loop, name)
    raise AttributeError(name)
