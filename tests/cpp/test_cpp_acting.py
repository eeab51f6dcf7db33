"""CPP's cognition inside the agent's acting step (`cpp_mujoco.cpp.acting`): the networks are
conditioned on exactly what the cognition hands them, the handed φ, c, θ are the previous step's
output, prefill steps are recorded but not observed, evaluation forks leave the run's cognition
alone, and the cognition is checkpointed with the agent (old checkpoints migrate)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import torch

from cognition_configs import cognition

from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.cpp.acting import JUMP_KEY, THETA_KEY
from cpp_mujoco.cpp.conditioning import cpp_agent
from cpp_mujoco.ls_imagine.observer import MAPS_KEY
from cpp_mujoco.training.checkpoint import _cognition_into_agent
from cpp_mujoco.training.config import agent_config

SIZE, N, A = 16, 2, 12


def make_agent(num_envs: int = N, seed: int = 0):
    cfg = cognition("cpp")
    cfg.memory.tau_0, cfg.memory.tau_beta = -1.0, 1.0   # every committed step enters the episodic memory
    core = dataclasses.replace(agent_config("debug"), device="cpu", seed=seed)
    space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)})
    return cpp_agent(space, gym.spaces.Discrete(A), core, cognition=cfg, num_envs=num_envs)


def step(t: int, n: int = N, first: bool | None = None) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(t)
    maps = rng.uniform(0, 1, (n, SIZE, SIZE)).astype(np.float32)
    return {"rgb": rng.integers(0, 256, (n, SIZE, SIZE, 3), dtype=np.uint8),
            "affordance": np.round(maps * 255).astype(np.uint8)[..., None], MAPS_KEY: maps,
            "is_first": np.full(n, t == 0 if first is None else first), "action": rng.integers(0, A, n),
            "reward": rng.uniform(0, 1, n).astype(np.float32)}


@pytest.fixture(scope="module")
def agent(one_torch_thread):
    return make_agent()


def test_the_networks_are_conditioned_on_the_record(agent):
    """A policy step with the cognition equals the plain conditioned policy fed the step's record."""
    state = agent.start(N, agent.conditioner.fork(N))
    previous = agent.start(N)._replace(conditioner=None)
    for t in range(3):
        obs = step(t)
        torch.manual_seed(t)
        action, state, info = agent.policy(obs, state)
        record = info["record"]
        assert set(record) == set(agent.fields)
        plain = {**obs, "wm_cond": record["wm_cond"], "ac_cond": record["ac_cond"]}
        torch.manual_seed(t)
        # The same latent and action through a state without a conditioner: conditioned by `plain`.
        again, _, info_plain = agent.policy(plain, previous._replace(conditioner=None), predict=True)
        np.testing.assert_array_equal(again, action)
        np.testing.assert_array_equal(info_plain["action_probs"], info["action_probs"])
        np.testing.assert_array_equal(info_plain["prior_reward"], info["prior_reward"])
        previous = state


def test_each_step_is_handed_the_previous_steps_output(agent):
    state = agent.start(N, agent.conditioner.fork(N))
    _, state, first = agent.policy(step(0), state)
    # An episode's first step: the reset phase (explore), c = 0, θ_base of explore.
    np.testing.assert_array_equal(first["record"]["wm_cond"], np.tile([1, 0, 0], (N, 1)))
    assert not first["record"]["ac_cond"][:, 3:].any()
    np.testing.assert_allclose(first["record"][THETA_KEY], 0.5)
    for t in range(1, 4):
        obs = step(t)
        _, state, info = agent.policy(obs, state)
        record = info["record"]
        np.testing.assert_array_equal(record["wm_cond"].argmax(1), first["phase"])   # φ_{t-1}, observed from o_{t-1}
        np.testing.assert_array_equal(record[THETA_KEY], first["theta"])             # θ_{t-1}
        np.testing.assert_array_equal(record["uncertainty"], first["U"])
        # Eq. 12 at θ_{t-1} on this step's maps, which the probe reports as j_t
        np.testing.assert_array_equal(info["jump"], record[JUMP_KEY] > 0)
        first = info
    assert state.conditioner.cog.memory[0].episodic.size == 3 * N   # steps 0-2 committed, step 3 pending


def test_settling_a_step_commits_the_previous_one_once(agent):
    """The loop settles each step as it arrives (before evaluation or checkpoints read the memory);
    the policy's own settle is then a no-op, and an unsettled step is settled by the policy."""
    state = agent.start(N, agent.conditioner.fork(N))
    _, state, _ = agent.policy(step(0), state)
    memory = state.conditioner.cog.memory[0].episodic
    obs = step(1)
    agent.settle(obs, state)
    assert memory.size == N and not state.conditioner.observed   # step 0 committed now
    agent.settle(obs, state)
    _, state, _ = agent.policy(obs, state)
    assert memory.size == N                                       # not again
    _, state, _ = agent.policy(step(2), state)                    # unsettled: the policy settles it
    assert memory.size == 2 * N


def test_prefill_steps_are_recorded_but_not_observed():
    agent = make_agent()
    rng, same = np.random.default_rng(5), np.random.default_rng(5)
    state = None
    for t in range(3):
        action, state, info = agent.random_step(step(t), state, rng)
        np.testing.assert_array_equal(action, ActionSpec.of(agent.act_space).random(same, N))
        assert set(info["record"]) == set(agent.fields) and "embed" not in info
    assert state.conditioner is agent.conditioner and not agent.conditioner.observed
    assert agent.conditioner.cog.memory[0].episodic.size == 0
    _, state, info = agent.policy(step(3), state)   # the first policy step starts the latent
    assert agent.conditioner.observed and state.latent is not None


def test_evaluation_forks_leave_the_runs_cognition_alone(agent):
    run = agent.conditioner
    state = agent.start(N)
    for t in range(3):
        _, state, _ = agent.policy(step(t), state)
    before = run.state_dict()
    fork = agent.start(N, run.fork(N))
    for t in range(4):
        _, fork, _ = agent.policy(step(10 + t, first=t == 0), fork)
    assert fork.conditioner.cog.memory[0].episodic.size == before["cognition"]["episodic"]["size"] + 3 * N
    after = run.state_dict()
    assert after["cognition"]["episodic"]["size"] == before["cognition"]["episodic"]["size"]
    np.testing.assert_array_equal(after["cognition"]["features"]["mean"], before["cognition"]["features"]["mean"])
    for k in before["last"]:
        np.testing.assert_array_equal(after["last"][k], before["last"][k])
    with pytest.raises(ValueError, match="conditioner is for 2 envs, the batch has 1"):
        agent.start(1)


def test_the_agent_checkpoints_its_cognition():
    trained = make_agent()
    state = trained.start(N)
    for t in range(3):
        _, state, _ = trained.policy(step(t), state)
    saved = trained.state_dict()
    assert saved["conditioner"]["cognition"]["episodic"]["size"] == 2 * N
    fresh = make_agent(seed=1)
    fresh.load_state_dict(saved)
    assert fresh.conditioner.state_dict()["cognition"]["episodic"]["size"] == 2 * N
    np.testing.assert_array_equal(fresh.conditioner.last["context"], trained.conditioner.last["context"])
    assert fresh.conditioner.observed
    warm = make_agent(seed=1)
    warm.load_state_dict(saved, warm_start=True)   # the other run's env streams: a fresh cognition
    assert warm.conditioner.cog.memory[0].episodic.size == 0 and not warm.conditioner.observed
    # A cognition state for another number of envs is refused, and nothing is loaded.
    other = make_agent(num_envs=1, seed=1)
    weights = {k: v.clone() for k, v in other.wm.state_dict().items()}
    with pytest.raises(ValueError, match="num_envs=2"):
        other.load_state_dict(saved)
    assert all(torch.equal(v, other.wm.state_dict()[k]) for k, v in weights.items())
    missing = {k: v for k, v in saved.items() if k != "conditioner"}
    with pytest.raises(ValueError, match="no conditioner state"):
        other.load_state_dict(missing)


def test_a_checkpoint_with_the_cognition_in_its_observer_loads_it_into_the_agent():
    cognition_state = {"cognition": {"num_envs": 1}, "observed": True, "last": {"theta": np.zeros(1)}}
    old = {"agent": {"world_model": {}}, "observers": [{"affordance": {"labelers": []}, **cognition_state}]}
    new = _cognition_into_agent(old)
    assert new["agent"]["conditioner"] == cognition_state
    assert new["observers"] == [{"affordance": {"labelers": []}}]
    plain = {"agent": {"world_model": {}}, "observers": [{"labelers": []}]}   # dreamerv3 / ls_imagine: untouched
    assert _cognition_into_agent(plain) == {"agent": {"world_model": {}}, "observers": [{"labelers": []}]}
