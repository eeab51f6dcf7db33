"""CPP cognition diagnostics on oracle rollouts.

    MUJOCO_GL=egl python benchmarks/cpp_diagnostics.py --episodes 6 --max-steps 300 \\
        --out benchmarks/results/cpp_diagnostics
    MUJOCO_GL=egl python benchmarks/cpp_diagnostics.py --checkpoint RUN_DIR --episodes 6 --max-steps 300 \\
        --out benchmarks/results/cpp_diagnostics

Without ``--checkpoint``: for HarvestLog-v0 and ShearSheep-v0, seeded episodes of the scripted oracle
policy drive an *untrained* CPP agent (preset `debug` by default; it only supplies the embedding e_t
and the prior's r̂_t and ô_t, so ε_o and r̂ are those of random weights) and one `CognitionBatch`
(`CognitionConfig()`, num_envs=1, memory carried across episodes as in training), stepped by hand
beside the agent's networks (run without the agent's own cognition) in its acting step's order:
policy(o_t) -> observe(e_t, r_t, s_t, r̂_t, ε_o, M_t) -> commit(a_t).
Two conditions for M_t (and the agent's affordance channel): the simulator's oracle label and the
shipped U-Net. The env's actions come from the oracle, not from the agent.
Per step: PACC phase vs info["phase_gt"], Progress, memory size, τ, U_t, θ_t, jump flag.
Also the per-step cost of observe+commit vs the agent's policy forward (1 env).
Prints the report; ``--out DIR`` writes DIR/{report.md, report.json, *.png} (the committed ones:
benchmarks/results/cpp_diagnostics).

With ``--checkpoint RUN_DIR`` (a trained CPP run): the run's agent supplies e_t, r̂_t and ô_t, and the
training loop's own step (the CPP agent's acting step with a fresh cognition stack of one env and CPP's
jump decision, then `CognitionObserver`: U-Net maps, jump labels written back into a stand-in replay)
runs on oracle episodes of HarvestLog-v0, ShearSheep-v0 and
HarvestSand-v0 under two rule sets on the same frames: ``before`` (UMPR on the raw score with the
U / U_bar ratio at λ_U 0.05, jump labels without LS-Imagine's zoomed-score gate; the rules before
docs/decisions.md "UMPR scaled to our signals" and "Jump labels: gate, expiry, zoomed heads") and
``after`` (the run's own config). Reports θ_t's spread per phase_gt and per PACC phase and its
relation to U_t, and the jump labels: count, Δ histogram, share of Δ = 1 and of labels that expire
unreached at the 64-step cap (trained as Δ = 64 before, masked after).
Prints the report; ``--out DIR`` writes DIR/trained.{md,json} and DIR/trained_*.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cpp_ablations import oracle_steps  # noqa: E402
from report import write_report  # noqa: E402

import gymnasium as gym
import numpy as np
import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.agent import PolicyState
from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.cpp import CognitionBatch, CognitionConfig, cognitive_reward
from cpp_mujoco.cpp.acting import Cognition
from cpp_mujoco.cpp.conditioning import cpp_agent
from cpp_mujoco.cpp.memory import context_dim, observation_rmse
from cpp_mujoco.envs.labels import LABEL_STYLES, LabelStyle
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.ls_imagine.long_term import affordance_channel
from cpp_mujoco.training.config import agent_config

PHASES = ("explore", "approach", "complete")
TASKS = ("HarvestLog-v0", "ShearSheep-v0")
CONDITIONS = ("oracle_map", "unet_map")
QS = (0.05, 0.25, 0.5, 0.75, 0.95)


def build_agent(env, preset_name: str):
    cfg = dataclasses.replace(agent_config(preset_name), device="cpu")
    return cpp_agent(env.observation_space, env.action_space, cfg)


def rollout(task: str, cond: str, episodes: int, max_steps: int, seed0: int, agent, predictor,
            cog_cfg: CognitionConfig | None = None, label_style: LabelStyle = LABEL_STYLES["reach"]) -> dict:
    """Oracle episodes driving ``agent`` (it supplies e_t, r̂_t, ô_t) and one fresh `CognitionBatch`
    (``cog_cfg``, default the cpp one); ``cond`` picks M_t: the ``label_style`` label or ``predictor``."""
    env = gym.make(f"cpp_mujoco/{task}")
    A = int(env.action_space.n)
    cog = CognitionBatch(cog_cfg or CognitionConfig(), 1, agent.wm.encoder.out_dim, A)
    rec = {k: [] for k in ("episode", "t", "phase", "phase_gt", "progress", "memory_size", "tau",
                           "uncertainty", "theta", "jump", "score", "reward", "stagnant")}
    cost_cog, cost_pol = [], []
    successes = []
    for ep in range(episodes):
        seed = seed0 + ep
        obs, info = env.reset(seed=seed)
        pi = POLICIES["oracle"](env, seed=seed)
        cog.reset([0])
        # The networks alone (no conditioner): φ and c come from this rollout's own `cog`, which is
        # timed apart from the policy.
        state, phase1h = PolicyState(None, None), cog.phase[0].one_hot()[None].astype(np.float32)
        ctx = np.zeros((1, context_dim(A)), np.float32)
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
    cog = CognitionBatch(CognitionConfig(), 1, embed_dim, A)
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


def report_md(rep: dict) -> str:
    S, C = rep["summary"], rep["cost"]
    a = rep["args"]
    L = ["# CPP cognition diagnostics (issue 6, must-show 3 and 4)", "", "```", rep["command"], "```", "",
         f"Oracle policy rollouts, {a['episodes']} seeded episodes per task (seeds {a['seed']}..{a['seed'] + a['episodes'] - 1}), "
         f"at most {a['max_steps']} steps. One `CognitionBatch(CognitionConfig(), num_envs=1)` per "
         "task and condition, memory carried across that condition's episodes, stepped by hand beside the agent's "
         "networks in its acting step's order (policy -> observe(e_t, r_t, s_t, r̂_t, ε_o, M_t) -> commit(a_t)). **The CPP agent is untrained** "
         f"({rep['agent']}): it only supplies e_t, r̂_t (prior reward) and ô_t (prior recon, for ε_o); the env "
         "is driven by the oracle. Conditions: `oracle_map` = M_t from `env.unwrapped.affordance_label()`, "
         "`unet_map` = the shipped U-Net. The terminal frame of each episode is not observed (simplification).",
         f"Wall time {rep['wall_s']:.0f} s on CPU, torch 1 thread.", ""]
    L += ["## Phase agreement (PACC φ_t vs info['phase_gt'])", "",
          "| task | condition | steps | agreement | best constant (majority) | PACC explore/approach/complete | gt explore/approach/complete | stagnant steps |",
          "|---|---|---|---|---|---|---|---|"]
    f3 = lambda v: "/".join("-" if x is None else f"{x:.2f}" for x in v)  # noqa: E731  (None: a phase never seen)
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
    return "\n".join(L)


# --------------------------------------------------------------------- a trained agent (--checkpoint)
TRAINED_TASKS = ("HarvestLog-v0", "ShearSheep-v0", "HarvestSand-v0")
# The two rule sets compared on the same frames: `before` restores the UMPR and jump-label rules
# that preceded docs/decisions.md "UMPR scaled to our signals" and "Jump labels: gate, expiry,
# zoomed heads" (expired labels are counted either way: before, they were trained as Δ = 64).
RULES = {"before": {"cpp.regulator.score_range": None, "cpp.regulator.uncertainty_norm": "ratio",
                    "cpp.regulator.lambda_u": 0.05, "ls_imagine.zoomed_std": None},
         "after": {}}
DELTA_BINS = ((1, 1), (2, 4), (5, 16), (17, 63))


class LabelReplay:
    """Stand-in for the replay: keeps the Δ the observer writes back for each reached jump label."""

    def __init__(self):
        self.delta: dict[int, float] = {}

    def set(self, key: str, flat: int, value) -> None:
        if key == "delta":
            self.delta[int(flat)] = float(value)


def observer_rollout(run_cfg, agent, task: str, rules: dict, episodes: int, max_steps: int, seed0: int) -> dict:
    """Oracle episodes of `task` through the training loop's step: the trained `agent`'s acting
    step with a fresh cognition stack of one env (memory carried across the episodes) and the
    `CognitionObserver` over it, both built from the run's config with `rules` (dotted section
    overrides) applied; the run's own cognition is left alone, and the agent's actions are
    discarded (the oracle drives). Returns per-step records and the jump labels."""
    from cpp_mujoco.cpp.observer import CognitionObserver
    from cpp_mujoco.agents.observers import affordance_observer
    from cpp_mujoco.training.config import with_overrides

    cfg = with_overrides(run_cfg, {"env.task": f"cpp_mujoco/{task}", "env.spawn_distance": None,
                                   "env.max_episode_steps": None, **rules})
    env = gym.make(f"cpp_mujoco/{task}")
    cognition = Cognition(cfg.cpp, 1, agent.wm.encoder.out_dim, int(env.action_space.n))
    observer = CognitionObserver(affordance_observer(cfg, env.observation_space, labels=True), cognition)
    keys = list(env.observation_space.spaces) + list(observer.policy_keys) + ["is_first"]
    keys += [k for k in agent.inputs if k not in keys]
    env.close()
    replay = LabelReplay()
    rec = {k: [] for k in ("episode", "phase_gt", "phase", "theta_base", "theta", "uncertainty", "trend",
                           "stagnation", "u_term", "decision", "jump")}
    flat, ep, state = 0, -1, None
    for step, info in oracle_steps(task, episodes, max_steps, seed0):
        if step["is_first"][0]:
            ep, state = ep + 1, agent.start(1, cognition)
        step.update(observer.on_step(step, info))
        _, state, agent_info = agent.policy({k: step[k] for k in keys}, state, mode="sample")
        step.update(agent_info["record"])
        step.update(observer.on_policy(step, agent_info))
        observer.on_added(np.array([flat]), step, agent_info, replay)
        reg, pc = cognition.cog.regulator[0], cognition.cog.phase[0]   # after observing step t
        rec["episode"].append(ep)
        rec["phase_gt"].append(PHASES.index(info["phase_gt"]))
        rec["phase"].append(pc.phase)
        rec["theta_base"].append(pc.theta_base)
        for k in ("theta", "uncertainty", "trend", "stagnation", "u_term"):
            rec[k].append(float(getattr(reg, k)))
        rec["decision"].append(float(step["cpp_jump"][0]))
        rec["jump"].append(float(step["jump"][0]))
        flat += 1
    pending = len(observer.aff.pipe.labelers[0].pending)   # jumps of the last episode still open
    labels = observer.metrics()
    return {"rec": {k: np.asarray(v) for k, v in rec.items()}, "reached_delta": np.asarray(sorted(
        replay.delta.values())), "labels": {"jumps": int(np.sum(rec["jump"])), "reached": int(labels["affordance/resolved"]),
                                            "expired": int(labels["affordance/capped"]),
                                            "open_at_episode_end": int(labels["affordance/unresolved"]) + pending}}


def regulation_summary(r: dict) -> dict:
    """θ_t per phase_gt and per PACC phase, its relation to U_t, and the jump-label statistics."""
    rec = r["rec"]
    th, u = rec["theta"], rec["uncertainty"]

    def stats(x):
        if not x.size:
            return None
        return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std()),
                **{f"q{int(q * 100):02d}": float(np.quantile(x, q)) for q in (0.05, 0.5, 0.95)}}

    base = rec["theta_base"]   # θ_base(φ_t) of the run's config
    rel = th - base
    lab = dict(r["labels"])
    d = r["reached_delta"]
    done = lab["reached"] + lab["expired"]
    hist = {f"{lo}" if lo == hi else f"{lo}-{hi}": int(((d >= lo) & (d <= hi)).sum()) for lo, hi in DELTA_BINS}
    hist["64 (expired)"] = lab["expired"]
    corr = float(np.corrcoef(rel, u)[0, 1]) if rel.std() > 0 and u.std() > 0 else None
    return {"steps": int(th.size), "theta": stats(th),
            "theta_by_gt": [stats(th[rec["phase_gt"] == i]) for i in range(3)],
            "theta_by_pacc": [stats(th[rec["phase"] == i]) for i in range(3)],
            # pinned: T = -0.1 and S = 0.15, so θ = θ_base - 0.25 up to the U term
            "theta_pinned_frac": float(np.mean(np.isclose(rec["trend"], -0.1) & np.isclose(rec["stagnation"], 0.15))),
            "theta_minus_base": stats(rel), "uncertainty": stats(u), "corr_theta_minus_base_U": corr,
            "trend_frac": {str(v): float(np.mean(np.isclose(rec["trend"], v))) for v in (-0.1, 0.0, 0.1)},
            "stagnation_saturated_frac": float(np.mean(np.isclose(rec["stagnation"], 0.15))),
            "u_term": stats(rec["u_term"]), "decision_rate": float(rec["decision"].mean()),
            "labels": {**lab, "delta_hist": hist,
                       "delta1_frac": float((d == 1).sum() / max(done, 1)),
                       "expired_frac": float(lab["expired"] / max(done, 1)),
                       "delta_mean_reached": float(d.mean()) if d.size else None}}


def regulation_plots(results: dict, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    fig, axes = plt.subplots(len(results), 2, figsize=(11, 3.0 * len(results)), squeeze=False)
    bins = np.linspace(0.0, 1.0, 41)
    for row, (task, by_rule) in zip(axes, results.items()):
        for ax, (rule, r) in zip(row, by_rule.items()):
            rec = r["rec"]
            for i, name in enumerate(PHASES):
                sel = rec["phase_gt"] == i
                if sel.any():
                    ax.hist(rec["theta"][sel], bins=bins, alpha=0.55, label=f"phase_gt {name} ({sel.sum()})")
            ax.set_title(f"{task} / {rule}: θ_t by phase_gt", fontsize=9)
            ax.legend(fontsize=7)
    axes[-1][0].set_xlabel("θ_t"); axes[-1][1].set_xlabel("θ_t")
    fig.tight_layout()
    f = out / "trained_theta.png"
    fig.savefig(f, dpi=90); plt.close(fig); files.append(f.name)
    fig, axes = plt.subplots(1, len(results), figsize=(4.0 * len(results), 3.2), squeeze=False)
    for ax, (task, by_rule) in zip(axes[0], results.items()):
        names = list(regulation_summary(next(iter(by_rule.values())))["labels"]["delta_hist"])
        x = np.arange(len(names))
        for k, (rule, r) in enumerate(by_rule.items()):
            hist = regulation_summary(r)["labels"]["delta_hist"]
            ax.bar(x + (k - 0.5) * 0.4, [hist[n] for n in names], width=0.4, label=rule)
        ax.set_xticks(x, names, fontsize=7)
        ax.set_title(f"{task}: jump labels by Δ", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    f = out / "trained_delta.png"
    fig.savefig(f, dpi=90); plt.close(fig); files.append(f.name)
    return files


def regulation_md(rep: dict) -> str:
    S, a = rep["summary"], rep["args"]
    f2 = lambda d: "-" if d is None else f"{d['mean']:.3f} ± {d['std']:.3f} ({d['q05']:.2f}/{d['q50']:.2f}/{d['q95']:.2f})"  # noqa: E731
    L = ["# UMPR and jump labels on a trained CPP agent", "", "```", rep["command"], "```", "",
         f"Agent: {rep['agent']}. Oracle episodes ({a['episodes']} per task, seeds {a['seed']}.., at most "
         f"{a['max_steps']} steps) drive the training loop's own step (the agent's acting step with a fresh "
         "cognition stack, then `CognitionObserver`: shipped U-Net maps, CPP's Eq. 12 decision with θ_{t-1}, jump labels); the agent supplies e_t, r̂_t and ô_t. "
         "Both rule sets see the same frames and the same agent:", "",
         "- **before**: " + ", ".join(f"`{k}={v}`" for k, v in RULES["before"].items()) +
         " (θ on the raw score with the U/Ū ratio; a CPP decision is a jump label with no zoomed-score gate). "
         "Labels that expire at the 64-step cap were trained as Δ = 64.",
         "- **after**: the run's config (UMPR on the affordance score rescaled by the net's range, standardised U at "
         "λ_U = 0.1, LS-Imagine's 2σ gate; expired labels masked).", "",
         f"Wall time {rep['wall_s']:.0f} s, torch 1 thread.", "",
         "## θ_t", "", "mean ± std (q05/q50/q95)", "",
         "| task | rules | all steps | phase_gt explore | phase_gt approach | phase_gt complete | pinned at θ_base − 0.25 (T = −0.1, S = 0.15) | T = −0.1 / 0 / +0.1 | S saturated | U term q05/q95 | corr(θ − θ_base, U) | U |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for t, by in S.items():
        for rule, d in by.items():
            tf, ut = d["trend_frac"], d["u_term"]
            c = "-" if d["corr_theta_minus_base_U"] is None else f"{d['corr_theta_minus_base_U']:+.2f}"
            L.append(f"| {t} | {rule} | {f2(d['theta'])} | " + " | ".join(f2(x) for x in d["theta_by_gt"]) +
                     f" | {d['theta_pinned_frac']:.2f} | {tf['-0.1']:.2f} / {tf['0.0']:.2f} / {tf['0.1']:.2f} | "
                     f"{d['stagnation_saturated_frac']:.2f} | {ut['q05']:+.3f} / {ut['q95']:+.3f} | {c} | {f2(d['uncertainty'])} |")
    L += ["", "θ_t by the PACC phase the agent was in (explore / approach / complete):", "",
          "| task | rules | explore | approach | complete |", "|---|---|---|---|---|"]
    for t, by in S.items():
        for rule, d in by.items():
            L.append(f"| {t} | {rule} | " + " | ".join(f2(x) for x in d["theta_by_pacc"]) + " |")
    L += ["", "## Jump labels", "",
          "| task | rules | decisions (share of steps) | labels | reached | expired at 64 | open at episode end | Δ = 1 (of closed) | expired (of closed) | Δ histogram (reached; expired) |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for t, by in S.items():
        for rule, d in by.items():
            lab = d["labels"]
            hist = ", ".join(f"{k}: {v}" for k, v in lab["delta_hist"].items())
            L.append(f"| {t} | {rule} | {d['decision_rate']:.3f} | {lab['jumps']} | {lab['reached']} | {lab['expired']} | "
                     f"{lab['open_at_episode_end']} | {lab['delta1_frac']:.2f} | {lab['expired_frac']:.2f} | {hist} |")
    L += ["", "Plots: " + ", ".join(f"`{f}`" for f in rep["plots"]) + ".", ""]
    return "\n".join(L)


def main_trained(args) -> None:
    from cpp_mujoco.training.run_dir import load_run_agent

    t0 = time.time()
    run_cfg, built, ck, manifest = load_run_agent(args.checkpoint)
    if "cpp" not in REGISTRY.resolve(run_cfg.run.agent)[0].sections:
        raise SystemExit(f"{args.checkpoint} is a {run_cfg.run.agent} run; the cognition stack needs a CPP agent")
    results, summary = {}, {}
    for task in args.tasks:
        results[task], summary[task] = {}, {}
        for rule, overrides in RULES.items():
            torch.manual_seed(0)
            r = observer_rollout(run_cfg, built.agent, task, overrides, args.episodes, args.max_steps, args.seed)
            results[task][rule], summary[task][rule] = r, regulation_summary(r)
            print(task, rule, json.dumps({"theta": summary[task][rule]["theta"], "labels": summary[task][rule]["labels"]}),
                  f"{time.time() - t0:.0f}s", flush=True)
    out = Path(args.out) if args.out else None   # without --out: printed, not written (no plots)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    files = regulation_plots(results, out) if out is not None else []
    report = {"command": command_line(sys.argv[1:]), "args": vars(args),
              "agent": f"{run_cfg.run.agent} from {ck} (trained {manifest['step']} env steps on {run_cfg.env.task}, "
                       f"recipes {' '.join(run_cfg.recipes)})",
              "rules": RULES, "summary": summary, "plots": files, "wall_s": time.time() - t0}
    write_report(out / "trained" if out else None, report, regulation_md(report))


def command_line(argv: list[str]) -> str:
    return "MUJOCO_GL=egl python " + " ".join(["benchmarks/cpp_diagnostics.py"] + argv)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=6)
    p.add_argument("--max-steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default="debug")
    p.add_argument("--checkpoint", help="a trained CPP run (or checkpoint): compare UMPR and jump labels, before/after")
    p.add_argument("--tasks", nargs="+", default=list(TRAINED_TASKS), help="with --checkpoint: the tasks")
    p.add_argument("--out", default=None,
                   help="write the report and plots into folder OUT (the committed ones: "
                        "benchmarks/results/cpp_diagnostics); default: print the report, write nothing")
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.checkpoint:
        return main_trained(args)
    out = Path(args.out) if args.out else None   # without --out: printed, not written (no plots)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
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
    cog_only = time_cog_only(agent.wm.encoder.out_dim, int(env.action_space.n), 2000,
                             np.random.default_rng(1).random((1, h, w)).astype(np.float32))
    pol = np.concatenate([results[t][c]["cost_pol"] for t in TASKS for c in CONDITIONS])
    cog_in = np.concatenate([results[t][c]["cost_cog"] for t in TASKS for c in CONDITIONS])
    cost = {"policy_us_median": float(np.median(pol) * 1e6), "policy_us_mean": float(pol.mean() * 1e6),
            "cog_in_rollout_us_median": float(np.median(cog_in) * 1e6),
            "cog_in_rollout_us_mean": float(cog_in.mean() * 1e6),
            "cog_isolated_us_median": float(np.median(cog_only) * 1e6),
            "cog_isolated_us_mean": float(cog_only.mean() * 1e6), "embed_dim": int(agent.wm.encoder.out_dim),
            "final_memory_sizes_in_rollouts": [summary[t][c]["memory_size_final"] for t in TASKS for c in CONDITIONS]}
    files = plots(results, out) if out is not None else []
    report = {"command": command_line(sys.argv[1:]), "args": vars(args), "agent": f"cpp, preset {args.preset}, untrained (random weights)",
              "cognition_config": "CognitionConfig()", "summary": summary, "cost": cost,
              "plots": files, "wall_s": time.time() - t0}
    write_report(out / "report" if out else None, report, report_md(report))
    print(json.dumps(cost, indent=1))


if __name__ == "__main__":
    main()
