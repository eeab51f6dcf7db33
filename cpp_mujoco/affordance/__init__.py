"""Affordance maps for the LS-Imagine / CPP agents (docs/design.md "Affordance map").

- :mod:`.dataset`: collect (frame, simulator label) pairs from random and oracle rollouts.
- :mod:`.unet`: a compact task-conditioned U-Net (FiLM on a learned task embedding).
- :mod:`.train`: offline training of that U-Net.
- :mod:`.predictor`: :class:`AffordancePredictor`, the shipped weights or the simulator labels.
- :mod:`.score`: affordance score, gated intrinsic reward, concentration and the zoom-in window.

Task indices are fixed by :data:`TASKS`; every model, dataset and predictor uses this order.
"""

from __future__ import annotations

TASKS: tuple[str, ...] = (
    "HarvestLog-v0",
    "HarvestWater-v0",
    "HarvestSand-v0",
    "ShearSheep-v0",
    "MineIronOre-v0",
)


def task_index(task: str) -> int:
    """Index of ``task`` in :data:`TASKS`; accepts ``cpp_mujoco/HarvestLog-v0``, ``HarvestLog-v0``
    or the task's prompt (``"Cut a tree"``)."""
    short = task.split("/")[-1]
    if short in TASKS:
        return TASKS.index(short)
    from cpp_mujoco.envs.registration import specs

    for spec in specs().values():
        if spec.prompt.strip().lower() == task.strip().lower():
            return TASKS.index(spec.id.split("/")[-1])
    raise ValueError(f"unknown task or prompt {task!r}; valid tasks: {', '.join(TASKS)}")
