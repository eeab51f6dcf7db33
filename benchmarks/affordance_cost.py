"""Per-step cost of the affordance pipeline in the env loop, on this CPU.

    python benchmarks/affordance_cost.py --out benchmarks/results/affordance_cost

U-Net forward (shipped weights, torch.inference_mode) per frame at batch 1 and batch 8, with 1 and
2 torch threads (HarvestLog frames: unet.pt), and at 1 thread for the MineIronOre specialist
(weights/mine_iron_ore.pt, same architecture: the same cost is expected); the numpy score / concentration / zoom per frame; and a bare env step of
HarvestLog-v0 for scale. Median of repeated timings. Prints the table; ``--out OUT`` writes OUT.json
and OUT.md (the committed ones: benchmarks/results/affordance_cost).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from cpp_mujoco.affordance.predictor import AffordancePredictor  # noqa: E402
from cpp_mujoco.affordance.score import (  # noqa: E402
    affordance_score,
    concentration,
    zoom_observation,
)
from cpp_mujoco.affordance.unet import n_params  # noqa: E402

COMMAND = "python benchmarks/affordance_cost.py"


def timeit(fn, reps: int, rounds: int = 7) -> float:
    """Median over rounds of the mean seconds per call."""
    fn()
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        out.append((time.perf_counter() - t0) / reps)
    return float(np.median(out))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None,
                        help="write OUT.json and OUT.md (the committed ones: benchmarks/results/affordance_cost); "
                             "default: print the table, write nothing")
    args = parser.parse_args(argv)
    command = COMMAND + (f" --out {args.out}" if args.out else "")
    import gymnasium as gym

    import cpp_mujoco  # noqa: F401

    pred = AffordancePredictor.load()
    env = gym.make("cpp_mujoco/HarvestLog-v0")
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(8):
        obs, *_ = env.step(int(rng.integers(12)))
        frames.append(obs["rgb"])
    frames = np.stack(frames)
    res = {"command": command, "cpu": platform.processor() or platform.machine(),
           "cpu_count": os.cpu_count(), "torch": torch.__version__,
           "load_avg_1min": os.getloadavg()[0], "params": n_params(pred.model),
           "weights_kib": round((ROOT / "cpp_mujoco/affordance/weights/unet.pt").stat().st_size / 1024, 1),
           "mine_params": n_params(pred.task_models[4]) if 4 in pred.task_models else None,
           "mine_weights_kib": round((ROOT / "cpp_mujoco/affordance/weights/mine_iron_ore.pt").stat().st_size / 1024, 1)
           if 4 in pred.task_models else None}
    for threads in (1, 2):
        torch.set_num_threads(threads)
        b1 = timeit(lambda: pred.predict(frames[:1], 0), reps=50)
        b8 = timeit(lambda: pred.predict(frames, 0), reps=10)
        res[f"unet_ms_per_frame_batch1_threads{threads}"] = round(b1 * 1e3, 3)
        res[f"unet_ms_per_frame_batch8_threads{threads}"] = round(b8 / 8 * 1e3, 3)
    torch.set_num_threads(1)
    res["unet_ms_per_frame_batch1_threads1_mine"] = round(timeit(lambda: pred.predict(frames[:1], 4), reps=50) * 1e3, 3)
    res["unet_ms_per_frame_batch8_threads1_mine"] = round(timeit(lambda: pred.predict(frames, 4), reps=10) / 8 * 1e3, 3)
    m = pred.predict(frames[:1], 0)[0]
    res["score_concentration_ms"] = round(timeit(lambda: (affordance_score(m), concentration(m)), 200) * 1e3, 3)
    res["zoom_window_and_resize_ms"] = round(timeit(lambda: zoom_observation(frames[0], m), 200) * 1e3, 3)
    res["env_step_ms"] = round(timeit(lambda: env.step(int(rng.integers(12))), 100) * 1e3, 3)
    res["unet_batch1_vs_env_step"] = round(res["unet_ms_per_frame_batch1_threads1"] / res["env_step_ms"], 3)
    env.close()
    lines = [f"`{command}`", "",
             f"CPU: {res['cpu']}, {res['cpu_count']} cores (shared; 1-min load average at the start "
             f"{res['load_avg_1min']:.1f}), torch {res['torch']}. U-Net: {res['params']} parameters, "
             f"{res['weights_kib']} KiB checkpoint (MineIronOre specialist: {res['mine_params']} parameters, "
             f"{res['mine_weights_kib']} KiB). Median of 7 rounds.", "",
             "| what | ms per frame |", "|---|---:|"]
    for threads in (1, 2):
        lines.append(f"| U-Net, batch 1, {threads} thread(s) | {res[f'unet_ms_per_frame_batch1_threads{threads}']:.2f} |")
        lines.append(f"| U-Net, batch 8, {threads} thread(s) | {res[f'unet_ms_per_frame_batch8_threads{threads}']:.2f} |")
    lines += [f"| U-Net, batch 1, 1 thread, MineIronOre specialist | {res['unet_ms_per_frame_batch1_threads1_mine']:.2f} |",
              f"| U-Net, batch 8, 1 thread, MineIronOre specialist | {res['unet_ms_per_frame_batch8_threads1_mine']:.2f} |"]
    lines += [f"| score + concentration (numpy) | {res['score_concentration_ms']:.3f} |",
              f"| zoom window + bilinear upsample (numpy) | {res['zoom_window_and_resize_ms']:.3f} |",
              f"| env step HarvestLog-v0 (for scale) | {res['env_step_ms']:.2f} |", "",
              f"U-Net batch 1 (1 thread) costs {res['unet_batch1_vs_env_step']:.2f}x an env step. "
              "With other processes on the cores, 2 threads can be slower than 1 (OpenMP spin-waits): "
              "set `torch.set_num_threads(1)` in env workers.", ""]
    print("\n".join(lines))
    if args.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=2) + "\n")
    out.with_suffix(".md").write_text("\n".join(lines))


if __name__ == "__main__":
    main()
