"""What each CPP variant's modules do on the same oracle frames, and how the world-model loss is
weighed: the committed before/after table of the ablation and long-term-branch fixes.

    MUJOCO_GL=egl python benchmarks/cpp_ablations.py --checkpoint RUN_DIR --label after \\
        --out benchmarks/results/cpp_diagnostics
    PYTHONPATH=<checkout of the earlier commit> MUJOCO_GL=egl python benchmarks/cpp_ablations.py \\
        --checkpoint RUN_DIR --label before --out benchmarks/results/cpp_diagnostics
    python benchmarks/cpp_ablations.py --combine benchmarks/results/cpp_diagnostics

For every task and each of `cpp`, `cpp_no_pacc`, `cpp_no_dmis` and `cpp_no_umpr`, the variant is
built as `cpp-mujoco train --agent VARIANT --task TASK` builds it (the code's own defaults, `cpu`
sizes), its networks are replaced by the trained CPP run's (`--checkpoint`; they are the same
networks for all four variants), and seeded oracle episodes drive the training loop's own step
sequence (observers' on_step -> the agent's policy, whose acting step runs the variant's cognition ->
the observers' on_policy -> replay add -> on_added, with the labels written back into a stand-in
replay; cpp_mujoco/core/interfaces.py). The oracle acts; the agent supplies e_t, r̂_t and ô_t. Per
variant:

- PACC phase occupancy within each phase_gt, and the agreement rate;
- θ_t quantiles (q05/q50/q95);
- jump labels per 1,000 steps (CPP's), beside LS-Imagine's own rule on the same frames (the
  `ls_imagine` agent's observer);
- the world-model loss on windows of the stored episodes: the long fraction (zoomed rows per row)
  and the share of each term in the total, as the code weighs them.

The same script runs on an earlier checkout (`PYTHONPATH`) for the "before" numbers: it uses only
the registry (`build`), `resolve` and the checkpoint loader, which both versions have, and its step
loop also drives the earlier API, whose cognition observer did the acting step's work in on_step
and on_added. `--combine` writes ablations.md from the ablations_<label>.json files of a folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

import gymnasium as gym
import numpy as np
import torch

PHASES = ("explore", "approach", "complete")
VARIANTS = ("cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr")
TASKS = ("HarvestLog-v0", "HarvestWater-v0", "HarvestSand-v0", "ShearSheep-v0", "MineIronOre-v0")
# World-model terms: ordinary rows, then the long-term branch.
ORDINARY = ("recon", "kl", "reward", "cont", "intrinsic", "jump")
LONG = ("long_kl", "zoom_recon", "zoom_heads", "delta", "long_return")
# The step's U-Net maps (cpp_mujoco.ls_imagine.observer.MAPS_KEY, spelled out: an earlier checkout,
# whose observers kept their maps, has no such name).
MAPS_KEY = "affordance_maps"


class StandInReplay:
    """The rows the loop would store (step records plus observer and agent fields) and the label writes."""

    def __init__(self):
        self.rows: list[dict[str, np.ndarray]] = []

    def add(self, step: dict[str, np.ndarray]) -> int:
        # The step's U-Net maps are no replay field (the loop's replay keeps them as "affordance").
        self.rows.append({k: np.asarray(v)[0].copy() for k, v in step.items() if k != MAPS_KEY})
        return len(self.rows) - 1

    def set(self, key: str, flat: int, value) -> None:
        self.rows[int(flat)][key] = np.asarray(value)

    def stream(self) -> dict[str, np.ndarray]:
        return {k: np.stack([r[k] for r in self.rows]) for k in self.rows[0]}


def step_record(obs: dict, action: int, reward: float, first: bool, terminal: bool) -> dict[str, np.ndarray]:
    """The training loop's step record for one env (cpp_mujoco/training/driver.py)."""
    out = {k: np.asarray(v)[None] for k, v in obs.items()}
    out.update(action=np.array([action], np.int64), reward=np.array([reward], np.float32),
               is_first=np.array([first]), is_terminal=np.array([terminal]))
    return out


def build_variant(agent_name: str, task: str, weights: dict | None, recipe: str = "cpu"):
    """The variant as the CLI builds it (`recipe`), with the trained run's networks (None: untrained)."""
    from cpp_mujoco.agents import build
    from cpp_mujoco.training.config import resolve
    from cpp_mujoco.training.envs import space_of

    cfg = resolve({"run.agent": agent_name, "env.task": f"cpp_mujoco/{task}", "run.device": "cpu"}, [recipe])
    obs_space, act_space = space_of(cfg)
    built = build(cfg, obs_space, act_space)
    if weights is not None:
        built.agent.wm.load_state_dict(weights["world_model"])
        built.agent.behavior.load_state_dict(weights["behavior"])
    return cfg, built


def oracle_steps(task: str, episodes: int, max_steps: int, seed0: int):
    """Seeded oracle episodes (seeds seed0..) of at most `max_steps` + 1 steps each, as the loop's step
    records: yields (record, info) and then acts on the record the caller may have updated."""
    from cpp_mujoco.envs.oracles import POLICIES

    env = gym.make(f"cpp_mujoco/{task}")
    for ep in range(episodes):
        seed = seed0 + ep
        obs, info = env.reset(seed=seed)
        pi = POLICIES["oracle"](env, seed=seed)
        step = step_record(obs, 0, 0.0, True, False)
        for t in range(max_steps + 1):
            yield step, info
            if t == max_steps or bool(step["is_terminal"][0]):
                break
            action = int(pi(obs, info))
            obs, reward, term, trunc, info = env.step(action)
            step = step_record(obs, action, float(reward), False, bool(term))
            if trunc:
                break
    env.close()


def rollout(task: str, agent, observer, label_observer, episodes: int, max_steps: int, seed0: int) -> dict:
    """Seeded oracle episodes through the agent's acting step (its cognition, `agent.conditioner`,
    of one env, its memory carried across the episodes) and `observer` (and LS-Imagine's
    `label_observer` on the same frames), in the training loop's order; returns the per-step
    records and the stored stream."""
    keys = None
    replay, ls_replay = StandInReplay(), StandInReplay()
    rec = {k: [] for k in ("phase_gt", "phase", "theta")}
    state = None
    for step, info in oracle_steps(task, episodes, max_steps, seed0):
        if keys is None:   # the loop's policy_obs: observation and policy keys, is_first, the agent's inputs
            keys = [k for k in step if k not in ("action", "reward", "is_terminal")] + list(observer.policy_keys)
            # An earlier checkout's agent (the "before" numbers) reads no inputs of its own.
            keys += [k for k in getattr(agent, "inputs", ()) if k not in keys]
        if step["is_first"][0]:
            state = None   # the policy starts it, with the agent's own cognition
        ls_step = dict(step)
        step.update(observer.on_step(step, info))
        ls_step.update(label_observer.on_step(ls_step, info))
        _, state, agent_info = agent.policy({k: step[k] for k in keys}, state, mode="sample")
        step.update(agent_info.get("record", {}))
        # `or {}`: the earlier API's on_policy was the evaluators' and returned nothing.
        step.update(observer.on_policy(step, agent_info) or {})
        ls_step.update(label_observer.on_policy(ls_step, None) or {})
        observer.on_added(np.array([replay.add(step)]), step, agent_info, replay)
        label_observer.on_added(np.array([ls_replay.add(ls_step)]), ls_step, None, ls_replay)
        rec["phase_gt"].append(PHASES.index(info["phase_gt"]))
        rec["phase"].append(int(step["phase"][0]))
        rec["theta"].append(float(step["theta"][0]))
    return {"rec": {k: np.asarray(v) for k, v in rec.items()}, "stream": replay.stream(),
            "ls_jumps": int(ls_replay.stream()["jump"].sum())}


def loss_shares(agent, stream: dict[str, np.ndarray], length: int, batch: int, seed: int) -> dict:
    """World-model metrics on `batch` windows of `length` steps of the stored stream, and each
    term's share of the total as this code weighs it (the long-term terms' weights read from the
    metrics: "weight/ordinary" and "weight/zoomed" where rows share one mean, else each long-term
    term enters at its scale, the rule before that change)."""
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, len(stream["reward"]) - length, batch)
    data = {k: np.stack([v[s:s + length] for s in starts]) for k, v in stream.items()
            if k not in ("phase", "cpp_jump", "uncertainty")}
    data["is_first"][:, 0] = True
    torch.manual_seed(seed)
    wm = agent.wm
    with torch.no_grad():
        total, _, m = wm.loss(wm.preprocess({k: torch.as_tensor(v) for k, v in data.items()}))
    m = {k: float(v) for k, v in m.items()}
    scale = {name: h.scale for name, h in wm.head_cfgs.items()}
    ls = agent.parts.imagination.ls
    parts: dict[str, float] = {}
    if "weight/ordinary" in m:   # one mean over ordinary and zoomed rows
        wo, wz, w = m["weight/ordinary"], m["weight/zoomed"], ls.long_term_branch_weight
        resolved = m["long/resolved_fraction"] * wo   # resolved rows per row of the joint batch
        parts["recon"] = wo * wm.cfg.recon_scale * m["loss/recon"]
        parts["kl"] = wo * m["loss/kl"]
        for name in ("reward", "cont", "intrinsic", "jump"):
            parts[name] = wo * scale[name] * m.get(f"loss/{name}", 0.0)
        parts["long_kl"] = wz * m.get("loss/long_kl", 0.0)
        parts["zoom_recon"] = wz * w * wm.cfg.recon_scale * m.get("loss/zoom_recon", 0.0)
        parts["zoom_heads"] = wz * w * sum(scale[k] * m.get(f"loss/zoom_{k}", 0.0)
                                           for k in ("reward", "cont", "intrinsic", "jump"))
        for name in ("delta", "long_return"):
            parts[name] = resolved * w * scale[name] * m.get(f"loss/{name}", 0.0)
    else:                        # each long-term term at its scale next to the whole short-term loss
        parts["recon"] = wm.cfg.recon_scale * m["loss/recon"]
        parts["kl"] = m["loss/kl"]
        for name in ("reward", "cont", "intrinsic", "jump", "delta", "long_return"):
            parts[name] = scale[name] * m.get(f"loss/{name}", 0.0)
        parts["long_kl"] = ls.long_kl_scale * m.get("loss/long_kl", 0.0)
        parts["zoom_recon"] = ls.zoom_recon_scale * m.get("loss/zoom_recon", 0.0)
        parts["zoom_heads"] = ls.zoom_heads_scale * sum(scale[k] * m.get(f"loss/zoom_{k}", 0.0)
                                                        for k in ("reward", "cont", "intrinsic", "jump"))
    total = float(total)
    assert abs(sum(parts.values()) - total) < 1e-3 * max(1.0, abs(total)), (sum(parts.values()), total)
    return {"total": total, "long_fraction": m.get("long/fraction", 0.0),
            "share": {k: v / total for k, v in parts.items()}}


def summarise(r: dict, shares: dict) -> dict:
    rec, stream = r["rec"], r["stream"]
    steps = len(rec["phase"])
    occupancy = [[float(np.mean(rec["phase"][rec["phase_gt"] == g] == p)) if (rec["phase_gt"] == g).any() else None
                  for p in range(3)] for g in range(3)]
    return {"steps": steps, "phase_gt_steps": [int((rec["phase_gt"] == g).sum()) for g in range(3)],
            "occupancy": occupancy, "agreement": float(np.mean(rec["phase"] == rec["phase_gt"])),
            "theta_q": [float(np.quantile(rec["theta"], q)) for q in (0.05, 0.5, 0.95)],
            "jumps_per_1000": 1000.0 * float(stream["jump"].sum()) / steps,
            "ls_jumps_per_1000": 1000.0 * r["ls_jumps"] / steps, **shares}


def measure(args) -> None:
    from cpp_mujoco.training import checkpoint as ckpt

    t0 = time.time()
    ck = ckpt.find(args.checkpoint)
    manifest, state, _ = ckpt.load(ck, with_replay=False)
    weights = state["agent"]
    summary: dict[str, dict] = {}
    for task in args.tasks:
        summary[task] = {}
        for variant in args.variants:
            torch.manual_seed(args.seed)
            _, built = build_variant(variant, task, weights)
            _, ls_built = build_variant("ls_imagine", task, None)   # a fresh LS-Imagine labeler per variant
            r = rollout(task, built.agent, built.observers[0], ls_built.observers[0], args.episodes,
                        args.max_steps, args.seed)
            shares = loss_shares(built.agent, r["stream"], args.window, args.windows, args.seed)
            summary[task][variant] = summarise(r, shares)
            print(task, variant, json.dumps({k: summary[task][variant][k] for k in
                                             ("agreement", "jumps_per_1000", "ls_jumps_per_1000", "long_fraction")}),
                  f"{time.time() - t0:.0f}s", flush=True)
    report = {"label": args.label, "command": command_line("cpp_ablations.py", None),
              "checkpoint": f"{ck} ({manifest['step']} env steps)", "args": vars(args), "summary": summary,
              "wall_s": time.time() - t0}
    write_report(Path(args.out) / f"ablations_{args.label}" if args.out else None, report)


def combine_md(reports: list[dict]) -> str:
    pct = lambda x: "-" if x is None else f"{100 * x:.0f}"  # noqa: E731
    L = ["# CPP's ablations and the long-term branch, before and after", "",
         "Oracle episodes of every task through each variant's own observer, with a trained CPP run's networks; "
         "see benchmarks/cpp_ablations.py. Commands:", ""]
    for r in reports:
        L += [f"- **{r['label']}** ({r['checkpoint']}; {r['args']['episodes']} episodes of at most "
              f"{r['args']['max_steps']} steps per task, seeds {r['args']['seed']}..; {r['wall_s'] / 60:.0f} min): "
              f"`{r['command']}`"]
    L += ["", "## PACC phase by phase_gt", "",
          "Share of each phase_gt's steps (explore / approach / complete rows) that PACC put in explore / approach / "
          "complete, in %; agreement = share of steps where PACC's phase is phase_gt.", "",
          "| task | variant | " + " | ".join(f"{r['label']}: gt {g}" for r in reports for g in PHASES) +
          " | " + " | ".join(f"{r['label']}: agreement" for r in reports) + " |",
          "|---|---|" + "---|" * (4 * len(reports))]
    tasks = list(reports[0]["summary"])
    for task in tasks:
        for v in reports[0]["summary"][task]:
            cells = []
            for r in reports:
                occ = r["summary"][task][v]["occupancy"]
                cells += ["/".join(pct(x) for x in row) if row[0] is not None else "-" for row in occ]
            cells += [pct(r["summary"][task][v]["agreement"]) for r in reports]
            L.append(f"| {task} | {v} | " + " | ".join(cells) + " |")
    L += ["", "## θ_t, jump labels and the long-term branch", "",
          "θ_t q05/q50/q95; jump labels per 1,000 steps: CPP's / LS-Imagine's rule on the same frames; "
          "long fraction: zoomed rows per ordinary row of the world-model batch.", "",
          "| task | variant | " + " | ".join(f"{r['label']}: {c}" for c in ("θ_t", "labels CPP / LS", "long fraction")
                                           for r in reports) + " |",
          "|---|---|" + "---|" * (3 * len(reports))]
    for task in tasks:
        for v in reports[0]["summary"][task]:
            s = [r["summary"][task][v] for r in reports]
            cells = ["/".join(f"{q:.2f}" for q in d["theta_q"]) for d in s]
            cells += [f"{d['jumps_per_1000']:.1f} / {d['ls_jumps_per_1000']:.1f}" for d in s]
            cells += [f"{d['long_fraction']:.3f}" for d in s]
            L.append(f"| {task} | {v} | " + " | ".join(cells) + " |")
    L += ["", "## Share of each world-model loss term in the total (%)", "",
          "Ordinary rows: " + ", ".join(ORDINARY) + "; long-term branch: " + ", ".join(LONG) +
          " (zoom_heads: reward, continue, intrinsic and jump on the zoomed posterior).", "",
          "| task | variant | rule | " + " | ".join(ORDINARY + LONG) + " | long-term total |",
          "|---|---|---|" + "---|" * (len(ORDINARY) + len(LONG) + 1)]
    for task in tasks:
        for v in reports[0]["summary"][task]:
            for r in reports:
                sh = r["summary"][task][v]["share"]
                L.append(f"| {task} | {v} | {r['label']} | " + " | ".join(f"{100 * sh.get(k, 0.0):.1f}" for k in ORDINARY + LONG)
                         + f" | {100 * sum(sh.get(k, 0.0) for k in LONG):.1f} |")
    return "\n".join(L) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", help="a trained CPP run or checkpoint: its networks serve every variant")
    p.add_argument("--label", default="after", help="name of this code version in the table (before, after)")
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--max-steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--window", type=int, default=32, help="steps per world-model window")
    p.add_argument("--windows", type=int, default=16, help="windows in the world-model batch")
    p.add_argument("--combine", metavar="DIR", help="write DIR/ablations.md from DIR/ablations_*.json")
    p.add_argument("--out", default=None, help="folder of ablations_<label>.json; default: print, write nothing")
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.combine:
        folder = Path(args.combine)
        order = {"before": 0, "after": 1}
        reports = sorted((json.loads(f.read_text()) for f in folder.glob("ablations_*.json")),
                         key=lambda r: order.get(r["label"], 2))
        md = combine_md(reports)
        (folder / "ablations.md").write_text(md)
        print(md)
        return
    if not args.checkpoint:
        p.error("--checkpoint RUN_DIR (a trained CPP run) or --combine DIR")
    measure(args)


if __name__ == "__main__":
    main()
