"""benchmarks/reward_head_probe.py: what a world model's reward heads pay, and whether it knows the cut."""

import json

import numpy as np
import pytest
from training_helpers import load_benchmark


def test_cut_summary_splits_on_and_off_target_steps():
    probe = load_benchmark("reward_head_probe")
    rows = [{"on_target": [False, True, True], "p_attack": [0.1, 0.5, 0.7], "reward_attack": [0.0, 0.9, 0.2],
             "reward_noop": [0.0, 0.1, 0.0], "cont_attack": [1.0, 0.2, 0.6]},
            {"on_target": [False], "p_attack": [0.3], "reward_attack": [0.1], "reward_noop": [0.0], "cont_attack": [0.9]}]
    c = probe.cut_summary(rows)
    assert c["on_target_steps"] == 2
    assert c["p_attack_on"] == pytest.approx(0.6) and c["p_attack_off"] == pytest.approx(0.2)
    assert c["reward_attack_on"] == pytest.approx(0.55) and c["cont_attack_on"] == pytest.approx(0.4)
    assert c["cut_predicted_on"] == pytest.approx(0.5)       # one of the two on-target steps pays > 0.5
    none = probe.cut_summary([{k: v[:1] for k, v in rows[0].items()}])
    assert none["on_target_steps"] == 0 and none["p_attack_on"] is None and none["cut_predicted_on"] is None


def test_probe_drives_a_run_with_every_driver_and_writes_both_tables(tiny_run, tiny_intrinsic_run, tmp_path):
    probe = load_benchmark("reward_head_probe")
    with pytest.raises(SystemExit, match="no intrinsic-reward head"):     # plain DreamerV3
        probe.main(["--checkpoint", str(tiny_run[0]), "--episodes", "1", "--max-steps", "5"])
    out = tmp_path / "probe"
    probe.main(["--checkpoint", str(tiny_intrinsic_run[0]), "--episodes", "1", "--max-steps", "30",
                "--drivers", "actor", "random", "oracle", "--out", str(out)])
    report = json.loads(out.with_suffix(".json").read_text())
    assert set(report["summary"]) == {"actor (mode)", "uniform random actions", "oracle"}
    for d in report["summary"].values():
        assert d["steps"] == 30 and d["episodes"] == 1
        cut = d["cut"]
        assert 0.0 <= cut["p_attack_off"] <= 1.0 and 0.0 <= cut["cont_attack_off"] <= 1.0
        assert np.isfinite(cut["reward_attack_off"])
    # The oracle walks off towards its tree; the random policy stays near spawn.
    assert report["summary"]["oracle"]["farthest_m_median"] > report["summary"]["uniform random actions"]["farthest_m_median"]
    assert "## The cut" in out.with_suffix(".md").read_text()
