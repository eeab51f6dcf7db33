"""PACC with Table 5's thresholds on the raw affordance score vs the calibrated PACC (`pacc=calibrated`).

    MUJOCO_GL=egl python benchmarks/pacc_calibration.py \
        --checkpoint runs/learning_zoom_s1/HarvestLog-v0-cpp-0 --affordance-labels zoom \
        --out benchmarks/results/pacc_calibration

Oracle episodes on HarvestLog-v0 (seeds 0..) drive the cognition stack exactly as
`benchmarks/cpp_diagnostics.py` does, with a *trained* CPP agent supplying e_t, r̂_t and ô_t (a
run's latest checkpoint; its run memory is not used: each condition starts an empty episodic
memory and carries it across its episodes). M_t is the shipped U-Net of the label style. Two
cognition configs, the same frames: `paper` (`CognitionConfig.for_agent("cpp")`) and `calibrated`
(the run config's `cpp.pacc=calibrated`: s_t rescaled by the net's
`SCORE_RANGE`, the reward-weighted memory term). Reports PACC agreement with `info["phase_gt"]`,
the confusion matrices, and the Eq. 15 split per phase_gt.

Prints the table; ``--out OUT`` writes ``OUT.{json,md}`` (the committed ones:
``benchmarks/results/pacc_calibration``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.envs.labels import label_style
from cpp_mujoco.evaluation.evaluate import load_run_agent
from cpp_mujoco.training.config import resolve

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cpp_diagnostics import PHASES, confusion_table, rollout, summarise  # noqa: E402
from report import command_line, write_report  # noqa: E402

TASK = "HarvestLog-v0"


def markdown(report: dict) -> str:
    L = ["# PACC calibration: agreement with phase_gt (HarvestLog-v0, oracle episodes)", "",
         "```", report["command"], "```", "",
         f"Agent: {report['agent']}. Affordance nets: `{report['labels']}` labels. "
         f"{report['episodes']} oracle episodes (seeds {report['seed']}..), at most {report['max_steps']} steps; "
         "the same frames for both configs, each with its own empty episodic memory carried across episodes. "
         f"Wall time {report['wall_s']:.0f} s.", "",
         "| PACC | steps | agreement | best constant | PACC explore/approach/complete | gt explore/approach/complete "
         "| stagnant steps | reward-window term by gt | memory term by gt |",
         "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda xs: "/".join("-" if x is None else f"{x:.2f}" for x in xs)  # noqa: E731
    for name, d in report["summary"].items():
        L.append(f"| {name} | {d['steps']} | **{d['agreement']:.3f}** | {d['best_constant_rate']:.3f} ({d['best_constant']}) "
                 f"| {fmt(d['pacc_phase_frac'])} | {fmt(d['phase_gt_frac'])} | {d['stagnant_frac']:.2f} "
                 f"| {fmt(d['progress_reward_term_mean_by_gt'])} | {fmt(d['progress_memory_term_mean_by_gt'])} |")
    for name, d in report["summary"].items():
        L += ["", f"**{name}** (rows phase_gt, columns PACC):", "", confusion_table(d["confusion_gt_rows_pacc_cols"])]
    L += ["", f"Phases: {', '.join(PHASES)}. The split of Progress (Eq. 15) is the mean over steps of each gt "
          "phase of the reward-window term (mean r^c over k = 20 steps) and the memory term (the rest).", ""]
    return "\n".join(L)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="a CPP run directory or checkpoint folder")
    p.add_argument("--affordance-labels", default="reach", help="label style of the nets (reach | zoom)")
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--max-steps", type=int, default=400)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/pacc_calibration); "
                        "default: print the table, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.time()
    run_cfg, built, ck, manifest = load_run_agent(args.checkpoint)
    if not run_cfg.run.agent.startswith("cpp"):
        raise SystemExit(f"{args.checkpoint} is a {run_cfg.run.agent} run; the cognition stack needs a CPP agent")
    predictor = AffordancePredictor.load(labels=args.affordance_labels)
    style = label_style(args.affordance_labels)
    summary = {}
    for pacc in ("paper", "calibrated"):
        cog_cfg = resolve({"run.agent": run_cfg.run.agent, "cpp.pacc": pacc,
                           "ls_imagine.affordance_labels": args.affordance_labels}, recipes=[]).cpp
        r = rollout(TASK, "unet_map", args.episodes, args.max_steps, args.seed, built.agent, predictor,
                    cog_cfg, style)
        summary[pacc] = summarise(r, cog_cfg.score_range)
        print(pacc, json.dumps({k: summary[pacc][k] for k in ("agreement", "best_constant_rate", "pacc_phase_frac")}),
              f"{time.time() - t0:.0f}s", flush=True)
    report = {"command": command_line("pacc_calibration.py", argv),
              "agent": f"{run_cfg.run.agent} checkpoint {ck} (step {manifest.get('step')}, preset {run_cfg.agent.preset})",
              "labels": args.affordance_labels, "episodes": args.episodes, "max_steps": args.max_steps,
              "seed": args.seed, "summary": summary, "wall_s": time.time() - t0}
    write_report(args.out, report, markdown(report))   # without --out: printed, not written


if __name__ == "__main__":
    main()
