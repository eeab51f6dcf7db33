"""The replay's chunk files: a write stores only what changed, and reading gives back exactly the
replay that was written, also after the ring wrapped and labels were set into written slots."""

import numpy as np

from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.training.replay import CHUNK_STEPS, Replay, base_fields
from cpp_mujoco.training.replay_files import ReplayFiles, read

SPEC = {"rgb": ((4, 4, 3), np.uint8), "label": ((), np.float32), **base_fields(ActionSpec(True, 2))}


def add(replay, rng, steps):
    for _ in range(steps):
        replay.add({"rgb": rng.integers(0, 255, (replay.num_envs, 4, 4, 3), np.uint8),
                    "label": np.zeros(replay.num_envs, np.float32),
                    "action": rng.uniform(-1, 1, (replay.num_envs, 2)).astype(np.float32),
                    "reward": rng.normal(size=replay.num_envs).astype(np.float32),
                    "is_first": rng.random(replay.num_envs) < 0.01, "is_terminal": np.zeros(replay.num_envs, bool)})


def same(state, replay):
    restored = Replay(SPEC, replay.cap * replay.num_envs, replay.num_envs, 8)
    restored.load_state_dict(state)
    for k in SPEC:
        np.testing.assert_array_equal(restored.data[k], replay.data[k], err_msg=k)
    assert (restored.pos == replay.pos).all() and (restored.count == replay.count).all()
    assert restored.total == replay.total
    assert restored.sample(4)["rgb"].tobytes() == replay.sample(4)["rgb"].tobytes()   # the sampling RNG too


def test_a_write_stores_only_the_slots_that_changed_and_reads_back_exactly(tmp_path):
    rng = np.random.default_rng(0)
    replay = Replay(SPEC, 2 * 3 * CHUNK_STEPS, num_envs=2, length=8, seed=3)
    files = ReplayFiles(tmp_path)
    add(replay, rng, CHUNK_STEPS + 10)
    first = files.write(replay)
    assert len(first["chunks"]) == 4 and len(list(tmp_path.iterdir())) == 4     # 2 streams x 2 slots
    state = read(tmp_path, first)
    same(state, replay)

    add(replay, rng, 5)                          # only the second slot of each stream changes
    second = files.write(replay)
    unchanged = {(c["env"], c["slot"]): c["file"] for c in first["chunks"] if c["slot"] == 0}
    assert all(unchanged[(c["env"], 0)] == c["file"] for c in second["chunks"] if c["slot"] == 0)
    assert len(list(tmp_path.iterdir())) == 6
    assert files.write(replay)["chunks"] == second["chunks"]     # nothing dirty: nothing new
    assert len(list(tmp_path.iterdir())) == 6

    replay.set("label", np.array([3]), 7.0)      # a label resolved later, in the first slot of stream 0
    third = files.write(replay)
    changed = [c for c, old in zip(third["chunks"], second["chunks"]) if c["file"] != old["file"]]
    assert [(c["env"], c["slot"]) for c in changed] == [(0, 0)]
    same(read(tmp_path, third), replay)


def test_the_ring_wraps_and_a_resumed_writer_adopts_the_loaded_files(tmp_path):
    rng = np.random.default_rng(1)
    replay = Replay(SPEC, int(1.5 * CHUNK_STEPS), num_envs=1, length=8, seed=0)
    files = ReplayFiles(tmp_path)
    add(replay, rng, 2 * CHUNK_STEPS)            # wraps: the oldest steps are overwritten
    index = files.write(replay)
    assert replay.count[0] == replay.cap
    same(read(tmp_path, index), replay)

    resumed = Replay(SPEC, replay.cap, 1, 8)
    state = read(tmp_path, index)
    resumed.load_state_dict(state)
    writer = ReplayFiles(tmp_path)
    writer.adopt(state["files"])
    resumed.dirty[:] = False
    before = set(p.name for p in tmp_path.iterdir())
    assert writer.write(resumed)["chunks"] == index["chunks"]
    assert set(p.name for p in tmp_path.iterdir()) == before
