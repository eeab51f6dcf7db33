"""Task levels (docs/decisions.md "Levels: easy, medium, hard"): what a level sets, that `hard` is the
task itself, and how bad levels are refused, from `gymnasium.make` and from the run config."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cpp_mujoco.envs import ForageEnv, get_spec
from cpp_mujoco.envs.config import EnvConfig
from cpp_mujoco.envs.spec import LEVELS, SpawnRule, parse_spec

# The eye's distance to the nearest target at spawn, per level. The rule's own numbers are measured
# from a point 1 m above the feet (trees, sand, water), from the sheep's centre (each sheep of the
# herd is drawn in the range) or between cave cell centres (1 m beyond an ore's face), so the eye
# sees them within about 1.2 m of the rule.
EYE_DISTANCE = {"easy": (1.5, 5.0), "medium": (3.0, 10.8)}
SEEDS = range(4)


def test_every_task_has_the_three_levels(task):
    spec = get_spec(task)
    assert tuple(spec.levels) == LEVELS and spec.level == "hard"
    assert spec.levels["hard"].spawn == spec.spawn and spec.levels["hard"].max_episode_steps == spec.max_episode_steps
    easy, medium, hard = (spec.levels[n] for n in LEVELS)
    # Easier levels are nearer and no longer: easy's range ends where medium's begins.
    assert easy.spawn.max_target_distance == medium.spawn.min_target_distance
    assert easy.max_episode_steps <= medium.max_episode_steps < hard.max_episode_steps


@pytest.mark.parametrize("level", ["easy", "medium"])
def test_a_level_sets_the_spawn_rule_and_the_episode_limit(task, level, make):
    env = make(task, level=level)
    chosen = get_spec(task).levels[level]
    assert env.unwrapped.level == level and env.unwrapped.task.level == level
    assert env.unwrapped.task.spawn == chosen.spawn
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps == chosen.max_episode_steps
    lo, hi = EYE_DISTANCE[level]
    distances = [env.reset(seed=seed)[1]["target_distance"] for seed in SEEDS]
    assert all(lo <= d <= hi for d in distances), distances


def test_the_level_limit_truncates_and_an_explicit_one_replaces_it(make):
    def length(env) -> int:
        env.reset(seed=0)
        for t in range(1, 2000):
            if env.step(0)[3]:  # noop never succeeds: the episode ends by truncation only
                return t
        raise AssertionError("never truncated")

    assert length(make("cpp_mujoco/ShearSheep-v0", level="easy")) == 250
    assert length(make("cpp_mujoco/ShearSheep-v0", level="easy", max_episode_steps=300)) == 300
    assert make("cpp_mujoco/ShearSheep-v0", level="easy", max_episode_steps=300).spec.max_episode_steps == 300


def test_spawn_distance_replaces_the_levels_rule_and_keeps_its_limit(make):
    env = make("cpp_mujoco/HarvestLog-v0", level="easy", spawn_distance=(5.0, 8.0))
    assert env.unwrapped.task.spawn == SpawnRule(5.0, 8.0)
    assert env.spec.max_episode_steps == get_spec("HarvestLog-v0").levels["easy"].max_episode_steps
    assert env.unwrapped.level == "easy"


def test_hard_is_the_default_task_bit_for_bit(task, make):
    default, hard = make(task), make(task, level="hard")
    assert hard.unwrapped.level == default.unwrapped.level == "hard"
    assert hard.unwrapped.task == default.unwrapped.task and hard.spec.max_episode_steps == default.spec.max_episode_steps
    (obs_d, info_d), (obs_h, info_h) = default.reset(seed=11), hard.reset(seed=11)
    assert info_d == info_h
    for key in obs_d:
        np.testing.assert_array_equal(obs_d[key], obs_h[key])
    for action in np.random.default_rng(5).integers(0, 12, 20).tolist():
        *rest_d, info_d = default.step(action)
        *rest_h, info_h = hard.step(action)
        assert rest_d[1:] == rest_h[1:] and info_d == info_h
        for key in rest_d[0]:
            np.testing.assert_array_equal(rest_d[0][key], rest_h[0][key])


@pytest.mark.parametrize("level", ["easy", "medium"])
def test_check_env_stays_clean_at_a_level(level, make):
    def warned(env) -> set[str]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=False)
        return {str(w.message) for w in caught}

    # Passes, and warns of nothing the task itself does not (its unbounded inventory counts).
    assert warned(make("cpp_mujoco/MineIronOre-v0", level=level)) == warned(make("cpp_mujoco/MineIronOre-v0"))


@pytest.mark.parametrize("bad", ["nightmare", "Easy", "", 2])
def test_a_bad_level_is_refused_with_the_valid_ones(bad):
    with pytest.raises(ValueError, match="valid levels: easy, medium, hard"):
        gym.make("cpp_mujoco/HarvestLog-v0", level=bad)
    with pytest.raises(ValueError, match="valid levels: easy, medium, hard"):
        ForageEnv(get_spec("HarvestLog-v0"), level=bad)


def _raw(**extra):
    return {"id": "x/T-v0", "minedojo_task": "t", "prompt": "p", "max_episode_steps": 100,
            "world": {"generator": "surface"}, "target": {"item": "log", "action": "attack", "block": "log"}, **extra}


@pytest.mark.parametrize("levels, message", [
    ({"hard": {"spawn": {}, "max_episode_steps": 5}}, r"unknown level\(s\) \['hard'\]"),
    ({"nightmare": {"spawn": {}, "max_episode_steps": 5}}, r"unknown level\(s\) \['nightmare'\]"),
    ({"easy": {"spawn": {"min_target_distance": 2.0, "max_target_distance": 4.4}}}, r"levels.easy: missing \['max_episode_steps'\]"),
    ({"easy": {"spawn": {"min_target_distance": 5.0, "max_target_distance": 4.4}, "max_episode_steps": 5}},
     r"levels.easy.spawn: needs 0 <= min_target_distance < max_target_distance"),
    ({"medium": {"spawn": {"min_target_distance": 4.4, "max_target_distance": 10.0}, "max_episode_steps": 0}},
     r"levels.medium: max_episode_steps must be an int >= 1"),
    ({"easy": {"spawn": {"near": 2.0}, "max_episode_steps": 5}}, r"levels.easy.spawn: unknown field\(s\) \['near'\]"),
])
def test_a_bad_levels_section_is_refused_by_name(levels, message):
    with pytest.raises(ValueError, match=message):
        parse_spec(_raw(levels=levels), where="t.yaml")


def test_a_task_file_without_levels_has_only_hard():
    spec = parse_spec(_raw())
    assert tuple(spec.levels) == ("hard",) and spec.at_level("hard") is spec
    with pytest.raises(ValueError, match="valid levels: hard"):
        spec.at_level("easy")


def test_env_level_resolves_in_the_run_config_and_reaches_the_env():
    from cpp_mujoco.training.config import resolve
    from cpp_mujoco.training.envs import make_task_env

    cfg = resolve({"env.level": "easy"}, ["debug"])
    assert cfg.env.level == "easy" and cfg.env.spawn_distance is None and cfg.env.max_episode_steps is None
    env = make_task_env(cfg)
    easy = get_spec("HarvestLog-v0").levels["easy"]
    assert env.unwrapped.level == "easy" and env.spec.max_episode_steps == easy.max_episode_steps
    assert env.unwrapped.task.spawn == easy.spawn
    env.close()
    # An explicit limit or spawn range still wins over the level's.
    env = make_task_env(resolve({"env.level": "medium", "env.max_episode_steps": 60, "env.spawn_distance": [5, 8]},
                                ["debug"]))
    assert env.unwrapped.level == "medium" and env.spec.max_episode_steps == 60
    assert env.unwrapped.task.spawn == SpawnRule(5.0, 8.0)
    env.close()
    assert resolve({"env.level": "hard"}, ["debug"]).env.level is None  # one spelling of the task itself


def test_env_level_is_validated_and_refused_for_dmc():
    assert EnvConfig(task="ShearSheep-v0", level="medium").resolved().level == "medium"
    with pytest.raises(ValueError, match="env.level: unknown level 'nightmare'.*valid levels: easy, medium, hard"):
        EnvConfig(level="nightmare").resolved()
    with pytest.raises(ValueError, match="env.level picks one of a cpp_mujoco task's levels; dmc tasks have none"):
        EnvConfig(task="dmc/cartpole-swingup", level="easy").resolved()
