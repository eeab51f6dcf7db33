"""Dataset collection smoke (tiny), save/load round trip, CLI group registration."""

import argparse

import numpy as np
import pytest

from cpp_mujoco.affordance import dataset
from cpp_mujoco.affordance.cli import register
from cpp_mujoco.affordance.metrics import evaluate, peak_hits


def test_collect_tiny_reproducible(tmp_path):
    kw = dict(seed=7, oracle_fraction=0.5, stride=4, visible_stride=2, max_episode_steps=12)
    a = dataset.collect("HarvestLog-v0", 2, **kw)
    b = dataset.collect("HarvestLog-v0", 2, **kw)
    n = len(a["frames"])
    assert n >= 6                                    # >= 3 frames per 12-step episode
    assert a["frames"].shape == (n, 64, 64, 3) and a["frames"].dtype == np.uint8
    assert a["labels"].shape == (n, 64, 64) and a["labels"].dtype == np.float16
    assert (a["task"] == 0).all() and a["visible"].dtype == bool
    assert set(a["step"][a["episode"] == 0]) >= {0, 4, 8}
    for k in ("frames", "labels", "visible", "step", "oracle"):
        np.testing.assert_array_equal(a[k], b[k])
    p = dataset.save(a, tmp_path / "x.npz")
    c = dataset.load([p, p])
    assert len(c["frames"]) == 2 * n and "meta" not in c
    # the same episodes with zoom-in labels: same frames, labels at least the per-pixel ones
    z = dataset.collect("HarvestLog-v0", 2, label_style="zoom", **kw)
    np.testing.assert_array_equal(z["frames"], a["frames"])
    assert (z["labels"] >= a["labels"]).all() and '"label_style": "zoom"' in str(z["meta"])


def test_peak_hits_and_evaluate_on_hand_data():
    labels = np.zeros((2, 4, 4), np.float32)
    labels[0, 1, 1] = 0.5
    labels[1, 3, 3] = 0.9
    maps = np.zeros_like(labels)
    maps[0, 1, 1] = 1.0    # hit
    maps[1, 0, 0] = 1.0    # miss
    np.testing.assert_array_equal(peak_hits(maps, labels, 0.1), [True, False])
    data = {"labels": labels, "task": np.array([2, 2]), "visible": np.array([True, True]),
            "frames": np.zeros((2, 4, 4, 3), np.uint8)}
    r = evaluate(None, data, maps=maps)["HarvestSand-v0"]
    assert r["peak_hit"] == 0.5 and r["with_target_pixels"] == 2
    assert r["mse"] == pytest.approx((0.25 + 0.81 + 1.0) / 32)


def test_cli_register_parses():
    parser = argparse.ArgumentParser()
    subs = parser.add_subparsers(dest="command")
    register(subs)
    args = parser.parse_args(["affordance", "train", "--data", "a.npz", "b.npz", "--epochs", "2"])
    assert args.affordance_command == "train" and args.data == ["a.npz", "b.npz"] and args.epochs == 2
    args = parser.parse_args(["affordance", "collect", "--task", "ShearSheep-v0"])
    assert args.stride == 6 and args.visible_stride == 3 and callable(args.fn)


def test_cli_collect_train_eval_end_to_end(tmp_path, capsys):
    """Tiny run of the three commands: collect 1 short episode, train 1 epoch, eval the result."""
    from cpp_mujoco.affordance.cli import main
    from cpp_mujoco.affordance.predictor import AffordancePredictor

    prefix = tmp_path / "d"
    main(["collect", "--task", "ShearSheep-v0", "--episodes", "1", "--max-episode-steps", "8",
          "--stride", "2", "--out", str(prefix)])
    data = tmp_path / "d_ShearSheep-v0.npz"
    assert data.exists()
    ckpt = tmp_path / "u.pt"
    main(["train", "--data", str(data), "--epochs", "1", "--batch-size", "4", "--out", str(ckpt)])
    pred = AffordancePredictor.load(ckpt)
    assert pred.checkpoint["train"]["epochs"] == 1 and pred.checkpoint["train"]["frames"] >= 4
    main(["eval", "--data", str(data), "--weights", str(ckpt)])
    assert '"ShearSheep-v0"' in capsys.readouterr().out
