"""Checkpoints: atomic writes, the previous good one kept, corruption refused (unit and CLI level)."""

import json

import numpy as np
import pytest
import torch
from training_helpers import cli, train_args

from cpp_mujoco.training import checkpoint as ckpt


def state(step):
    return {"agent": {"w": torch.full((3,), float(step))}, "counters": {"env_steps": step}}


def replay(step):
    return {"data": {"x": np.full((1, 4), step, np.int64)}, "pos": np.zeros(1, np.int64),
            "count": np.full(1, 4), "total": 4, "cap": 4, "rng": {"state": 1}}


def test_save_keeps_previous_and_verifies(tmp_path):
    for step in (10, 20, 30):
        ckpt.save(tmp_path, step, state(step), replay(step), {"c": 1})
    names = [p.name for p in ckpt.list_checkpoints(tmp_path)]
    assert names == ["ckpt-000000020", "ckpt-000000030"]
    assert ckpt.latest(tmp_path).name == "ckpt-000000030"
    manifest, st, rp = ckpt.load(ckpt.latest(tmp_path))
    assert manifest["step"] == 30 and st["counters"]["env_steps"] == 30 and rp["data"]["x"][0, 0] == 30
    assert not list(tmp_path.glob(".tmp-*"))


@pytest.mark.parametrize("damage", ["flip_byte", "truncate", "delete_manifest", "delete_replay"])
def test_corrupt_checkpoint_is_refused_and_previous_kept(tmp_path, damage):
    ckpt.save(tmp_path, 10, state(10), replay(10), {})
    newest = ckpt.save(tmp_path, 20, state(20), replay(20), {})
    target = newest / "state.pt"
    if damage == "flip_byte":
        data = bytearray(target.read_bytes())
        data[len(data) // 2] ^= 0xFF
        target.write_bytes(bytes(data))
    elif damage == "truncate":
        target.write_bytes(target.read_bytes()[:-10])
    elif damage == "delete_manifest":
        (newest / "manifest.json").unlink()
    else:
        (newest / "replay.npz").unlink()
    with pytest.raises(ckpt.CheckpointError) as err:
        ckpt.load(newest)
    msg = str(err.value)
    assert "ckpt-000000020" in msg and "Refusing to load it" in msg
    assert "ckpt-000000010 is intact and was kept" in msg
    assert ckpt.load(tmp_path / "ckpt-000000010")[0]["step"] == 10


def test_train_refuses_corrupt_latest_checkpoint(run_copy):
    latest = ckpt.latest(run_copy / "checkpoints")
    previous = [p for p in ckpt.list_checkpoints(run_copy / "checkpoints") if p != latest][-1]
    data = bytearray((latest / "replay.npz").read_bytes())
    data[100] ^= 0xFF
    (latest / "replay.npz").write_bytes(bytes(data))
    result = cli(train_args(run_copy, steps=400))
    assert result.returncode == 2
    assert "is corrupt: replay.npz fails its sha256 checksum" in result.stderr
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
