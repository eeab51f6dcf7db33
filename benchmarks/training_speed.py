"""Training throughput of whole `cpp-mujoco train` runs, this code against a baseline commit.

For each agent, one run of this tree and one of the baseline commit (a git worktree) train side by
side, one per core, with the same command: HarvestLog-v0, the `cpu` sizes, one torch thread.
From each run's metrics.jsonl it reports env steps/s and updates/s from the first log row after
prefill to the last (`training.logging.training_throughput`: the periodic evaluations included,
the final one not), and the ratio of this code's to the baseline's. Both runs of a pair share the machine, so a ratio compares like
with like; the absolute rates depend on the CPU and on what else runs.

    MUJOCO_GL=egl python benchmarks/training_speed.py --agents dreamerv3 ls_imagine cpp \\
        --baseline 38c40f7 --out benchmarks/results/training_speed
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

from cpp_mujoco.training.logging import training_throughput  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def train_args(agent: str, logdir: Path, args: argparse.Namespace) -> list[str]:
    """Flags both the baseline's CLI and this one read the same way."""
    return ["train", "--task", args.task, "--agent", agent, "--preset", "cpu", "--steps", str(args.steps),
            "--prefill", str(args.prefill), "--eval-every", str(args.eval_every), "--eval-episodes",
            str(args.eval_episodes), "--checkpoint-every", str(args.steps), "--video-every", "0",
            "--log-every", str(args.log_every), "--threads", "1", "--no-progress", "--logdir", str(logdir)]


def cpu_name() -> str:
    try:
        return next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def run_pair(agent: str, trees: dict[str, Path], root: Path, args: argparse.Namespace) -> dict[str, dict]:
    """This tree's and the baseline's runs of `agent`, started together."""
    procs = {}
    for label, tree in trees.items():
        logdir = root / f"{agent}-{label}"
        env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1",
                   MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        log = open(root / f"{agent}-{label}.log", "w")
        procs[label] = (subprocess.Popen([sys.executable, "-m", "cpp_mujoco.cli", *train_args(agent, logdir, args)],
                                         cwd=tree, env=env, stdout=log, stderr=subprocess.STDOUT), logdir, log)
    out = {}
    for label, (proc, logdir, log) in procs.items():
        code = proc.wait()
        log.close()
        if code != 0:
            raise SystemExit(f"{agent} on {label} exited {code}:\n{(root / f'{agent}-{label}.log').read_text()[-3000:]}")
        out[label] = training_throughput(logdir / "metrics.jsonl", args.prefill)
    return out


def markdown(report: dict) -> str:
    lines = ["# Training throughput: this code against the baseline", "",
             f"Command: `{report['command']}`", "",
             f"Machine: {report['machine']}. HarvestLog-v0, `cpu` sizes, train ratio 16, one torch thread per "
             f"run; this code's and the baseline's run of an agent train side by side, one per core. Rates span "
             f"the first log row after the {report['args']['prefill']}-step prefill to the last of the "
             f"{report['args']['steps']}-step run, its periodic evaluations ({report['args']['eval_episodes']} "
             f"episodes every {report['args']['eval_every']} steps) included. Time in updates: the share of that "
             "span inside gradient steps (`perf/update_s`; the baseline does not log it); the rest is acting, "
             "evaluation and logging, which an actor running beside the learner could at best hide.", "",
             "| agent | code | env steps/s | updates/s | time in updates | env steps | seconds | this / baseline |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for agent, pair in report["runs"].items():
        ratio = pair["this"]["env_steps_per_s"] / pair["baseline"]["env_steps_per_s"]
        for label in ("this", "baseline"):
            r = pair[label]
            name = report["this"] if label == "this" else report["baseline"]
            share = f"{100 * r['update_share']:.0f} %" if "update_share" in r else "-"
            lines.append(f"| {agent} | {name} | {r['env_steps_per_s']:.2f} | {r['updates_per_s']:.3f} | {share} | "
                         f"{r['window_env_steps']:.0f} | {r['window_s']:.0f} | "
                         f"{f'{ratio:.2f}x' if label == 'this' else ''} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="+", default=["dreamerv3", "ls_imagine", "cpp"])
    p.add_argument("--baseline", default="38c40f7", help="the commit to compare against")
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--steps", type=int, default=2500)
    p.add_argument("--prefill", type=int, default=1000)
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--eval-episodes", type=int, default=2)
    p.add_argument("--log-every", type=int, default=100)
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md (the committed ones: "
                                               "benchmarks/results/training_speed)")
    args = p.parse_args(argv)
    this = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True,
                          check=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "cpp_mujoco"], cwd=REPO, capture_output=True,
                           text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="training_speed-") as tmp:
        root = Path(tmp)
        baseline = root / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(baseline), args.baseline], cwd=REPO,
                       check=True, capture_output=True)
        try:
            runs = {}
            for agent in args.agents:
                runs[agent] = run_pair(agent, {"this": REPO, "baseline": baseline}, root, args)
                print(agent, json.dumps({k: round(v["env_steps_per_s"], 3) for k, v in runs[agent].items()}),
                      flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(baseline)], cwd=REPO, capture_output=True)
    report = {"command": command_line("training_speed.py", argv), "this": this + (" (+ uncommitted)" if dirty else ""),
              "baseline": args.baseline, "machine": f"{cpu_name()}, {os.cpu_count()} cores", "args": vars(args),
              "runs": runs}
    write_report(args.out, report, markdown(report))


if __name__ == "__main__":
    main()
