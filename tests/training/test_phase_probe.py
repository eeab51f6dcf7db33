"""benchmarks/phase_probe.py: a CPP checkpoint played with its own or a forced PACC phase."""

import json

import numpy as np
import pytest
from training_helpers import cli, load_benchmark, train_args


@pytest.fixture(scope="module")
def tiny_cpp_run(tmp_path_factory):
    logdir = tmp_path_factory.mktemp("runs") / "HarvestLog-v0-cpp-0"
    extra = ["--agent", "cpp", "--prefill", "80", "--max-episode-steps", "40", "--train-ratio", "2",
             "--eval-every", "0", "--eval-episodes", "1", "--video-every", "0", "--log-every", "60"]
    result = cli(train_args(logdir, steps=120, extra=extra), timeout=200)
    assert result.returncode == 0, result.stdout + result.stderr
    return logdir


def test_probe_forces_the_phase_and_counts_only_playing_slots(tiny_cpp_run, tmp_path):
    probe = load_benchmark("phase_probe")
    out = tmp_path / "probe"
    # 3 episodes on 2 slots: one slot idles through the last episode, and those steps must not count.
    probe.main(["--checkpoint", str(tiny_cpp_run), "--episodes", "3", "--parallel", "2",
                "--phases", "own", "complete", "--seeds", "eval", "train", "--out", str(out)])
    report = json.loads(out.with_suffix(".json").read_text())
    conditions = {(c["seeds"], c["phase"]): c for c in report["conditions"]}
    assert set(conditions) == {("eval", "own"), ("eval", "complete"), ("train", "own"), ("train", "complete")}
    for c in conditions.values():
        assert c["episodes"] == 3
        assert c["policy_steps"] == round(c["length"] * c["episodes"])
        assert sum(c["phase_split"].values()) == pytest.approx(1.0)
    for seeds in ("eval", "train"):
        assert conditions[(seeds, "complete")]["phase_split"]["complete"] == 1.0
        # An episode starts in explore (Eq. 1's reset), so the own phase is never complete throughout.
        assert conditions[(seeds, "own")]["phase_split"]["explore"] > 0
    assert report["training_phase_split"] is not None
    assert "| train | sample | complete |" in out.with_suffix(".md").read_text()


def test_probe_refuses_an_agent_without_a_phase(tiny_run, tmp_path):
    probe = load_benchmark("phase_probe")
    with pytest.raises(SystemExit, match="no PACC phase"):
        probe.main(["--checkpoint", str(tiny_run[0]), "--episodes", "1", "--out", str(tmp_path / "p")])


def test_probe_overrides_only_the_phase_and_its_forks_share_the_tally():
    from cpp_mujoco.cpp.acting import Cognition
    from cpp_mujoco.ls_imagine.observer import MAPS_KEY

    probe_module = load_benchmark("phase_probe")
    run = Cognition(None, 1, feature_dim=8, action_dim=4)
    probe = probe_module.PhaseProbe(run, force=2)   # complete
    assert probe.inputs == run.inputs + ("active",) and probe.fields == run.fields
    step = {"is_first": np.ones(2, bool), "action": np.zeros(2, np.int64), "active": np.array([True, False]),
            MAPS_KEY: np.zeros((2, 16, 16), np.float32)}
    forced = probe.fork(2).begin(step)
    own = run.fork(2).begin(step)
    np.testing.assert_array_equal(forced["wm_cond"], [[0, 0, 1], [0, 0, 1]])
    np.testing.assert_array_equal(forced["ac_cond"][:, :3], forced["wm_cond"])
    np.testing.assert_array_equal(forced["ac_cond"][:, 3:], own["ac_cond"][:, 3:])   # c_t as computed
    assert own["wm_cond"].argmax(1).tolist() == [0, 0]   # an episode starts in explore
    # The fork counted its active row only, in the tally of the probe it came from.
    assert probe.counts.tolist() == [0, 0, 1]
