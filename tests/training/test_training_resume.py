"""Kill a training run with SIGKILL after a checkpoint, rerun the same command, and check that it
continues exactly from the checkpoint: counters, replay contents, optimiser state, metrics."""

import json
import signal
import time

import numpy as np
from training_helpers import cli, popen, signal_after, train_args

from cpp_mujoco.training import checkpoint as ckpt

STEPS, PREFILL, RATIO, BATCH = 400, 80, 4, 16


def adam_steps(opt_state):
    return {int(s["step"]) for s in opt_state["state"].values()}


def test_sigkill_then_resume(tmp_path):
    logdir = tmp_path / "run"
    args = train_args(logdir, steps=STEPS)
    proc = popen(args)
    try:
        deadline = time.time() + 240
        while time.time() < deadline:
            latest = ckpt.latest(logdir / "checkpoints")
            if latest is not None and int(latest.name.split("-")[1]) >= 160:
                break
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.2)
        else:
            raise AssertionError("no checkpoint at >= 160 steps in time")
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    latest = ckpt.latest(logdir / "checkpoints")
    manifest, state, replay = ckpt.load(latest)
    at = manifest["step"]
    assert 160 <= at < STEPS, "the kill must land mid-run"
    counters = state["counters"]
    assert counters["env_steps"] == at and counters["updates"] == (at - PREFILL) * RATIO // BATCH
    assert adam_steps(state["agent"]["wm_opt"]) == {counters["updates"]}
    rows_before = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()
                   if line.strip().endswith("}")]

    result = cli(args)  # the same command again
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"resumed from {latest} at env step {at}" in result.stdout + result.stderr
    assert "sps=" in result.stderr  # the progress bar
    final = ckpt.latest(logdir / "checkpoints")
    fmanifest, fstate, freplay = ckpt.load(final)
    fc = fstate["counters"]
    assert fmanifest["step"] == fc["env_steps"] == STEPS
    assert fc["updates"] == (STEPS - PREFILL) * RATIO // BATCH
    assert fc["episodes"] >= counters["episodes"]
    # Optimiser state continued (Adam's step count = all updates, not restarted at 0).
    assert adam_steps(fstate["agent"]["wm_opt"]) == {fc["updates"]}
    assert adam_steps(fstate["agent"]["actor_opt"]) == {fc["updates"]}
    # Replay: everything up to the checkpoint is still there, unchanged; the resumed part starts
    # a new episode.
    assert int(freplay["total"]) == STEPS and int(replay["total"]) == at
    for k, old in replay["data"].items():
        np.testing.assert_array_equal(freplay["data"][k][:, :at], old[:, :at], err_msg=k)
    assert freplay["data"]["is_first"][0, at]
    # Metrics: rows up to the checkpoint kept, rows of the lost part dropped, then continued.
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    kept = [r for r in rows_before if r["step"] <= at]
    assert rows[:len(kept)] == kept
    assert rows[len(kept)]["kind"] == "resume" and rows[len(kept)]["step"] == at
    train_steps = [r["step"] for r in rows if r["kind"] == "train"]
    assert train_steps == list(range(40, STEPS + 1, 40))


def test_sigint_writes_a_checkpoint_then_resume(tmp_path):
    """Ctrl-C before the first periodic checkpoint: the run finishes its step, checkpoints where it
    stopped and exits 130; the same command resumes from there."""
    logdir = tmp_path / "run"
    args = train_args(logdir, steps=STEPS, extra=["--checkpoint-every", "0", "--eval-every", "0"])
    def no_checkpoint_yet():
        assert ckpt.latest(logdir / "checkpoints") is None

    rc, out = signal_after(args, logdir, signal.SIGINT, 120, before=no_checkpoint_yet)   # past prefill
    assert rc == 130, out
    manifest, state, replay = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    at = manifest["step"]
    assert f"interrupted: checkpoint written at env step {at}" in out
    assert 120 <= at < STEPS and state["counters"]["env_steps"] == at == int(replay["total"])
    assert state["counters"]["updates"] == (at - PREFILL) * RATIO // BATCH
    result = cli(train_args(logdir, steps=at + 40, extra=["--checkpoint-every", "0", "--eval-every", "0"]))
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"resumed from {logdir / 'checkpoints' / f'ckpt-{at:09d}'} at env step {at}" in result.stdout + result.stderr
    fmanifest, fstate, _ = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    assert fmanifest["step"] == fstate["counters"]["env_steps"] == at + 40
