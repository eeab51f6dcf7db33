"""benchmarks/agent_update.py's floor: the FLOP count of an update and the GEMM speed it is set against."""

from __future__ import annotations

import pytest
import torch
from training_helpers import load_benchmark

agent_update = load_benchmark("agent_update")


class MatmulTrainer:
    """Stands in for an agent: one (m x k) @ (k x n) forward and its backward."""

    def __init__(self, m: int, k: int, n: int):
        self.a = torch.randn(m, k, requires_grad=True)
        self.b = torch.randn(k, n)

    def train(self, batch) -> None:
        (self.a @ self.b).sum().backward()


def test_update_gflop_counts_forward_and_backward_matmuls():
    m, k, n = 64, 32, 16
    forward = 2 * m * k * n
    # backward: d(a) = grad @ b.T, the same size again; b needs no gradient
    assert agent_update.update_gflop(MatmulTrainer(m, k, n), None) == pytest.approx(2 * forward / 1e9)


def test_update_gflop_of_an_agent_is_positive_and_repeatable():
    import dataclasses

    import gymnasium as gym
    import numpy as np

    from cpp_mujoco.training.config import agent_config

    torch.manual_seed(0)
    cfg = dataclasses.replace(agent_config("debug"), device="cpu")
    obs = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
                           "inventory": gym.spaces.Box(0, np.inf, (8,), np.float32)})
    agent = agent_update.build_agent("dreamerv3", obs, gym.spaces.Discrete(12), cfg)
    batch = agent_update.make_batch("dreamerv3", agent, cfg.batch_size, cfg.batch_length, np.random.default_rng(0))
    first, second = agent_update.update_gflop(agent, batch), agent_update.update_gflop(agent, batch)
    assert first > 0.5 and first == pytest.approx(second)   # the same shapes: the same count


def test_gemm_floor_is_a_speed():
    assert agent_update.gemm_floor("float32", n=128, reps=2) > 0
