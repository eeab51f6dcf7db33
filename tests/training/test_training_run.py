"""A short real training run through the CLI produces logs, checkpoints, images and an eval JSON."""

import json

from cpp_mujoco.training import checkpoint as ckpt


def test_tiny_run_outputs(tiny_run):
    logdir, result = tiny_run
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == 240
    assert summary["updates"] == (240 - 80) * 4 // 16  # train_ratio 4, batch 2x8
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    train_rows = [r for r in rows if r["kind"] == "train"]
    assert [r["step"] for r in train_rows] == list(range(40, 241, 40))
    last = train_rows[-1]
    assert "train/loss/world_model" in last and "perf/env_sps" in last and last["counters/updates"] == 40
    assert any("episode/return" in r for r in train_rows)
    assert [r["step"] for r in rows if r["kind"] == "eval"] == [160, 240]
    assert list((logdir / "tb").glob("events.out.tfevents.*"))
    assert list((logdir / "openloop").glob("openloop_*.png"))
    # Checkpoints: the newest and the previous one, both intact.
    names = [p.name for p in ckpt.list_checkpoints(logdir / "checkpoints")]
    assert names == ["ckpt-000000160", "ckpt-000000240"]
    manifest = ckpt.verify(logdir / "checkpoints" / names[-1])
    assert manifest["config"]["run"]["steps"] == 240
    # Eval JSON: the paper protocol on held-out seeds.
    ev = json.loads((logdir / "eval.json").read_text())
    assert ev["episodes"] == 2 and 0 <= ev["success_rate"] <= 100
    assert ev["protocol"]["mode"] == "mode" and ev["protocol"]["max_steps"] == 50
    assert all(r["seed"] >= 2 ** 31 for r in ev["per_episode"])
    assert all(r["steps_to_success"] == (r["steps"] if r["success"] else 50) for r in ev["per_episode"])
    config = json.loads((logdir / "config.json").read_text())
    assert config["agent"]["batch_size"] == 2 and "preset" not in config["agent"] and config["recipes"] == ["debug"]


def test_two_async_envs(tmp_path):
    from training_helpers import cli, train_args

    logdir = tmp_path / "two"
    result = cli(train_args(logdir, steps=120, extra=["--num-envs", "2", "--vector", "async", "--eval-every", "0",
                                                      "--eval-episodes", "0", "--video-every", "0"]), timeout=200)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == 120 and summary["updates"] == (120 - 80) * 4 // 16
    _, state, replay = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    assert replay["data"]["is_first"].shape[0] == 2 and replay["data"]["is_first"][:, 0].all()
    assert int(replay["count"].sum()) == 120 and state["env_episodes"] == [2, 2]  # 60 steps each: 2 episodes started
    assert not (logdir / "eval.json").exists()


def test_throughput_of_a_resumed_run_leaves_out_the_stop(tmp_path):
    from cpp_mujoco.training.logging import training_throughput

    def train(step, updates, time):
        return {"kind": "train", "step": step, "counters/updates": updates, "time": time}

    rows = [train(100, 0, 0.0), train(200, 10, 10.0), train(300, 20, 20.0),   # 10 steps/s, 1 update/s
            {"kind": "resume", "step": 200, "time": 5000.0},                  # killed at 300, resumed from 200
            train(300, 20, 5040.0), train(400, 30, 5080.0)]                   # 2.5 steps/s, 0.25 updates/s
    path = tmp_path / "metrics.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    result = training_throughput(path, prefill=150)
    assert result["window_env_steps"] == 200 and result["window_s"] == 50.0
    assert result["env_steps_per_s"] == 4.0 and result["updates_per_s"] == 0.4
    assert "update_share" not in result   # these rows do not time their updates
    assert training_throughput(path, prefill=1000) == {}


def test_throughput_reports_the_share_of_time_in_updates(tmp_path):
    from cpp_mujoco.training.logging import training_throughput

    rows = [{"kind": "train", "step": 100, "counters/updates": 0, "time": 0.0},
            {"kind": "train", "step": 200, "counters/updates": 10, "time": 20.0, "perf/update_s": 1.5},
            {"kind": "train", "step": 300, "counters/updates": 20, "time": 40.0, "perf/update_s": 0.5}]
    path = tmp_path / "metrics.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    assert training_throughput(path, prefill=50)["update_share"] == (10 * 1.5 + 10 * 0.5) / 40.0


def test_training_successes_count_episodes_not_rows_and_drop_undone_rows(tmp_path):
    from cpp_mujoco.training.logging import training_successes

    def train(step, episodes, success=None):
        row = {"kind": "train", "step": step, "counters/episodes": episodes}
        return row if success is None else {**row, "episode/success": success}

    rows = [train(500, 2, 0.5), train(1000, 2),                   # a row that closed no episode
            train(1500, 5, 2 / 3), {"kind": "eval", "step": 1500, "eval/success_rate": 50.0},
            train(2000, 7, 1.0),                                   # killed after this row
            {"kind": "resume", "step": 1500},                      # resumed from the 1500 checkpoint
            train(2000, 7, 0.0), train(2500, 9, 0.5)]
    path = tmp_path / "metrics.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    assert training_successes(path) == {"training_episodes": 9, "training_successes": 1 + 2 + 0 + 1}
    path.write_text(json.dumps(train(500, 0)) + "\n")
    assert training_successes(path) == {}


def test_eta_uses_the_rate_after_prefill(tmp_path):
    """Prefill steps (random actions, no updates) run far faster than training steps; the ETA
    times only the latter."""
    import pytest

    from cpp_mujoco.training.logging import Logger

    log = Logger(tmp_path, total_steps=1000, progress=False, tensorboard=False, prefill=100)
    assert log.eta(50, 10.0) is None                          # prefill says nothing of training's speed
    assert log.eta(100, 20.0) is None                         # the first training step starts the clock
    assert log.eta(200, 70.0) == pytest.approx(800 / 2.0)     # 100 steps in 50 s: 2 steps/s
    assert log.eta(600, 170.0) == pytest.approx(400 / (500 / 150))
    log.close()
