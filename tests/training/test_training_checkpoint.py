"""Checkpoints: atomic writes, the previous good one kept, corruption refused (unit and CLI level)."""

import json

import numpy as np
import pytest
import torch
from training_helpers import cli, train_args

from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.replay import Replay
from cpp_mujoco.training.replay_files import FOLDER, ReplayFiles


def state(step):
    return {"agent": {"w": torch.full((3,), float(step))}, "counters": {"env_steps": step}}


def replay(root, step):
    """The index of a one-stream replay whose 4 steps all hold `step`, its chunk files under root."""
    buffer = Replay({"x": ((), np.int64)}, 4, 1, 2)
    for _ in range(4):
        buffer.add({"x": np.array([step])})
    return ReplayFiles(root / FOLDER).write(buffer)


def test_save_keeps_previous_and_verifies(tmp_path):
    for step in (10, 20, 30):
        ckpt.save(tmp_path, step, state(step), replay(tmp_path, step), {"c": 1})
    names = [p.name for p in ckpt.list_checkpoints(tmp_path)]
    assert names == ["ckpt-000000020", "ckpt-000000030"]
    assert ckpt.latest(tmp_path).name == "ckpt-000000030"
    manifest, st, rp = ckpt.load(ckpt.latest(tmp_path))
    assert manifest["step"] == 30 and st["counters"]["env_steps"] == 30 and rp["data"]["x"][0, 0] == 30
    assert not list(tmp_path.glob(".tmp-*"))
    # Step 10's chunk went with its checkpoint; the kept ones' stayed.
    assert len(list((tmp_path / FOLDER).iterdir())) == 2


@pytest.mark.parametrize("damage", ["flip_byte", "truncate", "delete_manifest", "delete_replay", "flip_chunk"])
def test_corrupt_checkpoint_is_refused_and_previous_kept(tmp_path, damage):
    ckpt.save(tmp_path, 10, state(10), replay(tmp_path, 10), {})
    newest = ckpt.save(tmp_path, 20, state(20), replay(tmp_path, 20), {})
    chunk = tmp_path / FOLDER / next(iter(ckpt.verify(newest)["chunks"]))
    target = newest / "state.pt"
    if damage == "flip_byte":
        data = bytearray(target.read_bytes())
        data[len(data) // 2] ^= 0xFF
        target.write_bytes(bytes(data))
    elif damage == "truncate":
        target.write_bytes(target.read_bytes()[:-10])
    elif damage == "delete_manifest":
        (newest / "manifest.json").unlink()
    elif damage == "delete_replay":
        chunk.unlink()
    else:
        data = bytearray(chunk.read_bytes())
        data[len(data) // 2] ^= 0xFF
        chunk.write_bytes(bytes(data))
    with pytest.raises(ckpt.CheckpointError) as err:
        ckpt.load(newest)
    msg = str(err.value)
    assert "ckpt-000000020" in msg and "Refusing to load it" in msg
    assert "ckpt-000000010 is intact and was kept" in msg
    assert ckpt.load(tmp_path / "ckpt-000000010")[0]["step"] == 10


def test_train_refuses_corrupt_latest_checkpoint(run_copy):
    latest = ckpt.latest(run_copy / "checkpoints")
    previous = [p for p in ckpt.list_checkpoints(run_copy / "checkpoints") if p != latest][-1]
    data = bytearray((latest / "replay.json").read_bytes())
    data[10] ^= 0x01
    (latest / "replay.json").write_bytes(bytes(data))
    result = cli(train_args(run_copy, steps=400))
    assert result.returncode == 2
    assert "is corrupt: replay.json fails its sha256 checksum" in result.stderr
    assert f"previous checkpoint {previous} is intact and was kept" in result.stderr
    assert previous.exists() and latest.exists()  # nothing deleted, nothing half-loaded
    ckpt.verify(previous)


def test_train_refuses_incompatible_resume_naming_fields(run_copy):
    before = (run_copy / "metrics.jsonl").read_text()
    result = cli(train_args(run_copy, steps=400, extra=["--prefill", "40", "--set", "agent.behavior.horizon=7"]))
    assert result.returncode == 2
    assert "refusing to resume" in result.stderr
    assert "run.prefill (saved 80, now 40)" in result.stderr
    assert "agent.behavior.horizon (saved 5, now 7)" in result.stderr
    assert (run_copy / "metrics.jsonl").read_text() == before
    assert json.loads((run_copy / "config.json").read_text())["run"]["prefill"] == 80
