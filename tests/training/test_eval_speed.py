"""benchmarks/eval_speed.py: batched evaluation plays the same episodes as one env at a time."""

from __future__ import annotations

import json

from training_helpers import load_benchmark

eval_speed = load_benchmark("eval_speed")


def test_batched_episodes_equal_one_at_a_time(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    out = tmp_path / "eval_speed"
    eval_speed.main(["--preset", "debug", "--agents", "cpp", "--episodes", "3", "--limit", "12",
                     "--parallel", "1", "3", "--out", str(out)])
    report = json.loads(out.with_suffix(".json").read_text())
    one, three = report["runs"]["cpp@0"]   # CPP with the episodic memory the untrained run left
    assert (one["parallel"], three["parallel"]) == (1, 3)
    assert one["lengths"] == three["lengths"] == [12, 12, 12] and one["env_steps"] == 36
    assert max(abs(a - b) for a, b in zip(one["returns"], three["returns"])) < 1e-3
    assert one["actions"] == three["actions"]
    for r in (one, three):   # CPP's cognition is found where it runs and counted apart from the policy call around it
        ms = r["ms_per_step"]
        assert min(ms["cognition commit"], ms["cognition observe"], ms["evaluators built"]) > 0
        assert ms["rest"] >= 0
    assert "| cpp | 0 | 3 | 36 |" in out.with_suffix(".md").read_text()
