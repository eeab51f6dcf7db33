"""benchmarks/learning.py: two tiny training jobs scheduled on a local Ray, their results collected."""

import json
import os
import subprocess
import sys

import pytest
from training_helpers import REPO, TINY, cli

from cpp_mujoco.training.envs import EVAL_SEED_BASE


def sweep(tmp_path, *extra: str) -> subprocess.CompletedProcess:
    # The sweep names the agent itself; the tiny settings go through as extra train arguments.
    i = TINY.index("--agent")
    tiny = TINY[:i] + TINY[i + 2:]
    cmd = [sys.executable, "benchmarks/learning.py", "--tasks", "HarvestLog-v0", "--agents", "dreamerv3",
           "--seeds", "0", "1", "--steps", "160", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out"),
           "--num-cpus", "2", "--random-episodes", "2", *extra, "--", *tiny]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), RAY_USAGE_STATS_ENABLED="0")
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow     # 90 s on 2 cores, most of it Ray starting twice; needs the bench extra
def test_two_jobs_on_local_ray_are_run_and_collected(tmp_path):
    pytest.importorskip("ray", reason='the learning sweep runs on Ray: pip install -e ".[dev,bench]"')
    result = sweep(tmp_path)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "[2/2]" in result.stdout
    out = tmp_path / "out"
    summary = json.loads((out / "learning.json").read_text())
    assert sorted((r["run"], r["seed"]) for r in summary["runs"]) == [
        ("HarvestLog-v0-dreamerv3-0", 0), ("HarvestLog-v0-dreamerv3-1", 1)]
    for row in summary["runs"]:
        assert row["env_steps"] == 160 and row["eval_episodes"] == 2
        assert row["job_seconds"] > 0 and row["updates_per_s"] > 0
        assert row["training_episodes"] == 3 and 0 <= row["training_successes"] <= 3  # 160 steps, 50 per episode
        run = out / "runs" / row["run"]
        evaluation = json.loads((run / "eval.json").read_text())
        assert [e["seed"] for e in evaluation["per_episode"]] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
        assert (run / "config.json").exists() and (run / "metrics.jsonl").exists()
        assert not (run / "checkpoints").exists()  # results only, not the run's checkpoints
    # Two seeds of one agent: the table cell is mean ± std; the random baseline ran the same seeds.
    tables = (out / "tables" / "tables.md").read_text()
    assert "Not the benchmark tasks**: runs with env overrides max_episode_steps=50" in tables
    dreamer = next(line for line in tables.splitlines() if line.startswith("| DreamerV3 |"))
    assert "±" in dreamer
    assert (out / "tables" / "learning_curves.png").stat().st_size > 0
    random = json.loads((out / "random.json").read_text())
    assert [r["task"] for r in random] == ["cpp_mujoco/HarvestLog-v0"] and random[0]["episodes"] == 2
    assert [e["seed"] for e in random[0]["per_episode"]] == [EVAL_SEED_BASE, EVAL_SEED_BASE + 1]
    # ... on the runs' env: their 50-step time limit, not the task's 1,000.
    assert random[0]["max_episode_steps"] == 50 and all(e["steps"] <= 50 for e in random[0]["per_episode"])
    assert "| HarvestLog-v0-dreamerv3-1 | max_episode_steps=50 | 160 |" in (out / "learning.md").read_text()

    # Rerunning the sweep resumes: finished runs are not trained again. A sampled-policy evaluation
    # and one on the task itself (not the runs' 50-step variant) written in between are collected
    # beside the protocol's, the second with the random policy on the task itself.
    result = cli(["eval", str(tmp_path / "runs" / "HarvestLog-v0-dreamerv3-1"), "--episodes", "1", "--mode", "sample"])
    assert result.returncode == 0, result.stdout + result.stderr
    result = cli(["eval", str(tmp_path / "runs" / "HarvestLog-v0-dreamerv3-0"), "--episodes", "1", "--task-defaults"])
    assert result.returncode == 0, result.stdout + result.stderr
    again = sweep(tmp_path)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    log = (tmp_path / "runs" / "HarvestLog-v0-dreamerv3-0" / "train.log").read_text()
    assert "is complete" in log
    rows = {r["run"]: r for r in json.loads((out / "learning.json").read_text())["runs"]}
    assert rows["HarvestLog-v0-dreamerv3-0"]["sampled_episodes"] is None
    assert rows["HarvestLog-v0-dreamerv3-1"]["sampled_episodes"] == 1
    assert (out / "runs" / "HarvestLog-v0-dreamerv3-1" / "eval-sample.json").exists()
    assert rows["HarvestLog-v0-dreamerv3-1"]["on_task_episodes"] is None
    assert rows["HarvestLog-v0-dreamerv3-0"]["on_task_episodes"] == 1
    assert (out / "runs" / "HarvestLog-v0-dreamerv3-0" / "eval-task.json").exists()
    random = {r.get("max_episode_steps"): r for r in json.loads((out / "random.json").read_text())}
    assert set(random) == {50, None} and random[None]["length"] > 50   # the task's own 1,000-step limit
    assert "| HarvestLog-v0-dreamerv3-0 | max_episode_steps=50 | 160 | 2 |" in (out / "learning.md").read_text()
    # The tables again from the one evaluation on the task itself; the run without one is named, not counted.
    on_task = (out / "tables_on_task" / "tables.md").read_text()
    assert "1 evaluated runs" in on_task and "Played on the task itself" in on_task
    assert "HarvestLog-v0-dreamerv3-1: no eval-task.json" in on_task
    evaluated = json.loads((out / "runs" / "HarvestLog-v0-dreamerv3-0" / "eval-task.json").read_text())
    dreamer = next(line for line in on_task.splitlines() if line.startswith("| DreamerV3 |"))
    assert dreamer.split(" | ")[1] == f"{evaluated['success_rate']:.2f}"
    assert "tables_on_task/tables.md" in (out / "learning.md").read_text()


def test_extra_train_arguments_name_each_job():
    from pathlib import Path

    from training_helpers import load_benchmark

    learning = load_benchmark("learning")
    jobs = learning.make_jobs(["HarvestLog-v0"], ["cpp"], [0, 1], 100, Path("runs/stage2"),
                              ["--set", "run.init_from=runs/near/{task}-{agent}-{seed}", "--set", "env.spawn_distance=[4.6, 7.0]"])
    assert [j.extra for j in jobs] == [("--set", f"run.init_from=runs/near/HarvestLog-v0-cpp-{s}", "--set",
                                        "env.spawn_distance=[4.6, 7.0]") for s in (0, 1)]
