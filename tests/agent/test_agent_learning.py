"""Learning tests on synthetic tasks (debug preset, CPU, well under a minute each).

Learning rates are raised above the DreamerV3 recipe so that a few hundred updates suffice."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch
from agent_synthetic import ColourTask, bouncing_square_video, video_batch, video_space

from cpp_mujoco.agent import Agent, AgentConfig
from cpp_mujoco.agent.agent import cpu_has_native_bfloat16
from cpp_mujoco.training.config import agent_config


def fast_config(wm_lr: float, ac_lr: float, precision: str = "float32") -> AgentConfig:
    cfg = agent_config("debug")
    return dataclasses.replace(cfg, precision=precision, wm_opt=dataclasses.replace(cfg.wm_opt, lr=wm_lr),
                               actor_opt=dataclasses.replace(cfg.actor_opt, lr=ac_lr),
                               critic_opt=dataclasses.replace(cfg.critic_opt, lr=ac_lr))


def test_open_loop_video_prediction_beats_copy_last_frame():
    torch.set_num_threads(1)
    agent = Agent(video_space(32), gym.spaces.Discrete(1), fast_config(wm_lr=1e-3, ac_lr=0.0))
    rng = np.random.default_rng(0)
    for _ in range(300):
        batch = agent.wm.preprocess(agent.to_torch(video_batch(bouncing_square_video(rng, 16, 16))))
        agent.train_world_model(batch)

    context, horizon = 6, 8
    videos = bouncing_square_video(np.random.default_rng(123), 64, context + horizon)
    with torch.no_grad():
        data = agent.wm.preprocess(agent.to_torch(video_batch(videos[:, :context])))
        post, _ = agent.wm.rssm.observe(agent.wm.encode(data), agent.wm.action_input(data["action"]), data["is_first"])
        start = post.map(lambda x: x[:, -1])
    imagined = agent.imagine(start, horizon)  # the only action is the dummy one: pure open loop
    prediction = agent.decode(imagined["latent"])["rgb"][:, 1:]
    truth = videos[:, context:] / 255.0

    def mse(x):
        return float(((x - truth) ** 2).mean())

    model = mse(prediction)
    copy_last = mse(np.repeat(videos[:, context - 1:context] / 255.0, horizon, 1))
    blank = mse(np.zeros_like(truth))  # predicting no square at all
    print(f"open-loop MSE: model {model:.4f}, copy-last {copy_last:.4f}, blank {blank:.4f}")
    assert model < 0.6 * copy_last
    assert model < 0.9 * blank


# Where the CPU emulates bfloat16 (no AMX / AVX-512 BF16) the bfloat16 case takes ~160 s on 2 cores,
# 1.6x the float32 one: it runs with `-m slow` there, and in the fast suite where bfloat16 is native.
BF16_CASE = "bfloat16" if cpu_has_native_bfloat16() is not False else pytest.param("bfloat16", marks=pytest.mark.slow)


@pytest.mark.filterwarnings("ignore:precision='bfloat16' on a CPU without native:UserWarning")
@pytest.mark.parametrize("precision", ["float32", BF16_CASE])
def test_actor_solves_colour_task(precision):
    torch.set_num_threads(1)
    env = ColourTask(num_envs=16, n=3, size=16, length=10, seed=0)
    agent = Agent(env.observation_space, env.action_space, fast_config(wm_lr=3e-3, ac_lr=1e-3, precision=precision))
    rng = np.random.default_rng(0)
    replay = env.collect(lambda obs: rng.integers(0, 3, env.num_envs), episodes=8)  # uniform random data
    for _ in range(400):
        index = rng.integers(0, len(replay["rgb"]), 16)
        metrics = agent.train({k: v[index] for k, v in replay.items()})
    assert all(np.isfinite(v) for v in metrics.values())

    test_env = ColourTask(num_envs=64, n=3, size=16, length=10, seed=1)
    obs, state, hits, done = test_env.reset(), None, [], False
    while not done:
        action, state, _ = agent.policy(obs, state, mode="mode")
        obs, reward, done = test_env.step(action)
        hits.append(reward.mean())
    accuracy = float(np.mean(hits))
    print(f"colour task accuracy {accuracy:.3f} (chance 0.333)")
    assert accuracy > 0.8
