"""Equation-level tests of LS-Imagine's Δ-aware lambda return and jump-step actor masking."""

import pytest
import torch

from cpp_mujoco.agent import lambda_return
from cpp_mujoco.agent.config import BehaviorConfig, MLPConfig
from cpp_mujoco.ls_imagine.mixed_imagination import (
    LSActorCritic,
    LSTrajectory,
    decide_jump,
    delta_lambda_return,
    geometric_sum,
)

GAMMA, LAM = 0.9, 0.5
REWARD = torch.tensor([[1.0, 2.0]], dtype=torch.float64)
VALUE = torch.tensor([[0.5, 1.0, 3.0]], dtype=torch.float64)
CONT = torch.tensor([[1.0, 0.8, 0.6]], dtype=torch.float64)


def _ret(delta, g, end="arrival"):
    return delta_lambda_return(REWARD, VALUE, CONT, torch.tensor([delta], dtype=torch.float64),
                               torch.tensor([g], dtype=torch.float64), GAMMA, LAM, end=end)


def test_hand_computed_without_jump():
    # R_1 = r_2 + g c_2 v_2 = 2 + 0.9 * 0.6 * 3 = 3.62
    # R_0 = r_1 + g c_1 ((1 - lam) v_1 + lam R_1) = 1 + 0.9 * 0.8 * (0.5 + 1.81) = 2.6632
    torch.testing.assert_close(_ret([1.0, 1.0], [0.0, 0.0]), torch.tensor([[2.6632, 3.62]], dtype=torch.float64))


def test_hand_computed_with_jump():
    # Jump at t = 0 with Δ = 3 and G = 0.5 (mean of the 2 inner rewards): Ĝ = 0.5 (1 + 0.9) = 0.95.
    # R_0 = g^2 r_1 + Ĝ + g^3 c_1 ((1 - lam) v_1 + lam R_1) = 0.81 + 0.95 + 0.729 * 0.8 * 2.31 = 3.107192
    torch.testing.assert_close(_ret([3.0, 1.0], [0.5, 0.0]), torch.tensor([[3.107192, 3.62]], dtype=torch.float64))


def test_hand_computed_design_literal_form():
    # "start": R_t = c_t [g^(Δ-1) r + Ĝ + g^Δ ((1 - lam) v + lam R)]
    # R_1 = 0.8 (2 + 0.9 * 3) = 3.76;  R_0 = 1 * (0.81 + 0.95 + 0.729 (0.5 + 1.88)) = 3.49502
    torch.testing.assert_close(_ret([3.0, 1.0], [0.5, 0.0], end="start"),
                               torch.tensor([[3.49502, 3.76]], dtype=torch.float64))


def test_reduces_to_plain_lambda_return():
    g = torch.Generator().manual_seed(0)
    n, h = 7, 15
    reward = torch.randn(n, h, generator=g, dtype=torch.float64)
    value = torch.randn(n, h + 1, generator=g, dtype=torch.float64)
    cont = torch.rand(n, h + 1, generator=g, dtype=torch.float64)
    ones, zeros = torch.ones(n, h, dtype=torch.float64), torch.zeros(n, h, dtype=torch.float64)
    plain = lambda_return(reward, value, 0.997 * cont[:, 1:], 0.95)
    torch.testing.assert_close(delta_lambda_return(reward, value, cont, ones, zeros, 0.997, 0.95), plain)
    # Without episode ends the literal form (end="start") agrees as well.
    full = torch.ones_like(cont)
    torch.testing.assert_close(delta_lambda_return(reward, value, full, ones, zeros, 0.997, 0.95, end="start"),
                               lambda_return(reward, value, 0.997 * full[:, 1:], 0.95))


def test_geometric_sum_turns_mean_into_sum():
    n = torch.tensor([0.0, 1.0, 2.0, 5.0])
    torch.testing.assert_close(geometric_sum(0.5, n), torch.tensor([0.0, 1.0, 1.5, 1.9375]))
    torch.testing.assert_close(geometric_sum(1.0, n), n)


def test_decide_jump_rule():
    p_jump = torch.tensor([1.0, 1.0, 0.9, 0.4, 0.6])
    p_end = torch.tensor([0.5, 0.49, 0.1, 0.0, 0.0])
    assert decide_jump(p_jump, p_end).tolist() == [False, True, True, False, True]
    assert decide_jump(p_jump, p_end, torch.full((5,), 0.55)).tolist() == [False, False, True, False, True]


def test_actor_loss_masks_jump_steps():
    torch.manual_seed(0)
    cfg = BehaviorConfig(actor=MLPConfig(1, 16), critic=MLPConfig(1, 16), horizon=3)
    ac = LSActorCritic(8, 4, cfg, bins=255)
    n, h = 5, 3
    action = torch.nn.functional.one_hot(torch.randint(0, 4, (n, h)), 4).float()
    traj = dict(feat=torch.randn(n, h + 1, 8), action=action, reward=torch.randn(n, h), cont=torch.ones(n, h + 1),
                delta=torch.full((n, h), 2.0), long_return=torch.ones(n, h))
    actor_loss, critic_loss, metrics = ac.loss(LSTrajectory(**traj, is_jump=torch.ones(n, h, dtype=torch.bool)))
    assert actor_loss.item() == 0.0 and critic_loss.item() != 0.0 and metrics["imagine/jump_rate"] == 1.0
    ac.actor.zero_grad()
    actor_loss.backward()
    assert all(p.grad is None or torch.all(p.grad == 0) for p in ac.actor.parameters())
    # Only the non-jump step contributes: changing the action at jump steps leaves the loss unchanged.
    is_jump = torch.tensor([[True, False, True]]).expand(n, h)
    base, _, _ = ac.loss(LSTrajectory(**traj, is_jump=is_jump))
    other = dict(traj, action=torch.roll(action, 1, -1) * torch.tensor([1.0, 0.0, 1.0])[:, None]
                 + action * torch.tensor([0.0, 1.0, 0.0])[:, None])
    assert ac.loss(LSTrajectory(**other, is_jump=is_jump))[0].item() == pytest.approx(base.item(), rel=1e-6)
