"""init_from: a run that starts its agent from another run's checkpoint (a curriculum stage)."""

import json

import numpy as np
import pytest
import torch
from training_helpers import TINY

from cpp_mujoco.cli import build_parser, main, train_config_from_args
from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.loop import IncompatibleConfig, Trainer


def trainer(logdir, *extra: str) -> Trainer:
    args = build_parser().parse_args(["train", *TINY, "--steps", "120", "--logdir", str(logdir), "--no-progress", *extra])
    return Trainer(train_config_from_args(args))


def test_init_from_loads_the_agent_and_starts_everything_else_fresh(tiny_run, tmp_path):
    source = tiny_run[0]
    newest = ckpt.latest(source / "checkpoints")
    saved = ckpt.load(newest, with_replay=False)[1]["agent"]
    # Another task variant, seed and training hyperparameters: what a curriculum stage changes.
    t = trainer(tmp_path / "stage2", "--seed", "3", "--set", f"run.init_from={source}", "--set", "env.spawn_distance=[4.6, 7.0]",
                "--set", "agent.behavior.entropy=1e-5", "--set", "agent.actor_opt.lr=1e-5")
    t.setup()
    try:
        assert t.initialised_from == str(newest) and t.resumed_from is None
        assert t.agent.config.behavior.entropy == 1e-5 and t.agent.actor_opt.opt.param_groups[0]["lr"] == 1e-5
        for key, value in t.agent.state_dict()["world_model"].items():
            torch.testing.assert_close(value, saved["world_model"][key])
        assert len(t.replay) == 0 and t.counters["env_steps"] == 0 and t.counters["updates"] == 0
    finally:
        t.close()
    rows = [json.loads(line) for line in (tmp_path / "stage2" / "metrics.jsonl").read_text().splitlines()]
    assert {"kind": "init", "initialised_from": str(newest)}.items() <= rows[0].items()
    # A named checkpoint directory works too, and a run that resumes its own checkpoint ignores init_from.
    named = trainer(tmp_path / "named", "--set", f"run.init_from={newest}")
    named.setup()
    assert named.initialised_from == str(newest)
    named.close()


def test_init_replay_also_starts_with_the_source_replay(tiny_run, tmp_path):
    source = tiny_run[0]
    manifest, state, saved_replay = ckpt.load(ckpt.latest(source / "checkpoints"))
    t = trainer(tmp_path / "stage2", "--set", f"run.init_from={source}", "--set", "run.init_replay=true",
                "--set", "replay.capacity=2000")
    t.setup()
    try:
        assert len(t.replay) == int(saved_replay["count"].sum()) > 0
        np.testing.assert_array_equal(t.replay.recent(0, len(t.replay))["reward"][0],
                                      saved_replay["data"]["reward"][0, :len(t.replay)])
        assert t.counters["env_steps"] == 0
    finally:
        t.close()
    # Without init_from there is nothing to carry; a checkpoint without a replay is refused.
    with pytest.raises(ValueError, match="set run.init_from too"):
        trainer(tmp_path / "a", "--set", "run.init_replay=true")
    bare = ckpt.save(tmp_path / "bare", 240, state, None, manifest["config"])
    with pytest.raises(IncompatibleConfig, match="holds no replay; nothing was loaded"):
        trainer(tmp_path / "b", "--set", f"run.init_from={bare}", "--set", "run.init_replay=true").setup()
    # Another intrinsic reward is recomputed from the replay's affordance maps
    # (tests/training/test_training_relabel.py, which also refuses a replay without maps); plain
    # DreamerV3 has no intrinsic reward to change.
    with pytest.raises(ValueError, match="this dreamerv3 run has none"):
        trainer(tmp_path / "c", "--set", f"run.init_from={source}", "--set", "run.init_replay=true",
                "--set", "replay.capacity=2000", "--set", "ls_imagine.intrinsic_sigma=0.2")
    with pytest.raises(ValueError, match="intrinsic_sigma must be > 0"):
        trainer(tmp_path / "d", "--configs", "intrinsic", "--set", "ls_imagine.intrinsic_sigma=0")


def test_init_from_refuses_another_agent_or_config_and_a_missing_checkpoint(tiny_run, tmp_path):
    source = tiny_run[0]
    with pytest.raises(IncompatibleConfig, match="holds a 'dreamerv3' agent; this run trains 'cpp'"):
        trainer(tmp_path / "a", "--agent", "cpp", "--set", f"run.init_from={source}").setup()
    other = trainer(tmp_path / "b", "--set", f"run.init_from={source}", "--set", "agent.world_model.rssm.deter=96")
    with pytest.raises(IncompatibleConfig, match=r"differs in \['world_model.rssm.deter'\]; nothing was loaded"):
        other.setup()
    with pytest.raises(ValueError, match="no checkpoint there"):
        trainer(tmp_path / "c", "--set", f"run.init_from={tmp_path / 'nowhere'}").setup()
    # Bad input, so the CLI says so without a traceback.
    args = ["train", *TINY, "--steps", "120", "--logdir", str(tmp_path / "d"), "--no-progress",
            "--set", f"run.init_from={tmp_path / 'nowhere'}"]
    assert main(args) == 2


def test_a_resumed_stage_continues_from_its_own_checkpoint(tiny_run, tmp_path):
    from training_helpers import cli, train_args

    logdir = tmp_path / "stage2"
    extra = ["--set", f"run.init_from={tiny_run[0]}"]
    first = cli(train_args(logdir, steps=160, extra=extra))
    assert first.returncode == 0, first.stdout + first.stderr
    again = cli(train_args(logdir, steps=240, extra=extra))
    assert again.returncode == 0, again.stdout + again.stderr
    assert "resumed from" in again.stdout and "initialised from" not in again.stdout
