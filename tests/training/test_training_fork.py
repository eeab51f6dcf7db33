"""`cpp-mujoco fork`: a run cut at one of its checkpoints, in a new directory that trains and evaluates
as that checkpoint, with the source left as it was."""

import json

import pytest
from training_helpers import TINY

from cpp_mujoco.cli import build_parser, main, train_config_from_args
from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.fork import fork_run
from cpp_mujoco.training.loop import Trainer


def rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_fork_cuts_the_run_at_the_checkpoint_and_resumes_there(tiny_run, tmp_path, capsys):
    source = tiny_run[0]
    first, last = ckpt.list_checkpoints(source / "checkpoints")
    before = {p.name: p.stat().st_mtime_ns for p in (source / "checkpoints").iterdir()}
    source_rows = rows(source / "metrics.jsonl")
    step = ckpt.verify(first)["step"]
    assert step < ckpt.verify(last)["step"], "the fixture must have an earlier checkpoint to cut at"

    dest = tmp_path / "fork"
    assert main(["fork", str(source), str(dest), "--checkpoint", str(first)]) == 0
    assert f"cut at {first.name}" in capsys.readouterr().out

    assert json.loads((dest / "config.json").read_text())["run"]["logdir"] == str(dest)
    kept = rows(dest / "metrics.jsonl")
    assert kept == [r for r in source_rows if r["step"] <= step] and len(kept) < len(source_rows)
    forked = ckpt.latest(dest / "checkpoints")
    assert forked.name == first.name and ckpt.verify(forked)["step"] == step
    assert (forked / "state.pt").samefile(first / "state.pt")          # hard-linked, not copied
    # the source is untouched
    assert {p.name: p.stat().st_mtime_ns for p in (source / "checkpoints").iterdir()} == before
    assert rows(source / "metrics.jsonl") == source_rows

    args = build_parser().parse_args(["train", *TINY, "--steps", "240", "--logdir", str(dest), "--no-progress"])
    trainer = Trainer(train_config_from_args(args))
    try:
        trainer.setup()
        assert trainer.resumed_from == str(forked)
        assert trainer.counters["env_steps"] == step
    finally:
        trainer.close()


def test_fork_refuses_bad_input_before_writing(tiny_run, run_copy, tmp_path):
    source = tiny_run[0]
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="exists and is not empty"):
        fork_run(source, taken)
    assert [p.name for p in taken.iterdir()] == ["keep.txt"]

    with pytest.raises(ValueError, match="not a run directory"):
        fork_run(tmp_path / "nothing", tmp_path / "a")
    other = ckpt.latest(run_copy / "checkpoints")
    with pytest.raises(ValueError, match="is not one of"):
        fork_run(source, tmp_path / "b", checkpoint=other)

    latest = ckpt.latest(run_copy / "checkpoints")
    data = bytearray((latest / "state.pt").read_bytes())
    data[100] ^= 0xFF
    (latest / "state.pt").write_bytes(bytes(data))
    with pytest.raises(ckpt.CheckpointError, match="fails its sha256 checksum"):
        fork_run(run_copy, tmp_path / "c")
    assert not any((tmp_path / name).exists() for name in "abc")
