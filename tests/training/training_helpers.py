"""Shared settings of the training tests: a tiny debug run that still exercises every part of the loop."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# dreamerv3 (unless a test names another agent) on the debug preset made cheaper still: 2x8
# batches, 5-step imagination, 50-step episodes.
TINY = ["--agent", "dreamerv3", "--preset", "debug", "--prefill", "80", "--max-episode-steps", "50", "--train-ratio", "4",
        "--eval-every", "160", "--eval-episodes", "2", "--checkpoint-every", "80", "--log-every", "40",
        "--video-every", "160", "--threads", "1",
        "--set", "agent.batch_size=2", "--set", "agent.batch_length=8", "--set", "agent.behavior.horizon=5"]


def train_args(logdir: Path, steps: int = 240, seed: int = 0, extra: list[str] | None = None) -> list[str]:
    return ["train", *TINY, "--steps", str(steps), "--seed", str(seed), "--logdir", str(logdir), *(extra or [])]


def cli(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    """Run `cpp-mujoco ARGS` in a subprocess (1 torch thread, EGL), capturing output."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "cpp_mujoco.cli", *args], cwd=REPO, env=env,
                          capture_output=True, text=True, **kwargs)


def popen(args: list[str]) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "cpp_mujoco.cli", *args], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def load_benchmark(name: str):
    """The module of `benchmarks/<name>.py` (benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module
