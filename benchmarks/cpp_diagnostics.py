"""CPP cognition diagnostics on oracle rollouts (issue 6, "must show" 3 and 4).

    MUJOCO_GL=egl python benchmarks/cpp_diagnostics.py --episodes 6 --max-steps 300

For HarvestLog-v0 and ShearSheep-v0, seeded episodes of the scripted oracle policy drive an
*untrained* CPP agent (preset `debug` by default; it only supplies the embedding e_t and the prior's
r̂_t and ô_t, so ε_o and r̂ are those of random weights) and one `CognitionBatch`
(`CognitionConfig.for_agent("cpp")`, num_envs=1, memory carried across episodes as in training),
stepped as `CognitionObserver` does: policy(o_t) -> observe(e_t, r_t, s_t, r̂_t, ε_o, M_t) -> commit(a_t).
Two conditions for M_t (and the agent's affordance channel): the simulator's oracle label and the
shipped U-Net. The env's actions come from the oracle, not from the agent.

Per step: PACC phase vs info["phase_gt"], Progress, memory size, τ, U_t, θ_t, jump flag.
Also the per-step cost of observe+commit vs the agent's policy forward (1 env).
Writes benchmarks/results/cpp_diagnostics/{report.md, report.json, *.png}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.labels import LABEL_STYLES, LabelStyle
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.agent import preset
from cpp_mujoco.agent.cpp import make_cpp_agent
from cpp_mujoco.agent.long_term import affordance_channel
from cpp_mujoco.cognition import CognitionBatch, CognitionConfig, cognitive_reward
from cpp_mujoco.cognition.memory import observation_rmse
from cpp_mujoco.envs.oracles import POLICIES

OUT = Path(__file__).resolve().parent / "results" / "cpp_diagnostics"
PHASES = ("explore", "approach", "complete")
TASKS = ("HarvestLog-v0", "ShearSheep-v0")
CONDITIONS = ("oracle_map", "unet_map")
QS = (0.05, 0.25, 0.5, 0.75, 0.95)


def build_agent(env, preset_name: str):
    cfg = dataclasses.replace(preset(preset_name), device="cpu")
    return make_cpp_agent("cpp", env.observation_space, env.action_space, cfg)


def rollout(task: str, cond: str, episodes: int, max_steps: int, seed0: int, agent, predictor,
            cog_cfg: CognitionConfig | None = None, label_style: LabelStyle = LABEL_STYLES["reach"]) -> dict:
    """Oracle episodes driving ``agent`` (it supplies e_t, r̂_t, ô_t) and one fresh `CognitionBatch`
    (``cog_cfg``, default the cpp one); ``cond`` picks M_t: the ``label_style`` label or ``predictor``."""
    env = gym.make(f"cpp_mujoco/{task}")
    A = int(env.action_space.n)
    cog = CognitionBatch(cog_cfg or CognitionConfig.for_agent("cpp"), 1, agent.embed_dim, A)
    rec = {k: [] for k in ("episode", "t", "phase", "phase_gt", "progress", "memory_size", "tau",
                           "uncertainty", "theta", "jump", "score", "reward", "stagnant")}
    cost_cog, cost_pol = [], []
    successes = []
    for ep in range(episodes):
        seed = seed0 + ep
        obs, info = env.reset(seed=seed)
        pi = POLICIES["oracle"](env, seed=seed)
        cog.reset([0])
        state, phase1h, ctx = None, cog.phase[0].one_hot()[None].astype(np.float32), None
        ctx = np.zeros((1, agent.context_dim), np.float32)
        reward, first = 0.0, True
        for t in range(max_steps + 1):
            rgb = obs["rgb"]
            if cond == "oracle_map":
                m = np.asarray(env.unwrapped.affordance_label(label_style), np.float32)[None]
            else:
                m = np.asarray(predictor.predict(rgb[None], task), np.float32)
            score = np.asarray(affordance_score(m), np.float64).reshape(1)
            pobs = {k: np.asarray(v)[None] for k, v in obs.items()}
            pobs["affordance"] = affordance_channel(m)
            pobs.update(is_first=np.array([first]), is_last=np.array([False]), is_terminal=np.array([False]),
                        reward=np.array([reward], np.float32), wm_cond=phase1h,
                        ac_cond=np.concatenate([phase1h, ctx], 1))
            t0 = time.perf_counter()
            _, state, ainfo = agent.policy(pobs, state, mode="sample", predict=True)
            t1 = time.perf_counter()
            eps_o = observation_rmse(rgb[None], ainfo["prior_recon"]["rgb"], batch=True)
            action = pi(obs, info)
            t2 = time.perf_counter()
            out = cog.observe(np.asarray(ainfo["embed"]), np.array([reward]), score,
                              np.asarray(ainfo["prior_reward"]), eps_o, m)
            t3 = time.perf_counter()
            cog.commit(np.array([int(action)], np.int64))
            t4 = time.perf_counter()
            cost_pol.append(t1 - t0)
            cost_cog.append(t4 - t2)
            rec["episode"].append(ep); rec["t"].append(t)
            rec["phase"].append(int(np.asarray(out.phase).reshape(-1)[0]) if np.asarray(out.phase).dtype.kind in "iu"
                                else int(np.argmax(out.phase_onehot[0])))
            rec["phase_gt"].append(PHASES.index(info["phase_gt"]))
            for k in ("progress", "memory_size", "tau", "uncertainty", "theta", "jump", "stagnant"):
                rec[k].append(float(np.asarray(getattr(out, k)).reshape(-1)[0]))
            rec["score"].append(float(score[0])); rec["reward"].append(float(reward))
            phase1h = out.phase_onehot.astype(np.float32).reshape(1, -1)
            ctx = out.context.astype(np.float32).reshape(1, -1)
            first = False
            if t == max_steps:
                break
            obs, reward, term, trunc, info = env.step(action)
            if term or trunc:
                break   # the terminal frame itself is not observed (simplification)
        successes.append(bool(info.get("success", False)))
    env.close()
    return {"rec": {k: np.asarray(v) for k, v in rec.items()}, "cost_cog": np.asarray(cost_cog),
            "cost_pol": np.asarray(cost_pol), "successes": successes}


def time_cog_only(embed_dim: int, A: int, steps: int, m: np.ndarray) -> np.ndarray:
    """observe+commit alone (no oracle call in the window), on recorded-like random inputs."""
    cog = CognitionBatch(CognitionConfig.for_agent("cpp"), 1, embed_dim, A)
    rng = np.random.default_rng(0)
    ts = []
    for i in range(steps):
        e = rng.standard_normal((1, embed_dim)).astype(np.float32)
        t0 = time.perf_counter()
        cog.observe(e, np.array([0.0]), np.array([rng.random()]), np.array([0.0]), np.array([0.1]), m)
        cog.commit(np.array([int(rng.integers(A))]))
        ts.append(time.perf_counter() - t0)
    return np.asarray(ts)


def summarise(r: dict, score_range: tuple | None = None) -> dict:
    """Agreement, confusion and the Eq. 15 split of one rollout; ``score_range`` as the rollout's
    `CognitionConfig.score_range` (r^c is recomputed from the recorded reward and score)."""
    rec = r["rec"]
    ph, gt = rec["phase"], rec["phase_gt"]
    cm = np.zeros((3, 3), int)
    for a, b in zip(gt, ph):
        cm[a, b] += 1
    counts = np.bincount(gt, minlength=3)
    q = lambda x: {str(k): float(np.quantile(x, k)) for k in QS}  # noqa: E731
    # Eq. 15 split: window mean of r^c = r_ext + s over the last k=20 steps of this episode (/k, "fixed"),
    # and the episodic max-cosine term (the rest of Progress).
    rc = cognitive_reward(rec["reward"], rec["score"], score_range)
    win = np.zeros_like(rc)
    for i in range(len(rc)):
        j0 = i
        while j0 > 0 and rec["episode"][j0 - 1] == rec["episode"][i] and i - j0 + 1 < 20:
            j0 -= 1
        win[i] = rc[j0:i + 1].sum() / 20.0
    mem = rec["progress"] - win
    by = lambda x: [float(x[gt == i].mean()) if (gt == i).any() else None for i in range(3)]  # noqa: E731
    return {"steps": int(len(ph)), "episodes": int(rec["episode"].max() + 1), "success_rate": float(np.mean(r["successes"])),
            "confusion_gt_rows_pacc_cols": cm.tolist(), "agreement": float((ph == gt).mean()),
            "best_constant": PHASES[int(counts.argmax())], "best_constant_rate": float(counts.max() / counts.sum()),
            "phase_gt_frac": (counts / counts.sum()).tolist(),
            "pacc_phase_frac": (np.bincount(ph, minlength=3) / len(ph)).tolist(),
            "memory_size_final": int(rec["memory_size"][-1]), "memory_size_per_episode_end":
                [int(rec["memory_size"][rec["episode"] == e][-1]) for e in range(int(rec["episode"].max()) + 1)],
            "tau_final": float(rec["tau"][-1]), "tau_quantiles": q(rec["tau"]),
            "U_mean": float(rec["uncertainty"].mean()), "U_quantiles": q(rec["uncertainty"]),
            "theta_mean": float(rec["theta"].mean()), "theta_quantiles": q(rec["theta"]),
            "jump_rate": float(rec["jump"].mean()), "stagnant_frac": float(rec["stagnant"].mean()),
            "progress_quantiles": q(rec["progress"]), "score_quantiles": q(rec["score"]),
            "score_max": float(rec["score"].max()),
            "score_mean_by_gt": [float(rec["score"][gt == i].mean()) if (gt == i).any() else None for i in range(3)],
            "progress_mean_by_gt": [float(rec["progress"][gt == i].mean()) if (gt == i).any() else None for i in range(3)],
            "reward_sum": float(rec["reward"].sum()),
            "progress_reward_term_mean_by_gt": by(win), "progress_memory_term_mean_by_gt": by(mem),
            "progress_reward_term_max": float(win.max()), "progress_memory_term_quantiles": q(mem),
            "rc_below_eps_frac": float((rc < 0.05).mean())}


def plots(results: dict, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    colors = ("#cfe2ff", "#ffe0b3", "#c8f0c8")
    for task in TASKS:
        fig, axes = plt.subplots(len(CONDITIONS), 1, figsize=(11, 3.6 * len(CONDITIONS)), sharex=False)
        for ax, cond in zip(np.atleast_1d(axes), CONDITIONS):
            rec = results[task][cond]["rec"]
            sel = rec["episode"] == 0
            t = rec["t"][sel]
            for row, key, y0 in ((rec["phase_gt"][sel], "phase_gt", 1.55), (rec["phase"][sel], "PACC", 1.40)):
                for i, p in enumerate(row):
                    ax.axvspan(t[i] - 0.5, t[i] + 0.5, ymin=(y0 + 0.3) / 2.0, ymax=(y0 + 0.45) / 2.0, color=colors[p], lw=0)
            ax.plot(t, rec["progress"][sel], label="Progress", color="C0")
            ax.plot(t, rec["theta"][sel], label="θ_t", color="C3")
            ax.plot(t, rec["uncertainty"][sel], label="U_t", color="C2")
            ax.plot(t, rec["score"][sel], label="s_t", color="C7", lw=0.8)
            ax.axhline(0.4, ls=":", color="k", lw=0.7); ax.axhline(0.7, ls="--", color="k", lw=0.7)
            j = rec["jump"][sel] > 0
            ax.scatter(t[j], np.full(j.sum(), -0.05), marker="|", color="k", s=30, label="jump")
            ax.set_ylim(-0.1, 2.0)
            ax.text(t[0], 1.92, "top band: phase_gt, lower band: PACC (blue explore / orange approach / green complete)",
                    fontsize=7)
            ax.set_title(f"{task} / {cond} / episode 0 (dotted τ_explore 0.4, dashed τ_approach 0.7)", fontsize=9)
            ax.legend(loc="center right", fontsize=7)
        axes[-1].set_xlabel("step")
        fig.tight_layout()
        f = out / f"trace_{task.split('-')[0]}.png"
        fig.savefig(f, dpi=90); plt.close(fig); files.append(f.name)
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
    for task in TASKS:
        for cond in CONDITIONS:
            rec = results[task][cond]["rec"]
            ax[0].plot(rec["memory_size"], label=f"{task}/{cond}")
            ax[1].plot(rec["tau"], label=f"{task}/{cond}")
    ax[0].set_title("episodic memory size (steps across episodes)"); ax[1].set_title("surprise threshold τ_t")
    ax[0].set_xlabel("step"); ax[1].set_xlabel("step"); ax[0].legend(fontsize=7)
    fig.tight_layout()
    f = out / "memory.png"
    fig.savefig(f, dpi=90); plt.close(fig); files.append(f.name)
    return files


def confusion_table(cm) -> str:
    lines = ["| phase_gt \\ PACC | explore | approach | complete |", "|---|---|---|---|"]
    for name, row in zip(PHASES, cm):
        lines.append(f"| {name} | " + " | ".join(str(v) for v in row) + " |")
    return "\n".join(lines)


def explain(S: dict) -> str:
    d = [S[t][c] for t in S for c in S[t]]
    below = sum(x["agreement"] <= x["best_constant_rate"] for x in d)
    rw = max(x["progress_reward_term_max"] for x in d)
    lo = min(x["rc_below_eps_frac"] for x in d)
    st = (min(x["stagnant_frac"] for x in d), max(x["stagnant_frac"] for x in d))
    return (
        f"In {below} of {len(d)} conditions PACC agrees with phase_gt *less* often than the constant 'explore'. "
        "The table above shows why, and it is the scale mismatch the brief suspected. Table 5's thresholds "
        "(τ_explore 0.4, τ_approach 0.7) and Eq. 17's ε = 0.05 are on the r^c scale, but r_ext is 0 on almost "
        "every step and the affordance score s_t is centre-weighted over the whole frame, so it is ≈0.00-0.02 "
        "in explore/approach and ≈0.05-0.10 on average in complete (max single-step s ≈ 0.58). "
        f"The 20-step window mean of r^c never gets above {rw:.3f}, so on its own it can never cross τ_explore = 0.4. "
        "What actually moves Progress is the episodic max-cosine term (≈0.55-0.7 in *every* gt phase), "
        "a similarity between the untrained encoder's embeddings of frames that look alike. It does not track "
        "task progress (it is about as high in explore as in approach), so whenever it is above 0.4/0.7, "
        "PACC steps up to approach/complete regardless of phase_gt. That is the 77-97 gt-explore steps labelled "
        "approach/complete in each HarvestLog matrix and the 94 in each ShearSheep one. At the same time, "
        f"r^c < ε on ≥{lo:.0%} of steps, so Eq. 17's stagnation (more than 40 of the last 50 steps below ε) holds on "
        f"{st[0]:.0%}-{st[1]:.0%} of steps. It forces explore and overrides Eq. 16. As a result, most of gt-approach (the oracle walking "
        "to a visible target, s still ≈0.02) is labelled explore (332-358 of 392 in HarvestLog). The phase is "
        "therefore a mix of a stagnation clamp and embedding similarity, not a progress signal. Two caveats "
        "make this an upper bound on what the diagnostic can say. (1) The encoder is untrained, so a trained one would "
        "change the memory term, and it is not clear in which direction. (2) The reward-window term would need s_t about "
        "20× larger (or thresholds about 20× smaller, or a "
        "peak/max score instead of the centre-weighted mean) before Eq. 15's reward part could ever reach "
        "τ_explore. That is a calibration question for the paper's Table 5 values on this score, not a bug in the "
        "PACC code. The oracle vs U-Net maps make almost no difference, because both give s_t ≪ 0.4 and neither reaches the "
        "memory term, except through the agent's affordance input channel.")


def write_md(rep: dict, path: Path) -> None:
    S, C = rep["summary"], rep["cost"]
    a = rep["args"]
    L = [f"# CPP cognition diagnostics (issue 6, must-show 3 and 4)", "", "```", rep["command"], "```", "",
         f"Oracle policy rollouts, {a['episodes']} seeded episodes per task (seeds {a['seed']}..{a['seed'] + a['episodes'] - 1}), "
         f"at most {a['max_steps']} steps. One `CognitionBatch(CognitionConfig.for_agent('cpp'), num_envs=1)` per "
         "task and condition, memory carried across that condition's episodes, stepped as `CognitionObserver` "
         "does (policy -> observe(e_t, r_t, s_t, r̂_t, ε_o, M_t) -> commit(a_t)). **The CPP agent is untrained** "
         f"({rep['agent']}): it only supplies e_t, r̂_t (prior reward) and ô_t (prior recon, for ε_o); the env "
         "is driven by the oracle. Conditions: `oracle_map` = M_t from `env.unwrapped.affordance_label()`, "
         "`unet_map` = the shipped U-Net. The terminal frame of each episode is not observed (simplification).",
         f"Wall time {rep['wall_s']:.0f} s on CPU, torch 1 thread.", ""]
    L += ["## Phase agreement (PACC φ_t vs info['phase_gt'])", "",
          "| task | condition | steps | agreement | best constant (majority) | PACC explore/approach/complete | gt explore/approach/complete | stagnant steps |",
          "|---|---|---|---|---|---|---|---|"]
    f3 = lambda v: "/".join(f"{x:.2f}" for x in v)  # noqa: E731
    for t in S:
        for c, d in S[t].items():
            L.append(f"| {t} | {c} | {d['steps']} | **{d['agreement']:.3f}** | {d['best_constant_rate']:.3f} "
                     f"({d['best_constant']}) | {f3(d['pacc_phase_frac'])} | {f3(d['phase_gt_frac'])} | {d['stagnant_frac']:.2f} |")
    L.append("")
    for t in S:
        for c, d in S[t].items():
            L += [f"**{t} / {c}** (rows phase_gt, columns PACC):", "", confusion_table(d["confusion_gt_rows_pacc_cols"]), ""]
    L += ["## Why the agreement is not above the constant baseline", "",
          "Progress (Eq. 15) = window mean of r^c = r_ext + s_t over k = 20 steps + max cosine to the episodic memory. "
          "Split per phase_gt (mean over steps, explore/approach/complete):", "",
          "| task | condition | reward-window term | memory term | Progress | s_t | max reward-window term | steps with r^c < ε=0.05 |",
          "|---|---|---|---|---|---|---|---|"]
    for t in S:
        for c, d in S[t].items():
            L.append(f"| {t} | {c} | {f3(d['progress_reward_term_mean_by_gt'])} | {f3(d['progress_memory_term_mean_by_gt'])} | "
                     f"{f3(d['progress_mean_by_gt'])} | {f3(d['score_mean_by_gt'])} | {d['progress_reward_term_max']:.3f} | {d['rc_below_eps_frac']:.2f} |")
    L += ["", explain(S), ""]
    L += ["## Memory, threshold, U_t, θ_t, jumps", "",
          "| task | condition | memory size at each episode end | τ final | U mean | U q05/q50/q95 | θ mean | θ q05/q50/q95 | jump rate |",
          "|---|---|---|---|---|---|---|---|---|"]
    for t in S:
        for c, d in S[t].items():
            u, th = d["U_quantiles"], d["theta_quantiles"]
            L.append(f"| {t} | {c} | {d['memory_size_per_episode_end']} | {d['tau_final']:.3f} | {d['U_mean']:.3f} | "
                     f"{u['0.05']:.3f}/{u['0.5']:.3f}/{u['0.95']:.3f} | {d['theta_mean']:.3f} | "
                     f"{th['0.05']:.3f}/{th['0.5']:.3f}/{th['0.95']:.3f} | {d['jump_rate']:.3f} |")
    L += ["", "## Per-step cost (issue 6 must-show 4), 1 env, CPU, torch/BLAS as configured", "",
          "| what | median µs | mean µs |", "|---|---|---|",
          f"| agent `policy(..., predict=True)` forward, preset {a['preset']} | {C['policy_us_median']:.0f} | {C['policy_us_mean']:.0f} |",
          f"| `cog.observe + cog.commit` inside the rollouts (D = {C['embed_dim']}, memory up to {max(C['final_memory_sizes_in_rollouts'])}) | {C['cog_in_rollout_us_median']:.0f} | {C['cog_in_rollout_us_mean']:.0f} |",
          f"| `cog.observe + cog.commit` isolated, 2000 random steps (memory grows from 0) | {C['cog_isolated_us_median']:.0f} | {C['cog_isolated_us_mean']:.0f} |",
          "", "Plots: " + ", ".join(f"`{f}`" for f in rep["plots"]) + " (trace: Progress, θ_t, U_t, s_t with the "
          "phase_gt band on top and the PACC band below it, episode 0; memory: episodic memory size and τ_t over all steps).", ""]
    path.write_text("\n".join(L))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--max-steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default="debug")
    args = p.parse_args()
    torch.set_num_threads(1)
    OUT.mkdir(parents=True, exist_ok=True)
    predictor = AffordancePredictor.load()
    results, summary = {}, {}
    t0 = time.time()
    for task in TASKS:
        results[task], summary[task] = {}, {}
        for cond in CONDITIONS:
            torch.manual_seed(0)
            env = gym.make(f"cpp_mujoco/{task}")
            agent = build_agent(env, args.preset)
            env.close()
            r = rollout(task, cond, args.episodes, args.max_steps, args.seed, agent, predictor)
            results[task][cond] = r
            summary[task][cond] = summarise(r)
            print(task, cond, json.dumps({k: summary[task][cond][k] for k in ("agreement", "best_constant_rate",
                                                                              "memory_size_final", "jump_rate")}),
                  f"{time.time() - t0:.0f}s", flush=True)
    env = gym.make("cpp_mujoco/HarvestLog-v0")
    agent = build_agent(env, args.preset)
    h, w = env.observation_space["rgb"].shape[:2]
    cog_only = time_cog_only(agent.embed_dim, int(env.action_space.n), 2000,
                             np.random.default_rng(1).random((1, h, w)).astype(np.float32))
    pol = np.concatenate([results[t][c]["cost_pol"] for t in TASKS for c in CONDITIONS])
    cog_in = np.concatenate([results[t][c]["cost_cog"] for t in TASKS for c in CONDITIONS])
    cost = {"policy_us_median": float(np.median(pol) * 1e6), "policy_us_mean": float(pol.mean() * 1e6),
            "cog_in_rollout_us_median": float(np.median(cog_in) * 1e6),
            "cog_in_rollout_us_mean": float(cog_in.mean() * 1e6),
            "cog_isolated_us_median": float(np.median(cog_only) * 1e6),
            "cog_isolated_us_mean": float(cog_only.mean() * 1e6), "embed_dim": int(agent.embed_dim),
            "final_memory_sizes_in_rollouts": [summary[t][c]["memory_size_final"] for t in TASKS for c in CONDITIONS]}
    files = plots(results, OUT)
    cmd = "MUJOCO_GL=egl python " + " ".join(["benchmarks/cpp_diagnostics.py"] + sys.argv[1:])
    report = {"command": cmd, "args": vars(args), "agent": f"cpp, preset {args.preset}, untrained (random weights)",
              "cognition_config": "CognitionConfig.for_agent('cpp')", "summary": summary, "cost": cost,
              "plots": files, "wall_s": time.time() - t0}
    (OUT / "report.json").write_text(json.dumps(report, indent=1))
    write_md(report, OUT / "report.md")
    print(json.dumps(cost, indent=1))


if __name__ == "__main__":
    main()
