"""benchmarks/campaign.py: a 2-cell grid run end to end (in this process; on a local Ray in the slow
test), skipped on a rerun, reported from its cell files alone; bad specs refused."""

import json
import os
import re
import shutil
import subprocess
import sys

import pytest
import yaml
from training_helpers import REPO, load_benchmark

# dreamerv3 and cpp on HarvestLog-v0 (easy), the debug preset made as cheap as the other training
# tests: 200 env steps, 50-step episodes, a periodic eval at step 100 for the curve, 2 eval episodes.
TINY_SPEC = {
    "name": "tiny", "agents": ["dreamerv3", "cpp"], "tasks": ["HarvestLog-v0"], "levels": ["easy"], "seeds": [0],
    "recipe": {"preset": "debug", "steps": 200,
               "set": {"run.prefill": 80, "run.train_ratio": 4, "run.eval_every": 100, "run.eval_episodes": 1,
                       "run.checkpoint_every": 100, "run.log_every": 50, "run.video_every": 0,
                       "env.max_episode_steps": 50, "agent.batch_size": 2, "agent.batch_length": 8,
                       "agent.behavior.horizon": 5}},
    "evaluation": {"episodes": 2, "seeds": "test"},
}
CELLS = ["dreamerv3-HarvestLog-v0-easy-s0", "cpp-HarvestLog-v0-easy-s0"]


def write_spec(path, **changes):
    spec = {**TINY_SPEC, **changes}
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.fixture(scope="module")
def campaign():
    return load_benchmark("campaign")


def test_two_cells_run_skip_on_rerun_and_report_from_files(campaign, tmp_path):
    spec = write_spec(tmp_path / "tiny.yaml")
    results, runs = tmp_path / "results", tmp_path / "runs"
    written = campaign.run(spec, runs=runs, results=results, in_process=True)
    out = results / "tiny"
    assert sorted(p.name for p in written) == sorted(f"{c}.json" for c in CELLS)
    cells = {c: json.loads((out / f"{c}.json").read_text()) for c in CELLS}
    for name, cell in cells.items():
        ev = json.loads((runs / name / "eval.json").read_text())
        assert cell["success_rate"] == ev["success_rate"] and cell["steps_to_success"] == ev["steps_to_success"]
        # The campaign's evaluation (2 episodes, test seeds) replaced train's final one (1 episode).
        assert cell["eval"] == {"episodes": 2, "split": "test", "max_steps": 50, "checkpoint": "ckpt-000000200"}
        assert cell["env_steps"] == 200 and cell["updates"] > 0 and cell["level"] == "easy"
        assert cell["core_hours"] == pytest.approx(cell["wall_s"] / 3600) and cell["wall_s"] > 0
        assert len(cell["code"]["commit"]) == 40 and isinstance(cell["code"]["dirty"], bool)
        assert cell["recipe"] == {"recipes": ["debug"], "steps": 200, "set": TINY_SPEC["recipe"]["set"]}
        assert [s for s, _ in cell["curves"]["eval"]] == [100, 200]   # the periodic eval and train's final one
    assert cells[CELLS[0]]["modules"] == {}   # plain DreamerV3 has no modules
    cpp = cells[CELLS[1]]["modules"]
    # PACC against phase_gt and UMPR's θ quantiles, logged by the cognition observer.
    assert 0.0 <= cpp["phase_agreement"] <= 1.0
    assert sum(cpp["phase_gt_share"].values()) == pytest.approx(1.0)
    q = cpp["theta_quantiles"]
    assert q["q10"] <= q["q50"] <= q["q90"]
    assert 0.0 < cpp["memory_fill"] <= 1.0 and cpp["jump_labels_per_1k"] >= 0.0

    # A rerun finds both result files and trains nothing.
    before = {c: (out / f"{c}.json").read_text() for c in CELLS}
    assert campaign.run(spec, runs=runs, results=results, in_process=True) == []
    assert {c: (out / f"{c}.json").read_text() for c in CELLS} == before

    # The report needs the cell files alone (the run directories are gone), plus levels.json's
    # random and oracle rows at the cells' level.
    shutil.rmtree(runs)
    levels = tmp_path / "levels.json"
    levels.write_text(json.dumps([
        {"task": "cpp_mujoco/HarvestLog-v0", "policy": "random", "level": "easy", "success_rate": 0.05,
         "mean_steps_failures_as_max": 240.0},
        {"task": "cpp_mujoco/HarvestLog-v0", "policy": "oracle", "level": "easy", "success_rate": 1.0,
         "mean_steps_failures_as_max": 80.5},
        {"task": "cpp_mujoco/HarvestLog-v0", "policy": "random", "level": "hard", "success_rate": 0.0,
         "mean_steps_failures_as_max": 1000.0}]))
    text = campaign.report(spec, results=results, levels_file=levels)
    assert (out / "report.md").read_text() == text
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    dreamer = f"| DreamerV3 | {cells[CELLS[0]]['success_rate']:.2f} | - | - | - | - |"
    assert dreamer in rows
    assert f"| Full CPP | {cells[CELLS[1]]['success_rate']:.2f} | - | - | - | - |" in rows
    assert "| random policy | 5.00 | - | - | - | - |" in rows and "| oracle policy | 100.00 | - | - | - | - |" in rows
    assert "| random policy | 240.00 | - | - | - | - |" in rows   # Table 3: steps, failures as the limit
    summary = json.loads((out / "report.json").read_text())
    assert summary["cells_done"] == 2 and summary["missing"] == []
    assert summary["levels"]["easy"]["table2"]["CPP (Ours)"]["cpp_mujoco/HarvestLog-v0"] == {
        "mean": cells[CELLS[1]]["success_rate"], "std": 0.0, "n": 1}
    assert summary["levels"]["easy"]["modules"]["cpp/HarvestLog-v0"]["phase_agreement"] == cpp["phase_agreement"]
    assert summary["cost"]["total_core_hours"] == pytest.approx(sum(c["core_hours"] for c in cells.values()))
    assert (out / "learning_curves_easy.png").stat().st_size > 0


@pytest.mark.parametrize("changes, message", [
    ({"agents": ["dreamer"]}, "unknown agent 'dreamer'; valid agents: dreamerv3, ls_imagine, cpp"),
    ({"tasks": ["HarvestWood-v0"]}, "unknown task 'HarvestWood-v0'; valid tasks: "),
    ({"levels": ["expert"]}, "unknown level 'expert'; valid levels: easy, medium, hard"),
    ({"recipe": {"preset": "fast"}}, "unknown recipe 'fast'; valid recipes: "),
    ({"recipe": {"set": {"run.seed": 3}}}, "recipe.set may not set run.seed"),
    ({"recipe": {"set": {"run.prefil": 3}}}, "dreamerv3 on HarvestLog-v0 at level easy: "),
    ({"evaluation": {"seeds": "train"}}, "unknown seed split 'train'; valid seed splits: test, validation"),
    ({"seeds": [0, 0]}, "'seeds' lists a value twice"),
])
def test_bad_spec_is_refused_with_the_valid_choices(campaign, tmp_path, changes, message):
    spec = write_spec(tmp_path / "bad.yaml", **changes)
    with pytest.raises(ValueError, match=re.escape(message)):
        campaign.load_spec(spec)


def test_baseline_spec_is_valid(campaign):
    spec = campaign.load_spec(REPO / "benchmarks" / "campaigns" / "baseline.yaml")
    assert len(spec.cells()) == len(spec.agents) * len(spec.tasks) * len(spec.levels) * len(spec.seeds)
    assert spec.cells()[0].name == "dreamerv3-HarvestLog-v0-easy-s0"


@pytest.mark.slow     # Ray starting and the two cells; needs the bench extra
def test_two_cells_on_local_ray(tmp_path):
    pytest.importorskip("ray", reason='the campaign runs on Ray: pip install -e ".[dev,bench]"')
    spec = write_spec(tmp_path / "tiny.yaml")
    cmd = [sys.executable, "benchmarks/campaign.py", "run", str(spec), "--runs", str(tmp_path / "runs"),
           "--results", str(tmp_path / "results"), "--num-cpus", "2"]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), RAY_USAGE_STATS_ENABLED="0")
    result = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "[2/2]" in result.stdout
    assert sorted(p.name for p in (tmp_path / "results" / "tiny").iterdir()) == sorted(f"{c}.json" for c in CELLS)
