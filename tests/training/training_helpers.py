"""Shared settings of the training tests: a tiny debug run that still exercises every part of the loop."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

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


def signal_after(args: list[str], logdir: Path, sig: int, step: int, before=None) -> tuple[int, str]:
    """Start `cpp-mujoco ARGS`, wait until its metrics.jsonl has logged env step `step`, call
    `before()` (a check of the run as it then is), send `sig`; returns (exit status, output)."""
    import json
    import time

    proc = popen(args)
    try:
        deadline = time.time() + 240
        metrics = logdir / "metrics.jsonl"
        while time.time() < deadline:
            rows = metrics.read_text().splitlines() if metrics.exists() else []
            if any(json.loads(r)["step"] >= step for r in rows if r.strip().endswith("}")):
                break
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
        else:
            raise AssertionError("no training progress in time")
        if before is not None:
            before()
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out


def load_benchmark(name: str):
    """The module of `benchmarks/<name>.py` (benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def assert_nested_equal(a: Any, b: Any, path: str = "state") -> None:
    """Nested dicts and lists of tensors, arrays and plain values are equal, value for value
    (NaN equals NaN); raises AssertionError naming the first path that differs."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, set(a) ^ set(b) if isinstance(b, dict) else b)
        for k in a:
            assert_nested_equal(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_nested_equal(x, y, f"{path}[{i}]")
    elif isinstance(a, torch.Tensor) or isinstance(b, torch.Tensor):
        assert torch.equal(torch.as_tensor(a).cpu(), torch.as_tensor(b).cpu()), path
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        assert np.array_equal(np.asarray(a), np.asarray(b)), path
    else:
        assert a == b or (a != a and b != b), (path, a, b)
