"""Config resolution: recipes, overrides, sections and bad input (unknown task / agent / recipe, bad --set)."""

import dataclasses
import json

import numpy as np
import pytest

from cpp_mujoco.cli import main
from cpp_mujoco.core.config import parse_value
from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.training.config import (
    SIZE_RECIPES,
    TrainConfig,
    agent_config,
    config_diff,
    load_recipe,
    recipe_names,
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
    run = cfg["run"]
    assert cfg["env"]["task"] == "cpp_mujoco/HarvestLog-v0" and run["agent"] == "cpp" and run["seed"] == 0
    assert run["device"] in ("cpu", "cuda") and cfg["recipes"] == ["paper" if run["device"] == "cuda" else "cpu"]
    assert cfg["agent"]["world_model"]["rssm"]["deter"] == (4096 if run["device"] == "cuda" else 256)   # its sizes
    assert run["logdir"] == "runs/HarvestLog-v0-cpp-0"
    assert set(cfg) == {"recipes", "derived", "run", "replay", "env", "agent", "ls_imagine", "cpp"}
    # what resolve derived, each with why: the device, the score ranges of calibrated PACC, the logdir
    derived = {d.partition(" = ")[0] for d in cfg["derived"]}
    assert {"run.device", "cpp.score_range", "cpp.regulator.score_range", "cpp.memory.progress_similarity",
            "run.logdir"} <= derived


@pytest.mark.parametrize("args, expected", [
    (["--task", "NoSuchTask-v0"], ["unknown task", "cpp_mujoco/HarvestLog-v0", "cpp_mujoco/MineIronOre-v0",
                                   "dmc/"]),
    (["--task", "dmc/cartpole-flying"], ["unknown dm_control task", "dmc/cartpole-swingup"]),
    (["--agent", "ppo"], ["unknown agent 'ppo'", *REGISTRY.names()]),
    (["--preset", "huge"], ["unknown recipe 'huge'", "debug", "cpu", "paper", "shaped"]),
    (["--configs", "shaped", "stage_far"], ["unknown recipe 'stage_far'", "stage_close", "stage_mid"]),
    (["--set", "stepz=3"], ["unknown config key 'stepz'", "run.steps"]),
    (["--set", "steps=3"], ["unknown config key 'steps'", "did you mean run.steps?"]),
    (["--set", "run.stepz=3"], ["run.stepz", "valid at this level", "steps"]),
    (["--set", "agent.world_model.rssm.detr=3"], ["agent.world_model.rssm.detr", "deter"]),
    (["--set", "run.steps=abc"], ["run.steps: expected an integer"]),
    (["--set", "agent.precision=float16"], ["agent.precision: expected one of auto, float32, bfloat16", "'float16'"]),
    (["--set", "agent.preset=small"], ["agent.preset='small'", "sizes are recipes", "--preset or --configs",
                                        "debug, small, cpu, paper"]),
    (["--set", "ls_imagine.affordance_labels=blurry"], ["unknown affordance label style 'blurry'", "reach", "zoom"]),
    (["--task", "ShearSheep-v0", "--set", "ls_imagine.affordance_labels=zoom"],
     ["no shipped 'zoom'-label affordance net for ShearSheep-v0", "HarvestLog-v0"]),
    (["--configs", "stage_mid"], ["run.init_replay=true", "set run.init_from too"]),
    (["--set", "env.action_repeat=2"], ["env.action_repeat is a dm_control setting"]),
    (["--set", "env.dmc_bins=3"], ["env.dmc_bins is a dm_control setting"]),
    (["--agent", "dreamerv3", "--task", "dmc/cartpole-swingup", "--set", "env.dmc_bins=1"],
     ["env.dmc_bins must be >= 2"]),
])
def test_bad_input_lists_valid_choices(capsys, args, expected):
    rc, _, err = run_cli(capsys, "train", *args, "--print-config")
    assert rc == 2
    for text in expected:
        assert text in err, (text, err)
    assert "Traceback" not in err


def test_overrides_and_recipes_combine_in_order():
    r = resolve({"run.steps": 123, "agent.world_model.rssm.deter": 32, "agent.behavior.entropy": 1e-3}, ["debug"])
    assert r.run.steps == 123 and r.agent.world_model.rssm.deter == 32 and r.agent.behavior.entropy == 1e-3
    assert r.run.prefill == 200 and r.agent.batch_size == 4             # the rest is the debug recipe's
    # A later recipe wins over an earlier one, an override over both.
    staged = resolve({"run.steps": 9000}, ["debug", "shaped", "stage_close"])
    assert staged.recipes == ["debug", "shaped", "stage_close"]
    assert (staged.run.steps, staged.run.prefill, staged.run.train_ratio) == (9000, 1000, 64.0)
    assert staged.env.spawn_distance == [2.0, 4.4] and staged.env.max_episode_steps == 250
    assert staged.replay.capacity == 50000 and staged.ls_imagine.affordance_labels == "zoom"
    assert staged.cpp.pacc == "calibrated" and staged.agent.head_lr_scale == 10
    # Round trip through JSON gives the same config.
    assert TrainConfig.from_dict(json.loads(json.dumps(r.to_dict()))) == r


def test_every_recipe_resolves_and_names_only_section_fields():
    for name in recipe_names():
        if name == "auto":
            continue
        settings = load_recipe(name)
        assert settings and all(k.split(".")[0] in ("run", "replay", "env", "agent", "ls_imagine", "cpp")
                                for k in settings)
        extra = {"run.init_from": "runs/x"} if settings.get("run.init_replay") else {}
        for agent in ("dreamerv3", "cpp"):     # a recipe's sections a run lacks are left out
            resolve({"run.agent": agent, **extra}, ["debug", name])


def test_config_diff_names_fields_and_ignores_runtime_ones():
    a = resolve(recipes=["debug"]).to_dict()
    b = resolve({"run.steps": 99, "run.prefill": 7, "agent.world_model.rssm.deter": 16}, ["debug"]).to_dict()
    diff = config_diff(a, b)
    assert any(d.startswith("run.prefill (saved 200, now 7)") for d in diff)
    assert any(d.startswith("agent.world_model.rssm.deter") for d in diff)
    assert not any(d.startswith("run.steps") for d in diff)  # extending a run is allowed
    # The compute dtype is a runtime choice, like the device: a run may resume in bfloat16.
    c = resolve({"agent.precision": "bfloat16"}, ["debug"]).to_dict()
    assert c["agent"]["precision"] == "bfloat16" and config_diff(a, c) == []
    # The same values reached through other recipes are the same run.
    assert config_diff(a, {**a, "recipes": ["debug", "cpu"]}) == []


def test_config_saved_before_a_field_existed_means_its_default():
    new = resolve(recipes=["debug"]).to_dict()
    old = json.loads(json.dumps(new))
    del old["ls_imagine"]["affordance_labels"]
    assert config_diff(old, new) == []
    changed = json.loads(json.dumps(new))
    changed["ls_imagine"]["affordance_labels"] = "zoom"
    assert config_diff(old, changed) == ["ls_imagine.affordance_labels (saved 'reach', now 'zoom')"]


def test_size_recipes_set_the_same_agent_keys_so_a_later_one_replaces_the_sizes_whole():
    keys = {name: {k for k in load_recipe(name) if k.startswith("agent.")} for name in SIZE_RECIPES}
    assert len({frozenset(k) for k in keys.values()}) == 1 and "agent.world_model.rssm.deter" in keys["cpu"]
    for first in SIZE_RECIPES:
        assert resolve(recipes=[first, "small"]).agent == resolve(recipes=["small"]).agent
    # agent_config is a recipe's agent section before the run fills seed, device and precision
    run = resolve({"run.seed": 3}, ["small"]).agent
    assert run.seed == 3 and run.device != "auto" and run.precision != "auto"
    assert dataclasses.replace(run, seed=0, device="auto", precision="auto") == agent_config("small")


def test_a_run_saved_with_agent_preset_loads_and_resumes():
    # config.json of runs trained before the sizes were recipes has agent.preset: it loads, and a
    # resume of the same sizes finds nothing changed.
    new = resolve(recipes=["debug"]).to_dict()
    old = json.loads(json.dumps(new))
    old["agent"] = {"preset": "debug", **old["agent"]}
    assert TrainConfig.from_dict(old) == TrainConfig.from_dict(new) and config_diff(old, new) == []


def test_a_config_of_the_old_flat_format_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="saved by an older version"):
        TrainConfig.from_dict({"task": "cpp_mujoco/HarvestLog-v0", "agent": "cpp", "preset": "debug"})
    bad = resolve(recipes=["debug"]).to_dict()
    bad["run"]["stepz"] = 3
    with pytest.raises(ValueError, match=r"run\.: unknown config keys \['stepz'\]"):
        TrainConfig.from_dict(bad)


def test_the_agent_list_is_the_paper_s():
    assert REGISTRY.names() == ("dreamerv3", "ls_imagine", "cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr")


def test_dreamerv3_is_plain_and_the_intrinsic_variant_is_a_named_recipe():
    """`--agent dreamerv3` is the paper's baseline, plain DreamerV3 (no ls_imagine section, no
    intrinsic head, no affordance observer); LS-Imagine's intrinsic reward is `--configs intrinsic`."""
    import gymnasium as gym

    from cpp_mujoco.agents import build

    plain = resolve({"run.agent": "dreamerv3"}, ["debug"])
    assert plain.ls_imagine is None and plain.cpp is None
    obs = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
                           "inventory": gym.spaces.Box(0, np.inf, (8,), np.float32)})
    built = build(plain, obs, gym.spaces.Discrete(12))
    assert set(built.agent.wm.heads) == {"reward", "cont"} and built.observers == []
    variant = resolve({"run.agent": "dreamerv3"}, ["debug", "intrinsic"])
    assert variant.ls_imagine.intrinsic_head is True and variant.recipes == ["debug", "intrinsic"]
    assert "intrinsic" in build(variant, obs, gym.spaces.Discrete(12)).agent.wm.heads
    assert resolve({"run.agent": "dreamerv3", "env.task": "dmc/cartpole-swingup"}).ls_imagine is None
    with pytest.raises(ValueError, match="affordance model"):
        resolve({"run.agent": "dreamerv3", "env.task": "dmc/cartpole-swingup", "ls_imagine.intrinsic_head": True})
    with pytest.raises(ValueError, match="agent ls_imagine requires ls_imagine.intrinsic_head=True"):
        resolve({"run.agent": "ls_imagine", "ls_imagine.intrinsic_head": False})
    with pytest.raises(ValueError, match="train dreamerv3 there"):
        resolve({"run.agent": "cpp", "env.task": "dmc/cartpole-swingup"})


def test_intrinsic_scale_and_label_style_reach_the_affordance_observer():
    import gymnasium as gym

    from cpp_mujoco.agents.observers import affordance_observer

    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8)})
    cfg = resolve({"run.agent": "dreamerv3", "ls_imagine.intrinsic_scale": 1.0,
                   "ls_imagine.affordance_labels": "zoom"}, ["debug", "intrinsic"])
    observer = affordance_observer(cfg, obs_space, labels=False)
    assert observer.pipe.intrinsic.scale == 1.0 and observer.pipe.intrinsic.kind == "gated"
    potential = affordance_observer(resolve({"ls_imagine.intrinsic_reward": "potential"}, ["debug"]),
                                    obs_space, labels=True)
    assert potential.pipe.intrinsic.kind == "potential" and potential.pipe.intrinsic.gamma == 0.997
    assert set(observer.predictor.task_checkpoints) == {"MineIronOre-v0", "HarvestLog-v0"}
    default = affordance_observer(resolve({"run.agent": "dreamerv3"}, ["debug", "intrinsic"]), obs_space,
                                  labels=False)
    assert default.pipe.intrinsic.scale == 0.01 and set(default.predictor.task_checkpoints) == {"MineIronOre-v0"}
    with pytest.raises(ValueError, match="LS-Imagine's parts; this dreamerv3 run has none"):
        resolve({"run.agent": "dreamerv3", "env.task": "dmc/cartpole-swingup",
                 "ls_imagine.affordance_labels": "zoom"}, ["debug"])
    with pytest.raises(ValueError, match="intrinsic_scale must be >= 0"):
        resolve({"ls_imagine.intrinsic_scale": -1.0}, ["debug"])
    with pytest.raises(ValueError, match="valid: gated, potential"):
        resolve({"ls_imagine.intrinsic_reward": "dense"}, ["debug"])


def test_pacc_modes_configure_the_cognition_stack():
    from cpp_mujoco.affordance.predictor import SCORE_RANGE
    paper = resolve({"cpp.pacc": "paper"}, ["debug"]).cpp
    assert paper.score_range is None and paper.memory.progress_similarity == "max_cos"
    default = resolve({"env.task": "cpp_mujoco/HarvestSand-v0"}, ["debug"]).cpp   # calibrated, the task's range
    assert default.pacc == "calibrated" and default.score_range == SCORE_RANGE["reach"]["HarvestSand-v0"]
    cal = resolve({"run.agent": "cpp_no_umpr", "ls_imagine.affordance_labels": "zoom"}, ["debug"]).cpp
    assert cal.score_range == SCORE_RANGE["zoom"]["HarvestLog-v0"] and cal.memory.progress_similarity == "reward_weighted"
    assert not cal.regulator.modulate                       # the ablation switch is kept
    # an explicit setting wins over what the mode derives
    raw = resolve({"cpp.memory.progress_similarity": "max_cos"}, ["debug"]).cpp
    assert raw.memory.progress_similarity == "max_cos" and raw.score_range == SCORE_RANGE["reach"]["HarvestLog-v0"]
    with pytest.raises(ValueError, match="expected one of paper, calibrated"):
        resolve({"cpp.pacc": "tuned"}, ["debug"])
    with pytest.raises(ValueError, match="has none"):
        resolve({"run.agent": "dreamerv3", "cpp.pacc": "calibrated"}, ["debug"])


def test_dmc_bins_is_a_dm_control_setting_of_at_least_two_bins():
    dmc = {"run.agent": "dreamerv3", "env.task": "dmc/cartpole-swingup"}
    assert resolve(dmc).env.dmc_bins is None             # continuous actions by default
    assert resolve({**dmc, "env.dmc_bins": 5}).env.dmc_bins == 5
    with pytest.raises(ValueError, match="env.dmc_bins is a dm_control setting.*HarvestLog-v0 has Discrete actions"):
        resolve({"env.dmc_bins": 3}, ["debug"])
    with pytest.raises(ValueError, match=r"env.dmc_bins must be >= 2 \(or None: continuous actions\), got 1"):
        resolve({**dmc, "env.dmc_bins": 1})
    with pytest.raises(ValueError, match="env.dmc_bins must be >= 2"):
        resolve({**dmc, "env.dmc_bins": 0})


def test_spawn_distance_reaches_the_env_and_is_validated():
    from cpp_mujoco.training.envs import make_task_env

    cfg = resolve({"env.spawn_distance": [5, 8], "env.max_episode_steps": 60}, ["debug"])
    assert cfg.env.spawn_distance == [5.0, 8.0]
    env = make_task_env(cfg)
    assert env.unwrapped.task.spawn.min_target_distance == 5.0 and env.spec.max_episode_steps == 60
    env.close()
    assert make_task_env(resolve(recipes=["debug"])).unwrapped.task.spawn.min_target_distance == 20.0
    with pytest.raises(ValueError, match="0 <= min < max"):
        resolve({"env.spawn_distance": [8, 5]}, ["debug"])
    with pytest.raises(ValueError, match="dmc tasks have none"):
        resolve({"run.agent": "dreamerv3", "env.task": "dmc/cartpole-swingup", "env.spawn_distance": [5, 8]})
    with pytest.raises(ValueError, match="env.spawn_distance: expected a list"):
        resolve({"env.spawn_distance": 5}, ["debug"])
    # It changes the task, so a run with another spawn_distance is not resumed.
    other = cfg.to_dict()
    other["env"]["spawn_distance"] = [4.6, 7.0]
    assert config_diff(cfg.to_dict(), other) == ["env.spawn_distance (saved [5.0, 8.0], now [4.6, 7.0])"]
    # A list of ranges is a mixture, passed to the env as it is; a list of one range is that range.
    mix = resolve({"env.spawn_distance": [[2, 4.4], [2, 20]]}, ["debug"])
    assert mix.env.spawn_distance == [[2.0, 4.4], [2.0, 20.0]]
    env = make_task_env(mix)
    assert [r.max_target_distance for r in env.unwrapped._spawn_rules] == [4.4, 20.0]
    env.close()
    assert resolve({"env.spawn_distance": [[5, 8]]}, ["debug"]).env.spawn_distance == [5.0, 8.0]
    with pytest.raises(ValueError, match="0 <= min < max"):
        resolve({"env.spawn_distance": [[2, 4.4], [8, 5]]}, ["debug"])


def test_rewarded_fraction_reaches_the_replay_and_is_validated(tmp_path):
    from cpp_mujoco.training.loop import Trainer

    cfg = resolve({"run.agent": "dreamerv3", "replay.rewarded_fraction": 0.25, "replay.rewarded_beta": 0.5,
                   "run.steps": 100, "run.logdir": str(tmp_path / "run"), "run.progress": False}, ["debug"])
    trainer = Trainer(cfg)
    trainer.setup()
    try:
        assert trainer.replay.rewarded_fraction == 0.25 and trainer.replay.rewarded_beta == 0.5
    finally:
        trainer.close()
    with pytest.raises(ValueError, match=r"rewarded_fraction must be in \[0, 1\]"):
        resolve({"replay.rewarded_fraction": -0.1}, ["debug"])
    with pytest.raises(ValueError, match=r"rewarded_beta must be in \[0, 1\]"):
        resolve({"replay.rewarded_beta": 1.5}, ["debug"])
    # It changes what the model learns from, so a run is not resumed with another value.
    other = cfg.to_dict()
    other["replay"]["rewarded_fraction"] = 0.0
    assert config_diff(cfg.to_dict(), other) == ["replay.rewarded_fraction (saved 0.25, now 0.0)"]


def test_exponents_without_a_dot_are_numbers():
    # YAML 1.1 reads "3e-4" as a string; a number field takes it as the number it spells.
    r = resolve({"run.steps": parse_value("2e3"), "ls_imagine.intrinsic_scale": parse_value("5e-1"),
                 "agent.actor_opt.lr": parse_value("3e-4")}, ["debug"])
    assert r.run.steps == 2000 and r.ls_imagine.intrinsic_scale == 0.5 and r.agent.actor_opt.lr == 3e-4
    with pytest.raises(ValueError, match="expected an integer"):
        resolve({"run.steps": parse_value("2.5e0")}, ["debug"])
    with pytest.raises(ValueError, match="expected a number"):
        resolve({"ls_imagine.intrinsic_scale": parse_value("lots")}, ["debug"])


def test_ls_imagine_and_cpp_sections_are_run_config():
    """Table 5 and LS-Imagine's settings are set from the command line, saved resolved, reach the
    built agent and observers, and a changed value is named on resume."""
    import gymnasium as gym

    from cpp_mujoco.agents import build

    r = resolve({"ls_imagine.jump_threshold": 0.6, "ls_imagine.zoomed_std": 1.5, "cpp.phase.tau_explore": 0.3,
                 "cpp.phase.theta_base": [0.4, 0.5, 0.6], "cpp.regulator.lambda_u": 0.0,
                 "cpp.memory.retrieve_k": 3}, ["debug"])
    assert r.ls_imagine.jump_threshold == 0.6 and r.to_dict()["cpp"]["phase"]["theta_base"] == [0.4, 0.5, 0.6]
    again = TrainConfig.from_dict(json.loads(json.dumps(r.to_dict())))   # as resumed from config.json
    assert again == r
    cog = r.cpp
    assert cog.phase.tau_explore == 0.3 and cog.phase.theta_base == (0.4, 0.5, 0.6) and cog.regulator.lambda_u == 0.0
    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8)})
    built = build(r, obs_space, gym.spaces.Discrete(12))
    assert built.agent.parts.imagination.ls.jump_threshold == 0.6
    observer = built.observers[0]
    cognition = built.agent.conditioner.cog
    assert cognition.phase[0].cfg.tau_explore == 0.3 and cognition.memory[0].cfg.retrieve_k == 3
    assert observer.aff.pipe.labelers[0].zoomed_std == 1.5 and observer.aff.pipe.labelers[0].max_steps == 64
    # Defaults: the UMPR rescaling of the run's affordance net, LS-Imagine's gate and cap.
    from cpp_mujoco.affordance.predictor import SCORE_RANGE

    d = resolve({"run.agent": "cpp_no_umpr"}, ["debug"])
    assert d.cpp.regulator.score_range == SCORE_RANGE["reach"]["HarvestLog-v0"]
    assert not d.cpp.regulator.modulate and d.ls_imagine.zoomed_std == 2.0
    diff = config_diff(d.to_dict(), resolve({"run.agent": "cpp_no_umpr", "cpp.regulator.lambda_u": 0.3},
                                            ["debug"]).to_dict())
    assert diff == ["cpp.regulator.lambda_u (saved 0.1, now 0.3)"]


@pytest.mark.parametrize("agent,key,value,match", [
    ("cpp", "cpp.phase.nope", 1, "valid at this level: .*tau_explore"),
    ("cpp", "cpp.phase.theta_base", [0.5, 0.6], "expected a list of 3 values"),
    ("cpp", "cpp.memory.progress_similarity", "mean", "valid: max_cos, reward_weighted"),
    ("cpp", "cpp.regulator.uncertainty_norm", "log", "valid: zscore, ratio"),
    ("cpp", "cpp.regulator.score_range", [0.2, 0.1], "floor < target"),
    ("cpp", "cpp.phase", 1, "cpp.phase is a section"),
    ("cpp", "ls_imagine.jump_threshold", "high", "expected a number"),
    ("ls_imagine", "cpp.regulator.lambda_u", 0.0, "agent 'ls_imagine' has none"),
    ("dreamerv3", "cpp.regulator.lambda_u", 0.0, "agent 'dreamerv3' has none"),
])
def test_bad_section_overrides_are_refused_with_the_reason(agent, key, value, match):
    with pytest.raises(ValueError, match=match):
        resolve({"run.agent": agent, key: value}, ["debug"])


def test_view_refuses_an_unknown_task_before_serving(capsys):
    rc, out, err = run_cli(capsys, "view", "--task", "Nope-v0")
    assert rc == 2 and "valid tasks: cpp_mujoco/HarvestLog-v0" in err
    assert "http://" not in out + err                       # no server banner came first


def test_the_saved_config_holds_the_precision_auto_chose(monkeypatch):
    from cpp_mujoco.agent import agent as agent_module

    monkeypatch.setattr(agent_module, "cpu_has_native_bfloat16", lambda: True)
    assert resolve({"run.device": "cpu"}).agent.precision == "bfloat16"
    assert resolve({"run.device": "cpu"}, ["debug"]).agent.precision == "float32"    # the debug sizes pin it
    monkeypatch.setattr(agent_module, "cpu_has_native_bfloat16", lambda: False)
    saved = resolve({"run.device": "cpu"})
    assert saved.agent.precision == "float32"
    # A resume on a machine that chooses otherwise is not refused: precision is a runtime field.
    other = saved.to_dict()
    other["agent"]["precision"] = "bfloat16"
    assert config_diff(saved.to_dict(), other) == []


def test_with_overrides_edits_a_resolved_config_section_by_section():
    from cpp_mujoco.training.config import with_overrides

    base = resolve({"run.agent": "dreamerv3", "ls_imagine.intrinsic_head": False}, ["debug"])
    edited = with_overrides(base, {"env.task": "cpp_mujoco/ShearSheep-v0", "agent.behavior.horizon": 7})
    assert edited.env.task == "cpp_mujoco/ShearSheep-v0" and edited.agent.behavior.horizon == 7
    assert base.env.task == "cpp_mujoco/HarvestLog-v0" and base.agent.behavior.horizon != 7   # a copy
    with pytest.raises(ValueError, match="has no ls_imagine section"):
        with_overrides(base, {"ls_imagine.jump_threshold": 0.6})
    with pytest.raises(ValueError, match="run.steps: expected an integer"):
        with_overrides(base, {"run.steps": "many"})


@pytest.mark.parametrize("agent", REGISTRY.names())
def test_every_registered_agent_offers_the_agent_interface(agent):
    import gymnasium as gym

    from cpp_mujoco.core.interfaces import AgentLike, Observer
    from cpp_mujoco.agents import build

    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (16, 16, 3), np.uint8)})
    built = build(resolve({"run.agent": agent}, ["debug"]), obs_space, gym.spaces.Discrete(12))
    assert isinstance(built.agent, AgentLike) and all(isinstance(o, Observer) for o in built.observers)
    assert not isinstance(object(), AgentLike)
