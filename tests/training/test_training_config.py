"""Config resolution, overrides and bad input (unknown task / agent / preset, bad --set)."""

import json

import pytest

from cpp_mujoco.cli import main
from cpp_mujoco.training.agents import AGENTS
from cpp_mujoco.training.config import (
    TrainConfig,
    apply_override,
    config_diff,
    parse_value,
    resolve,
)


def run_cli(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_defaults_with_no_flags(capsys):
    rc, out, _ = run_cli(capsys, "train", "--print-config")
    cfg = json.loads(out)
    assert rc == 0
    assert cfg["task"] == "cpp_mujoco/HarvestLog-v0" and cfg["agent"] == "cpp" and cfg["seed"] == 0
    assert cfg["preset"] in ("cpu", "paper") and cfg["device"] in ("cpu", "cuda")
    assert cfg["preset"] == ("paper" if cfg["device"] == "cuda" else "cpu")
    assert cfg["logdir"] == "runs/HarvestLog-v0-cpp-0"
    assert cfg["agent_config"]["preset"] == cfg["preset"]


@pytest.mark.parametrize("args, expected", [
    (["--task", "NoSuchTask-v0"], ["unknown task", "cpp_mujoco/HarvestLog-v0", "cpp_mujoco/MineIronOre-v0",
                                   "dmc/"]),
    (["--task", "dmc/cartpole-flying"], ["unknown dm_control task", "dmc/cartpole-swingup"]),
    (["--agent", "ppo"], ["unknown agent 'ppo'", *AGENTS]),
    (["--preset", "huge"], ["unknown preset 'huge'", "debug", "cpu", "paper"]),
    (["--set", "stepz=3"], ["unknown config field 'stepz'", "steps"]),
    (["--set", "agent.world_model.rssm.detr=3"], ["agent.world_model.rssm.detr", "deter"]),
    (["--set", "steps=abc"], ["steps: expected an integer"]),
    (["--set", "agent.precision=float16"], ["agent.precision: expected one of float32, bfloat16", "'float16'"]),
    (["--set", "affordance_labels=blurry"], ["unknown affordance label style 'blurry'", "reach", "zoom"]),
    (["--task", "ShearSheep-v0", "--set", "affordance_labels=zoom"],
     ["no shipped 'zoom'-label affordance net for ShearSheep-v0", "HarvestLog-v0"]),
])
def test_bad_input_lists_valid_choices(capsys, args, expected):
    rc, _, err = run_cli(capsys, "train", *args, "--print-config")
    assert rc == 2
    for text in expected:
        assert text in err, (text, err)
    assert "Traceback" not in err


def test_overrides_flat_and_dotted():
    cfg, agent = TrainConfig(preset="debug"), {}
    apply_override(cfg, agent, "steps", 123)
    apply_override(cfg, agent, "agent.world_model.rssm.deter", 32)
    apply_override(cfg, agent, "agent_config.behavior.entropy", 1e-3)
    r = resolve(cfg, agent)
    assert r.steps == 123 and r.agent_config["world_model"]["rssm"]["deter"] == 32
    assert r.agent_config["behavior"]["entropy"] == 1e-3
    assert r.agent_core_config().world_model.rssm.deter == 32
    # Round trip through JSON gives the same resolved config.
    assert resolve(TrainConfig.from_dict(json.loads(json.dumps(r.to_dict())))).to_dict() == r.to_dict()


def test_config_diff_names_fields_and_ignores_runtime_ones():
    a = resolve(TrainConfig(preset="debug")).to_dict()
    b = resolve(TrainConfig(preset="debug", steps=99, prefill=7, seed=0), {"agent.world_model.rssm.deter": 16}).to_dict()
    diff = config_diff(a, b)
    assert any(d.startswith("prefill (saved 200, now 7)") for d in diff)
    assert any(d.startswith("agent_config.world_model.rssm.deter") for d in diff)
    assert not any(d.startswith("steps") for d in diff)  # extending a run is allowed
    # The compute dtype is a runtime choice, like the device: a run may resume in bfloat16.
    c = resolve(TrainConfig(preset="debug"), {"agent.precision": "bfloat16"}).to_dict()
    assert c["agent_config"]["precision"] == "bfloat16" and config_diff(a, c) == []


def test_config_saved_before_a_field_existed_means_its_default():
    new = resolve(TrainConfig(preset="debug")).to_dict()
    old = {k: v for k, v in new.items() if k != "affordance_labels"}
    assert config_diff(old, new) == []
    assert config_diff(old, {**new, "affordance_labels": "zoom"}) == [
        "affordance_labels (saved 'reach', now 'zoom')"]


def test_the_agent_list_is_the_paper_s():
    assert AGENTS == ("dreamerv3", "ls_imagine", "cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr")


def test_dreamerv3_intrinsic_reward_default_per_task():
    assert resolve(TrainConfig(agent="dreamerv3")).intrinsic is True
    assert resolve(TrainConfig(agent="dreamerv3", intrinsic=False)).intrinsic is False
    assert resolve(TrainConfig(agent="dreamerv3", task="dmc/cartpole-swingup")).intrinsic is False
    with pytest.raises(ValueError, match="affordance model"):
        resolve(TrainConfig(agent="dreamerv3", task="dmc/cartpole-swingup", intrinsic=True))


def test_intrinsic_scale_and_label_style_reach_the_affordance_observer():
    import gymnasium as gym
    import numpy as np

    from cpp_mujoco.training.agents import affordance_observer

    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8)})
    cfg = resolve(TrainConfig(preset="debug", agent="dreamerv3", intrinsic_scale=1.0,
                              affordance_labels="zoom"))
    observer = affordance_observer(cfg, obs_space, labels=False)
    assert observer.pipe.intrinsic.scale == 1.0 and observer.pipe.intrinsic.kind == "gated"
    potential = affordance_observer(resolve(TrainConfig(preset="debug", agent="cpp", intrinsic_reward="potential")),
                                     obs_space, labels=True)
    assert potential.pipe.intrinsic.kind == "potential" and potential.pipe.intrinsic.gamma == 0.997
    assert set(observer.predictor.task_checkpoints) == {"MineIronOre-v0", "HarvestLog-v0"}
    default = affordance_observer(resolve(TrainConfig(preset="debug", agent="dreamerv3")), obs_space, labels=False)
    assert default.pipe.intrinsic.scale == 0.01 and set(default.predictor.task_checkpoints) == {"MineIronOre-v0"}
    with pytest.raises(ValueError, match="dmc tasks do not have"):
        resolve(TrainConfig(task="dmc/cartpole-swingup", preset="debug", affordance_labels="zoom"))
    with pytest.raises(ValueError, match="intrinsic_scale must be >= 0"):
        resolve(TrainConfig(preset="debug", intrinsic_scale=-1.0))
    with pytest.raises(ValueError, match="valid: gated, potential"):
        resolve(TrainConfig(preset="debug", intrinsic_reward="dense"))


def test_pacc_modes_configure_the_cognition_stack():
    from cpp_mujoco.affordance.predictor import SCORE_RANGE
    paper = resolve(TrainConfig(preset="debug", agent="cpp")).cognition_config()
    assert paper.score_range is None and paper.memory.progress_similarity == "max_cos"
    cal = resolve(TrainConfig(preset="debug", agent="cpp_no_umpr", pacc="calibrated",
                              affordance_labels="zoom")).cognition_config()
    assert cal.score_range == SCORE_RANGE["zoom"] and cal.memory.progress_similarity == "reward_weighted"
    assert not cal.regulator.modulate                       # the ablation switch is kept
    with pytest.raises(ValueError, match="valid: paper, calibrated"):
        resolve(TrainConfig(preset="debug", agent="cpp", pacc="tuned"))
    with pytest.raises(ValueError, match="has none"):
        resolve(TrainConfig(preset="debug", agent="dreamerv3", pacc="calibrated"))


def test_spawn_distance_reaches_the_env_and_is_validated():
    from cpp_mujoco.training.envs import make_task_env

    cfg = resolve(TrainConfig(preset="debug", spawn_distance=[5, 8], max_episode_steps=60))
    assert cfg.spawn_distance == [5.0, 8.0]
    env = make_task_env(cfg)
    assert env.unwrapped.task.spawn.min_target_distance == 5.0 and env.spec.max_episode_steps == 60
    env.close()
    assert make_task_env(resolve(TrainConfig(preset="debug"))).unwrapped.task.spawn.min_target_distance == 20.0
    with pytest.raises(ValueError, match="0 <= min < max"):
        resolve(TrainConfig(preset="debug", spawn_distance=[8, 5]))
    with pytest.raises(ValueError, match="dmc tasks have none"):
        resolve(TrainConfig(preset="debug", task="dmc/cartpole-swingup", spawn_distance=[5, 8]))
    # It changes the task, so a run with another spawn_distance is not resumed.
    assert config_diff(cfg.to_dict(), {**cfg.to_dict(), "spawn_distance": [4.6, 7.0]}) == [
        "spawn_distance (saved [5.0, 8.0], now [4.6, 7.0])"]
    # A list of ranges is a mixture, passed to the env as it is; a list of one range is that range.
    mix = resolve(TrainConfig(preset="debug", spawn_distance=[[2, 4.4], [2, 20]]))
    assert mix.spawn_distance == [[2.0, 4.4], [2.0, 20.0]]
    env = make_task_env(mix)
    assert [r.max_target_distance for r in env.unwrapped._spawn_rules] == [4.4, 20.0]
    env.close()
    assert resolve(TrainConfig(preset="debug", spawn_distance=[[5, 8]])).spawn_distance == [5.0, 8.0]
    with pytest.raises(ValueError, match="0 <= min < max"):
        resolve(TrainConfig(preset="debug", spawn_distance=[[2, 4.4], [8, 5]]))


def test_rewarded_fraction_reaches_the_replay_and_is_validated(tmp_path):
    from cpp_mujoco.training.loop import Trainer

    cfg = resolve(TrainConfig(preset="debug", agent="dreamerv3", rewarded_fraction=0.25, rewarded_beta=0.5,
                              steps=100, logdir=str(tmp_path / "run"), progress=False))
    trainer = Trainer(cfg)
    trainer.setup()
    try:
        assert trainer.replay.rewarded_fraction == 0.25 and trainer.replay.rewarded_beta == 0.5
    finally:
        trainer.close()
    with pytest.raises(ValueError, match=r"rewarded_fraction must be in \[0, 1\]"):
        resolve(TrainConfig(preset="debug", rewarded_fraction=-0.1))
    with pytest.raises(ValueError, match=r"rewarded_beta must be in \[0, 1\]"):
        resolve(TrainConfig(preset="debug", rewarded_beta=1.5))
    # It changes what the model learns from, so a run is not resumed with another value.
    assert config_diff(cfg.to_dict(), {**cfg.to_dict(), "rewarded_fraction": 0.0}) == [
        "rewarded_fraction (saved 0.25, now 0.0)"]


def test_exponents_without_a_dot_are_numbers():
    # YAML 1.1 reads "3e-4" as a string; a number field takes it as the number it spells.
    cfg, agent = TrainConfig(preset="debug"), {}
    apply_override(cfg, agent, "steps", parse_value("2e3"))
    apply_override(cfg, agent, "intrinsic_scale", parse_value("5e-1"))
    apply_override(cfg, agent, "agent.actor_opt.lr", parse_value("3e-4"))
    r = resolve(cfg, agent)
    assert r.steps == 2000 and r.intrinsic_scale == 0.5 and r.agent_config["actor_opt"]["lr"] == 3e-4
    with pytest.raises(ValueError, match="expected an integer"):
        apply_override(cfg, agent, "steps", parse_value("2.5e0"))
    with pytest.raises(ValueError, match="expected a number"):
        apply_override(cfg, agent, "intrinsic_scale", parse_value("lots"))


def test_ls_imagine_and_cpp_sections_are_run_config():
    """Table 5 and LS-Imagine's settings are set from the command line, saved resolved, reach the
    built agent and observers, and a changed value is named on resume."""
    import gymnasium as gym
    import numpy as np

    from cpp_mujoco.training.agents import build

    cfg, overrides = TrainConfig(preset="debug", agent="cpp"), {}
    for key, value in (("ls_imagine.jump_threshold", 0.6), ("ls_imagine.zoomed_std", 1.5),
                       ("cpp.phase.tau_explore", 0.3), ("cpp.phase.theta_base", [0.4, 0.5, 0.6]),
                       ("cpp.regulator.lambda_u", 0.0), ("cpp.memory.retrieve_k", 3)):
        apply_override(cfg, overrides, key, value)
    r = resolve(cfg, overrides)
    assert r.ls_imagine["jump_threshold"] == 0.6 and r.cpp["phase"]["theta_base"] == [0.4, 0.5, 0.6]
    again = resolve(TrainConfig.from_dict(json.loads(json.dumps(r.to_dict()))))   # as resumed from config.json
    assert again.to_dict() == r.to_dict()
    cog = r.cognition_config()
    assert cog.phase.tau_explore == 0.3 and cog.phase.theta_base == (0.4, 0.5, 0.6) and cog.regulator.lambda_u == 0.0
    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8)})
    built = build(r, obs_space, gym.spaces.Discrete(12))
    assert built.agent.variant.ls.jump_threshold == 0.6
    observer = built.observers[0]
    assert observer.cog.phase[0].cfg.tau_explore == 0.3 and observer.cog.memory[0].cfg.retrieve_k == 3
    assert observer.aff.pipe.labelers[0].zoomed_std == 1.5 and observer.aff.pipe.labelers[0].max_steps == 64
    # Defaults: the UMPR rescaling of the run's affordance net, LS-Imagine's gate and cap.
    from cpp_mujoco.affordance.predictor import SCORE_RANGE

    d = resolve(TrainConfig(preset="debug", agent="cpp_no_umpr"))
    assert d.cognition_config().regulator.score_range == SCORE_RANGE["reach"]
    assert not d.cognition_config().regulator.modulate and d.ls_imagine["zoomed_std"] == 2.0
    diff = config_diff(d.to_dict(), resolve(TrainConfig(preset="debug", agent="cpp_no_umpr"),
                                            {"cpp.regulator.lambda_u": 0.3}).to_dict())
    assert diff == ["cpp.regulator.lambda_u (saved 0.1, now 0.3)"]


@pytest.mark.parametrize("agent,key,value,match", [
    ("cpp", "cpp.phase.nope", 1, "valid at this level: .*tau_explore"),
    ("cpp", "cpp.phase.theta_base", [0.5, 0.6], "expected a list of 3 values"),
    ("cpp", "cpp.memory.progress_similarity", "mean", "valid: max_cos, reward_weighted"),
    ("cpp", "cpp.regulator.uncertainty_norm", "log", "valid: zscore, ratio"),
    ("cpp", "cpp.regulator.score_range", [0.2, 0.1], "floor < target"),
    ("cpp", "ls_imagine.jump_threshold", "high", "expected a number"),
    ("ls_imagine", "cpp.regulator.lambda_u", 0.0, "agent 'ls_imagine' has no such section"),
    ("dreamerv3", "ls_imagine.jump_threshold", 0.6, "agent 'dreamerv3' has no such section"),
])
def test_bad_section_overrides_are_refused_with_the_reason(agent, key, value, match):
    cfg, overrides = TrainConfig(preset="debug", agent=agent), {}
    apply_override(cfg, overrides, key, value)
    with pytest.raises(ValueError, match=match):
        resolve(cfg, overrides)


def test_view_refuses_an_unknown_task_before_serving(capsys):
    rc, out, err = run_cli(capsys, "view", "--task", "Nope-v0")
    assert rc == 2 and "valid tasks: cpp_mujoco/HarvestLog-v0" in err
    assert "http://" not in out + err                       # no server banner came first
