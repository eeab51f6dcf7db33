"""benchmarks/episode_outcomes.py: success by spawn distance and how close the failures came."""

import json

from training_helpers import load_benchmark


def report(per_episode, mode="mode"):
    return {"task": "cpp_mujoco/HarvestLog-v0", "protocol": {"mode": mode, "spawn_distance": None},
            "per_episode": per_episode}


def test_outcomes_bin_successes_by_start_and_failures_by_closest_approach(tmp_path):
    outcomes = load_benchmark("episode_outcomes")
    reach = {1: [0, 1] + [0] * 10, 2: [0, 0, 0, 0, 3, 0, 6, 0, 0, 0, 0, 0], 3: [0] * 12, 4: [0, 1] + [0] * 10,
             5: [0] * 12, 6: [0] * 12}   # actions taken in reach; failure 2 turned (yaw_left) and walked (forward) there
    episodes = [  # seed, success, steps, start and closest distance (m)
        {"seed": 1, "success": True, "steps": 300, "start_distance": 21.0, "closest_distance": 2.0},
        {"seed": 2, "success": False, "steps": 1000, "start_distance": 22.0, "closest_distance": 3.0},
        {"seed": 3, "success": False, "steps": 1000, "start_distance": 33.0, "closest_distance": 15.0},
        {"seed": 4, "success": True, "steps": 700, "start_distance": 41.0, "closest_distance": 1.0},
        {"seed": 5, "success": False, "steps": 1000, "start_distance": 42.0, "closest_distance": 41.0},
        {"seed": 6, "success": False, "steps": 1000, "start_distance": 25.0, "closest_distance": 4.5},  # at reach
    ]
    episodes = [{**e, "in_reach_actions": reach[e["seed"]], "actions": [0] * 8 + [e["steps"]] + [0] * 3}
                for e in episodes]   # strafe_left on every step
    paths = []
    for name, mode in (("a", "mode"), ("b", "sample")):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(report(episodes, mode)))
    out = tmp_path / "outcomes"
    outcomes.main([str(p) for p in paths] + ["--out", str(out)])
    result = json.loads(out.with_suffix(".json").read_text())
    o = result["reports"][0]["outcomes"]
    assert o["success_rate"] == 100 / 3 and o["failures"] == 4 and o["failures_closest_unknown"] == 0
    by_start = {b["bin"]: b for b in o["by_start_distance"]}
    assert by_start["0-25 m"]["episodes"] == 3 and by_start["0-25 m"]["success_rate"] == 100 / 3   # 25 m included
    assert by_start["30-35 m"]["success_rate"] == 0.0 and by_start["25-30 m"]["success_rate"] is None
    assert by_start["> 40 m"]["median_steps_to_success"] == 700.0
    assert [b["failures"] for b in o["failures_by_closest"]] == [2, 0, 1, 1]   # in reach, -, 10-20, never near
    assert o["median_closest_of_failures"] == 9.75
    in_reach = o["failures_in_reach"]
    assert in_reach["failures"] == 1 and in_reach["median_steps"] == 9.0
    assert in_reach["target_action"] == "attack" and in_reach["target_action_share"] == 0.0
    assert in_reach["failures_never_target_action"] == 1 and in_reach["action_shares"]["forward"] == 6 / 9
    assert o["action_shares"]["strafe_left"] == 1.0 and "strafe_left 100 %" in out.with_suffix(".md").read_text()
    assert [(p["mode"], p["episodes"]) for p in result["pooled"]] == [("mode", 6), ("sample", 6)]
    assert f"| {paths[0]} | mode | 33 (6) |" in out.with_suffix(".md").read_text()


def test_old_reports_get_their_start_distance_from_a_reset_of_the_task():
    outcomes = load_benchmark("episode_outcomes")
    old = report([{"seed": 2 ** 31, "success": False, "steps": 1000}])
    starts = outcomes.start_distances(old)
    assert 20.0 <= starts[2 ** 31] <= 46.0        # HarvestLog-v0 spawns 20-45 m from the nearest trunk
    o = outcomes.outcomes([{**old["per_episode"][0], "start_distance": starts[2 ** 31]}], "attack")
    assert o["failures_closest_unknown"] == 1 and o["failures_in_reach"] is None and o["action_shares"] is None
