"""`cpp-mujoco train --agent ls_imagine` end to end: trains, checkpoints, evaluates, and the replay
holds the affordance observer's fields with jump labels resolved and written back under masks."""

import json

import numpy as np

from cpp_mujoco.training import checkpoint as ckpt

# 120-step episodes: longer than the 64-step Δ cap, so a jump can resolve or expire inside its episode.
STEPS, PREFILL, EPISODE = 300, 80, 120


def test_ls_imagine_run(tmp_path):
    from training_helpers import cli, train_args

    logdir = tmp_path / "lsi"
    extra = ["--agent", "ls_imagine", "--prefill", str(PREFILL), "--max-episode-steps", str(EPISODE),
             "--train-ratio", "2", "--eval-every", "0", "--video-every", "0", "--checkpoint-every", "0",
             "--log-every", "100"]
    result = cli(train_args(logdir, steps=STEPS, extra=extra), timeout=240)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == STEPS and summary["updates"] == (STEPS - PREFILL) * 2 // 16 > 0
    ev = json.loads((logdir / "eval.json").read_text())
    assert ev["agent"] == "ls_imagine" and ev["episodes"] == 2
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r["kind"] == "train"]
    assert "train/loss/world_model" in train[-1] and "affordance/jump_frac" in train[-1]

    manifest, state, replay = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    d = {k: v[0] for k, v in replay["data"].items()}   # env 0's stream, in order
    n = int(replay["count"][0])
    assert n == STEPS
    h, w = d["rgb"].shape[1:3]
    assert d["affordance"].shape == (n, h, w, 1) and d["affordance"].dtype == np.uint8
    assert d["zoom_rgb"].shape == (n, h, w, 3) and d["zoom_affordance"].shape == (n, h, w, 1)
    assert d["affordance"].max() > 0
    jump, zoomed, long_mask, delta, G = d["jump"], d["zoom_mask"], d["long_mask"], d["delta"], d["long_return"]
    assert set(np.unique(jump)) <= {0.0, 1.0} and (d["jump_mask"] == 1).all()
    assert set(np.unique(long_mask)) <= {0.0, 1.0} and set(np.unique(zoomed)) <= {0.0, 1.0}
    # A jump label is a centred zoomed step (LS-Imagine: jump = is_zoomed and centred).
    assert (zoomed[jump == 1] == 1).all()
    # Every zoomed step's label is accounted for: resolved (long_mask 1), expired after the cap or
    # pending at its episode's end (both masked), or still pending when the run stopped. Resolved
    # labels are zoomed steps with Δ in [1, 64] and finite G.
    resolved = long_mask == 1
    logged = {k: sum(r[f"affordance/{k}"] for r in train) for k in ("resolved", "capped", "unresolved")}
    assert zoomed.sum() >= 1 and resolved.sum() == logged["resolved"], (zoomed.sum(), logged)
    assert zoomed.sum() >= sum(logged.values())
    assert (zoomed[resolved] == 1).all()
    assert (delta[resolved] >= 1).all() and (delta[resolved] <= 64).all() and np.isfinite(G[resolved]).all()
    # Masked where unresolved: Δ and G keep their 0 placeholder.
    assert (delta[~resolved] == 0).all() and (G[~resolved] == 0).all()
    # A resolved jump lies inside its episode: no episode start within (t, t + Δ) ...
    starts = np.flatnonzero(d["is_first"])
    for t in np.flatnonzero(resolved):
        k = int(delta[t])
        assert not any(t < s <= t + k for s in starts if t + k < n or s < n), (t, k, starts)
    # The zoomed pair is stored wherever the long-term branch trains.
    assert all(d["zoom_rgb"][t].max() > 0 for t in np.flatnonzero(zoomed))
    # Intrinsic reward: non-negative, 0 on an episode's first step; the zoomed frame's only on zoomed rows.
    assert (d["intrinsic"] >= 0).all() and (d["intrinsic"][d["is_first"]] == 0).all()
    assert (d["zoom_intrinsic"] >= 0).all() and (d["zoom_intrinsic"][zoomed == 0] == 0).all()
    assert state["observers"][0]["labelers"][0]["index"] == STEPS  # one push per stored step, after its policy step


def test_dreamerv3_with_the_intrinsic_recipe(tmp_path):
    """`--agent dreamerv3 --configs intrinsic`: the intrinsic reward is stored (as for ls_imagine), no
    affordance channel, no jumps. (Plain `--agent dreamerv3` stores none: tests/training/test_training_config.py.)"""
    from training_helpers import cli, train_args

    logdir = tmp_path / "dv"
    extra = ["--configs", "intrinsic", "--train-ratio", "2", "--eval-every", "0", "--eval-episodes", "0",
             "--video-every", "0", "--checkpoint-every", "0"]
    result = cli(train_args(logdir, steps=120, extra=extra), timeout=200)
    assert result.returncode == 0, result.stdout + result.stderr
    _, _, replay = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    assert "intrinsic" in replay["data"] and "affordance" not in replay["data"] and "jump" not in replay["data"]
    assert (replay["data"]["intrinsic"] >= 0).all()
