"""Our dm_control pixel env against the peer's (sheeprl's DMCWrapper), the env side of
benchmarks/peer_check.py: from the same physics state, with the same actions, both show the same
frames and pay the same rewards, so the two trainings see one task. Our action repeat of 2 is two
of the peer's steps with their rewards summed (the peer repeats actions in a wrapper of its own).

The dev extra installs the peer; without it this test is skipped."""

import numpy as np
import pytest

pytest.importorskip("sheeprl", reason="the peer extra (sheeprl) is not installed")
from sheeprl.envs.dmc import DMCWrapper  # noqa: E402

from cpp_mujoco.envs.dmc import DMCEnv  # noqa: E402


@pytest.mark.parametrize("domain, task", [("cartpole", "swingup"), ("walker", "walk")])
def test_same_frames_and_rewards_as_the_peer_env(domain, task):
    peer = DMCWrapper(domain, task, from_pixels=True, from_vectors=False, height=64, width=64, camera_id=0,
                      channels_first=False)
    ours = DMCEnv(f"dmc/{domain}-{task}", size=64, action_repeat=2)
    first, _ = peer.reset(seed=3)
    ours.reset(seed=0)
    physics = ours._env.physics
    physics.set_state(peer.env.physics.get_state())
    physics.forward()
    np.testing.assert_array_equal(ours._obs()["rgb"], first["rgb"])
    rng = np.random.default_rng(0)
    for _ in range(4):
        action = rng.uniform(-1, 1, ours.action_space.shape).astype(np.float32)
        obs, reward, *_ = ours.step(action)
        peer_reward = 0.0
        for _ in range(2):
            peer_obs, r, *_ = peer.step(action)
            peer_reward += r
        np.testing.assert_array_equal(obs["rgb"], peer_obs["rgb"])
        assert reward == pytest.approx(peer_reward, rel=1e-5, abs=1e-7)
    ours.close()
    peer.close()
