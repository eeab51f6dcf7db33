"""Calibration of every task: oracle and uniform-random success over many seeds (docs/design.md "The five tasks").

    python benchmarks/policies.py --episodes 100 --out benchmarks/results/policies

prints the success rate and mean steps to success per task and policy; ``--out OUT`` writes them
to ``OUT.json`` and ``OUT.md`` (the committed ones: ``benchmarks/results/policies``). The bar:
oracle >= 95 %, random <= 10 %.

    python benchmarks/policies.py --episodes 100 --held-out test --levels easy medium hard --out benchmarks/results/levels

plays every task at each of its levels (docs/decisions.md "Levels: easy, medium, hard") on the
evaluation protocol's held-out test seeds (``EVAL_SEED_BASE + k``, the seeds ``cpp-mujoco eval``
plays), one row per task and level: the table agents are compared with.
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
from cpp_mujoco.envs.spec import LEVELS
from cpp_mujoco.training.envs import EVAL_SEED_BASE, SEED_SPLITS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402


def run(task: str, policy: str, episodes: int, first_seed: int, level: str | None = None,
        max_episode_steps: int | None = None) -> dict:
    """``policy`` on ``task`` (at ``level``; None: the task as registered) for seeds
    ``first_seed .. first_seed + episodes - 1``, each episode up to the env's step limit (or
    ``max_episode_steps``)."""
    kwargs = {} if level is None else {"level": level}
    env = gym.make(task, max_episode_steps=max_episode_steps, **kwargs)
    limit = env.spec.max_episode_steps
    successes, steps = [], []
    start = time.perf_counter()
    for seed in range(first_seed, first_seed + episodes):
        obs, info = env.reset(seed=seed)
        pi = POLICIES[policy](env, seed=seed)
        for t in range(1, limit + 1):
            obs, reward, terminated, truncated, info = env.step(pi(obs, info))
            if terminated or truncated:
                break
        successes.append(bool(info["success"]))
        steps.append(t)
    spawn = env.unwrapped.task.spawn
    env.close()
    ok = [s for s, good in zip(steps, successes) if good]
    where = {} if level is None else {
        "level": level, "max_episode_steps": limit,
        "spawn_distance": [spawn.min_target_distance, spawn.max_target_distance]}
    return {
        "task": task, "policy": policy, **where,
        "episodes": episodes, "seeds": [first_seed, first_seed + episodes - 1],
        "success_rate": float(np.mean(successes)),
        "mean_steps_to_success": float(np.mean(ok)) if ok else None,
        "mean_steps_failures_as_max": float(np.mean([s if g else limit for s, g in zip(steps, successes)])),
        "wall_s": time.perf_counter() - start,
        "steps_to_success": [s if g else None for s, g in zip(steps, successes)],  # per episode, None: failed
    }


def _steps(row: dict) -> str:
    return f"{row['mean_steps_to_success']:.1f}" if row["mean_steps_to_success"] is not None else "-"


def policy_table(rows: list[dict]) -> list[str]:
    """One line per task and policy (the tasks as registered)."""
    lines = ["| task | policy | episodes | success | mean steps to success |", "|---|---|---|---|---|"]
    lines += [f"| {r['task']} | {r['policy']} | {r['episodes']} | {100 * r['success_rate']:.0f}% | {_steps(r)} |"
              for r in rows]
    return lines


def level_table(rows: list[dict]) -> list[str]:
    """One line per task and level, its policies side by side."""
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    cells = {(r["task"], r["level"], r["policy"]): r for r in rows}
    head = "| task | level | spawn to target (m) | max steps | episodes |" + "".join(
        f" {p} success | {p} steps to success |" for p in policies)
    lines = [head, "|" + "---|" * (5 + 2 * len(policies))]
    for task, level in dict.fromkeys((r["task"], r["level"]) for r in rows):
        first = cells[task, level, policies[0]]
        lo, hi = first["spawn_distance"]
        line = f"| {task} | {level} | {lo:g}-{hi:g} | {first['max_episode_steps']} | {first['episodes']} |"
        for p in policies:
            r = cells[task, level, p]
            line += f" {100 * r['success_rate']:.0f}% | {_steps(r)} |"
        lines.append(line)
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--held-out", choices=SEED_SPLITS, default=None,
                        help=f"play the evaluation protocol's held-out seeds instead of --first-seed + k: "
                             f"test ({EVAL_SEED_BASE}+k, what `cpp-mujoco eval` plays) or validation "
                             f"({SEED_SPLITS['validation']}+k, for choosing settings)")
    parser.add_argument("--max-episode-steps", type=int, default=None,
                        help="play every episode up to this limit instead of the task's or level's own")
    parser.add_argument("--tasks", nargs="*", default=sorted(specs()))
    parser.add_argument("--policies", nargs="*", default=["oracle", "random"])
    parser.add_argument("--levels", nargs="*", default=None, choices=LEVELS,
                        help="play each task at these levels, one row per task and level "
                             "(default: the tasks as registered, which is level hard)")
    parser.add_argument("--out", default=None,
                        help="write OUT.json and OUT.md (the committed ones: benchmarks/results/policies, "
                             "benchmarks/results/levels); default: print the table, write nothing")
    args = parser.parse_args(argv)
    first_seed = SEED_SPLITS[args.held_out] if args.held_out else args.first_seed
    rows = []
    for task in args.tasks:
        for level in args.levels or [None]:
            for policy in args.policies:
                row = run(task, policy, args.episodes, first_seed, level, args.max_episode_steps)
                print(json.dumps(row), flush=True)
                rows.append(row)
    seeds = f"seeds {first_seed}-{first_seed + args.episodes - 1}" + (f", held-out {args.held_out}" if args.held_out else "")
    lines = [f"Command: `{command_line('policies.py', argv)}` ({seeds}). Bar on the tasks themselves: "
             "oracle >= 95 %, random <= 10 %.", ""]
    lines += level_table(rows) if args.levels else policy_table(rows)
    write_report(args.out, rows, "\n".join(lines) + "\n", indent=2)


if __name__ == "__main__":
    main()
