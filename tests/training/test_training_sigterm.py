"""SIGTERM (`timeout`, Slurm preemption, `docker stop`) stops training as Ctrl-C does: the run
finishes its step, writes a checkpoint where it stopped and exits 130; the same command resumes
from that checkpoint. The handlers exist only while a run trains."""

from __future__ import annotations

import os
import signal

from training_helpers import cli, signal_after, train_args

from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.loop import Interrupt

STEPS, PERIODIC = 240, 100
# No evaluation: the test is about where the checkpoints land.
EXTRA = ["--checkpoint-every", str(PERIODIC), "--eval-every", "0", "--eval-episodes", "0"]


def test_interrupt_handles_sigterm_only_inside_its_block():
    before = {s: signal.getsignal(s) for s in Interrupt.SIGNALS}
    interrupt = Interrupt()
    with interrupt:
        assert signal.getsignal(signal.SIGTERM) == interrupt._handle
        os.kill(os.getpid(), signal.SIGTERM)   # handled: this process goes on
        assert interrupt.requested == "SIGTERM"
    assert {s: signal.getsignal(s) for s in Interrupt.SIGNALS} == before


def test_sigterm_writes_a_checkpoint_then_resume(tmp_path):
    logdir = tmp_path / "run"
    args = train_args(logdir, steps=STEPS, extra=EXTRA)
    rc, out = signal_after(args, logdir, signal.SIGTERM, PERIODIC + 20)   # past the first periodic checkpoint
    assert rc == 130, out
    latest = ckpt.latest(logdir / "checkpoints")
    manifest, state, replay = ckpt.load(latest)   # verifies the checkpoint's hashes
    at = manifest["step"]
    assert f"interrupted: checkpoint written at env step {at} (SIGTERM)" in out
    # The step it reached, not the periodic checkpoint before it.
    assert PERIODIC < at < STEPS and state["counters"]["env_steps"] == at == int(replay["total"])
    last_periodic = (at - 1) // PERIODIC * PERIODIC
    assert [c.name for c in ckpt.list_checkpoints(logdir / "checkpoints")] == [f"ckpt-{last_periodic:09d}",
                                                                               f"ckpt-{at:09d}"]

    result = cli(args)   # the same command again
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"resumed from {latest} at env step {at}" in result.stdout + result.stderr
    fmanifest, fstate, _ = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    assert fmanifest["step"] == fstate["counters"]["env_steps"] == STEPS
