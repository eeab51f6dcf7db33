"""benchmarks/peer_check.py: both implementations are told the same settings, and the report reads
the runs' files right. The peer itself (sheeprl, the `peer` extra) is needed only by the test that
composes its config."""

from __future__ import annotations

import json

import pytest
from training_helpers import cli, load_benchmark

peer_check = load_benchmark("peer_check")


@pytest.mark.parametrize("sizes,expected", [("cpu", (16, 256)), ("small", (8, 128))])
def test_our_command_resolves_to_the_matched_settings(tmp_path, sizes, expected):
    m = peer_check.Matched(agent_steps=8000, prefill=500, train_ratio=32.0, eval_every=2000, sizes=sizes)
    cmd = peer_check.ours_command("cartpole-swingup", 3, m, tmp_path / "run")
    assert cmd[:2] == ["cpp-mujoco", "train"]
    result = cli(cmd[1:] + ["--print-config"])
    assert result.returncode == 0, result.stderr
    cfg = json.loads(result.stdout)
    run, env, agent = cfg["run"], cfg["env"], cfg["agent"]
    assert (run["agent"], run["seed"], run["steps"], run["prefill"], run["train_ratio"], run["eval_every"]) == \
        ("dreamerv3", 3, 8000, 500, 32.0, 2000)
    assert (env["task"], env["action_repeat"], env["dmc_bins"]) == ("dmc/cartpole-swingup", 2, None)
    assert cfg["ls_imagine"] is None and agent["precision"] == "float32"   # plain DreamerV3, float32 like the peer
    wm, n = agent["world_model"], m.net
    assert (agent["batch_size"], agent["batch_length"], wm["encoder_cnn"]["depth"], wm["rssm"]["deter"],
            wm["rssm"]["hidden"], wm["rssm"]["stoch"], wm["rssm"]["classes"], wm["encoder_mlp"]["units"],
            wm["encoder_mlp"]["layers"]) == (n["batch_size"], n["batch_length"], n["cnn_depth"], n["deter"], n["hidden"],
                                              n["stoch"], n["classes"], n["units"], n["layers"])
    assert (cfg["recipes"], n["cnn_depth"], n["units"]) == ([sizes], *expected)


def overrides(items: list[str]) -> dict[str, str]:
    return dict(item.split("=", 1) for item in items)


def test_peer_overrides_carry_the_same_numbers(tmp_path):
    m = peer_check.Matched(agent_steps=8000, prefill=500, train_ratio=32.0, eval_every=2000)
    o = overrides(peer_check.peer_overrides("walker-walk", 1, m, tmp_path / "peer"))
    assert (o["env.wrapper.domain_name"], o["env.wrapper.task_name"], o["seed"]) == ("walker", "walk", "1")
    assert float(o["algo.replay_ratio"]) == 32.0 / (16 * 32)     # gradient steps per policy step
    assert (o["algo.total_steps"], o["algo.learning_starts"], o["checkpoint.every"]) == ("8000", "500", "2000")
    assert (o["algo.per_rank_batch_size"], o["algo.per_rank_sequence_length"]) == ("16", "32")
    assert o["algo.world_model.recurrent_model.recurrent_state_size"] == str(m.net["deter"])
    assert o["algo.actor.objective_mix"] == "1" and o["fabric.precision"] == "32-true"
    assert o["env.action_repeat"] == "2" and o["num_threads"] == "1"


def composed_peer_config(task: str, m, tmp_path):
    """sheeprl's own config for `task`, composed with peer_check's overrides."""
    pytest.importorskip("sheeprl")
    from pathlib import Path

    import sheeprl
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(str(Path(sheeprl.__file__).parent / "configs"), version_base="1.3"):
        return compose("config", overrides=peer_check.peer_overrides(task, 0, m, tmp_path / "p"))


def test_peer_overrides_are_valid_keys_of_the_installed_peer(tmp_path):
    """Composes sheeprl's own config with the overrides, so a renamed key fails here, not an hour in."""
    m = peer_check.Matched(sizes="small")
    cfg = composed_peer_config("cartpole-swingup", m, tmp_path)
    n = m.net
    assert cfg.algo.world_model.discrete_size == n["classes"] and cfg.algo.world_model.stochastic_size == n["stoch"]
    assert cfg.algo.world_model.encoder.cnn_channels_multiplier == n["cnn_depth"] and cfg.algo.dense_units == n["units"]
    assert cfg.env.wrapper.task_name == "swingup" and cfg.algo.replay_ratio == m.replay_ratio


def test_the_settings_neither_is_given_are_the_same(tmp_path):
    """What peer_check does not pass (optimisers, gradient clipping, KL balancing, imagination, the
    actor's std range, the return normaliser, the slow critic) is each side's own default; this
    holds them equal, so a default changed on either side fails here."""
    m = peer_check.Matched(sizes="small")
    algo = composed_peer_config("walker-walk", m, tmp_path).algo
    result = cli(peer_check.ours_command("walker-walk", 0, m, tmp_path / "ours")[1:] + ["--print-config"])
    assert result.returncode == 0, result.stderr
    agent = json.loads(result.stdout)["agent"]
    wm, behavior = agent["world_model"], agent["behavior"]
    for ours, theirs in [(agent["wm_opt"], algo.world_model), (agent["actor_opt"], algo.actor),
                         (agent["critic_opt"], algo.critic)]:
        opt = theirs.optimizer
        assert opt._target_ == "torch.optim.Adam" and opt.weight_decay == 0 and tuple(opt.betas) == (0.9, 0.999)
        assert (ours["lr"], ours["eps"], ours["clip"]) == (opt.lr, opt.eps, theirs.clip_gradients)
    assert agent["head_lr_scale"] == 1.0 and algo.world_model.discount_model.learnable
    assert (wm["dyn_scale"], wm["rep_scale"], wm["free_nats"]) == \
        (algo.world_model.kl_dynamic, algo.world_model.kl_representation, algo.world_model.kl_free_nats)
    assert (wm["rssm"]["unimix"], wm["bins"]) == (algo.unimix, algo.world_model.reward_model.bins)
    assert (behavior["horizon"], behavior["lam"]) == (algo.horizon, algo.lmbda)
    # sheeprl's gamma is 1 - 1/333, ours DreamerV3's 0.997: the effective horizons differ by 0.3 steps
    assert behavior["gamma"] == pytest.approx(algo.gamma, abs=1e-5)
    assert (behavior["entropy"], behavior["actor_min_std"], behavior["actor_max_std"]) == \
        (algo.actor.ent_coef, algo.actor.min_std, algo.actor.max_std)
    moments = algo.actor.moments
    assert (behavior["return_low"], behavior["return_high"], 1 - behavior["return_rate"], behavior["return_max_scale"]) \
        == (moments.percentile.low, moments.percentile.high, moments.decay, moments.max)
    assert (behavior["slow_critic_rate"], behavior["slow_critic_every"], behavior["critic"]["units"]) == \
        (algo.critic.tau, algo.critic.per_rank_target_network_update_freq, algo.critic.dense_units)


def test_our_curve_and_update_time_come_from_the_run_files(tmp_path):
    rows = [
        {"step": 500, "kind": "train", "counters/updates": 0},
        {"step": 1000, "kind": "train", "counters/updates": 10, "perf/update_s": 2.0},
        {"step": 1000, "kind": "eval", "eval/return": 120.0},
        {"step": 1500, "kind": "train", "counters/updates": 40, "train/update_s": 1.0},
    ]
    (tmp_path / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    (tmp_path / "eval.json").write_text(json.dumps({"env_steps": 1500, "return": 300.0}))
    assert peer_check.ours_curve(tmp_path) == {1000: 120.0, 1500: 300.0}
    assert peer_check.ours_update_s(tmp_path) == pytest.approx((10 * 2.0 + 30 * 1.0) / 40)
    assert peer_check.Matched(agent_steps=10_000, eval_every=2500).eval_steps() == [2500, 5000, 7500, 10_000]


def test_our_traces_and_their_value_at_an_eval_step(tmp_path):
    rows = [{"step": 500, "kind": "train", "episode/return": 40.0},
            {"step": 1000, "kind": "train", "train/loss/recon": 90.0, "train/loss/reward": 2.0, "train/dyn_kl": 1.5},
            {"step": 1000, "kind": "eval", "eval/return": 120.0},
            {"step": 1500, "kind": "train", "train/loss/recon": 30.0, "episode/return": 70.0}]
    (tmp_path / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    traces = peer_check.ours_traces(tmp_path)
    assert traces == {"recon": {1000: 90.0, 1500: 30.0}, "reward": {1000: 2.0}, "dyn_kl": {1000: 1.5},
                      "train_return": {500: 40.0, 1500: 70.0}}
    recon = {str(k): v for k, v in traces["recon"].items()}
    at = [peer_check.trace_at(recon, step) for step in (999, 1200, 1500, 2100)]
    assert at == [None, 90.0, 30.0, None]    # nothing past what the run has logged


def test_both_keep_the_same_replay_and_a_larger_budget_trains_on(tmp_path):
    m = peer_check.Matched(agent_steps=8000, eval_every=2000, replay=5000)
    ours = peer_check.ours_command("cartpole-swingup", 0, m, tmp_path / "run")
    assert "replay.capacity=5000" in ours
    assert overrides(peer_check.peer_overrides("cartpole-swingup", 0, m, tmp_path / "p"))["buffer.size"] == "5000"
    assert peer_check.Matched(agent_steps=8000).replay_steps == 8000
    # ours: done only once its final evaluation is at the budget
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "eval.json").write_text(json.dumps({"env_steps": 6000}))
    assert not peer_check.ours_done(tmp_path / "run", m)
    assert peer_check.ours_done(tmp_path / "run", peer_check.Matched(agent_steps=6000))
    # the peer: its run config's budget is raised, never lowered
    pytest.importorskip("omegaconf")
    from omegaconf import OmegaConf

    ckpt = tmp_path / "p" / "run" / "version_0" / "checkpoint" / "ckpt_6000_0.ckpt"
    ckpt.parent.mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"algo": {"total_steps": 6000}, "buffer": {"size": 5000}}),
                   ckpt.parents[1] / "config.yaml")
    peer_check.extend_peer(ckpt, 8000)
    peer_check.extend_peer(ckpt, 7000)
    cfg = OmegaConf.load(ckpt.parents[1] / "config.yaml")
    assert (cfg.algo.total_steps, cfg.buffer.size) == (8000, 5000)


def test_the_report_holds_the_pairs_that_have_started(tmp_path):
    """A campaign stopped part-way: only cartpole seed 0 has run, and the report says so."""
    m = peer_check.Matched(agent_steps=2000, eval_every=1000)
    ours = tmp_path / "cartpole-swingup-ours-0"
    ours.mkdir()
    rows = [{"step": 1000, "kind": "train", "counters/updates": 10, "perf/update_s": 2.0, "train/loss/recon": 9.0},
            {"step": 1000, "kind": "eval", "eval/return": 80.0}]
    (ours / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    (tmp_path / "cartpole-swingup-peer-0").mkdir()   # started, no checkpoint or log yet
    pairs = [("cartpole-swingup", 0), ("walker-walk", 0), ("cartpole-swingup", 1)]
    report = peer_check.build_report(pairs, m, tmp_path, {"cartpole-swingup-ours-0": 60.0}, "cmd", "cpu")
    assert [(r["task"], r["impl"], r["seed"]) for r in report["runs"]] == \
        [("cartpole-swingup", "ours", 0), ("cartpole-swingup", "peer", 0)]
    ours_run, peer_run = report["runs"]
    assert ours_run["returns"] == {"1000": 80.0} and ours_run["wall_s"] == 60.0 and peer_run["returns"] == {}
    assert list(report["update_ratio"]) == ["cartpole-swingup"]
    table = peer_check.markdown({**report, "plot": "p.png"})
    assert "| cartpole-swingup | ours | 0 | 80.0 | - |" in table and "walker-walk" not in table


class FakeRun:
    """A training process that ends with `code` at its `polls`-th poll."""

    def __init__(self, polls: int, code: int = 0):
        self.polls, self.code = polls, code

    def poll(self) -> int | None:
        self.polls -= 1
        return self.code if self.polls <= 0 else None


def test_wall_clock_adds_up_over_sittings_and_a_failed_run_is_named(tmp_path, monkeypatch):
    runs = {"ours": lambda: FakeRun(3), "peer": lambda: FakeRun(1)}
    monkeypatch.setattr(peer_check, "start", lambda cmd, log: runs["peer" if cmd[0] == "sheeprl" else "ours"]())
    clock = iter(range(0, 10_000, 10))   # every reading of the clock is 10 s after the last
    monkeypatch.setattr(peer_check.time, "time", lambda: float(next(clock)))
    monkeypatch.setattr(peer_check.time, "sleep", lambda s: None)
    m = peer_check.Matched(agent_steps=2000, eval_every=1000)
    (tmp_path / "wall_s.json").write_text(json.dumps({"cartpole-swingup-ours-0": 100.0}))   # an earlier sitting
    peer_check.train_pair("cartpole-swingup", 0, m, tmp_path, peer_check.Walls(tmp_path))
    # start at 0; poll 1 at 10 (ours) and 20 (peer, done); ours at 30, and done at 40
    assert json.loads((tmp_path / "wall_s.json").read_text()) == \
        {"cartpole-swingup-ours-0": 140.0, "cartpole-swingup-peer-0": 20.0}
    runs["peer"] = lambda: FakeRun(2, code=3)
    with pytest.raises(RuntimeError, match="peer training of cartpole-swingup seed 1 failed"):
        peer_check.train_pair("cartpole-swingup", 1, m, tmp_path, peer_check.Walls(tmp_path))
    # the failed run's time up to its end is saved too
    assert "cartpole-swingup-peer-1" in json.loads((tmp_path / "wall_s.json").read_text())


def test_two_campaigns_sharing_a_root_keep_each_others_walls(tmp_path):
    first, second = peer_check.Walls(tmp_path), peer_check.Walls(tmp_path)   # e.g. seed 0 and seed 1 at once
    first.set("walker-walk-ours-0", 10.0)
    second.set("walker-walk-ours-1", 20.0)
    first.set("walker-walk-ours-0", 30.0)
    assert json.loads((tmp_path / "wall_s.json").read_text()) == {"walker-walk-ours-0": 30.0, "walker-walk-ours-1": 20.0}
    assert list(tmp_path.iterdir()) == [tmp_path / "wall_s.json"]   # no temporary file left behind
