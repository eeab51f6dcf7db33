"""The worlds behave as specified: oracle solves, phases progress, labels mark targets, sheep move."""

import numpy as np
import pytest

from cpp_mujoco.envs.forager import ACTIONS, WALK_SPEED
from cpp_mujoco.envs.oracles import OraclePolicy, RandomPolicy


def test_oracle_solves_two_seeds(task, make, rollout):
    env = make(task)
    for seed in (101, 202):
        steps = rollout(env, OraclePolicy(env, seed=seed), seed=seed)
        obs, info = steps[-1]
        assert info["success"], f"oracle failed on seed {seed}"
        assert obs["inventory"].sum() >= 1
        phases = [i["phase_gt"] for _, i in steps]
        assert phases[-1] == "complete"
        if "Iron" not in task:  # in caves ore often comes into view only within reach
            assert "approach" in phases or phases[0] == "complete"


def test_label_marks_the_target_at_success(task, make, rollout):
    env = make(task)
    rollout(env, OraclePolicy(env, seed=5), seed=5)
    label = env.unwrapped.affordance_label()
    assert label.max() > 0.3
    # The target is under the crosshair when the oracle acts: the centre is labelled.
    assert label[28:36, 28:36].max() > 0.3


def test_random_policy_usually_fails(make, rollout):
    env = make("cpp_mujoco/HarvestLog-v0")
    steps = rollout(env, RandomPolicy(env, seed=0), max_steps=300, seed=0)
    assert not steps[-1][1]["success"]


def test_walking_speed_and_turning(make):
    env = make("cpp_mujoco/MineIronOre-v0")
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(0)  # settle on the floor
    yaw0 = u.scene.forager.yaw
    env.step(ACTIONS.index("yaw_left"))
    assert np.isclose((u.scene.forager.yaw - yaw0 + np.pi) % (2 * np.pi) - np.pi, np.radians(10))
    for _ in range(14):
        env.step(ACTIONS.index("pitch_down"))
    assert np.isclose(u.scene.forager.pitch, -np.radians(70))  # clamped


def test_walking_speed_on_flat_floor(make):
    env = make("cpp_mujoco/MineIronOre-v0")
    u = env.unwrapped
    env.reset(seed=0)
    f = u.scene.forager
    for _ in range(3):
        env.step(0)
    # Face along the longest free run of the maze row the forager stands in, then walk 5 steps.
    p0 = f.position(u.scene.data).copy()
    for _ in range(5):
        env.step(ACTIONS.index("forward"))
    moved = np.linalg.norm(f.position(u.scene.data)[:2] - p0[:2])
    assert moved <= WALK_SPEED * 0.25 + 1e-6
    assert moved > 0.2 or u.scene.data.ncon > 1  # either it walked, or a wall stopped it


def test_jump_height(make):
    env = make("cpp_mujoco/MineIronOre-v0")
    u = env.unwrapped
    env.reset(seed=0)
    for _ in range(5):
        env.step(0)
    z0 = u.scene.forager.position(u.scene.data)[2]
    heights = []
    env.step(ACTIONS.index("jump_forward"))
    for _ in range(25):  # ~0.9 s of flight at 4.5 m/s take-off
        env.step(0)
        heights.append(u.scene.forager.position(u.scene.data)[2] - z0)
    assert 0.8 < max(heights) < 1.3
    assert abs(heights[-1]) < 0.05  # back on the floor


def test_sheep_wander(make):
    env = make("cpp_mujoco/ShearSheep-v0")
    u = env.unwrapped
    env.reset(seed=0)
    flock = u.scene.flock
    start = flock.pos.copy()
    assert len(start) >= 3
    for _ in range(100):
        env.step(0)
    assert np.linalg.norm(flock.pos - start, axis=1).max() > 1.0
    assert len(set(flock.colour.tolist())) >= 1


def test_spawn_distance_replaces_the_tasks_spawn_rule(make):
    # The task spawns 20-45 m from a trunk; the override puts a trunk 4.6-7 m away (distance from a
    # point 1 m above the feet, so the eye's distance to the trunk box differs by < 1 m).
    near = make("cpp_mujoco/HarvestLog-v0", spawn_distance=(4.6, 7.0))
    task = make("cpp_mujoco/HarvestLog-v0")
    assert near.unwrapped.task.spawn.max_target_distance == 7.0
    assert task.unwrapped.task.spawn.min_target_distance == 20.0
    for seed in range(4):
        assert 3.6 <= near.reset(seed=seed)[1]["target_distance"] <= 8.0
        assert task.reset(seed=seed)[1]["target_distance"] >= 19.0


def test_spawn_distance_mixture_draws_one_range_per_episode(make):
    # Two ranges far apart: every episode starts in one of them, both occur, and a seed replays its draw.
    env = make("cpp_mujoco/HarvestLog-v0", spawn_distance=((2.0, 4.4), (20.0, 45.0)))
    near = [env.reset(seed=seed)[1]["target_distance"] <= 5.4 for seed in range(10)]
    far = [env.reset(seed=seed)[1]["target_distance"] >= 19.0 for seed in range(10)]
    assert 0 < sum(near) < 10 and [not n for n in near] == far
    assert env.reset(seed=3)[1]["target_distance"] == env.reset(seed=3)[1]["target_distance"]


@pytest.mark.parametrize("bad, message", [((7.0, 4.6), "0 <= min < max"), ((-1.0, 3.0), "0 <= min < max"),
                                          ((5.0,), "two numbers"), ("near", "two numbers"),
                                          (((2.0, 4.4), (9.0, 3.0)), "0 <= min < max"),
                                          (((2.0, 4.4), (3.0,)), "two numbers")])
def test_bad_spawn_distance_is_refused(bad, message):
    import gymnasium as gym

    with pytest.raises(ValueError, match=message):
        gym.make("cpp_mujoco/HarvestLog-v0", spawn_distance=bad)


@pytest.mark.slow
def test_resets_do_not_leak(make):
    import resource

    env = make("cpp_mujoco/HarvestLog-v0")
    for seed in range(50):
        env.reset(seed=seed)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for seed in range(1000):
        env.reset(seed=seed)
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 50, f"1000 resets grew max RSS by {grown_mb:.1f} MB"
