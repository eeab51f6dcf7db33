"""A run directory: its config, its checkpoints, and the agent loaded from one.

A training run writes ``<logdir>/config.json`` and ``<logdir>/checkpoints/ckpt-*`` (`checkpoint`).
Evaluation (`cpp-mujoco eval`), the viewer's checkpoint policy (`cpp-mujoco view --policy RUN`) and
the benchmarks that probe a trained agent all start from :func:`load_run_agent`; the episode player
they hand the agent to is `cpp_mujoco.training.episodes`.

    cfg, built, ck, manifest = load_run_agent("runs/HarvestLog-v0-dreamerv3-0")
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from cpp_mujoco import agents as agent_registry
from cpp_mujoco.core.interfaces import Built
from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.config import TrainConfig, detect_device
from cpp_mujoco.training.envs import space_of


def load_run_agent(path: str | Path) -> tuple[TrainConfig, Built, Path, dict[str, Any]]:
    """(TrainConfig, Built agent, checkpoint folder, manifest) from a run logdir (its latest
    checkpoint) or a checkpoint folder; the checkpoint is verified first and refused if corrupt
    (`checkpoint.CheckpointError`, before anything is built). The agent runs on this machine's
    device (CUDA when there is one), whatever device it was trained on."""
    ck = ckpt.find(path)
    manifest, state, _ = ckpt.load(ck, with_replay=False)  # verifies; raises on corruption
    cfg = TrainConfig.from_dict(manifest["config"])
    cfg.run.device = detect_device("auto")
    cfg.agent = dataclasses.replace(cfg.agent, device=cfg.run.device)
    obs_space, act_space = space_of(cfg)
    built = agent_registry.build(cfg, obs_space, act_space)
    built.agent.load_state_dict(state["agent"])
    for observer, observer_state in zip(built.observers, state.get("observers", [])):
        observer.load_state_dict(observer_state)
    return cfg, built, ck, manifest


__all__ = ["load_run_agent"]
