"""Evaluation repeats whatever the batching: the same agent and seeds give the same episodes
(actions, returns, successes) at parallel 1, 2 and 4, for plain DreamerV3 and for CPP, whose
cognition runs per episode in evaluation (training.episodes.PerEpisode) while its U-Net runs once
per step on the whole batch."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco import agents as agent_registry
from cpp_mujoco.agent import Agent
from cpp_mujoco.training.config import resolve
from cpp_mujoco.training.envs import eval_seeds, make_task_env, space_of
from cpp_mujoco.training.episodes import run_episodes

STEPS = 12          # env.max_episode_steps: short episodes keep the test at a few seconds
SEEDS = eval_seeds(4)


class RecordActions(gym.Wrapper):
    """Logs the actions of each episode under its reset seed (shared `log` across the envs)."""

    def __init__(self, env: gym.Env, log: dict[int, list[int]]):
        super().__init__(env)
        self.log, self.seed = log, None

    def reset(self, *, seed=None, options=None):
        self.seed = seed
        self.log[seed] = []
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self.log[self.seed].append(int(action))
        return self.env.step(action)


def play(agent_name: str, parallel: int, mode: str = "mode", full_memory: bool = False
         ) -> tuple[dict[int, list[int]], list[tuple]]:
    """A freshly built debug agent (fixed init seed, untrained) plays SEEDS with `parallel` envs;
    `full_memory`: CPP's episodic memory filled to capacity first (unit random features), as a
    trained run's is, so that every step's cosines read the run's rows (cpp.memory.FeatureRows)."""
    cfg = resolve({"run.agent": agent_name, "env.max_episode_steps": STEPS,
                   "run.logdir": "unused"}, ["debug"])
    obs_space, act_space = space_of(cfg)
    built = agent_registry.build(cfg, obs_space, act_space)
    if full_memory:
        mem = built.agent.conditioner.cog.memory[0].episodic
        rng = np.random.default_rng(0)
        feats = rng.normal(size=(mem.capacity, mem.feature_dim)).astype(np.float32)
        for i, f in enumerate(feats / np.linalg.norm(feats, axis=1, keepdims=True)):
            mem.insert(f, np.eye(mem.action_dim, dtype=np.float32)[i % mem.action_dim], float(rng.random()),
                       1.0 + float(rng.random()), i % 3)
    log: dict[int, list[int]] = {}
    torch.manual_seed(parallel)   # the global RNG differs per call: evaluation must not read it
    results = run_episodes(built.agent, lambda: RecordActions(make_task_env(cfg), log), SEEDS, parallel, mode,
                           built.observers)
    return log, [(r["seed"], r["return"], r["success"], r["steps"]) for r in results]


@pytest.mark.parametrize("agent_name, mode, full_memory", [("dreamerv3", "mode", False), ("cpp", "mode", False),
                                                         ("cpp", "mode", True), ("dreamerv3", "sample", False)])
def test_episodes_do_not_depend_on_the_batch(agent_name, mode, full_memory, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    actions, outcomes = play(agent_name, 1, mode, full_memory)
    assert sorted(actions) == SEEDS and all(len(a) == STEPS for a in actions.values())
    # The untrained actor does not repeat one action everywhere: equal sequences are a real check.
    assert len({tuple(a) for a in actions.values()}) == len(SEEDS)
    for parallel in (2, 4):
        batched_actions, batched_outcomes = play(agent_name, parallel, mode, full_memory)
        for seed in SEEDS:
            np.testing.assert_array_equal(batched_actions[seed], actions[seed],
                                          err_msg=f"{agent_name} seed {seed} at parallel {parallel}")
        assert batched_outcomes == outcomes


def test_cpp_maps_come_from_one_prediction_per_step(monkeypatch):
    """The U-Net runs once per vector step on all rows, and each episode's evaluator reads its own
    row: with a stand-in map that is exact whatever the batch (the frame's grey level), the episodes
    at parallel 3 equal those at parallel 1, so no row reached another episode."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    rows: list[int] = []   # frames per predictor call
    steps: list[int] = []  # envs per policy call

    def grey(self, rgb_batch, task_ids, envs=None):
        rows.append(len(rgb_batch))
        return np.asarray(rgb_batch, np.float32).mean(-1) / 255.0

    policy = Agent.policy

    def counted(self, obs, *args, **kwargs):
        steps.append(len(obs["is_first"]))
        return policy(self, obs, *args, **kwargs)

    monkeypatch.setattr(AffordancePredictor, "predict", grey)
    monkeypatch.setattr(Agent, "policy", counted)
    actions, outcomes = play("cpp", 1)
    assert rows == steps and set(rows) == {1}
    rows.clear(), steps.clear()
    batched_actions, batched_outcomes = play("cpp", 3)
    assert rows == steps and set(rows) == {3}   # one call of 3 frames per step, not 3 calls of one
    for seed in SEEDS:
        np.testing.assert_array_equal(batched_actions[seed], actions[seed], err_msg=f"seed {seed}")
    assert batched_outcomes == outcomes
