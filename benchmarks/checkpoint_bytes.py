"""Bytes a training run writes per checkpoint: the replay as chunk files (training.replay_files)
against the whole replay in every checkpoint, as checkpoints were written before (FORMAT 1).

One `cpp-mujoco train` run per agent fills its replay with the task's real frames and the agent's
real replay fields (affordance maps, cognition labels, ...): uniform-random actions throughout
(the whole run is prefill, so no update changes what is stored), a checkpoint every
`--every` env steps, all of them kept. For each checkpoint it reports the bytes it added on disk
(its own files plus the chunk files it is the first to reference) and the bytes FORMAT 1 wrote for
it: the same state.pt plus `np.savez` of the filled replay, which is what its replay.npz held.

    MUJOCO_GL=egl python benchmarks/checkpoint_bytes.py --agents dreamerv3 cpp \\
        --out benchmarks/results/checkpoint_bytes
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

from cpp_mujoco.training import checkpoint as ckpt  # noqa: E402
from cpp_mujoco.training.replay_files import FOLDER  # noqa: E402


def format1_replay_bytes(replay: dict) -> int:
    """The size of the replay.npz a FORMAT 1 checkpoint wrote for this replay state."""
    arrays = {f"data/{k}": v for k, v in replay["data"].items()}
    arrays.update(pos=replay["pos"], count=replay["count"])
    meta = {k: v for k, v in replay.items() if k not in ("data", "pos", "count", "files")}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getbuffer().nbytes


def measure(agent: str, args: argparse.Namespace, logdir: Path) -> list[dict]:
    cmd = [sys.executable, "-m", "cpp_mujoco.cli", "train", "--agent", agent, "--task", args.task,
           "--preset", "cpu", "--steps", str(args.steps), "--prefill", str(args.steps), "--eval-every", "0",
           "--checkpoint-every", str(args.every), "--video-every", "0", "--threads", "1", "--no-progress",
           "--set", f"run.keep_checkpoints={args.steps // args.every + 1}", "--logdir", str(logdir)]
    env = dict(os.environ, OMP_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    rows, seen = [], set()
    for path in ckpt.list_checkpoints(logdir / "checkpoints"):
        manifest, _, replay = ckpt.load(path)
        new_chunks = {n: m["size"] for n, m in manifest["chunks"].items() if n not in seen}
        seen |= set(manifest["chunks"])
        own = sum(f.stat().st_size for f in path.iterdir())
        state = (path / "state.pt").stat().st_size
        rows.append({"step": manifest["step"], "written": own + sum(new_chunks.values()),
                     "new_chunk_bytes": sum(new_chunks.values()), "new_chunk_files": len(new_chunks), "state_pt": state,
                     "format1": state + format1_replay_bytes(replay) + (path / "manifest.json").stat().st_size,
                     "replay_raw": sum(v.nbytes for v in replay["data"].values())})
    on_disk = sum(f.stat().st_size for f in (logdir / "checkpoints" / FOLDER).iterdir())
    assert on_disk == sum(r["new_chunk_bytes"] for r in rows), "each chunk file counts once, where it first appears"
    return rows


def markdown(report: dict) -> str:
    mb = 1e6
    lines = ["# Checkpoint bytes: replay chunk files against the whole replay per checkpoint", "",
             f"Command: `{report['command']}`", "",
             f"{report['task']}, `cpu` preset, a checkpoint every {report['every']} env steps for {report['steps']} "
             "steps, uniform-random actions (the replay's contents are the task's real frames and the agent's real "
             "fields). *Written*: what a checkpoint adds on disk (its own files and the chunk files it first "
             "references). *Before*: what a checkpoint held when each one stored the whole replay (FORMAT 1).", "",
             "| agent | per 1,000 env steps, before (MB) | after (MB) | last checkpoint, before (MB) | after (MB) | "
             "whole run, before (MB) | after (MB) | replay in memory (MB) |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for agent, rows in report["runs"].items():
        k = report["steps"] / 1000
        before, after = sum(r["format1"] for r in rows), sum(r["written"] for r in rows)
        lines.append(f"| {agent} | {before / k / mb:.1f} | {after / k / mb:.1f} | {rows[-1]['format1'] / mb:.1f} | "
                     f"{rows[-1]['written'] / mb:.1f} | {before / mb:.0f} | {after / mb:.0f} | "
                     f"{rows[-1]['replay_raw'] / mb:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="+", default=["dreamerv3", "cpp"])
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--every", type=int, default=1000)
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md (the committed ones: "
                                               "benchmarks/results/checkpoint_bytes)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="checkpoint_bytes-") as tmp:
        runs = {agent: measure(agent, args, Path(tmp) / agent) for agent in args.agents}
    report = {"command": command_line("checkpoint_bytes.py", argv), "task": args.task, "steps": args.steps,
              "every": args.every, "runs": runs}
    write_report(args.out, report, markdown(report))


if __name__ == "__main__":
    main()
