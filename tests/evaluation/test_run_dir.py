"""Loading a run (cpp_mujoco.training.run_dir): the latest verified checkpoint's agent, a corrupt one
refused before anything is built; evaluation imports it, and its own helpers, at module level."""

from __future__ import annotations

import ast
import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))
from training_helpers import assert_nested_equal, train_args  # noqa: E402

from cpp_mujoco.cli import build_parser, train_config_from_args  # noqa: E402
from cpp_mujoco.evaluation import evaluate  # noqa: E402
from cpp_mujoco.training import checkpoint as ckpt  # noqa: E402
from cpp_mujoco.training import loop, run_dir  # noqa: E402
from cpp_mujoco.training.config import detect_device  # noqa: E402
from cpp_mujoco.training.run_dir import load_run_agent  # noqa: E402

STEPS = 160  # two checkpoints (every 80 env steps)


@pytest.fixture(scope="module")
def run(tmp_path_factory, one_torch_thread):
    logdir = tmp_path_factory.mktemp("run_dir") / "run"
    args = build_parser().parse_args(train_args(logdir, steps=STEPS) + ["--no-progress", "--eval-episodes", "1"])
    loop.train(train_config_from_args(args))
    return logdir


def test_a_run_loads_its_latest_checkpoint_with_its_weights(run):
    cfg, built, ck, manifest = load_run_agent(run)
    assert ck == ckpt.latest(run / "checkpoints") and manifest["step"] == STEPS
    saved_config = json.loads((run / "config.json").read_text())
    assert cfg.env.task == saved_config["env"]["task"] and cfg.run.agent == "dreamerv3"
    assert cfg.run.device == cfg.agent.device == detect_device("auto")  # this machine's, whatever it trained on
    _, saved, _ = ckpt.load(ck, with_replay=False)
    mine = built.agent.state_dict()
    for part in ("world_model", "behavior"):
        assert_nested_equal(mine[part], saved["agent"][part], part)
    earlier = [p for p in ckpt.list_checkpoints(run / "checkpoints") if p != ck][-1]
    assert load_run_agent(earlier)[2] == earlier  # a checkpoint folder names itself
    assert load_run_agent(earlier)[3]["step"] < STEPS


def test_a_corrupt_checkpoint_is_refused_before_anything_is_built(run, tmp_path, monkeypatch):
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    state = ckpt.latest(copy / "checkpoints") / "state.pt"
    data = bytearray(state.read_bytes())
    data[len(data) // 2] ^= 0xFF
    state.write_bytes(bytes(data))

    def build(*args, **kwargs):
        raise AssertionError("an agent was built from a corrupt checkpoint")

    monkeypatch.setattr(run_dir.agent_registry, "build", build)
    with pytest.raises(ckpt.CheckpointError, match="Refusing to load it"):
        load_run_agent(copy)
    with pytest.raises(ValueError, match="neither a run directory"):
        load_run_agent(tmp_path / "nothing")


@pytest.mark.parametrize("module", [evaluate, run_dir])
def test_loading_and_evaluating_import_at_module_level(module):
    tree = ast.parse(Path(module.__file__).read_text())
    lazy = [f"{fn.name}: line {node.lineno}" for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef)
            for node in ast.walk(fn) if isinstance(node, (ast.Import, ast.ImportFrom))]
    assert not lazy, f"imports inside functions of {module.__name__}: {lazy}"
