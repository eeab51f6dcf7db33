import numpy as np
import pytest

from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.training.replay import Replay, base_fields

SPEC = {"obs": ((2,), np.float32), "episode": ((), np.int64), **base_fields(ActionSpec(False, 12))}


def fill(replay, steps, num_envs, ends_every=(5, 7)):
    """Per env: episodes of fixed length; obs[0] = global step counter, episode id stored."""
    episode = np.zeros(num_envs, np.int64)
    t_in_ep = np.zeros(num_envs, np.int64)
    for t in range(steps):
        first = t_in_ep == 0
        replay.add({"obs": np.stack([np.full(num_envs, t), np.arange(num_envs)], 1).astype(np.float32),
                    "episode": episode.copy(), "action": np.full(num_envs, t % 3), "reward": np.zeros(num_envs),
                    "is_first": first, "is_terminal": np.zeros(num_envs, bool)})
        t_in_ep += 1
        for i in range(num_envs):
            if t_in_ep[i] == ends_every[i % len(ends_every)]:
                t_in_ep[i] = 0
                episode[i] += 1


def test_windows_are_consecutive_and_cross_episodes_only_at_is_first():
    replay = Replay(SPEC, capacity=60, num_envs=2, length=8, seed=0)
    fill(replay, 100, 2)  # wraps the ring (30 steps per stream)
    batch = replay.sample(256)
    assert batch["obs"].shape == (256, 8, 2) and batch["is_first"].shape == (256, 8)
    steps, env = batch["obs"][..., 0], batch["obs"][..., 1]
    assert (np.diff(steps, axis=1) == 1).all(), "windows must be consecutive steps of one stream"
    assert (env == env[:, :1]).all()
    changed = np.diff(batch["episode"], axis=1) != 0
    assert (batch["is_first"][:, 1:][changed]).all(), "an episode change inside a window must be marked is_first"
    # Only the 30 newest steps per stream survive the wrap.
    assert steps.min() >= 70


def test_add_returns_indices_for_later_labels_and_state_roundtrip():
    replay = Replay(SPEC, capacity=40, num_envs=2, length=4, seed=1)
    fill(replay, 10, 2)
    index = replay.add({"obs": np.zeros((2, 2), np.float32), "episode": np.zeros(2, np.int64),
                        "action": np.zeros(2), "reward": np.zeros(2), "is_first": np.zeros(2, bool),
                        "is_terminal": np.zeros(2, bool)})
    replay.set("reward", index, [1.5, 2.5])
    assert replay.recent(0, 1)["reward"][0, -1] == 1.5 and replay.recent(1, 1)["reward"][0, -1] == 2.5
    state = replay.state_dict()
    other = Replay(SPEC, capacity=40, num_envs=2, length=4, seed=99)
    other.load_state_dict(state)
    assert len(other) == len(replay) == 22 and other.total == replay.total
    a, b = replay.sample(16), other.sample(16)  # same sampler RNG state -> same batch
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_sampling_needs_a_full_window():
    replay = Replay(SPEC, capacity=40, num_envs=1, length=8)
    fill(replay, 5, 1)
    assert not replay.can_sample()
    with pytest.raises(ValueError, match="no sequence of length 8"):
        replay.sample(2)



def rewarded_replay(fraction: float, reward_at: tuple[int, ...]) -> Replay:
    """Two streams of a wrapped ring (global steps 70-99 kept) with reward 1 at `reward_at` in stream 1."""
    replay = Replay(SPEC, capacity=60, num_envs=2, length=8, seed=3, rewarded_fraction=fraction)
    fill(replay, 100, 2)
    for t in reward_at:
        replay.data["reward"][1, t % replay.cap] = 1.0
    return replay


@pytest.mark.parametrize("reward_at", [(72,), (99,), (85, 71)])
def test_rewarded_fraction_puts_that_share_of_windows_around_a_reward(reward_at):
    # 71 and 72 sit next to the oldest kept step (70), 99 is the newest: windows are clipped to stay valid.
    replay = rewarded_replay(0.25, reward_at)
    batch = replay.sample(400)
    steps, env = batch["obs"][..., 0], batch["obs"][..., 1]
    assert (np.diff(steps, axis=1) == 1).all() and (env == env[:, :1]).all() and steps.min() >= 70
    held = (batch["reward"] != 0).any(1)
    # The last 100 of 400 are drawn around a reward; a uniform window holds one by chance (at most
    # 16 of the 46 valid windows here), so far fewer of the first 300 do.
    assert held[300:].all() and (env[300:] == 1).all()
    assert held[:300].mean() < 0.3
    # Every valid window (start 70-92) that holds a rewarded step is drawn, and no other.
    around = {start for start in range(70, 93) if any(start <= t < start + 8 for t in reward_at)}
    assert set(steps[300:, 0].astype(int)) == around


def test_rewarded_windows_carry_importance_weights_that_undo_the_oversampling():
    replay = rewarded_replay(0.25, (85,))
    held, weighted = [], []
    for _ in range(20):
        batch = replay.sample(400)
        w = batch["loss_mask"]
        assert w.shape == (400, 8) and (w == w[:, :1]).all() and np.isclose(w.mean(), 1.0)
        has = (batch["reward"] != 0).any(1)
        held.append(has.mean())
        weighted.append((w[:, 0] * has).sum() / w[:, 0].sum())
    # Uniform replay: 8 of the 46 valid windows hold step 85. Oversampled: far more; weighted: back to 8/46.
    assert np.mean(held) > 0.3
    assert abs(np.mean(weighted) - 8 / 46) < 0.02
    assert "loss_mask" not in rewarded_replay(0.0, (85,)).sample(4)   # uniform replay: no weights
    unweighted = rewarded_replay(0.25, (85,))
    unweighted.rewarded_beta = 0.0
    assert (unweighted.sample(64)["loss_mask"] == 1).all()


def test_rewarded_fraction_falls_back_to_uniform_and_is_checked():
    batch = rewarded_replay(1.0, ()).sample(64)      # no reward yet: the whole batch is uniform
    assert batch["obs"].shape == (64, 8, 2) and not batch["reward"].any() and (batch["loss_mask"] == 1).all()
    assert (rewarded_replay(0.0, (80,)).sample(400)["reward"] != 0).any(1).mean() < 0.3
    assert (rewarded_replay(1.0, (80,)).sample(400)["reward"] != 0).any(1).all()
    with pytest.raises(ValueError, match=r"rewarded_fraction must be in \[0, 1\]"):
        Replay(SPEC, capacity=60, num_envs=2, length=8, rewarded_fraction=1.5)
    with pytest.raises(ValueError, match=r"rewarded_beta must be in \[0, 1\]"):
        Replay(SPEC, capacity=60, num_envs=2, length=8, rewarded_fraction=0.5, rewarded_beta=2.0)


@pytest.mark.parametrize("source_steps", [12, 50])  # the source ring not wrapped, and wrapped
def test_extend_appends_another_replays_steps_oldest_first(source_steps):
    source = Replay(SPEC, capacity=40, num_envs=2, length=4, seed=0)
    fill(source, source_steps, 2)
    state = source.state_dict()
    kept = min(source_steps, 20)  # 20 steps per stream in the source ring
    replay = Replay(SPEC, capacity=60, num_envs=2, length=4, seed=1)
    fill(replay, 3, 2)
    assert replay.extend(state) == 2 * kept and len(replay) == 2 * (3 + kept) and replay.total == 2 * (3 + kept)
    for env in range(2):
        stream = replay.recent(env, 3 + kept)["obs"][0]
        np.testing.assert_array_equal(stream[:, 0], np.r_[0:3, source_steps - kept:source_steps])
        assert (stream[:, 1] == env).all()
    # A smaller replay keeps the newest steps of each stream.
    small = Replay(SPEC, capacity=16, num_envs=2, length=4)
    assert small.extend(state) == 16
    np.testing.assert_array_equal(small.recent(0, 8)["obs"][0, :, 0], np.arange(source_steps - 8, source_steps))


def test_extend_refuses_a_replay_that_does_not_fit():
    source = Replay(SPEC, capacity=40, num_envs=2, length=4)
    fill(source, 10, 2)
    other_fields = Replay({**SPEC, "obs": ((3,), np.float32)}, capacity=40, num_envs=2, length=4)
    other_envs = Replay(SPEC, capacity=40, num_envs=1, length=4)
    for replay in (other_fields, other_envs):
        with pytest.raises(ValueError, match="does not fit"):
            replay.extend(source.state_dict())
        assert len(replay) == 0
