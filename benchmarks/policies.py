"""Calibration of every task: oracle and uniform-random success over many seeds (docs/design.md "The five tasks").

    python benchmarks/policies.py --episodes 100 --out benchmarks/results/policies

prints the success rate and mean steps to success per task and policy; ``--out OUT`` writes them
to ``OUT.json`` and ``OUT.md`` (the committed ones: ``benchmarks/results/policies``). The bar:
oracle >= 95 %, random <= 10 %.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.envs.registration import specs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import write_report  # noqa: E402


def run(task: str, policy: str, episodes: int, first_seed: int) -> dict:
    env = gym.make(task)
    successes, steps = [], []
    start = time.perf_counter()
    for seed in range(first_seed, first_seed + episodes):
        obs, info = env.reset(seed=seed)
        pi = POLICIES[policy](env, seed=seed)
        for t in range(1, env.spec.max_episode_steps + 1):
            obs, reward, terminated, truncated, info = env.step(pi(obs, info))
            if terminated or truncated:
                break
        successes.append(bool(info["success"]))
        steps.append(t)
    env.close()
    ok = [s for s, good in zip(steps, successes) if good]
    return {
        "task": task, "policy": policy, "episodes": episodes, "seeds": [first_seed, first_seed + episodes - 1],
        "success_rate": float(np.mean(successes)),
        "mean_steps_to_success": float(np.mean(ok)) if ok else None,
        "mean_steps_failures_as_max": float(np.mean([s if g else env.spec.max_episode_steps
                                                      for s, g in zip(steps, successes)])),
        "wall_s": time.perf_counter() - start,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--tasks", nargs="*", default=sorted(specs()))
    parser.add_argument("--policies", nargs="*", default=["oracle", "random"])
    parser.add_argument("--out", default=None,
                        help="write OUT.json and OUT.md (the committed ones: benchmarks/results/policies); "
                             "default: print the table, write nothing")
    args = parser.parse_args(argv)
    rows = []
    for task in args.tasks:
        for policy in args.policies:
            row = run(task, policy, args.episodes, args.first_seed)
            print(json.dumps(row), flush=True)
            rows.append(row)
    command = f"python benchmarks/policies.py --episodes {args.episodes}" + (f" --out {args.out}" if args.out else "")
    lines = [f"Command: `{command}`", "",
             "| task | policy | episodes | success | mean steps to success |", "|---|---|---|---|---|"]
    for r in rows:
        steps = f"{r['mean_steps_to_success']:.1f}" if r["mean_steps_to_success"] is not None else "-"
        lines.append(f"| {r['task']} | {r['policy']} | {r['episodes']} | {100 * r['success_rate']:.0f}% | {steps} |")
    write_report(args.out, rows, "\n".join(lines) + "\n", indent=2)


if __name__ == "__main__":
    main()
