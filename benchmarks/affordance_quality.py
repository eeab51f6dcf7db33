"""Affordance U-Net quality per task on held-out seeds (docs/design.md "Affordance map").

    python benchmarks/affordance_quality.py [--data /tmp/affordance_data/heldout_*.npz] [--weights PATH] \\
        --out benchmarks/results

Held-out frames come from env seeds 100000.. and 200000.. (training used seeds 0.., 2000.., 3000..,
4000.., and for the MineIronOre specialist also 6000.. and 7000..); when
``--data`` files are missing they are collected first with the same settings as the committed run.
Prints the table; ``--out DIR`` writes DIR/affordance_quality.{json,md} and DIR/affordance_grid.png
(the committed ones: benchmarks/results).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cpp_mujoco.affordance import TASKS, dataset  # noqa: E402
from cpp_mujoco.affordance.metrics import evaluate, predict_all  # noqa: E402
from cpp_mujoco.affordance.predictor import AffordancePredictor  # noqa: E402

COMMAND = "python benchmarks/affordance_quality.py"
HELDOUT = dict(episodes=12, seed=1, seed_base=100000, stride=6, visible_stride=3, max_frames=1000)
# MineIronOre's mixed rollouts see ore in ~10% of frames (95 frames with target pixels above), so a
# second, oracle-only held-out set on further seeds gives its peak-hit rate a usable sample.
MINE_EXTRA = dict(episodes=30, seed=5, seed_base=200000, oracle_fraction=1.0, stride=20,
                  visible_stride=2, max_episode_steps=1500, max_frames=2000)


def heldout_data(prefix: str) -> dict:
    paths = []
    for t in TASKS:
        p = Path(f"{prefix}_{t}.npz")
        if not p.exists():
            steps = 600 if t.startswith("MineIronOre") else 300
            print(f"collecting held-out {t} -> {p}", flush=True)
            dataset.save(dataset.collect(t, max_episode_steps=steps, **HELDOUT), p)
        paths.append(p)
    return dataset.load(paths)


def mine_extra_data(prefix: str) -> dict:
    p = Path(f"{prefix}_mine_oracle_MineIronOre-v0.npz")
    if not p.exists():
        print(f"collecting oracle-only held-out MineIronOre -> {p}", flush=True)
        dataset.save(dataset.collect("MineIronOre-v0", **MINE_EXTRA), p)
    return dataset.load(p)


def grid(data: dict, maps: np.ndarray, path: Path, per_task: int = 3, threshold: float = 0.1) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(TASKS), 3 * per_task, figsize=(1.6 * 3 * per_task, 1.75 * len(TASKS)))
    for row, name in enumerate(TASKS):
        m = np.flatnonzero((data["task"] == row) & data["visible"]
                           & (data["labels"].reshape(len(data["labels"]), -1).max(1) > threshold))
        # evenly spaced frames with target pixels, the last one from the far end (near and far views)
        pick = m[np.linspace(0, len(m) - 1, per_task).astype(int)] if len(m) else []
        for k in range(per_task):
            for j, title in enumerate(("frame", "label", "U-Net")):
                ax = axes[row, 3 * k + j]
                ax.set_xticks([])
                ax.set_yticks([])
                if k >= len(pick):
                    continue
                i = pick[k]
                if j == 0:
                    ax.imshow(data["frames"][i])
                else:
                    img = data["labels"][i].astype(np.float32) if j == 1 else maps[i]
                    ax.imshow(img, vmin=0, vmax=1, cmap="magma")
                    if j == 2:
                        r, c = np.unravel_index(int(maps[i].argmax()), maps[i].shape)
                        ax.plot(c, r, "c+", ms=8, mew=1.5)
                if row == 0:
                    ax.set_title(title, fontsize=8)
            if k == 0:
                axes[row, 0].set_ylabel(name, fontsize=8)
    fig.suptitle("held-out frames with a visible target: frame | simulator label | U-Net (+ = peak)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="/tmp/affordance_data/heldout", help="path prefix of PREFIX_<task>.npz")
    ap.add_argument("--weights", default=None)
    ap.add_argument("--threshold", type=float, default=0.1)
    ap.add_argument("--out", type=Path, default=None,
                    help="write OUT/affordance_quality.json, OUT/affordance_quality.md and OUT/affordance_grid.png "
                         "(the committed ones: benchmarks/results); default: print the table, write nothing")
    args = ap.parse_args()
    command = COMMAND + (f" --out {args.out}" if args.out else "")
    import torch

    torch.set_num_threads(1)
    data = heldout_data(args.data)
    pred = AffordancePredictor.load(args.weights)
    maps = predict_all(pred, data["frames"], data["task"].astype(np.int64))
    res = evaluate(pred, data, threshold=args.threshold, maps=maps)
    mine = evaluate(pred, mine_extra_data(args.data), threshold=args.threshold)["MineIronOre-v0"]
    out = {"command": command, "threshold": args.threshold, "heldout": HELDOUT,
           "weights": args.weights or "package: cpp_mujoco/affordance/weights/unet.pt",
           "train": pred.checkpoint.get("train", {}),
           # per-task specialists (MineIronOre: weights/mine_iron_ore.pt) with their training records
           "task_weights": pred.task_checkpoints, "tasks": res,
           "mine_oracle_heldout": {"collect": MINE_EXTRA, **mine}}
    lines = [f"`{command}`", "",
             f"Held-out env seeds {HELDOUT['seed_base']}.. ({HELDOUT['episodes']} episodes per task, "
             "random and oracle rollouts), disjoint from the training seeds. Target pixel: label > "
             f"{args.threshold}. `peak hit`: over frames with a visible target and at least one target "
             "pixel, the fraction whose map argmax is a target pixel. Mean-map baseline: the per-pixel "
             "mean label of the same held-out frames (the best constant map in MSE). `empty max`: mean "
             "of the map's maximum on frames whose label is all < 0.02. "
             + ("Maps: `weights/unet.pt`; MineIronOre rows: its specialist `"
                + ", ".join(f"{t}: {c['weights']}" for t, c in pred.task_checkpoints.items()) + "`."
                if pred.task_checkpoints else ""), "",
             "| task | frames | with target px | MSE U-Net | MSE mean map | peak hit U-Net | peak hit within 2 px |  peak hit mean map | peak hit, small (n) | peak hit, large (n) | empty max |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, r in res.items():
        lines.append(f"| {name} | {r['frames']} | {r['with_target_pixels']} | {r['mse']:.5f} | "
                     f"{r['mse_mean_map']:.5f} | {r['peak_hit']:.3f} | {r['peak_hit_2px']:.3f} | {r['peak_hit_mean_map']:.3f} | "
                     f"{r['peak_hit_small']:.3f} ({r['n_small']}) | {r['peak_hit_large']:.3f} ({r['n_large']}) | "
                     f"{r['empty_max']:.3f} |")
    tot = sum(r["with_target_pixels"] for r in res.values())
    hit = sum(r["peak_hit"] * r["with_target_pixels"] for r in res.values()) / tot
    out["all_tasks_peak_hit"] = hit
    r = mine
    lines += [f"| MineIronOre-v0, oracle-only set (seeds {MINE_EXTRA['seed_base']}.., "
              f"{MINE_EXTRA['episodes']} episodes) | {r['frames']} | {r['with_target_pixels']} | {r['mse']:.5f} | "
              f"{r['mse_mean_map']:.5f} | {r['peak_hit']:.3f} | {r['peak_hit_2px']:.3f} | {r['peak_hit_mean_map']:.3f} | "
              f"{r['peak_hit_small']:.3f} ({r['n_small']}) | {r['peak_hit_large']:.3f} ({r['n_large']}) | "
              f"{r['empty_max']:.3f} |"]
    lines += ["", f"First five rows pooled: peak hit {hit:.3f} over {tot} frames. Small = fewer than "
              "64 target pixels (a far target, a few pixels wide); large = at least 64. The last row "
              "is a second held-out set for MineIronOre only (oracle rollouts, so that ore is in view "
              "often enough for a usable sample)."]
    lines += ["", "![grid](affordance_grid.png)", ""]
    print("\n".join(lines))
    if args.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "affordance_quality.json").write_text(json.dumps(out, indent=2) + "\n")
    (args.out / "affordance_quality.md").write_text("\n".join(lines))
    grid(data, maps, args.out / "affordance_grid.png", threshold=args.threshold)


if __name__ == "__main__":
    main()
