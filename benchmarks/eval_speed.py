"""Evaluation throughput: env steps/s of held-out episodes played one at a time and in batches.

A run of `--agent` at the `cpu` sizes is made with no updates (its networks as initialised: the
cost of a step does not depend on what the weights learned), then its checkpoint plays the same
`--episodes` held-out seeds with `--parallel` envs batched (training.episodes.run_episodes: the
policy once per step on the whole batch, each row drawing from its episode's own generator; the
evaluators, U-Net and cognition, per episode), one torch thread. It reports env steps/s per batch
size, the speed-up over one env, and whether the episodes came out the same as with one env
(returns, lengths and how often each action was taken; they should be, whatever the batch:
docs/design.md "Training and evaluation").

    MUJOCO_GL=egl python benchmarks/eval_speed.py --agents dreamerv3 cpp --out benchmarks/results/eval_speed
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402
from training_speed import cpu_name  # noqa: E402


def make_run(agent: str, task: str, preset: str, limit: int, logdir: Path) -> None:
    """A run directory with one checkpoint and no updates (the whole run is prefill)."""
    cmd = [sys.executable, "-m", "cpp_mujoco.cli", "train", "--agent", agent, "--task", task, "--preset", preset,
           "--steps", "32", "--prefill", "32", "--eval-episodes", "0", "--video-every", "0", "--threads", "1",
           "--no-progress", "--set", f"env.max_episode_steps={limit}", "--logdir", str(logdir)]
    subprocess.run(cmd, check=True, capture_output=True)


def time_eval(logdir: Path, episodes: int, parallel: int) -> dict:
    import torch

    from cpp_mujoco.evaluation.evaluate import load_run_agent
    from cpp_mujoco.training.envs import eval_seeds, make_task_env
    from cpp_mujoco.training.episodes import run_episodes

    torch.set_num_threads(1)
    cfg, built, _, _ = load_run_agent(logdir)
    envs = [make_task_env(cfg) for _ in range(parallel)]   # built before the clock starts, as training keeps them
    torch.manual_seed(0)
    start = time.perf_counter()
    results = run_episodes(built.agent, lambda: make_task_env(cfg), eval_seeds(episodes), mode="mode",
                           observers=built.observers, envs=envs)
    seconds = time.perf_counter() - start
    for env in envs:
        env.close()
    steps = sum(r["steps"] for r in results)
    return {"parallel": parallel, "env_steps": steps, "seconds": seconds, "env_steps_per_s": steps / seconds,
            "returns": [r["return"] for r in results], "lengths": [r["steps"] for r in results],
            "actions": [r.get("actions") for r in results]}


def markdown(report: dict) -> str:
    a = report["args"]
    lines = ["# Evaluation throughput", "", f"Command: `{report['command']}`", "",
             f"Machine: {report['cpu']}, one torch thread. {a['task']}, `{a['preset']}` recipe, untrained networks, "
             f"{a['episodes']} held-out episodes of at most {a['limit']} steps, played by the actor's mode with "
             "N envs batched. Same episodes: the per-episode returns, lengths and action counts equal those of "
             "N = 1.", "",
             "| agent | N envs | env steps | seconds | env steps/s | vs N = 1 | same episodes |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for agent, rows in report["runs"].items():
        one = rows[0]
        for r in rows:
            same = (r["lengths"] == one["lengths"] and r["actions"] == one["actions"]
                    and all(abs(x - y) < 1e-3 for x, y in zip(r["returns"], one["returns"])))
            lines.append(f"| {agent} | {r['parallel']} | {r['env_steps']} | {r['seconds']:.1f} | "
                         f"{r['env_steps_per_s']:.1f} | {r['env_steps_per_s'] / one['env_steps_per_s']:.2f}x | "
                         f"{'yes' if same else 'no'} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="+", default=["dreamerv3", "cpp"])
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--preset", default="cpu", help="the recipe (and its agent sizes) of the run")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--limit", type=int, default=200, help="episode step limit (env.max_episode_steps)")
    p.add_argument("--parallel", nargs="+", type=int, default=[1, 4, 8])
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    if args.parallel[0] != 1:
        p.error("--parallel must start with 1: the speed-ups are against one env")
    runs = {}
    with tempfile.TemporaryDirectory(prefix="eval_speed-") as tmp:
        for agent in args.agents:
            logdir = Path(tmp) / agent
            make_run(agent, args.task, args.preset, args.limit, logdir)
            runs[agent] = [time_eval(logdir, args.episodes, n) for n in args.parallel]
            print(agent, [round(r["env_steps_per_s"], 1) for r in runs[agent]], flush=True)
    report = {"command": command_line("eval_speed.py", argv), "cpu": cpu_name(), "args": vars(args), "runs": runs}
    write_report(args.out, report, markdown(report))


if __name__ == "__main__":
    main()
