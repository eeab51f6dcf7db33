"""How far a policy gets from where it spawned, and whether it ever sees an affordance signal.

    MUJOCO_GL=egl python benchmarks/exploration.py --task HarvestLog-v0 --episodes 20 \
        --checkpoints runs/learning/HarvestLog-v0-cpp-0 --checkpoint-episodes 5 --out benchmarks/results/exploration

The from-scratch learning runs (docs/experiments/2026-12-13-from-scratch.md) never collect a
success, so their only reward is the gated
intrinsic one, r_int = 0.01 s_t when the affordance score s_t beats the episode's best
(docs/design.md "Affordance score and intrinsic reward").
This measures, per policy, what that signal can be: the closest approach to a target, the largest
distance from the spawn point, the fraction of steps whose U-Net score exceeds 0.05, and the
episode's summed intrinsic reward. Policies: the scripted oracle, the uniform random policy, the
uniform random policy holding each action for k steps (a crude model of a policy that commits to
a direction), and the actor of trained checkpoints (its mode, with its own cognition stack, as in
evaluation). From the oracle's episodes it also bins the U-Net score by target distance: how close
an agent must come before the score carries any signal.

Prints the tables; ``--out OUT`` writes ``OUT.json`` and ``OUT.md`` (the committed ones:
``benchmarks/results/exploration``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.predictor import AffordancePredictor, check_style
from cpp_mujoco.affordance.score import IntrinsicReward, affordance_score
from cpp_mujoco.envs.config import canonical_task
from cpp_mujoco.envs.labels import LABEL_STYLES
from cpp_mujoco.envs.oracles import POLICIES

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import write_report  # noqa: E402

SIGNAL = 0.05                                  # a score above this counts as "a target is in view"
DISTANCE_BINS = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, np.inf)
FIRST_SEED = 20_000                            # apart from training, eval and calibration seeds

Policy = Callable[[Any, Any], int]


class HoldRandom:
    """Uniform random actions, each held for ``hold`` steps."""

    def __init__(self, hold: int, seed: int):
        self.hold, self.rng = hold, np.random.default_rng(seed)
        self.t, self.action = 0, 0

    def __call__(self, obs=None, info=None) -> int:
        if self.t % self.hold == 0:
            self.action = int(self.rng.integers(12))
        self.t += 1
        return self.action


def policies(checkpoints: list[str], holds: list[int], episodes: int, checkpoint_episodes: int
             ) -> list[tuple[str, Callable[[gym.Env, int], Policy], int]]:
    """(name, factory(env, seed) -> policy, episodes) for every policy to measure."""
    from cpp_mujoco.training.run_dir import load_run_agent
    from cpp_mujoco.viewer.live import CheckpointPolicy

    out: list[tuple[str, Callable[[gym.Env, int], Policy], int]] = [
        ("oracle", lambda env, seed: POLICIES["oracle"](env, seed=seed), episodes),
        ("random", lambda env, seed: POLICIES["random"](env, seed=seed), episodes)]
    out += [(f"random (hold {k})", lambda env, seed, k=k: HoldRandom(k, seed), episodes) for k in holds]
    for path in checkpoints:
        _, built, _, manifest = load_run_agent(path)
        policy = CheckpointPolicy(built, reconstruct=False)

        def make(env, seed, policy=policy):
            policy.reset()
            return policy
        # "<sweep>/<run>@step": the same run name recurs across sweeps (runs/learning*/HarvestLog-v0-cpp-0)
        name = f"{Path(path).parent.name}/{Path(path).name}@{manifest.get('step', '?')}"
        out.append((name, make, checkpoint_episodes))
    return out


def episode(env: gym.Env, policy: Policy, predictor: AffordancePredictor, task: str, seed: int) -> dict:
    obs, info = env.reset(seed=seed)
    scene = env.unwrapped.scene
    spawn = scene.forager.position(scene.data)[:2].copy()
    intrinsic = IntrinsicReward(1)
    closest, farthest, signal, total, first, steps = info["target_distance"], 0.0, 0, 0.0, None, 0
    pairs = []                                  # (target distance, U-Net score) per step
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs, info))
        steps += 1
        done = terminated or truncated
        score = float(np.asarray(affordance_score(predictor.predict(obs["rgb"][None], task))).reshape(-1)[0])
        total += float(np.asarray(intrinsic.step(np.array([score]))).sum())
        signal += score > SIGNAL
        if score > SIGNAL and first is None:
            first = steps
        closest = min(closest, float(info["target_distance"]))
        farthest = max(farthest, float(np.linalg.norm(scene.forager.position(scene.data)[:2] - spawn)))
        pairs.append((float(info["target_distance"]), score))
    return {"seed": seed, "success": bool(info["success"]), "steps": steps, "closest_m": closest,
            "farthest_from_spawn_m": farthest, "signal_frac": signal / steps, "first_signal_step": first,
            "intrinsic_sum": total, "pairs": pairs}


def summarise(name: str, rows: list[dict]) -> dict:
    def mean(key):
        return float(np.mean([r[key] for r in rows]))
    return {"policy": name, "episodes": len(rows), "success_rate": 100 * mean("success"),
            "closest_m_median": float(np.median([r["closest_m"] for r in rows])),
            "farthest_from_spawn_m_median": float(np.median([r["farthest_from_spawn_m"] for r in rows])),
            "episodes_with_signal": 100 * float(np.mean([r["first_signal_step"] is not None for r in rows])),
            "signal_frac": mean("signal_frac"), "intrinsic_sum": mean("intrinsic_sum")}


def score_by_distance(rows: list[dict]) -> list[dict]:
    pairs = np.array([p for r in rows for p in r["pairs"]])
    out = []
    for lo, hi in zip(DISTANCE_BINS[:-1], DISTANCE_BINS[1:]):
        sel = pairs[(pairs[:, 0] >= lo) & (pairs[:, 0] < hi), 1] if len(pairs) else np.zeros(0)
        out.append({"from_m": lo, "to_m": None if np.isinf(hi) else hi, "steps": int(len(sel)),
                    "score_mean": float(sel.mean()) if len(sel) else None,
                    "signal_frac": float((sel > SIGNAL).mean()) if len(sel) else None})
    return out


def markdown(task: str, summary: list[dict], profile: list[dict], command: str) -> str:
    md = [f"# Exploration and affordance signal: {task}\n", f"Command: `{command}`\n",
          f"Signal: U-Net affordance score s_t > {SIGNAL}; intrinsic = the gated 0.01 s_t reward summed "
          "over the episode (docs/design.md \"Affordance score and intrinsic reward\").\n",
          "| policy | episodes | success (%) | closest to a target (m, median) | farthest from spawn (m, median) "
          "| episodes with a signal (%) | steps with a signal (%) | intrinsic reward / episode |",
          "|---|---|---|---|---|---|---|---|"]
    md += [f"| {s['policy']} | {s['episodes']} | {s['success_rate']:.0f} | {s['closest_m_median']:.1f} | "
           f"{s['farthest_from_spawn_m_median']:.1f} | {s['episodes_with_signal']:.0f} | "
           f"{100 * s['signal_frac']:.1f} | {s['intrinsic_sum']:.4f} |" for s in summary]
    if not profile:
        return "\n".join(md) + "\n"
    md += ["", "U-Net affordance score by distance to the nearest target, over the oracle's steps:", "",
           "| distance (m) | steps | mean score | steps with a signal (%) |", "|---|---|---|---|"]
    for b in profile:
        rng = f"{b['from_m']:.0f}-{b['to_m']:.0f}" if b["to_m"] is not None else f">= {b['from_m']:.0f}"
        score = "-" if b["score_mean"] is None else f"{b['score_mean']:.3f}"
        frac = "-" if b["signal_frac"] is None else f"{100 * b['signal_frac']:.0f}"
        md.append(f"| {rng} | {b['steps']} | {score} | {frac} |")
    return "\n".join(md) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--episodes", type=int, default=20, help="episodes per scripted or random policy (0: skip them)")
    p.add_argument("--holds", type=int, nargs="*", default=[4, 16], help="hold lengths of the held-random policies")
    p.add_argument("--checkpoints", nargs="*", default=[], help="run logdirs whose actor to measure")
    p.add_argument("--checkpoint-episodes", type=int, default=5, help="episodes per checkpoint policy")
    p.add_argument("--max-episode-steps", type=int, default=None, help="override the task's time limit (quick checks)")
    p.add_argument("--spawn-distance", type=float, nargs=2, default=None, metavar=("MIN", "MAX"),
                   help="override the task's spawn rule (m to the nearest target), as the run measured did")
    p.add_argument("--affordance-labels", default="reach", choices=sorted(LABEL_STYLES),
                   help="which shipped affordance nets score the frames (training's affordance_labels)")
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/exploration); "
                        "default: print the tables, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    task = canonical_task(args.task)   # validates; lists the valid ids
    if not task.startswith("cpp_mujoco/"):
        p.error(f"{task}: the probe needs a cpp_mujoco task (it reads target distances and the forager's position)")
    check_style(args.affordance_labels, task)
    predictor = AffordancePredictor.load(labels=args.affordance_labels)
    overrides = {"max_episode_steps": args.max_episode_steps, "spawn_distance": args.spawn_distance}
    env = gym.make(task, **{k: v for k, v in overrides.items() if v is not None})
    summary, oracle_rows = [], []
    for name, make, n in policies(args.checkpoints, args.holds, args.episodes, args.checkpoint_episodes):
        if n == 0:
            continue
        rows = [episode(env, make(env, FIRST_SEED + k), predictor, task, FIRST_SEED + k) for k in range(n)]
        oracle_rows = rows if name == "oracle" else oracle_rows
        summary.append(summarise(name, rows))
        print(json.dumps(summary[-1]), flush=True)
    env.close()
    profile = score_by_distance(oracle_rows) if oracle_rows else []
    command = "MUJOCO_GL=egl python benchmarks/exploration.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_report(args.out, {"task": task, "command": command, "signal": SIGNAL, "policies": summary,
                            "score_by_distance": profile}, markdown(task, summary, profile, command), indent=2)


if __name__ == "__main__":
    main()
