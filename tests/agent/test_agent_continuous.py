"""Continuous actions: the BoundedNormal actor, an Agent on a [-1, 1] Box (interface, checkpoint,
learning), and the agents that refuse one (LS-Imagine and CPP act in Discrete spaces only)."""

import dataclasses
import io
import time

import gymnasium as gym
import numpy as np
import pytest
import torch
from agent_synthetic import ColourTask
from test_agent_learning import fast_config

from cpp_mujoco.agent import Agent
from cpp_mujoco.agent.distributions import BoundedNormal
from cpp_mujoco.training.config import agent_config

B, T, A, SIZE = 3, 6, 2, 16


def test_bounded_normal_matches_torch_normal_summed_over_the_last_axis():
    torch.manual_seed(0)
    raw = 3 * torch.randn(4, 5, 2 * A, dtype=torch.float64)
    dist = BoundedNormal(raw, min_std=0.1, max_std=1.0)
    m, s = raw.chunk(2, -1)
    std = 0.9 * torch.sigmoid(s + 2.0) + 0.1
    reference = torch.distributions.Normal(torch.tanh(m), std)
    x = torch.randn(4, 5, A, dtype=torch.float64)
    torch.testing.assert_close(dist.log_prob(x), reference.log_prob(x).sum(-1))
    torch.testing.assert_close(dist.entropy(), reference.entropy().sum(-1))
    torch.testing.assert_close(dist.mode(), torch.tanh(m))
    torch.testing.assert_close(dist.mean, torch.tanh(m))
    torch.testing.assert_close(dist.std, std)
    assert dist.log_prob(x).shape == dist.entropy().shape == (4, 5)
    sample = BoundedNormal(raw.requires_grad_(), 0.1, 1.0).sample()
    assert sample.shape == (4, 5, A) and not sample.requires_grad   # REINFORCE: samples carry no gradient


def test_bounded_normal_std_stays_within_its_bounds_and_starts_broad():
    s = torch.tensor([-1e4, -50.0, -5.0, 0.0, 5.0, 50.0, 1e4])
    raw = torch.stack([torch.zeros_like(s), s], -1)            # A = 1: [m, s]
    std = BoundedNormal(raw, min_std=0.2, max_std=0.7).std[:, 0]
    assert torch.all(std >= 0.2) and torch.all(std <= 0.7)
    assert std[0] == pytest.approx(0.2) and std[-1] == pytest.approx(0.7)
    assert torch.all(std[1:] >= std[:-1])                      # monotone in s
    assert float(std[3]) == pytest.approx(0.2 + 0.5 * torch.sigmoid(torch.tensor(2.0)).item())  # s = 0: near max
    mean = BoundedNormal(torch.tensor([[-1e3, 0.0], [1e3, 0.0]]), 0.1, 1.0).mode()
    assert torch.all(mean.abs() <= 1.0)                         # tanh bounds the mean
    samples = BoundedNormal(torch.zeros(20000, 2), 0.1, 1.0).sample()
    expected = 0.9 * torch.sigmoid(torch.tensor(2.0)).item() + 0.1
    assert float(samples.std()) == pytest.approx(expected, rel=0.03) and abs(float(samples.mean())) < 0.03


def spaces():
    obs = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8),
                           "inventory": gym.spaces.Box(0, np.inf, (4,), np.float32)})
    return obs, gym.spaces.Box(-1.0, 1.0, (A,), np.float32)


def random_batch(rng):
    batch = {"rgb": rng.integers(0, 256, (B, T, SIZE, SIZE, 3), dtype=np.uint8),
             "inventory": rng.random((B, T, 4), dtype=np.float32),
             "action": rng.uniform(-1, 1, (B, T, A)).astype(np.float32),
             "reward": rng.random((B, T), dtype=np.float32),
             "is_first": np.zeros((B, T), bool), "is_terminal": np.zeros((B, T), bool)}
    batch["is_first"][:, 0] = True
    batch["action"][:, 0] = 0.0
    batch["is_terminal"][0, -1] = True
    return batch


def first_obs(batch, t=0):
    return {"rgb": batch["rgb"][:, t], "inventory": batch["inventory"][:, t], "is_first": batch["is_first"][:, t]}


def test_agent_on_a_box_acts_trains_and_round_trips():
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    agent = Agent(obs_space, act_space, agent_config("debug"))
    assert agent.behavior.continuous and agent.wm.continuous and agent.wm.rssm.action_dim == A
    rng = np.random.default_rng(0)
    batch = random_batch(rng)
    action, state, info = agent.policy(first_obs(batch), None, predict=True)
    assert action.shape == (B, A) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0) and "action_probs" not in info
    assert info["prior_reward"].shape == (B,) and info["embed"].shape[0] == B
    assert state.action.shape == (B, A) and torch.all(state.action.abs() <= 1.0)
    action, state, _ = agent.policy(first_obs(batch, 1), state, mode="mode")
    assert action.shape == (B, A) and np.all(np.abs(action) <= 1.0)
    imagined = agent.imagine(state, horizon=4)
    assert imagined["action"].shape == (B, 4, A) and torch.all(torch.as_tensor(imagined["action"]).abs() <= 1.0)
    assert imagined["reward"].shape == (B, 4)
    # The broad initial std (~0.9) sends many samples past the bounds: all of them are clipped.
    many, _, _ = agent.policy({k: np.repeat(v, 50, 0) for k, v in first_obs(batch).items()}, None)
    assert many.shape == (50 * B, A) and np.abs(many).max() == 1.0

    metrics = agent.train(batch)
    assert metrics and all(np.isfinite(v) for v in metrics.values())
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    buffer.seek(0)
    clone = Agent(obs_space, act_space, dataclasses.replace(agent_config("debug"), seed=1))
    clone.load_state_dict(torch.load(buffer))
    obs = first_obs(random_batch(np.random.default_rng(1)))
    torch.manual_seed(7)   # the posterior's latent is sampled even for the mode action
    mine, _, _ = agent.policy(obs, None, mode="mode")
    torch.manual_seed(7)
    theirs, _, _ = clone.policy(obs, None, mode="mode")
    np.testing.assert_array_equal(mine, theirs)
    # A Discrete agent's checkpoint does not fit (the actor outputs 2 A numbers here, not A).
    discrete = Agent(obs_space, gym.spaces.Discrete(A), agent_config("debug"))
    with pytest.raises((ValueError, RuntimeError)):
        discrete.load_state_dict(agent.state_dict())


def test_extra_world_model_actions_need_a_discrete_space():
    cfg = agent_config("debug")
    wm = dataclasses.replace(cfg.world_model, rssm=dataclasses.replace(cfg.world_model.rssm, extra_actions=1))
    obs_space, act_space = spaces()
    with pytest.raises(ValueError, match="extra_actions.*Discrete"):
        Agent(obs_space, act_space, dataclasses.replace(cfg, world_model=wm))


def test_a_box_outside_minus_one_one_is_refused_with_the_fix():
    obs_space, _ = spaces()
    with pytest.raises(ValueError, match="RescaleAction"):
        Agent(obs_space, gym.spaces.Box(-2.0, 2.0, (A,), np.float32), agent_config("debug"))


def mean_reward(env, act) -> float:
    obs, state, rewards, done = env.reset(), None, [], False
    while not done:
        action, state = act(obs, state)
        obs, reward, done = env.step(action)
        rewards.append(reward.mean())
    return float(np.mean(rewards))


def test_actor_solves_continuous_colour_task():
    """Reward 1 - |a - target(colour)|, targets -0.6, 0, 0.6: random actions earn 0.38, the best
    colour-blind action 0.6, the bang-bang policy (-1, 0, 1 by colour) 0.73, the targets 1."""
    torch.set_num_threads(1)
    start = time.perf_counter()
    env = ColourTask(num_envs=16, n=3, size=16, length=10, seed=0, continuous=True)
    # The world model's lr is above the discrete colour test's (3e-3): its reward head must resolve
    # where in [-1, 1] the reward peaks before the actor has anything to climb (~200 updates here).
    agent = Agent(env.observation_space, env.action_space, fast_config(wm_lr=1e-2, ac_lr=1e-3))
    rng = np.random.default_rng(0)
    replay = env.collect(lambda obs: env.random_action(rng), episodes=8)   # uniform random data
    assert replay["action"].shape == (128, 11, 1) and replay["action"].dtype == np.float32
    assert not replay["action"][:, 0].any()
    for _ in range(300):
        index = rng.integers(0, len(replay["rgb"]), 16)
        metrics = agent.train({k: v[index] for k, v in replay.items()})
    assert all(np.isfinite(v) for v in metrics.values())

    test_env = ColourTask(num_envs=64, n=3, size=16, length=10, seed=1, continuous=True)
    random_rng = np.random.default_rng(2)
    chance = mean_reward(test_env, lambda obs, state: (test_env.random_action(random_rng), None))
    trained = mean_reward(test_env, lambda obs, state: agent.policy(obs, state, mode="mode")[:2])
    print(f"continuous colour task mean reward {trained:.3f} (random {chance:.3f}, best constant 0.6, "
          f"bang-bang 0.733) in {time.perf_counter() - start:.1f} s")
    assert chance < 0.45
    assert trained > 0.78   # seeds 0-3 measured 0.82-0.87 after 300 updates


@pytest.mark.parametrize("agent_name", ["ls_imagine", "dreamerv3", "cpp", "cpp_no_umpr"])
def test_variant_agents_refuse_a_box(agent_name):
    """LS-Imagine, CPP and DreamerV3 with the intrinsic head (`intrinsic_agent`) act in the
    foragers' Discrete spaces; a Box is refused before anything is built. (The core Agent above,
    plain DreamerV3 with no ls_imagine section, is what trains continuous actions.)"""
    from cpp_mujoco.cpp.conditioning import cpp_agent
    from cpp_mujoco.ls_imagine.parts import intrinsic_agent, ls_imagine_agent, require_discrete

    make = {"ls_imagine": ls_imagine_agent, "dreamerv3": intrinsic_agent}.get(
        agent_name, lambda *a: cpp_agent(*a, agent_name=agent_name))
    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)})
    box = gym.spaces.Box(-1.0, 1.0, (A,), np.float32)
    with pytest.raises(ValueError, match=f"the {agent_name} agent needs a Discrete action space.*plain dreamerv3"):
        make(obs_space, box, agent_config("debug"))
    require_discrete(agent_name, gym.spaces.Discrete(3))   # no error
