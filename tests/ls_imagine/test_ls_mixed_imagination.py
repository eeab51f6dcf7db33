"""LS-Imagine's training imagination as its code does it (cpp_mujoco/ls_imagine/mixed_imagination.py
module docstring): the stochastic jump rule (jump_prob), zoomed starts and branched sequences, with
each extra trajectory's conditioning and c_0 taken from its source step. Head outputs are forced
(`forced_heads`) so that where the rule holds is known exactly."""

import contextlib
import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import ls_batches
import torch

from cpp_mujoco.ls_imagine.parts import ls_imagine_agent
from cpp_mujoco.ls_imagine.long_term import ZoomedPosterior
from cpp_mujoco.ls_imagine.mixed_imagination import BATCH_START, BRANCH, ZOOMED_START, mixed_imagine
from cpp_mujoco.training.config import agent_config

SIZE, B, T, A, H = 16, 2, 8, 12, 5
WM_COND, AC_COND = 3, 5
N = B * T


@pytest.fixture(scope="module")
def agent(one_torch_thread):
    cfg = dataclasses.replace(agent_config("debug"), device="cpu")
    cfg = dataclasses.replace(
        cfg, world_model=dataclasses.replace(cfg.world_model, rssm=dataclasses.replace(cfg.world_model.rssm,
                                                                                       cond_dim=WM_COND)),
        behavior=dataclasses.replace(cfg.behavior, horizon=H, cond_dim=AC_COND))
    space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)})
    return ls_imagine_agent(space, gym.spaces.Discrete(A), cfg)


def batch(seed: int = 0) -> dict[str, np.ndarray]:
    out = ls_batches.ls_batch(B, T, SIZE, A, seed, jump_rate=0.4, wm_cond=WM_COND, ac_cond=AC_COND, inventory=0)
    out["entropy_scale"] = np.random.default_rng(seed + 1).uniform(0.4, 1.6, (B, T)).astype(np.float32)
    out["is_terminal"][0, 3] = out["is_terminal"][1, 6] = True  # c_0 = 0 there
    return out


def indicator_of(feat: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
    """The forced jump indicator of a state: a function of its first feature and its phase only,
    elementwise, so a state gets the same value however many states share the call. Phase 0 never
    passes 0.5, so some sequences never jump or branch."""
    return torch.sigmoid(8.0 * feat[..., 0]) * torch.where(cond[..., 0] > 0, 0.5, 1.0)


def indicator_along(feat, data, rows) -> torch.Tensor:
    """indicator_of the states feat (M, L, F) of trajectories whose source steps are `rows` (M,)."""
    return indicator_of(feat, flat(data, "wm_cond")[rows][:, None])


@contextlib.contextmanager
def forced_heads(agent, **changes):
    """P_jump = indicator_of(f), P_end = 0, and the agent's LS config with `changes`."""
    wm, imagination = agent.wm, agent.parts.imagination
    ls = imagination.ls
    wm.jump_prob = indicator_of
    wm.continue_prob = lambda feat, cond=None: torch.ones(feat.shape[:-1])
    imagination.ls = dataclasses.replace(ls, **changes)
    try:
        yield
    finally:
        del wm.jump_prob, wm.continue_prob  # back to the class's methods
        imagination.ls = ls


def posteriors(agent, seed: int = 0):
    """(preprocessed batch, posteriors (B, T)), as `train` hands them to imagination."""
    data = agent.wm.preprocess(agent.to_torch(batch(seed)))
    with torch.no_grad():
        _, post, _ = agent.wm.loss(data)
    return data, post


def imagine(agent, data, post, zoomed: ZoomedPosterior | None = None, seed: int = 0, **changes):
    agent.wm.last_zoomed = zoomed
    with forced_heads(agent, **changes):
        torch.manual_seed(seed)
        return agent._imagine_for_training(post, data)


def flat(data, key):
    return data[key].reshape(N, -1).float()


def test_jump_prob_zero_never_jumps_one_jumps_exactly_where_the_indicator_passes(agent):
    data, post = posteriors(agent)
    never = imagine(agent, data, post, jump_prob=0.0, zoomed_starts=False, branch_sequences=False)
    assert never.feat.shape[0] == N and not never.is_jump.any()
    always = imagine(agent, data, post, jump_prob=1.0, zoomed_starts=False, branch_sequences=False)
    expected = indicator_along(always.feat[:, :-1], data, torch.arange(N)) > 0.5  # the rule on each s_t
    assert expected.any() and not expected.all()
    assert torch.equal(always.is_jump, expected)
    assert torch.all(always.delta[~expected] == 1) and torch.all(always.long_return[~expected] == 0)


def test_jump_prob_07_jumps_about_70_percent_of_eligible_steps(agent):
    """LS-Imagine's draw: P_jump (1 - P_end) > 0.5 is necessary, and then 70 % of such steps jump."""
    wm, n = agent.wm, 4000
    p_jump = torch.linspace(0.0, 1.0, n)  # per start, constant along the horizon; P_end = 0
    cond = torch.eye(WM_COND)[torch.zeros(n, dtype=torch.long)]
    policy = lambda s: torch.nn.functional.one_hot(torch.zeros(n, dtype=torch.long), A).float()  # noqa: E731
    with forced_heads(agent):
        wm.jump_prob = lambda feat, cond=None: p_jump
        torch.manual_seed(0)
        out = mixed_imagine(wm, wm.rssm.initial(n, cond), policy, H, cond, 0.5, 0.7)
    eligible = (p_jump > 0.5)[:, None].expand(-1, H)
    assert not out["is_jump"][~eligible].any()
    rate = out["is_jump"][eligible].float().mean().item()
    assert abs(rate - 0.7) < 0.02, rate  # ~10^4 eligible steps: 4.4 binomial standard deviations


def test_zoomed_starts_join_with_their_source_steps_conditioning_and_c0(agent):
    data, post = posteriors(agent)
    rows = torch.tensor([3, 3, 10, 14])  # step (0, 3) is terminal: its c_0 is 0
    r = rows.shape[0]
    torch.manual_seed(1)
    zoomed = ZoomedPosterior(post.map(lambda x: x.reshape(N, *x.shape[2:])[torch.randperm(N)[:r]]), rows)
    traj = imagine(agent, data, post, zoomed, jump_prob=0.0, branch_sequences=False)
    assert traj.feat.shape[:2] == (N + r, H + 1)
    assert torch.equal(traj.origin, torch.tensor([BATCH_START] * N + [ZOOMED_START] * r))
    torch.testing.assert_close(traj.feat[N:, 0], zoomed.latent.feat())  # they start at s'_t
    torch.testing.assert_close(traj.cond[N:], flat(data, "ac_cond")[rows])
    torch.testing.assert_close(traj.entropy_scale[N:], flat(data, "entropy_scale")[rows, 0])
    torch.testing.assert_close(traj.cont[N:, 0], data["cont"].reshape(N)[rows])
    assert traj.cont[N, 0] == 0 and traj.cont[N + 2, 0] == 1
    # wm_cond of the source step: the rewards are predicted under it.
    cond = flat(data, "wm_cond")[rows][:, None].expand(-1, H, -1)
    torch.testing.assert_close(traj.reward[N:], agent.wm.imagined_reward(traj.feat[N:, 1:], cond))
    # The batch starts are untouched by the extra ones, and the switch turns them off.
    assert torch.equal(traj.cond[:N], flat(data, "ac_cond"))
    assert imagine(agent, data, post, zoomed, jump_prob=0.0, zoomed_starts=False,
                   branch_sequences=False).feat.shape[0] == N


def test_each_sequence_branches_at_most_once_at_its_argmax_where_the_rule_holds(agent):
    data, post = posteriors(agent)
    landed_from = []
    long_step = agent.wm.long_step

    def recording_long_step(state, cond=None, sample=True):
        landed_from.append(state.feat())
        return long_step(state, cond, sample)

    agent.wm.long_step = recording_long_step
    try:
        traj = imagine(agent, data, post, jump_prob=1.0, zoomed_starts=False)
        no_branch = imagine(agent, data, post, jump_prob=0.0, zoomed_starts=False)
    finally:
        del agent.wm.long_step
    mixed = traj.feat[:N]
    best, at = indicator_along(mixed, data, torch.arange(N)).max(1)  # highest P_jump (1 - P_end)
    eligible = best > 0.5
    assert eligible.any() and not eligible.all()
    branches = traj.origin == BRANCH
    y = int(branches.sum())
    assert y == int(eligible.sum()) and traj.feat.shape[0] == N + y
    assert not no_branch.origin.eq(BRANCH).any() and no_branch.feat.shape[0] == N
    # Source of each branch: the batch start whose (distinct) ac_cond it carries; at most one each.
    match = (traj.cond[branches][:, None] == flat(data, "ac_cond")[None]).all(-1)  # (Y, N)
    assert torch.all(match.sum(1) == 1)
    source = match.float().argmax(1)
    assert torch.equal(source, torch.nonzero(eligible).squeeze(-1))  # ordered, each once
    # The branch's long-term transition started from that sequence's argmax state (the last
    # long_step call is the branches'), then one ordinary step and H more, all ordinary.
    torch.testing.assert_close(landed_from[-1], mixed[source, at[source]])
    assert traj.feat.shape[1] == H + 1
    assert torch.all(traj.delta[branches] == 1) and torch.all(traj.long_return[branches] == 0)
    assert not traj.is_jump[branches].any()
    assert torch.all(traj.cont[branches, 0] == 1)  # weights start at 1, even from a terminal step
    torch.testing.assert_close(traj.entropy_scale[branches], flat(data, "entropy_scale")[source, 0])
    cond = flat(data, "wm_cond")[source][:, None].expand(-1, H, -1)
    torch.testing.assert_close(traj.reward[branches], agent.wm.imagined_reward(traj.feat[branches, 1:], cond))
    # With the draw (jump_prob 0.7), only eligible sequences branch, still once each.
    drawn = imagine(agent, data, post, seed=3, jump_prob=0.7, zoomed_starts=False)
    match = (drawn.cond[drawn.origin == BRANCH][:, None] == flat(data, "ac_cond")[None]).all(-1)
    assert torch.all(match.sum(1) == 1) and torch.all(match.sum(0) <= 1)
    assert torch.all(eligible[match.float().argmax(1)])


def test_one_update_with_all_three_on(agent):
    """agent.train: the world model's zoomed posteriors start imagination, jumps are drawn and
    sequences branch, and the update's metrics count them."""
    ls = agent.parts.imagination.ls
    assert (ls.jump_prob, ls.zoomed_starts, ls.branch_sequences) \
        == (0.7, True, True)  # LS-Imagine's defaults
    data = batch(1)
    wm = agent.wm
    # Heads forced as above (the untrained jump head would rarely pass 0.5); training is untouched.
    wm.jump_prob = indicator_of
    wm.continue_prob = lambda feat, cond=None: torch.ones(feat.shape[:-1])
    try:
        torch.manual_seed(0)
        metrics = agent.train(data)
    finally:
        del wm.jump_prob, wm.continue_prob
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert metrics["imagine/zoomed_starts"] == data["zoom_mask"].sum() > 0
    assert metrics["imagine/branches"] > 0
    assert 0 < metrics["imagine/jump_rate"] < 1
