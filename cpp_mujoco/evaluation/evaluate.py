"""Evaluation, the paper's protocol: N episodes with the actor's mode on held-out seeds.

Metrics per run: success rate (%), steps to first success (the step at which the episode first
succeeded, a failed episode counting as the task's max steps; mean over episodes) and return.
Seeds are EVAL_SEED_BASE + k (cpp_mujoco.training.envs), disjoint from every training seed;
``--seeds validation`` plays VALIDATION_SEED_BASE + k instead, to choose a checkpoint without the test seeds.

    cpp-mujoco eval runs/HarvestLog-v0-dreamerv3-0 --episodes 100   # writes <run>/eval.json
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from cpp_mujoco.training.envs import eval_seeds, make_task_env, max_steps
from cpp_mujoco.training.episodes import run_episodes, summarize, write_report
from cpp_mujoco.training.run_dir import load_run_agent


def eval_path(run: str | Path, mode: str = "mode", task_defaults: bool = False, split: str = "test") -> Path:
    """Where a run's evaluation goes: eval.json for the protocol's mode, eval-sample.json for
    samples; eval-task.json / eval-task-sample.json when played on the task's own spawn and limit;
    a "-validation" suffix for the validation seeds (eval-task-validation.json)."""
    parts = (["eval"] + (["task"] if task_defaults else []) + ([] if mode == "mode" else [mode])
             + ([] if split == "test" else [split]))
    return Path(run) / ("-".join(parts) + ".json")


def evaluate_run(run: str | Path, episodes: int = 100, parallel: int = 8, checkpoint: str | None = None,
                 out: str | Path | None = None, mode: str = "mode", task_defaults: bool = False,
                 split: str = "test", progress: bool = False) -> dict[str, Any]:
    """Evaluate a run directory's latest (verified) checkpoint with the actor's `mode` (the
    paper's protocol) or its samples (`mode="sample"`, the training-time behaviour). Writes
    <run>/eval.json, or <run>/eval-sample.json for samples, so tables keep reading the protocol's.

    `task_defaults` plays a run trained on a level or variant of its task (`level`, `spawn_distance`,
    `max_episode_steps`: a curriculum stage) on the task itself, with the spawn rule and episode
    limit of its spec; the report goes to eval-task[-sample].json. `split="validation"` plays the
    validation seeds (cpp_mujoco.training.envs.VALIDATION_SEED_BASE + k), to choose a checkpoint
    without playing the test seeds; its report gets a "-validation" suffix."""
    run = Path(run)
    if mode not in ("mode", "sample"):
        raise ValueError(f"mode must be 'mode' or 'sample', got {mode!r}")
    seeds = eval_seeds(episodes, split)  # refuses an unknown split before anything is loaded
    if not (run / "config.json").exists():
        raise ValueError(f"{run} is not a training run directory (no config.json)")
    cfg, built, path, manifest = load_run_agent(Path(checkpoint) if checkpoint else run)
    cfg.run.logdir = str(run)
    if task_defaults:
        if cfg.env.task.startswith("dmc/"):
            raise ValueError(f"task_defaults plays a cpp_mujoco task's own spawn rule; {cfg.env.task} has none")
        cfg.env.level, cfg.env.spawn_distance, cfg.env.max_episode_steps = None, None, None
    t0 = time.time()
    results = run_episodes(built.agent, lambda: make_task_env(cfg), seeds, parallel, mode, built.observers,
                           progress=progress)
    env = make_task_env(cfg)
    limit = max_steps(env)
    env.close()
    return write_report(Path(out) if out else eval_path(run, mode, task_defaults, split), cfg, path, manifest["step"],
                        episodes, mode, limit, summarize(results), results, time.time() - t0, split)
