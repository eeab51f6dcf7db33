"""Where a training run's time goes, and its throughput: py-spy over `cpp-mujoco train`.

    MUJOCO_GL=egl python benchmarks/training_profile.py --label after --out benchmarks/results/training_profile
    python benchmarks/training_profile.py --compare before after --out benchmarks/results/training_profile

One profiled run = a fresh `cpp-mujoco train` process (default: agent cpp, preset cpu, HarvestLog,
2000 env steps after a 500-step random prefill, no periodic eval/video, a 2-episode final eval)
sampled by `py-spy record --format raw` (collapsed Python stacks). Every sample is put in one
category by the first rule below whose code appears anywhere in its stack (outermost rules first, so
a U-Net call made while labelling jumps counts as jump labelling, and anything under an evaluation
counts as evaluation):

  evaluation, checkpoint, world-model update, imagination + actor-critic, replay sampling,
  jump labels (zoom), affordance U-Net, cognition (PACC/DMIS/UMPR), policy forward,
  env render, env physics + rules, logging, startup (outside the run loop), other.

Throughput is read from the run's own metrics.jsonl (rows carry wall-clock time): env steps/s and
updates/s between the first row after the prefill and the last training row, so start-up, prefill
and the final evaluation are excluded. py-spy samples without pausing the process (--nonblocking),
so its overhead is one extra process on a core; compare labels measured the same way.

Prints the table; ``--out DIR`` writes DIR/<label>.{json,md} (+ the raw stacks, gzipped) and, with
--compare (which reads DIR/<label>.json), DIR/../training_profile.md side by side (the committed
ones: DIR = benchmarks/results/training_profile). Without --out, --compare reads the committed
labels and writes nothing.
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COMMITTED = REPO / "benchmarks" / "results" / "training_profile"   # --compare reads it without --out

# (category, substrings of a frame "function (file:line)"); first matching rule wins.
RULES: list[tuple[str, tuple[str, ...]]] = [
    ("evaluation", ("evaluate (cpp_mujoco/training/loop.py", "cpp_mujoco/evaluation/evaluate.py")),
    ("checkpoint", ("cpp_mujoco/training/checkpoint.py",)),
    ("world-model update", ("train_world_model (",)),
    ("imagination + actor-critic", ("train_behavior (",)),
    ("replay sampling", ("cpp_mujoco/training/replay.py",)),
    ("jump labels (zoom)", ("cpp_mujoco/ls_imagine/jump_labels.py",)),
    ("affordance U-Net", ("cpp_mujoco/affordance/", "cpp_mujoco/ls_imagine/observer.py")),
    ("cognition (PACC/DMIS/UMPR)", ("cpp_mujoco/cpp/", "cpp_mujoco/cpp/observer.py")),
    ("policy forward", ("policy (cpp_mujoco/agent/",)),
    ("env render", ("cpp_mujoco/envs/render.py",)),
    ("env physics + rules", ("cpp_mujoco/envs/", "gymnasium/")),
    ("logging", ("cpp_mujoco/training/logging.py", "tensorboard", "torch/utils/tensorboard")),
]
IN_LOOP = "_run (cpp_mujoco/training/loop.py"


def classify(frames: list[str]) -> str:
    """The category of one stack (outermost frame first)."""
    for name, needles in RULES:
        if any(n in f for f in frames for n in needles):
            return name
    return "other" if any(IN_LOOP in f for f in frames) else "startup"


def parse_raw(text: str) -> list[tuple[list[str], int]]:
    """py-spy's raw format: one `frame;frame;...;frame COUNT` line per distinct stack."""
    stacks = []
    for line in text.splitlines():
        stack, _, count = line.rpartition(" ")
        if stack and count.isdigit():
            stacks.append((stack.split(";"), int(count)))
    return stacks


def summarize_stacks(stacks: list[tuple[list[str], int]], top: int = 15) -> dict:
    cats: Counter[str] = Counter()
    self_time: Counter[str] = Counter()
    for frames, count in stacks:
        cats[classify(frames)] += count
        self_time[frames[-1]] += count
    total = sum(cats.values())
    loop = total - cats["startup"]
    return {
        "samples": total,
        "categories": {k: {"samples": v, "fraction": v / max(total, 1), "fraction_of_loop": (
            v / max(loop, 1) if k != "startup" else None)} for k, v in cats.most_common()},
        "top_self": [{"frame": f, "samples": n, "fraction": n / max(total, 1)} for f, n in self_time.most_common(top)],
    }


def throughput(metrics: Path, prefill: int) -> dict:
    from cpp_mujoco.training.logging import training_throughput

    result = training_throughput(metrics, prefill)
    if not result:
        raise RuntimeError(f"{metrics}: fewer than 2 training rows after the prefill; run more steps")
    return result


def train_args(args: argparse.Namespace, logdir: str) -> list[str]:
    return ["train", "--task", args.task, "--agent", args.agent, "--preset", "cpu", "--steps", str(args.steps),
            "--prefill", str(args.prefill), "--eval-every", "0", "--eval-episodes", str(args.eval_episodes),
            "--video-every", "0", "--checkpoint-every", str(args.steps), "--log-every", "100",
            "--threads", str(args.threads), "--no-progress", "--logdir", logdir, *args.extra]


def git_commit() -> str:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def profile(args: argparse.Namespace) -> dict:
    py_spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "stacks.txt"
        cmd = [py_spy, "record", "--format", "raw", "--rate", str(args.rate), "--nonblocking", "-o", str(raw),
               "--", sys.executable, "-m", "cpp_mujoco.cli", *train_args(args, str(Path(tmp) / "run"))]
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        subprocess.run(cmd, check=True, cwd=REPO, env=env)
        text = raw.read_text()
        result = {"label": args.label, "commit": git_commit(), "command": " ".join(sys.argv),
                  "train_args": train_args(args, "<tmp>"), "rate_hz": args.rate, "machine": platform.processor()
                  or platform.machine(), "cpus": os.cpu_count(), **summarize_stacks(parse_raw(text)),
                  "throughput": throughput(Path(tmp) / "run" / "metrics.jsonl", args.prefill)}
    if args.out is None:   # the committed results change only when asked
        return result
    with gzip.open(args.out / f"{args.label}.stacks.txt.gz", "wt") as f:
        f.write(text)
    (args.out / f"{args.label}.json").write_text(json.dumps(result, indent=2))
    (args.out / f"{args.label}.md").write_text(markdown([result]))
    return result


def markdown(results: list[dict]) -> str:
    head = ["| category | " + " | ".join(f"{r['label']} (% of loop)" for r in results) + " |",
            "|---|" + "---|" * len(results)]
    names = [name for name, _ in RULES] + ["other"]
    lines = []
    for name in names:
        cells = []
        for r in results:
            c = r["categories"].get(name)
            cells.append(f"{100 * c['fraction_of_loop']:.1f}" if c else "0.0")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    tp = [f"| env steps/s (training phase) | " + " | ".join(f"{r['throughput']['env_steps_per_s']:.2f}" for r in results) + " |",
          f"| updates/s | " + " | ".join(f"{r['throughput']['updates_per_s']:.3f}" for r in results) + " |"]
    cmds = "\n".join(f"- `{r['label']}` (commit {r['commit']}): `{r['command']}`; train args: "
                     f"`cpp-mujoco {' '.join(r['train_args'])}`" for r in results)
    return ("# Training profile (py-spy, share of samples inside the run loop)\n\n"
            + "\n".join(head + lines + tp) + "\n\n" + cmds + "\n")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--label", default="profile", help="name of this measurement (results file stem)")
    p.add_argument("--compare", nargs="+", metavar="LABEL", help="only build the side-by-side table of these labels")
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--agent", default="cpp")
    p.add_argument("--steps", type=int, default=2500)
    p.add_argument("--prefill", type=int, default=500)
    p.add_argument("--eval-episodes", type=int, default=2)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--rate", type=int, default=25, help="py-spy samples per second")
    p.add_argument("--out", type=Path, default=None,
                   help="write OUT/<label>.{json,md,stacks.txt.gz}, or with --compare read OUT/<label>.json and "
                        "write OUT/../training_profile.md (the committed ones: benchmarks/results/training_profile); "
                        "default: print the table, write nothing")
    p.add_argument("extra", nargs="*", help="more train arguments, after --")
    args = p.parse_args(argv)
    if args.compare:
        src = args.out if args.out is not None else COMMITTED
        results = [json.loads((src / f"{label}.json").read_text()) for label in args.compare]
        if args.out is not None:
            (args.out.parent / "training_profile.md").write_text(markdown(results))
        print(markdown(results))
    else:
        print(markdown([profile(args)]))
    if args.out is None:
        print("(nothing written: --out writes the files)", file=sys.stderr)


if __name__ == "__main__":
    main()
