"""Replay sampling against the peer's (sheeprl's SequentialReplayBuffer, the buffer of its DreamerV3):
both draw windows of consecutive steps uniformly over every valid start, before and after the ring
wraps, and never across the seam between the newest and the oldest step. The dev extra installs the
peer; without it this is skipped."""

import numpy as np
import pytest

buffers = pytest.importorskip("sheeprl.data.buffers", reason="the peer extra (sheeprl) is not installed")

from cpp_mujoco.training.replay import Replay  # noqa: E402

CAPACITY, LENGTH, DRAWS = 200, 32, 20_000


@pytest.mark.parametrize("added", [150, 450])   # before the ring is full, and wrapped twice over
def test_windows_are_drawn_like_the_peers(added):
    ours = Replay({"t": ((), np.int64)}, CAPACITY, num_envs=1, length=LENGTH, seed=0)
    peer = buffers.SequentialReplayBuffer(CAPACITY, n_envs=1, memmap=False, seed=0)
    for t in range(added):
        ours.add({"t": np.array([t])})
    peer.add({"t": np.arange(added).reshape(-1, 1, 1)})
    windows = {"ours": ours.sample(DRAWS, LENGTH)["t"],
               "peer": peer.sample(DRAWS, sequence_length=LENGTH)["t"][0, :, :, 0].T}
    oldest = max(0, added - CAPACITY)
    starts = np.arange(oldest, added - LENGTH + 1)   # every valid start, as a step of the stream
    counts = {}
    for name, w in windows.items():
        assert w.shape == (DRAWS, LENGTH)
        assert (np.diff(w, axis=1) == 1).all(), f"{name}: a window that is not consecutive steps"
        assert w.min() >= oldest and w.max() < added, f"{name}: a window over steps no longer kept"
        counts[name] = np.bincount(w[:, 0] - oldest, minlength=len(starts))
        assert len(counts[name]) == len(starts) and (counts[name] > 0).all(), f"{name}: a valid start never drawn"
    # the same distribution: uniform over the starts (Pearson's chi-square of each against it, and of the two)
    expected = DRAWS / len(starts)
    dof = len(starts) - 1
    bound = dof + 5 * (2 * dof) ** 0.5   # five standard deviations of a chi-square with dof degrees
    for name, c in counts.items():
        assert ((c - expected) ** 2 / expected).sum() < bound, f"{name}: starts not uniform"
    pooled = (counts["ours"] + counts["peer"]) / 2
    assert ((counts["ours"] - counts["peer"]) ** 2 / (2 * pooled)).sum() < bound
