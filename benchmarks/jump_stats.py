"""Jump statistics of LS-Imagine's affordance pipeline on oracle and random rollouts (docs/design.md "Jump labels").

    python benchmarks/jump_stats.py --episodes 10 --max-steps 300 --out benchmarks/results

For every task and policy (scripted oracle, uniform random) plays seeded episodes through one
`AffordancePipeline` with the shipped U-Net (num_envs=1, statistics carried across episodes as in
training) and records: the fraction of steps flagged as jumps (and zooms), how many jump labels
resolved (by the score rising above the zoomed score, or at the 64-step cap) or stayed unresolved
at the episode end, and the Δ distribution of the resolved ones. Prints the tables; ``--out DIR``
writes ``DIR/jump_stats.json``, ``jump_stats.md`` and ``jump_stats.png`` (Δ histograms; the
committed ones: ``benchmarks/results``).

Why a step is or is not a jump (docs/ls_imagine.md, "Jump labels per task"): on zoom steps, the
zoom gain s' - s against the is_zoomed threshold 2 std(s) (the labeler's lifetime std of the real
score at that step), the fraction of zooms that pass it, the fraction whose peak is near the centre,
and the jumps of the first episode (while std(s) is still small) vs the later ones.

``--cpp`` adds CPP's rows: the same oracle episodes through the training loop's step
(`cpp_diagnostics.observer_rollout`: the `CognitionObserver`'s shipped U-Net maps, an untrained
`debug`-preset CPP agent whose acting step runs a fresh cognition stack with Eq. 12's decision
j_t = [max M_t > θ_{t-1}] with a centred peak and supplies e_t, r̂_t and ô_t, then the observer's
zoomed-score gate), once per gate spread: ``score`` (LS-Imagine's 2 std(s)) and ``step``
(CPP's default, 2 std of the one-step score change; docs/decisions.md "CPP's jump labels on every
task").

``--fill`` / ``--delta-cap`` change the zoom window's fill (``score.zoom_window``) and the Δ cap
(``JumpLabeler.max_steps``) for a what-if run; with ``--tag T`` the results go to
``jump_stats_T.{json,md,png}`` and the committed default table is left alone.
"""

from __future__ import annotations

import argparse
import inspect
import json
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance import TASKS
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.affordance.score import peak_near_centre, zoom_window
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.ls_imagine.pipeline import AffordancePipeline

QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


def run(task: str, policy: str, episodes: int, max_steps: int, first_seed: int, predictor,
        fill: float | None = None, delta_cap: int = 64) -> dict:
    env = gym.make(f"cpp_mujoco/{task}")
    pipe = AffordancePipeline(predictor, task, num_envs=1, max_steps=delta_cap,
                              zoom_kwargs={} if fill is None else {"fill": fill})
    lab = pipe.labelers[0]
    steps = jumps = zooms = unresolved = first_ep_jumps = 0
    deltas, capped, G, lengths, successes = [], [], [], [], []
    gains, thresholds, centred, passed = [], [], [], []   # per zoom step
    ep = 0

    def count(out, thr: float) -> None:
        # thr: 2 std(s) as the labeler used it for this push (its std before the push)
        nonlocal steps, jumps, zooms, first_ep_jumps
        steps += 1
        jumps += int(out.jump[0])
        first_ep_jumps += int(out.jump[0]) if ep == 0 else 0
        zooms += int(out.zoom[0])
        if out.zoom[0]:
            gains.append(float(out.zoom_score[0] - out.score[0]))
            thresholds.append(thr)
            passed.append(bool(out.zoom_score[0] >= out.score[0] + thr))
            centred.append(bool(peak_near_centre(out.maps[0], pipe.centre_frac)))
        for r in out.resolved[0]:
            deltas.append(r.delta)
            capped.append(r.capped)
            G.append(r.G)

    def threshold() -> float:
        return lab.zoomed_std * lab.s_stats.std

    t0 = time.perf_counter()
    for ep, seed in enumerate(range(first_seed, first_seed + episodes)):
        obs, info = env.reset(seed=seed)
        pi = POLICIES[policy](env, seed=seed)
        if ep:
            unresolved += len(pipe.end_episode(0))
        thr = threshold()
        out = pipe.reset_envs(obs["rgb"][None])
        for t in range(1, max_steps + 1):
            count(out, thr)
            obs, reward, terminated, truncated, info = env.step(pi(obs, info))
            thr = threshold()
            out = pipe.step(obs["rgb"][None], [reward])
            if terminated or truncated:
                break
        count(out, thr)  # the last frame of the episode: counted, its resolutions kept
        lengths.append(t)
        successes.append(bool(info.get("success", False)))
    unresolved += len(pipe.end_episode(0))
    env.close()
    d = np.asarray(deltas, float)
    c = np.asarray(capped, bool)
    uncapped = d[~c]
    return {"task": task, "policy": policy, "episodes": episodes, "seeds": [first_seed, first_seed + episodes - 1],
            "steps": steps, "mean_length": float(np.mean(lengths)), "success_rate": float(np.mean(successes)),
            "jumps": jumps, "jump_frac": jumps / steps, "zoom_frac": zooms / steps,
            "resolved": int(len(d)), "capped": int(c.sum()), "unresolved": unresolved,
            "delta_quantiles": {str(q): float(np.quantile(d, q)) for q in QUANTILES} if len(d) else {},
            "delta_mean": float(d.mean()) if len(d) else None,
            "uncapped_delta_quantiles": {str(q): float(np.quantile(uncapped, q)) for q in QUANTILES}
            if len(uncapped) else {},
            "G_mean": float(np.mean(G)) if G else None,
            "first_episode_jumps": first_ep_jumps, "score_std_end": lab.s_stats.std,
            "zoom_gain_quantiles": {str(q): float(np.quantile(gains, q)) for q in QUANTILES} if gains else {},
            "zoom_threshold_quantiles": {str(q): float(np.quantile(thresholds, q)) for q in QUANTILES}
            if thresholds else {},
            "zooms_passing_frac": float(np.mean(passed)) if passed else None,
            "zooms_centred_frac": float(np.mean(centred)) if centred else None,
            "centred_zoom_gain_p50": float(np.median(np.asarray(gains)[np.asarray(centred)]))
            if any(centred) else None,
            "deltas": [int(x) for x in d], "capped_flags": [bool(x) for x in c],
            "seconds": time.perf_counter() - t0}


def run_cpp(task: str, episodes: int, max_steps: int, first_seed: int, run_cfg, agent, spread: str) -> dict:
    """CPP's jump labels on oracle episodes of ``task`` with the gate spread ``spread``."""
    from cpp_diagnostics import observer_rollout

    r = observer_rollout(run_cfg, agent, task, {"cpp.regulator.jump_gate_spread": spread}, episodes, max_steps,
                         first_seed)
    steps, lab, d = len(r["rec"]["jump"]), r["labels"], r["reached_delta"]
    return {"task": task, "gate_spread": spread, "steps": steps, "decision_frac": float(r["rec"]["decision"].mean()),
            "jumps": lab["jumps"], "per_1000": 1000.0 * lab["jumps"] / steps, "reached": lab["reached"],
            "expired": lab["expired"], "open": lab["open_at_episode_end"],
            "delta1": int((d == 1).sum()), "delta_median": float(np.median(d)) if d.size else None}


def cpp_rows(args) -> list[dict]:
    """CPP's rows (``--cpp``) for every task and gate spread, with one untrained debug agent."""
    import torch

    from cpp_mujoco.agents import build
    from cpp_mujoco.training.config import resolve

    def run_config(task: str):   # resolved per task: the score range in r^c is the task's own
        return resolve({"run.agent": "cpp", "env.task": f"cpp_mujoco/{task}"}, ["debug"])

    env = gym.make(f"cpp_mujoco/{args.tasks[0]}")
    torch.manual_seed(0)
    agent = build(run_config(args.tasks[0]), env.observation_space, env.action_space).agent
    env.close()
    rows = []
    for task in args.tasks:
        run_cfg = run_config(task)
        for spread in ("score", "step"):
            torch.manual_seed(0)
            rows.append(run_cpp(task, args.episodes, args.max_steps, args.seed, run_cfg, agent, spread))
            print(f"{task} cpp gate {spread}: {rows[-1]['jumps']} labels, {rows[-1]['per_1000']:.1f} per 1000 steps",
                  flush=True)
    return rows


def cpp_table(rows: list[dict], ls: list[dict]) -> list[str]:
    ls_oracle = {r["task"]: r for r in ls if r["policy"] == "oracle"}
    lines = ["", "CPP on the same oracle episodes (`--cpp`; an untrained `debug` CPP agent supplies e_t, r̂_t, ô_t): "
             "share of steps with an Eq. 12 decision, jump labels per 1,000 steps under each gate spread "
             "(`cpp.regulator.jump_gate_spread`), next to LS-Imagine's rule above; reached / expired at the cap / "
             "open at an episode end; Δ = 1 labels and the median reached Δ.", "",
             "| task | gate spread | steps | decisions | labels | per 1,000 steps | LS-Imagine per 1,000 | reached / expired / open | Δ = 1 | Δ p50 |",
             "|---|---|---:|---:|---:|---:|---:|---|---:|---:|"]
    for r in rows:
        l = ls_oracle.get(r["task"])
        lsr = "-" if l is None else f"{1000 * l['jump_frac']:.1f}"
        dm = "-" if r["delta_median"] is None else f"{r['delta_median']:.0f}"
        lines.append(f"| {r['task']} | {r['gate_spread']} | {r['steps']} | {r['decision_frac']:.3f} | {r['jumps']} | "
                     f"{r['per_1000']:.1f} | {lsr} | {r['reached']} / {r['expired']} / {r['open']} | {r['delta1']} | {dm} |")
    return lines


def plot(rows: list[dict], path: Path, cap: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in TASKS if any(r["task"] == t for r in rows)]
    fig, axes = plt.subplots(1, len(tasks), figsize=(4 * len(tasks), 3.2), sharey=False, squeeze=False)
    axes = axes[0]
    bins = np.arange(0.5, cap + 1.5, 2)
    for ax, task in zip(axes, tasks):
        for row in rows:
            if row["task"] == task and row["deltas"]:
                ax.hist(row["deltas"], bins=bins, alpha=0.6, label=f"{row['policy']} (n={row['resolved']})")
        ax.set_title(task)
        ax.set_xlabel(f"Δ (steps); cap at {cap}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    axes[0].set_ylabel("resolved jump labels")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--max-steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=20000)
    p.add_argument("--tasks", nargs="*", default=list(TASKS))
    p.add_argument("--fill", type=float, default=None, help="zoom window fill (default: score.zoom_window's)")
    p.add_argument("--delta-cap", type=int, default=64, help="Δ cap (JumpLabeler.max_steps)")
    p.add_argument("--policies", nargs="+", default=["oracle", "random"], choices=("oracle", "random"))
    p.add_argument("--cpp", action="store_true", help="add CPP's rows (oracle episodes, both gate spreads)")
    p.add_argument("--tag", default="", help="write jump_stats_TAG.* instead of jump_stats.*")
    p.add_argument("--out", type=Path, default=None,
                   help="write OUT/jump_stats.json, OUT/jump_stats.md and OUT/jump_stats.png (jump_stats_TAG.* "
                        "with --tag; the committed ones: benchmarks/results); default: print the tables, write nothing")
    args = p.parse_args(argv)
    stem = f"jump_stats_{args.tag}" if args.tag else "jump_stats"
    fill = args.fill if args.fill is not None else inspect.signature(zoom_window).parameters["fill"].default
    import torch

    torch.set_num_threads(1)
    predictor = AffordancePredictor.load()
    rows = []
    t0 = time.perf_counter()
    for task in args.tasks:
        for policy in args.policies:
            row = run(task, policy, args.episodes, args.max_steps, args.seed, predictor, args.fill, args.delta_cap)
            rows.append(row)
            print(f"{task} {policy}: {row['steps']} steps, jump frac {row['jump_frac']:.3f}, "
                  f"resolved {row['resolved']} (capped {row['capped']}), unresolved {row['unresolved']}, "
                  f"{row['seconds']:.0f} s", flush=True)
    crows = cpp_rows(args) if args.cpp else []
    command = "python benchmarks/jump_stats.py " + " ".join(sys.argv[1:] if argv is None else argv)
    meta = {"command": command, "max_steps": args.max_steps, "predictor": "shipped U-Net",
            "zoom_fill": fill, "delta_cap": args.delta_cap,
            "cpu": f"{platform.machine()}, {__import__('os').cpu_count()} cores", "seconds": time.perf_counter() - t0}
    lines = [f"Command: `{command.strip()}`", "",
             f"Affordance pipeline with the shipped U-Net, one pipeline per (task, policy) with statistics "
             f"carried across its episodes (as in training); seeds {args.seed}-{args.seed + args.episodes - 1}; "
             f"episodes cut at {args.max_steps} steps (random episodes run 500-2000 steps otherwise, so the "
             f"random rows see only their first {args.max_steps} steps; a label pending at the cut counts as "
             f"unresolved). Zoom fill {fill}; Δ cap {args.delta_cap} steps (a capped label has Δ = {args.delta_cap}). "
             f"Total {meta['seconds']:.0f} s on {meta['cpu']}. Histograms: `{stem}.png`.", "",
             "| task | policy | steps | success | jump frac | zoom frac | resolved | capped | unresolved "
             "| Δ p10 / p25 / p50 / p75 / p90 | Δ mean | uncapped Δ p50 | G mean |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for r in rows:
        q = r["delta_quantiles"]
        qs = " / ".join(f"{q[str(x)]:.0f}" for x in QUANTILES) if q else "-"
        uq = r["uncapped_delta_quantiles"].get("0.5")
        dm = "-" if r["delta_mean"] is None else f"{r['delta_mean']:.1f}"
        um = "-" if uq is None else f"{uq:.0f}"
        gm = "-" if r["G_mean"] is None else f"{r['G_mean']:.4f}"
        lines.append(f"| {r['task']} | {r['policy']} | {r['steps']} | {100 * r['success_rate']:.0f}% | "
                     f"{r['jump_frac']:.3f} | {r['zoom_frac']:.3f} | {r['resolved']} | {r['capped']} | "
                     f"{r['unresolved']} | {qs} | {dm} | {um} | {gm} |")
    lines += ["", "Why (not) a jump, over the zoom steps: the zoom gain s' - s against the is_zoomed threshold "
              "2 std(s) (lifetime std of the real score before that step), the fraction of zooms passing "
              "it, the fraction whose peak is near the centre (the other jump condition), the median gain on "
              "those centred zooms, the jumps of the first episode (std(s) still small) and std(s) at the end.", "",
              "| task | policy | zooms | gain s'-s p50 / p90 | 2 std(s) p10 / p50 / p90 | passing | centred "
              "| centred gain p50 | jumps: 1st episode / later | std(s) end |",
              "|---|---|---:|---|---|---:|---:|---:|---|---:|"]
    for r in rows:
        g, t = r["zoom_gain_quantiles"], r["zoom_threshold_quantiles"]
        f3 = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
        gs = f"{g['0.5']:.3f} / {g['0.9']:.3f}" if g else "-"
        ts = f"{t['0.1']:.3f} / {t['0.5']:.3f} / {t['0.9']:.3f}" if t else "-"
        n_z = round(r["zoom_frac"] * r["steps"])
        lines.append(f"| {r['task']} | {r['policy']} | {n_z} | {gs} | {ts} | {f3(r['zooms_passing_frac'])} | "
                     f"{f3(r['zooms_centred_frac'])} | {f3(r['centred_zoom_gain_p50'])} | "
                     f"{r['first_episode_jumps']} / {r['jumps'] - r['first_episode_jumps']} | {r['score_std_end']:.3f} |")
    if crows:
        lines += cpp_table(crows, rows)
    lines += ["", "Oracle success below 100% is the step cut (the oracle needs 56-310 steps on average). "
              "Most random-policy labels hit the Δ cap (the score never rises above the zoomed score). "
              "Why HarvestWater gets (almost) no jump labels, with these numbers: docs/ls_imagine.md, "
              "\"Jump labels per task\"."]
    print("\n".join(lines))
    if args.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{stem}.json").write_text(json.dumps({"meta": meta, "rows": rows, "cpp_rows": crows}, indent=1))
    plot(rows, args.out / f"{stem}.png", args.delta_cap)
    (args.out / f"{stem}.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
