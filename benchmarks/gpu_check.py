"""A short `paper`-recipe training on a GPU: updates/s, env steps/s, memory, and what a 1M-step run
of that recipe would take there. `benchmarks/gpu_check.sh` sets it up on a bare GPU machine.

One `cpp-mujoco train` of `--agent` (default cpp) with the `paper` sizes on `--device` (CUDA: bf16
autocast by `precision=auto`, EGL rendering): a uniform-random prefill, then `--updates` updates at
the recipe's train ratio, then an evaluation of `--eval-episodes` episodes. From its metrics.jsonl
and eval.json: seconds per update (`perf/update_s`, the first logged window left out as warm-up,
where torch.compile compiles), env steps/s while training, the peak CUDA memory, and the evaluation's
env steps/s. The projection of a 1M-step run adds its training time at the measured rate and the
recipe's evaluations (`eval_episodes` episodes every `eval_every` steps, at the step limit) at the
evaluation's rate.

    MUJOCO_GL=egl python benchmarks/gpu_check.py --out $OUT/gpu_check                 # on the GPU
    MUJOCO_GL=egl python benchmarks/gpu_check.py --device cpu --preset debug --updates 20 # its logic, here
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

from cpp_mujoco.training.config import resolve  # noqa: E402


def summarize(logdir: Path, preset: str, agent: str, wall: float) -> dict:
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r.get("kind") == "train" and "perf/update_s" in r]
    timed = train[1:] or train                      # the first window holds the warm-up and compilation
    update_s = sum(r["perf/update_s"] for r in timed) / len(timed)
    span = (timed[-1]["time"] - timed[0]["time"], timed[-1]["step"] - timed[0]["step"]) if len(timed) > 1 else None
    train_sps = span[1] / span[0] if span and span[0] > 0 else timed[-1]["perf/env_sps"]
    ev = json.loads((logdir / "eval.json").read_text())
    eval_sps = sum(e["steps"] for e in ev["per_episode"]) / ev["seconds"]
    recipe = resolve({"run.agent": agent}, recipes=(preset,)).run
    evals = recipe.steps // recipe.eval_every * recipe.eval_episodes * ev["protocol"]["max_steps"]
    projected = recipe.steps / train_sps + evals / eval_sps
    return {"update_s": update_s, "updates_per_s": 1 / update_s, "train_env_sps": train_sps, "eval_env_sps": eval_sps,
            "cuda_max_memory_gb": max((r.get("perf/cuda_max_memory_gb", 0.0) for r in rows), default=0.0),
            "updates": train[-1]["counters/updates"], "wall_s": wall,
            "projection": {"steps": recipe.steps, "train_ratio": recipe.train_ratio, "eval_env_steps": evals,
                           "hours": projected / 3600}}


def markdown(report: dict) -> str:
    r, p = report["result"], report["result"]["projection"]
    return "\n".join([
        f"# {report['args']['agent']} at the `{report['args']['preset']}` sizes on {report['device']}", "",
        f"Command: `{report['command']}`", "",
        "| s per update | updates/s | env steps/s training | env steps/s evaluating | peak CUDA memory (GiB) | "
        f"{p['steps']:,}-step run (h) |",
        "|---:|---:|---:|---:|---:|---:|",
        f"| {r['update_s']:.3f} | {r['updates_per_s']:.2f} | {r['train_env_sps']:.1f} | {r['eval_env_sps']:.1f} | "
        f"{r['cuda_max_memory_gb']:.1f} | {p['hours']:.1f} |", "",
        f"The projection: {p['steps']:,} steps at the measured training rate (train ratio {p['train_ratio']:g}) plus "
        f"the recipe's {p['eval_env_steps']:,} evaluation steps at the evaluation rate.", ""])


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agent", default="cpp")
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--preset", default="paper")
    p.add_argument("--device", default="cuda")
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--prefill", type=int, default=1000)
    p.add_argument("--eval-episodes", type=int, default=4)
    p.add_argument("--compile", action="store_true", help="torch.compile the RSSM steps and the CNNs")
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    if args.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise SystemExit("no CUDA device here: run this on a GPU machine (benchmarks/gpu_check.sh), "
                             "or --device cpu to check the script")
    cfg = resolve({"run.agent": args.agent, "env.task": args.task}, recipes=(args.preset,))
    per_update = cfg.agent.batch_size * cfg.agent.batch_length
    steps = args.prefill + int(args.updates * per_update / cfg.run.train_ratio)
    with tempfile.TemporaryDirectory(prefix="gpu_check-") as tmp:
        logdir = Path(tmp) / "run"
        cmd = [sys.executable, "-m", "cpp_mujoco.cli", "train", "--agent", args.agent, "--task", args.task,
               "--preset", args.preset, "--device", args.device, "--steps", str(steps), "--prefill", str(args.prefill),
               "--eval-every", "0", "--eval-episodes", str(args.eval_episodes), "--checkpoint-every", str(10 * steps),
               "--video-every", "0", "--log-every", str(max(100, (steps - args.prefill) // 6)), "--threads", "1",
               "--no-progress", "--set", f"agent.compile={str(args.compile).lower()}", "--logdir", str(logdir)]
        started = time.time()
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        done = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"training failed ({done.returncode}):\n{done.stdout[-2000:]}{done.stderr[-3000:]}")
        result = summarize(logdir, args.preset, args.agent, time.time() - started)
    device = args.device
    if device.startswith("cuda"):
        import torch

        device = torch.cuda.get_device_name(0)
    report = {"command": command_line("gpu_check.py", argv), "device": device, "args": vars(args), "result": result}
    write_report(args.out, report, markdown(report))


if __name__ == "__main__":
    main()
