"""CPP agent: φ reaches the prior, reward heads and decoder (Eq. 11); [φ, c] conditions the
actor-critic (Eq. 14); entropy_scale multiplies the entropy coefficient (Eq. 2); imagination jumps by
LS-Imagine's rule, not at the stored θ_t (Eq. 12 is data collection's); ablation configs."""

import copy
import dataclasses

import gymnasium as gym
import ls_batches
import numpy as np
import pytest
import torch

from cognition_configs import CPP_NAMES, cognition

from cpp_mujoco.agent import Agent
from cpp_mujoco.cpp.acting import THETA_KEY
from cpp_mujoco.cpp.conditioning import cpp_agent
from cpp_mujoco.ls_imagine.observer import MAPS_KEY
from cpp_mujoco.cpp.memory import context_dim
from cpp_mujoco.training.config import agent_config

SIZE, B, T, A = 16, 2, 8, 12


def space() -> gym.spaces.Dict:
    return gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)})


def config():
    cfg = dataclasses.replace(agent_config("debug"), device="cpu")
    return dataclasses.replace(cfg, behavior=dataclasses.replace(cfg.behavior, horizon=5))


@pytest.fixture(scope="module")
def agent() -> Agent:
    return cpp_agent(space(), gym.spaces.Discrete(A), config())


def batch(agent, seed: int = 0, scale: float | None = None) -> dict[str, np.ndarray]:
    out = ls_batches.ls_batch(B, T, SIZE, A, seed, jump_rate=0.3, wm_cond=3, ac_cond=agent.config.behavior.cond_dim,
                              inventory=0)
    out[THETA_KEY] = np.random.default_rng(seed + 1).uniform(0.25, 0.8, (B, T)).astype(np.float32)
    if scale is not None:
        out["entropy_scale"] = np.full((B, T), scale, np.float32)
    return out


def test_config_dims(agent):
    cfg = agent.config
    assert cfg.world_model.rssm.cond_dim == 3
    conditioned = {h.name for h in cfg.world_model.heads if h.conditioned}
    assert {"reward", "intrinsic"} <= conditioned
    assert agent.parts.identity["cpp"]["context_dim"] == context_dim(A) == 2 * A + 8   # fixed: not the embedding size
    assert cfg.behavior.cond_dim == 3 + context_dim(A)
    assert agent.parts.identity["agent"] == "cpp"
    assert agent.fields["ac_cond"] == ((cfg.behavior.cond_dim,), np.float32) and agent.fields["wm_cond"][0] == (3,)


def test_wm_cond_reaches_prior_reward_heads_and_decoder(agent):
    wm = agent.wm
    n = 4
    latent = wm.rssm.initial(n, torch.eye(3)[torch.zeros(n, dtype=torch.long)])
    action = torch.zeros(n, wm.rssm.action_dim)
    action[:, 0] = 1
    cond = torch.eye(3)[torch.tensor([0, 1, 2, 0])].requires_grad_(True)
    prior = wm.rssm.img_step(latent, action, cond, sample=False)
    feat = prior.feat()
    grad_prior, = torch.autograd.grad(feat.sum(), cond, retain_graph=True)
    assert grad_prior.abs().sum() > 0   # Eq. 11: φ enters the prior
    wm = copy.deepcopy(wm)   # reward heads are zero-initialised: give them random weights
    torch.manual_seed(0)
    with torch.no_grad():
        for p in wm.parameters():
            p.add_(0.1 * torch.randn_like(p))
    for name in ("reward", "intrinsic"):
        assert wm.head_input(name, feat.detach(), cond).shape[-1] == wm.feat_dim + 3
        f = feat.detach()
        out = wm.head_dist(name, wm.head_input(name, f, cond)).mean
        g, = torch.autograd.grad(out.sum(), cond)
        assert g.abs().sum() > 0, name
    # Output change: two phases, same feature -> different reward prediction and decoding.
    f = feat.detach()[:1].expand(3, -1)
    phases = torch.eye(3)
    reward = wm.imagined_reward(f, phases)
    assert not torch.allclose(reward[0], reward[1]) or not torch.allclose(reward[1], reward[2])
    dec = wm.decode(f, phases)["rgb"]
    mean = dec.mean if isinstance(getattr(dec, "mean", None), torch.Tensor) else dec.mode()
    assert not torch.allclose(mean[0], mean[1])


def test_entropy_scale_multiplies_entropy_coefficient(agent):
    data = agent.wm.preprocess(agent.to_torch(batch(agent, scale=2.0)))
    with torch.no_grad():
        _, post, _ = agent.wm.loss(data)
    torch.manual_seed(0)
    traj = agent._imagine_for_training(post, data)
    n = traj.feat.shape[0]   # B * T batch starts, plus zoomed starts and branches, each with its step's
    assert n >= B * T and traj.entropy_scale.shape == (n,) and (traj.entropy_scale == 2).all()

    def actor_loss(scale):
        t = dataclasses.replace(traj, entropy_scale=None if scale is None else torch.full((n,), float(scale)))
        return copy.deepcopy(agent.behavior).loss(t)[0].item()

    l0, l1, l2, ldef = actor_loss(0.0), actor_loss(1.0), actor_loss(2.0), actor_loss(None)
    assert abs(l1 - ldef) < 1e-6                # scale 1 == the core's coefficient
    assert abs((l2 - l0) - 2 * (l1 - l0)) < 1e-5  # linear in the scale
    assert l2 < l0                                # the entropy bonus lowers the loss


def test_imagination_ignores_the_stored_theta(agent):
    """Eq. 12 is applied while acting (the acting step's jump flag at θ_t gates the jump labels); the
    jump head learned from those labels, so imagination thresholds P_jump (1 - P_end) at
    LS-Imagine's 0.5, whatever θ_t the batch stores (θ_t stays in replay for the viewer)."""
    assert THETA_KEY in agent.fields and agent.parts.imagination.ls.jump_threshold == 0.5
    data = agent.wm.preprocess(agent.to_torch(batch(agent)))
    with torch.no_grad():
        _, post, _ = agent.wm.loss(data)
    agent = copy.deepcopy(agent)
    # P_jump (1 - P_end) = 0.3 at every state: below 0.5, above a low θ_t.
    agent.wm.jump_prob = lambda feat, cond=None: torch.full(feat.shape[:-1], 0.3)
    agent.wm.continue_prob = lambda feat, cond=None: torch.ones(feat.shape[:-1])
    runs = []
    for theta in (0.1, 0.9, None):   # a low, a high and no stored θ_t
        d = {k: v for k, v in data.items() if k != THETA_KEY}
        if theta is not None:
            d[THETA_KEY] = torch.full((B, T), theta)
        torch.manual_seed(0)
        runs.append(agent._imagine_for_training(post, d))
        assert not runs[-1].is_jump.any(), theta   # 0.3 < 0.5: no jump, even where θ_t = 0.1
        torch.testing.assert_close(runs[-1].feat, runs[0].feat)


def test_trains_with_conditioning(agent):
    metrics = agent.train(batch(agent, seed=1, scale=1.6))
    assert all(np.isfinite(v) for v in metrics.values())


def test_ablation_configs():
    cfgs = {name: cognition(name) for name in CPP_NAMES}
    full = cfgs["cpp"]
    assert full.phase.fixed_phase in (None, "") and full.memory.enabled and full.regulator.modulate
    assert cfgs["cpp_no_pacc"].phase.fixed_phase == "approach"
    assert cfgs["cpp_no_pacc"].memory.enabled and cfgs["cpp_no_pacc"].regulator.modulate
    assert not cfgs["cpp_no_dmis"].memory.enabled and not cfgs["cpp_no_dmis"].phase.use_memory_term
    assert cfgs["cpp_no_dmis"].regulator.modulate and cfgs["cpp_no_dmis"].phase.fixed_phase == full.phase.fixed_phase
    assert not cfgs["cpp_no_umpr"].regulator.modulate and cfgs["cpp_no_umpr"].memory.enabled
    # Every ablation agent builds with the same networks as cpp and keeps its name.
    for name in CPP_NAMES[1:]:
        a = cpp_agent(space(), gym.spaces.Discrete(A), config(), agent_name=name)
        assert a.parts.identity["agent"] == name and a.config == cpp_agent(space(), gym.spaces.Discrete(A), config()).config


def test_prior_reward_is_the_extrinsic_head_only(agent):
    """Eqs. 19 / 23 compare r̂ with the env's extrinsic reward: the intrinsic head must not enter it."""
    agent = copy.deepcopy(agent)
    data = batch(agent)
    obs = {"rgb": data["rgb"][:, 0], "affordance": data["affordance"][:, 0], "is_first": data["is_first"][:, 0],
           "action": np.zeros(B, np.int64), "reward": np.zeros(B, np.float32),
           MAPS_KEY: data["affordance"][:, 0, ..., 0] / 255.0}
    torch.manual_seed(0)
    with torch.no_grad():                            # heads are zero-initialised: make both predict
        for name in ("reward", "intrinsic"):
            for p in agent.wm.heads[name].parameters():
                p.add_(0.5 * torch.randn_like(p))
    torch.manual_seed(1)                             # the same latent samples in both calls
    _, _, before = agent.policy(obs, agent.start(B, agent.conditioner.fork(B)), mode="mode")
    with torch.no_grad():
        for p in agent.wm.heads["intrinsic"].parameters():
            p.add_(1.0)
    torch.manual_seed(1)
    _, _, after = agent.policy(obs, agent.start(B, agent.conditioner.fork(B)), mode="mode")
    assert np.abs(before["prior_reward"]).max() > 1e-3
    np.testing.assert_allclose(after["prior_reward"], before["prior_reward"], rtol=1e-6)
