"""PACC's inputs on oracle episodes: the affordance score range per task, the phases each CPP agent
visits, and agreement with phase_gt of `pacc=paper` vs `pacc=calibrated`.

    MUJOCO_GL=egl python benchmarks/pacc_calibration.py ranges --episodes 10 --max-steps 600 \
        --out benchmarks/results/pacc_calibration/score_range
    MUJOCO_GL=egl python benchmarks/pacc_calibration.py ablations --episodes 3 --max-steps 300 --seed 100 \
        --out benchmarks/results/pacc_calibration/ablations
    MUJOCO_GL=egl python benchmarks/pacc_calibration.py [agreement] \
        --checkpoint runs/learning_zoom_s1/HarvestLog-v0-cpp-0 --affordance-labels zoom \
        --out benchmarks/results/pacc_calibration/zoom

``ranges``: the scripted oracle plays seeded episodes of every task (``--tasks``); the shipped U-Net
of the label style scores each frame (s_t, docs/design.md "Affordance score and intrinsic reward").
Per task, the floor is the mean score over the steps with ``info["phase_gt"] == "explore"`` (no
target in view) and the target the mean over ``"complete"`` (a target within reach): the
(floor, target) that `SCORE_RANGE` in `cpp_mujoco/affordance/predictor.py` holds for (style, task).

``ablations``: oracle episodes of every task drive one `CognitionBatch` per CPP agent, with that
agent's resolved run config (the default `cpp.pacc`, the task's score range) and an *untrained*
`debug`-preset CPP agent supplying e_t, r̂_t and ô_t, stepped as `benchmarks/cpp_diagnostics.py`
does. Reports the PACC phase occupancy by phase_gt (rows phase_gt, columns PACC).

``agreement``: as ``ablations`` on HarvestLog-v0 with a *trained* CPP agent (a run's latest
checkpoint; its run memory is not used) and two cognition configs on the same frames, `paper`
(Table 5 on the raw score, the literal memory term) and `calibrated`. Reports agreement with
phase_gt, the confusion matrices and the Eq. 15 split per phase_gt.

Each condition starts an empty episodic memory and carries it across its episodes. Prints the
table; ``--out OUT`` writes ``OUT.{json,md}`` (the committed ones: ``benchmarks/results/pacc_calibration``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance import TASKS
from cpp_mujoco.affordance.predictor import AffordancePredictor, check_style
from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.envs.labels import label_style
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.training.config import resolve

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cpp_diagnostics import PHASES, build_agent, confusion_table, rollout, summarise  # noqa: E402
from report import command_line, write_report  # noqa: E402

AGREEMENT_TASK = "HarvestLog-v0"
def fmt(xs, digits: int = 2) -> str:
    return "/".join("-" if x is None else f"{x:.{digits}f}" for x in xs)


def cognition_config(agent: str, task: str, labels: str, **settings):
    """The `cpp` section a run of ``agent`` on ``task`` resolves to (its defaults, `settings` on top)."""
    return resolve({"run.agent": agent, "env.task": f"cpp_mujoco/{task}", "ls_imagine.affordance_labels": labels,
                    **settings}, recipes=[]).cpp


# ------------------------------------------------------------------------------------ ranges
def score_by_phase(task: str, predictor, episodes: int, max_steps: int, seed0: int) -> dict:
    """Oracle episodes of ``task``: the U-Net score of every frame, grouped by phase_gt."""
    env = gym.make(f"cpp_mujoco/{task}")
    scores, gt = [], []
    for ep in range(episodes):
        obs, info = env.reset(seed=seed0 + ep)
        pi = POLICIES["oracle"](env, seed=seed0 + ep)
        for t in range(max_steps + 1):
            scores.append(float(affordance_score(predictor.predict(obs["rgb"][None], task)[0])))
            gt.append(PHASES.index(info["phase_gt"]))
            if t == max_steps:
                break
            obs, _, term, trunc, info = env.step(pi(obs, info))
            if term or trunc:
                break
    env.close()
    s, g = np.asarray(scores), np.asarray(gt)
    by = [s[g == i] for i in range(3)]
    return {"steps": int(s.size), "phase_gt_steps": [int(x.size) for x in by],
            "mean_by_gt": [float(x.mean()) if x.size else None for x in by],
            "median_by_gt": [float(np.median(x)) if x.size else None for x in by],
            "range": [float(by[0].mean()), float(by[2].mean())]}


def ranges_markdown(report: dict) -> str:
    L = ["# Affordance score range per task (oracle episodes, shipped U-Net)", "", "```", report["command"], "```", "",
         f"{report['episodes']} oracle episodes per task (seeds {report['seed']}..), at most {report['max_steps']} steps. "
         "floor = mean s_t over the steps with phase_gt explore, target = mean s_t over phase_gt complete: "
         f"`SCORE_RANGE` in `cpp_mujoco/affordance/predictor.py`. Wall time {report['wall_s']:.0f} s.", "",
         "| labels | task | steps (gt explore/approach/complete) | mean s by gt | median s by gt | (floor, target) |",
         "|---|---|---|---|---|---|"]
    for labels, by_task in report["ranges"].items():
        for task, d in by_task.items():
            L.append(f"| {labels} | {task} | {d['steps']} ({'/'.join(map(str, d['phase_gt_steps']))}) "
                     f"| {fmt(d['mean_by_gt'], 3)} | {fmt(d['median_by_gt'], 3)} | ({d['range'][0]:.3f}, {d['range'][1]:.3f}) |")
    return "\n".join(L + [""])


def main_ranges(args, argv) -> None:
    t0 = time.time()
    out = {}
    for labels in args.labels:
        predictor = AffordancePredictor.load(labels=labels)
        out[labels] = {}
        for task in args.tasks:
            try:
                check_style(labels, task)
            except ValueError:
                continue   # no shipped net of this style for the task
            out[labels][task] = score_by_phase(task, predictor, args.episodes, args.max_steps, args.seed)
            print(labels, task, out[labels][task]["range"], f"{time.time() - t0:.0f}s", flush=True)
    report = {"command": command_line("pacc_calibration.py", argv), "episodes": args.episodes,
              "max_steps": args.max_steps, "seed": args.seed, "ranges": out, "wall_s": time.time() - t0}
    write_report(args.out, report, ranges_markdown(report))


# ------------------------------------------------------------------------------------ ablations
def ablations_markdown(report: dict) -> str:
    L = ["# PACC phases of each CPP agent by phase_gt (oracle episodes, untrained agent)", "", "```",
         report["command"], "```", "",
         f"{report['episodes']} oracle episodes per task (seeds {report['seed']}..), at most {report['max_steps']} "
         f"steps. Each agent's resolved run config (`cpp.pacc={report['pacc']}`, the task's score range); shipped "
         f"U-Net maps; an untrained `{report['preset']}`-preset CPP agent supplies e_t, r̂_t, ô_t. "
         f"Wall time {report['wall_s']:.0f} s.", "",
         "PACC occupancy (share of steps in explore/approach/complete), overall and within each phase_gt:", "",
         "| task | agent | all | gt explore | gt approach | gt complete | agreement | stagnant |",
         "|---|---|---|---|---|---|---|---|"]
    for task, by_agent in report["summary"].items():
        for agent, d in by_agent.items():
            cm = np.asarray(d["confusion_gt_rows_pacc_cols"], float)
            rows = [fmt(r / r.sum()) if r.sum() else "-" for r in cm]
            L.append(f"| {task} | {agent} | {fmt(d['pacc_phase_frac'])} | " + " | ".join(rows) +
                     f" | {d['agreement']:.2f} | {d['stagnant_frac']:.2f} |")
    return "\n".join(L + [""])


def main_ablations(args, argv) -> None:
    t0 = time.time()
    predictor = AffordancePredictor.load()
    summary = {}
    for task in args.tasks:
        env = gym.make(f"cpp_mujoco/{task}")
        torch.manual_seed(0)
        agent = build_agent(env, args.preset)
        env.close()
        summary[task] = {}
        for name in REGISTRY.family("cpp"):
            cfg = cognition_config(name, task, "reach")
            r = rollout(task, "unet_map", args.episodes, args.max_steps, args.seed, agent, predictor, cfg)
            summary[task][name] = summarise(r, cfg.score_range)
            print(task, name, fmt(summary[task][name]["pacc_phase_frac"]), f"{time.time() - t0:.0f}s", flush=True)
    report = {"command": command_line("pacc_calibration.py", argv), "episodes": args.episodes,
              "max_steps": args.max_steps, "seed": args.seed, "preset": args.preset,
              "pacc": cognition_config("cpp", args.tasks[0], "reach").pacc, "summary": summary,
              "wall_s": time.time() - t0}
    write_report(args.out, report, ablations_markdown(report))


# ------------------------------------------------------------------------------------ agreement
def agreement_markdown(report: dict) -> str:
    L = [f"# PACC calibration: agreement with phase_gt ({AGREEMENT_TASK}, oracle episodes)", "",
         "```", report["command"], "```", "",
         f"Agent: {report['agent']}. Affordance nets: `{report['labels']}` labels. "
         f"{report['episodes']} oracle episodes (seeds {report['seed']}..), at most {report['max_steps']} steps; "
         "the same frames for both configs, each with its own empty episodic memory carried across episodes. "
         f"Wall time {report['wall_s']:.0f} s.", "",
         "| PACC | steps | agreement | best constant | PACC explore/approach/complete | gt explore/approach/complete "
         "| stagnant steps | reward-window term by gt | memory term by gt |",
         "|---|---|---|---|---|---|---|---|---|"]
    for name, d in report["summary"].items():
        L.append(f"| {name} | {d['steps']} | **{d['agreement']:.3f}** | {d['best_constant_rate']:.3f} ({d['best_constant']}) "
                 f"| {fmt(d['pacc_phase_frac'])} | {fmt(d['phase_gt_frac'])} | {d['stagnant_frac']:.2f} "
                 f"| {fmt(d['progress_reward_term_mean_by_gt'])} | {fmt(d['progress_memory_term_mean_by_gt'])} |")
    for name, d in report["summary"].items():
        L += ["", f"**{name}** (rows phase_gt, columns PACC):", "", confusion_table(d["confusion_gt_rows_pacc_cols"])]
    L += ["", f"Phases: {', '.join(PHASES)}. The split of Progress (Eq. 15) is the mean over steps of each gt "
          "phase of the reward-window term (mean r^c over k = 20 steps) and the memory term (the rest).", ""]
    return "\n".join(L)


def main_agreement(args, argv) -> None:
    from cpp_mujoco.training.run_dir import load_run_agent

    if not args.checkpoint:
        raise SystemExit("agreement needs --checkpoint (a trained CPP run)")
    t0 = time.time()
    run_cfg, built, ck, manifest = load_run_agent(args.checkpoint)
    if not run_cfg.run.agent.startswith("cpp"):
        raise SystemExit(f"{args.checkpoint} is a {run_cfg.run.agent} run; the cognition stack needs a CPP agent")
    predictor = AffordancePredictor.load(labels=args.affordance_labels)
    style = label_style(args.affordance_labels)
    summary = {}
    for pacc in ("paper", "calibrated"):
        cog_cfg = cognition_config(run_cfg.run.agent, AGREEMENT_TASK, args.affordance_labels, **{"cpp.pacc": pacc})
        r = rollout(AGREEMENT_TASK, "unet_map", args.episodes, args.max_steps, args.seed, built.agent, predictor,
                    cog_cfg, style)
        summary[pacc] = summarise(r, cog_cfg.score_range)
        print(pacc, json.dumps({k: summary[pacc][k] for k in ("agreement", "best_constant_rate", "pacc_phase_frac")}),
              f"{time.time() - t0:.0f}s", flush=True)
    report = {"command": command_line("pacc_calibration.py", argv),
              "agent": f"{run_cfg.run.agent} checkpoint {ck} (step {manifest.get('step')}, recipes {' '.join(run_cfg.recipes)})",
              "labels": args.affordance_labels, "episodes": args.episodes, "max_steps": args.max_steps,
              "seed": args.seed, "summary": summary, "wall_s": time.time() - t0}
    write_report(args.out, report, agreement_markdown(report))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", nargs="?", default="agreement", choices=("ranges", "ablations", "agreement"))
    p.add_argument("--tasks", nargs="+", default=list(TASKS), help="ranges / ablations: the tasks")
    p.add_argument("--labels", nargs="+", default=["reach", "zoom"], help="ranges: the label styles")
    p.add_argument("--preset", default="debug", help="ablations: the untrained agent's preset")
    p.add_argument("--checkpoint", help="agreement: a CPP run directory or checkpoint folder")
    p.add_argument("--affordance-labels", default="reach", help="agreement: label style of the nets (reach | zoom)")
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--max-steps", type=int, default=400)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/pacc_calibration); "
                        "default: print the table, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    argv = sys.argv[1:] if argv is None else argv
    {"ranges": main_ranges, "ablations": main_ablations, "agreement": main_agreement}[args.mode](args, argv)


if __name__ == "__main__":
    main()
