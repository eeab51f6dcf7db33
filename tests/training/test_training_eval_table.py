"""`eval` and `table` on real (tiny) runs: the paper's table layout, CSV and learning curves."""

import csv
import json

from training_helpers import cli, train_args

from cpp_mujoco.evaluation.tables import TABLE2_COLUMNS, TABLE3_COLUMNS


def test_eval_and_table(tiny_run, run_copy, tmp_path):
    run0 = run_copy  # eval rewrites eval.json: work on a copy of the shared run
    run1 = tiny_run[0].parent / "HarvestLog-v0-dreamerv3-1"
    if not (run1 / "eval.json").exists():
        result = cli(train_args(run1, steps=160, seed=1, extra=["--eval-every", "80"]))
        assert result.returncode == 0, result.stdout + result.stderr
    result = cli(["eval", str(run0), "--episodes", "3", "--parallel", "3"])
    assert result.returncode == 0, result.stdout + result.stderr
    ev = json.loads((run0 / "eval.json").read_text())
    assert ev["episodes"] == 3 and [r["seed"] for r in ev["per_episode"]] == [2 ** 31 + k for k in range(3)]
    assert ev["env_steps"] == 240 and ev["checkpoint"].endswith("ckpt-000000240")
    assert "success" in result.stdout and "steps to first success" in result.stdout
    assert "eval:" in result.stderr and "episode" in result.stderr and "sps=" in result.stderr   # its progress bar
    protocol = (run0 / "eval.json").read_text()
    result = cli(["eval", str(run0), "--episodes", "2", "--parallel", "2", "--mode", "sample"])
    assert result.returncode == 0, result.stdout + result.stderr
    sampled = json.loads((run0 / "eval-sample.json").read_text())
    assert sampled["protocol"]["mode"] == "sample" and sampled["episodes"] == 2 and "eval-sample.json" in result.stdout
    assert (run0 / "eval.json").read_text() == protocol  # the protocol's evaluation, which tables read, is kept

    out = tmp_path / "tables"
    result = cli(["table", str(run0), str(run1), "--out", str(out), "--paper"])
    assert result.returncode == 0, result.stdout + result.stderr
    md = (out / "tables.md").read_text()
    assert "| Model | " + " | ".join(TABLE2_COLUMNS) + " |" in md
    assert "| Model | " + " | ".join(TABLE3_COLUMNS) + " |" in md
    assert "| Model Variant | " + " | ".join(TABLE2_COLUMNS) + " |" in md
    for row in ("| DreamerV3 |", "| LS-Imagine |", "| CPP (Ours) |", "| Full CPP |", "| w/o PACC |",
                "| w/o DMIS |", "| w/o UMPR |"):
        assert row in md
    ours = [line for line in md.splitlines() if line.startswith("| DreamerV3 |")][0]
    assert "±" in ours and ours.count("| - ") == 4  # HarvestLog filled (2 seeds), other tasks empty
    assert "Paper Table 2" in md and "88.33±3.21" in md
    with open(out / "table3.csv") as f:
        rows = list(csv.DictReader(f))
    dv3 = rows[0]
    assert dv3["Model"] == "DreamerV3" and dv3["Cut tree n"] == "2"
    steps = [json.loads((r / "eval.json").read_text())["steps_to_success"] for r in (run0, run1)]
    assert abs(float(dv3["Cut tree mean"]) - sum(steps) / 2) < 1e-3
    png = out / "learning_curves.png"
    assert png.exists() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_eval_on_the_task_defaults_of_a_variant_run(run_copy, tmp_path):
    """A run trained on a variant (here 50-step episodes) is played on the task's own spawn rule and
    1,000-step limit, into its own file: the run's eval.json, which tables read, is kept."""
    from cpp_mujoco.evaluation.evaluate import eval_path

    assert eval_path(run_copy, "mode", task_defaults=True).name == "eval-task.json"
    assert eval_path(run_copy, "sample", task_defaults=True).name == "eval-task-sample.json"
    protocol = (run_copy / "eval.json").read_text()
    result = cli(["eval", str(run_copy), "--episodes", "1", "--parallel", "1", "--task-defaults"])
    assert result.returncode == 0, result.stdout + result.stderr
    ev = json.loads((run_copy / "eval-task.json").read_text())
    assert ev["protocol"]["max_steps"] == 1000 and ev["protocol"]["spawn_distance"] is None
    episode = ev["per_episode"][0]
    assert episode["success"] or episode["steps"] == 1000      # not the run's 50-step limit
    # the task's spawn rule (20-45 m from the nearest trunk), and how close the episode came to one
    assert 19.0 < episode["start_distance"] < 46.0 and episode["closest_distance"] <= episode["start_distance"]
    assert sum(episode["actions"]) == episode["steps"] and len(episode["in_reach_actions"]) == 12
    assert all(0 <= r <= a for r, a in zip(episode["in_reach_actions"], episode["actions"]))
    assert json.loads(protocol)["protocol"]["max_steps"] == 50
    assert (run_copy / "eval.json").read_text() == protocol and "eval-task.json" in result.stdout

    # `table --task-defaults` tabulates that evaluation, not the protocol's on the variant.
    for flags, report in (([], json.loads(protocol)), (["--task-defaults"], ev)):
        result = cli(["table", str(run_copy), "--out", str(tmp_path / "tables"), *flags])
        assert result.returncode == 0, result.stdout + result.stderr
        dreamer = next(line for line in result.stdout.splitlines() if line.startswith("| DreamerV3 |"))
        assert dreamer.split(" | ")[1] == f"{report['success_rate']:.2f}"
        assert ("Played on the task itself" in result.stdout) == bool(flags)


def test_eval_on_validation_seeds_keeps_the_test_evaluation(run_copy):
    """`--seeds validation` plays seeds apart from the protocol's test seeds, into its own file, so a
    checkpoint can be chosen without playing the test seeds."""
    from cpp_mujoco.evaluation.evaluate import eval_path
    from cpp_mujoco.training.envs import (
        EVAL_SEED_BASE,
        VALIDATION_SEED_BASE,
        eval_seeds,
    )

    assert eval_path(run_copy, "mode", True, "validation").name == "eval-task-validation.json"
    assert not set(eval_seeds(1000, "validation")) & set(eval_seeds(1000)) and VALIDATION_SEED_BASE > EVAL_SEED_BASE
    protocol = (run_copy / "eval.json").read_text()
    result = cli(["eval", str(run_copy), "--episodes", "2", "--parallel", "2", "--seeds", "validation"])
    assert result.returncode == 0, result.stdout + result.stderr
    ev = json.loads((run_copy / "eval-validation.json").read_text())
    assert [r["seed"] for r in ev["per_episode"]] == [VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + 1]
    assert ev["protocol"]["split"] == "validation" and "eval-validation.json" in result.stdout
    assert ev["protocol"]["torch_threads"] >= 1  # what a rerun needs to reproduce the episodes
    assert (run_copy / "eval.json").read_text() == protocol
    result = cli(["eval", str(run_copy), "--episodes", "1", "--seeds", "train"])
    assert result.returncode != 0 and "invalid choice" in result.stderr
