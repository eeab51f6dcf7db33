"""benchmarks/reward_learning.py: the windows it reads, and its refusal without a reward."""

import pytest
from test_training_replay import SPEC, fill
from training_helpers import load_benchmark

from cpp_mujoco.training.replay import Replay


def test_probe_windows_end_at_each_rewarded_step_then_sample_uniformly():
    bench = load_benchmark("reward_learning")
    replay = Replay(SPEC, capacity=60, num_envs=2, length=8, seed=0, rewarded_fraction=0.25)
    fill(replay, 100, 2)                                  # global steps 70-99 kept per stream
    for t in (72, 85, 99):                                # 72 is too close to the oldest step for a full window
        replay.data["reward"][1, t % replay.cap] = 1.0
    state = replay.rng.bit_generator.state
    batch, rewarded = bench.probe_batch(replay, 8, uniform=5, seed=1)
    assert batch["obs"].shape == (7, 8, 2) and rewarded.shape == (7, 8)
    assert sorted(batch["obs"][:2, -1, 0].tolist()) == [85, 99] and rewarded[:2, -1].all() and rewarded[:2].sum() == 2
    assert "loss_mask" not in batch and replay.rewarded_fraction == 0.25
    assert replay.rng.bit_generator.state == state        # the training sampler's stream is left alone


def test_it_refuses_a_replay_without_a_reward(tiny_run):
    bench = load_benchmark("reward_learning")
    newest = sorted((tiny_run[0] / "checkpoints").glob("ckpt-*"))[-1]
    with pytest.raises(SystemExit, match="no rewarded step"):
        bench.main(["--checkpoint", str(newest), "--updates", "1", "--modes", "uniform", "--out", "/dev/null/x"])
