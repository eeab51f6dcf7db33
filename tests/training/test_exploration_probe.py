"""benchmarks/exploration.py: the probe of how far a policy gets and what affordance signal it sees."""

import json

from training_helpers import load_benchmark


def load_probe():
    return load_benchmark("exploration")


def test_hold_random_keeps_each_action_for_hold_steps():
    probe = load_probe()
    policy = probe.HoldRandom(hold=4, seed=0)
    actions = [policy() for _ in range(40)]
    blocks = [actions[i:i + 4] for i in range(0, 40, 4)]
    assert all(len(set(b)) == 1 for b in blocks)
    assert len({b[0] for b in blocks}) > 1   # and it does change between blocks


def test_probe_measures_the_oracle_reaching_a_target_and_writes_results(tmp_path):
    probe = load_probe()
    out = tmp_path / "exploration"
    probe.main(["--episodes", "1", "--holds", "4", "--max-episode-steps", "300", "--out", str(out)])
    result = json.loads(out.with_suffix(".json").read_text())
    rows = {r["policy"]: r for r in result["policies"]}
    assert set(rows) == {"oracle", "random", "random (hold 4)"}
    oracle = rows["oracle"]
    assert oracle["success_rate"] == 100 and oracle["episodes_with_signal"] == 100
    assert oracle["closest_m_median"] <= 4.5          # it attacked a trunk within reach
    assert oracle["farthest_from_spawn_m_median"] > 5.0
    bins = [b for b in result["score_by_distance"] if b["steps"]]
    assert bins[0]["from_m"] == 0.0 and bins[0]["score_mean"] > bins[-1]["score_mean"]
    assert "| oracle | 1 | 100 |" in out.with_suffix(".md").read_text()
