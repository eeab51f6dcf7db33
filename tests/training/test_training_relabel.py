"""A warm start's replay relabelled with the new run's intrinsic reward (`Observer.relabel`).

The check: two live observers that differ only in the intrinsic reward write two replays of the
same episodes; relabelling the first with the second's settings gives the second's intrinsic
rewards (of the frames and of the zoomed frames) and long-term returns G, and keeps everything else.
"""

import numpy as np
import pytest

from cpp_mujoco.ls_imagine.long_term import LSImagineConfig
from cpp_mujoco.ls_imagine.observer import AffordanceObserver
from cpp_mujoco.training.config import TrainConfig
from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.training.replay import Replay, base_fields

SIZE, STEPS = 16, 150


class ScriptedPredictor:
    """Maps that are multiples of 1/255 (so the replay's uint8 channel stores them exactly): a
    spot of random brightness that drifts across the frame, and every 7th step a bright full map;
    zoomed maps score between the two, so zooms become jumps and the full maps resolve them."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.t = 0

    def predict(self, rgb, task):
        m = np.zeros((len(rgb), SIZE, SIZE), np.float32)
        c = self.t % SIZE
        m[:, 6:10, c:c + 3] = self.rng.integers(40, 255) / 255.0
        if self.t % 7 == 6:
            m[:] = 250 / 255.0
        self.t += 1
        return m

    def predict_zoomed(self, rgb, task, current_maps=None, windows=None):
        return np.full((len(rgb), SIZE, SIZE), 200 / 255.0, np.float32)


def observer(kind: str, sigma: float, scale: float = 1.0, labels: bool = True) -> AffordanceObserver:
    return AffordanceObserver("HarvestLog-v0", 1, (SIZE, SIZE, 3), predictor=ScriptedPredictor(0), gamma=0.9,
                              labels=labels, intrinsic_scale=scale, intrinsic_reward=kind, intrinsic_sigma=sigma)


def settings(obs: AffordanceObserver) -> TrainConfig:
    """The config of a run whose observer is `obs` (what `relabel` reads of its source run)."""
    p = obs.pipe
    return TrainConfig(ls_imagine=LSImagineConfig(intrinsic_reward=p.intrinsic.kind, intrinsic_scale=p.intrinsic.scale,
                                                  intrinsic_sigma=p.intrinsic_sigma))


def collect(obs: AffordanceObserver, capacity: int = 1000) -> Replay:
    """STEPS steps of one env with episodes of 40 and a reward every 13th step."""
    replay = Replay({"rgb": ((SIZE, SIZE, 3), np.uint8), **base_fields(ActionSpec(False, 12)), **obs.fields}, capacity, 1, 8)
    for t in range(STEPS):
        step = {"rgb": np.zeros((1, SIZE, SIZE, 3), np.uint8), "is_first": np.array([t % 40 == 0]),
                "reward": np.array([float(t % 13 == 12)], np.float32), "action": np.zeros(1, np.int64),
                "is_terminal": np.zeros(1, bool)}
        step.update(obs.on_step(step, {}))
        step.update(obs.on_policy(step, None))
        obs.on_added(replay.add(step), step, None, replay)
    return replay


def ordered(replay: Replay) -> dict[str, np.ndarray]:
    pos = replay.stream(0)
    return {k: v[0, pos].copy() for k, v in replay.data.items()}


@pytest.mark.parametrize(("old", "new"), [(("potential", 0.5), ("potential", 0.2)),
                                          (("gated", 0.5), ("potential", 0.5)),
                                          (("potential", 0.3), ("gated", 0.5))])
@pytest.mark.parametrize("capacity", [1000, 100])   # 100: the ring has wrapped, the oldest step is mid-episode
def test_relabel_gives_the_new_runs_intrinsic_reward_and_long_returns(old, new, capacity):
    before, target = observer(*old), observer(*new)
    replay, wanted = collect(before, capacity), ordered(collect(target, capacity))
    kept = ordered(replay)
    assert kept["long_mask"].sum() >= 3                         # jumps resolved, so G is exercised
    assert not np.allclose(kept["intrinsic"], wanted["intrinsic"])
    target.relabel(replay, settings(before))
    got = ordered(replay)
    # A wrapped stream starts mid-episode: without the frames before, that episode is relabelled as
    # if it started there (0 on the first step); from the next episode on the rewards are exact.
    start = 0 if capacity == 1000 else int(np.flatnonzero(kept["is_first"])[0])
    assert got["intrinsic"][0] == 0.0
    np.testing.assert_allclose(got["intrinsic"][start:], wanted["intrinsic"][start:], atol=1e-6)
    np.testing.assert_allclose(got["long_return"][start:], wanted["long_return"][start:], atol=1e-6)
    np.testing.assert_allclose(got["zoom_intrinsic"][start:], wanted["zoom_intrinsic"][start:], atol=1e-6)
    assert (got["zoom_intrinsic"] != 0).any()
    for k in got.keys() - {"intrinsic", "long_return", "zoom_intrinsic"}:
        np.testing.assert_array_equal(got[k], kept[k], err_msg=k)   # jumps, Delta, maps: unchanged

def test_relabel_leaves_a_replay_of_the_same_intrinsic_reward_alone_and_refuses_one_without_maps():
    same = observer("potential", 0.2)
    replay = collect(same)
    kept = ordered(replay)
    same.relabel(replay, settings(observer("potential", 0.2)))
    for k, v in ordered(replay).items():
        np.testing.assert_array_equal(v, kept[k], err_msg=k)
    # dreamerv3 with the intrinsic reward stores no maps, so another intrinsic reward cannot be computed
    bare = observer("potential", 0.2, labels=False)
    with pytest.raises(ValueError, match=r"intrinsic_sigma.*no affordance maps"):
        bare.relabel(collect(observer("potential", 0.5, labels=False)), settings(observer("potential", 0.5)))
