"""Env speed benchmark (``cpp-mujoco bench env``): steps/s and the step-to-render ratio.

For each task, a single env takes uniform-random actions; after every step the same view is
rendered again with no physics or game logic: that is the "bare render of the same scene" the
step is compared with (docs/design.md "Rendering and speed" asks for step <= 1.25x render).
Resets are timed too; they never recompile (the model's structure is fixed per task), so their cost is re-layout + upload.
Vector envs (sync and async, 2 envs) report total steps/s.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from cpp_mujoco.envs.registration import specs


def _single(task: str, steps: int, seed: int) -> dict:
    """Time each env step, then a bare render of the very same view right after it.

    Interleaving the two makes the ratio robust to load that changes during the run."""
    env = gym.make(task)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    stepping = rendering = 0.0
    for a in rng.integers(0, env.action_space.n, steps):
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(int(a))
        t1 = time.perf_counter()
        f = u.scene.forager
        u.renderer.look(f.eye(u.scene.data), f.yaw, f.pitch)
        u.renderer.render(u.scene.data)
        t2 = time.perf_counter()
        stepping += t1 - t0
        rendering += t2 - t1
        if terminated or truncated:
            env.reset()
    resets = []
    for k in range(10):
        t0 = time.perf_counter()
        env.reset(seed=seed + 1 + k)
        resets.append(time.perf_counter() - t0)
    env.close()
    return {
        "task": task, "steps": steps,
        "steps_per_s": steps / stepping,
        "bare_render_per_s": steps / rendering,
        "step_over_render": stepping / rendering,
        "reset_ms": 1000 * float(np.mean(resets)),
    }


def _vector(task: str, steps: int, seed: int, mode: str, num_envs: int = 2) -> float:
    fns = [lambda: gym.make(task) for _ in range(num_envs)]
    # spawn, not fork: this process has already rendered, and EGL does not survive a fork.
    envs = gym.vector.SyncVectorEnv(fns) if mode == "sync" else gym.vector.AsyncVectorEnv(fns, context="spawn")
    envs.reset(seed=seed)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(rng.integers(0, 12, num_envs))
    rate = steps * num_envs / (time.perf_counter() - t0)
    envs.close()
    return rate


def bench_env(tasks: list[str] | None = None, steps: int = 2000, vector_steps: int = 500, seed: int = 0) -> list[dict]:
    """One row per task: single-env steps/s, bare render/s, their ratio, reset ms, vector steps/s."""
    rows = []
    for task in tasks or sorted(specs()):
        row = _single(task, steps, seed)
        for mode in ("sync", "async"):
            row[f"vector2_{mode}_steps_per_s"] = _vector(task, vector_steps, seed, mode)
        rows.append(row)
        print(row, flush=True)
    return rows


def markdown(rows: list[dict], command: str) -> str:
    lines = [f"Command: `{command}`", "",
             "| task | steps/s | bare render/s | step / render | reset ms | 2 envs sync steps/s | 2 envs async steps/s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {r['steps_per_s']:.0f} | {r['bare_render_per_s']:.0f} | "
                     f"{r['step_over_render']:.2f} | {r['reset_ms']:.1f} | {r['vector2_sync_steps_per_s']:.0f} | "
                     f"{r['vector2_async_steps_per_s']:.0f} |")
    return "\n".join(lines) + "\n"
