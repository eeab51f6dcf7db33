"""Does a trained world model's intrinsic-reward head pay for what the env does not?

    MUJOCO_GL=egl python benchmarks/reward_head_probe.py --checkpoint runs/learning_zoom_s1/HarvestLog-v0-cpp-0 \
        --out benchmarks/results/reward_head_probe

The gated intrinsic reward (docs/design.md "Affordance score and intrinsic reward") pays s_t only
when s_t beats the episode's best so far, a fact about the whole episode that the world model's state may not hold. A head that cannot tell
predicts the average: a positive reward for any view of a tree, also on the tenth step of holding
it, and an actor trained in imagination can then be paid for standing still. This plays real
episodes of a checkpoint (its actor's mode with its own cognition stack, as in evaluation, and
uniform random actions through the same filter) and compares, per step, the intrinsic head's
prediction on the posterior state with the gated reward the env step really earned (the run's
affordance net and `intrinsic_scale`).

It also asks whether the model knows the cut: on every step it records whether a target block is
under the crosshair within reach (one `attack` there succeeds), the actor's probability of
`attack`, and the extrinsic reward and continue heads one prior step ahead after `attack` and after
`noop`. A third driver, the privileged oracle, walks up to a target and attacks it, so its episodes
hold the on-target states the learned policies rarely reach.

Prints the tables; ``--out OUT`` writes ``OUT.{json,md}`` (the committed ones:
``benchmarks/results/reward_head_probe``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.affordance.score import IntrinsicReward, affordance_score
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.oracles import OraclePolicy
from cpp_mujoco.envs.scene import REACH
from cpp_mujoco.training.envs import make_task_env
from cpp_mujoco.training.episodes import evaluation_state, evaluation_step
from cpp_mujoco.training.run_dir import load_run_agent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

FIRST_SEED = 30_000                            # apart from training, eval and the other probes' seeds
ATTACK, NOOP = ACTIONS.index("attack"), ACTIONS.index("noop")
DRIVERS = {"actor": "actor (mode)", "random": "uniform random actions", "oracle": "oracle"}


@torch.no_grad()
def one_step_ahead(wm, latent, cond, action: int) -> tuple[float, float]:
    """(extrinsic reward, continue probability) the model predicts for taking `action` now."""
    onehot = wm.pad_action(torch.eye(wm.num_actions)[[action]])
    feat = wm.rssm.img_step(latent, onehot, cond, sample=False).feat()
    reward = wm.head_dist("reward", wm.head_input("reward", feat, cond)).mean
    return float(reward[0]), float(wm.continue_prob(feat, cond)[0])


def episode(cfg, built, predictor, seed: int, driver: str, max_steps: int) -> dict:
    """Per-step (predicted intrinsic, real intrinsic, score, cut statistics) of one episode driven
    by `driver` (one of DRIVERS); the agent filters the observations in every case."""
    agent = built.agent
    evaluators = [o.evaluator(1) for o in built.observers]
    env = make_task_env(cfg)                   # the run's env, its spawn and time-limit overrides included
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    oracle = OraclePolicy(env, seed=seed) if driver == "oracle" else None
    gate = IntrinsicReward(1, scale=cfg.ls_imagine.intrinsic_scale, kind=cfg.ls_imagine.intrinsic_reward,
                           gamma=float(cfg.agent.behavior.gamma))
    state, first, last_action = evaluation_state(agent, 1), True, 0   # CPP: a fork of the run's cognition
    pred, real, score, moved = [], [], [], []
    cut = {k: [] for k in ("on_target", "p_attack", "reward_attack", "reward_noop", "cont_attack")}
    start = env.unwrapped.scene.forager.position(env.unwrapped.scene.data)[:2].copy()
    for t in range(max_steps):
        s = float(np.asarray(affordance_score(predictor.predict(obs["rgb"][None], cfg.env.task))).reshape(-1)[0])
        r = float(gate.step(s))
        if t == 0:
            r = 0.0                             # the training observer stores 0 on an episode's first step
        step = {k: np.asarray(v)[None] for k, v in obs.items()}
        step.update(is_first=np.array([first]), action=np.array([last_action]),
                    reward=np.zeros(1, np.float32), is_terminal=np.zeros(1, bool))
        with torch.no_grad():
            action, state, agent_info = evaluation_step(agent, evaluators, step, list(obs), state)
            wm = agent.wm
            feat = state.latent.feat()
            record = agent_info.get("record", {})   # CPP's acting step: the φ one-hot it conditioned on
            cond = torch.as_tensor(record["wm_cond"], dtype=torch.float32) if "wm_cond" in record else None
            p = float(wm.head_dist("intrinsic", wm.head_input("intrinsic", feat, cond)).mean[0])
            scene = env.unwrapped.scene
            eye = np.asarray(scene.forager.eye_xyz(scene.data))
            cut["on_target"].append(scene.ray(eye, scene.forager.view_dir(), cutoff=REACH)[0] == scene.target_block)
            cut["p_attack"].append(float(agent_info["action_probs"][0, ATTACK]))
            reward_attack, cont_attack = one_step_ahead(wm, state.latent, cond, ATTACK)
            cut["reward_attack"].append(reward_attack), cut["cont_attack"].append(cont_attack)
            cut["reward_noop"].append(one_step_ahead(wm, state.latent, cond, NOOP)[0])
        if driver != "actor":
            action = np.array([int(rng.integers(env.action_space.n)) if oracle is None else oracle(obs, info)])
            state = state._replace(action=wm.pad_action(torch.eye(env.action_space.n)[action]))
        pred.append(p), real.append(r), score.append(s)
        first, last_action = False, int(action[0])
        obs, _, terminated, truncated, info = env.step(last_action)
        scene = env.unwrapped.scene
        moved.append(float(np.linalg.norm(scene.forager.position(scene.data)[:2] - start)))
        if terminated or truncated:
            break
    env.close()
    return {"seed": seed, "pred": pred, "real": real, "score": score, "farthest_m": max(moved),
            "success": bool(info.get("success", False)), **cut}


def summarise(rows: list[dict]) -> dict:
    pred = np.concatenate([r["pred"] for r in rows])
    real = np.concatenate([r["real"] for r in rows])
    paid = real > 0
    return {"episodes": len(rows), "steps": int(len(pred)),
            "pred_per_step": float(pred.mean()), "real_per_step": float(real.mean()),
            "pred_per_episode": float(pred.sum() / len(rows)), "real_per_episode": float(real.sum() / len(rows)),
            "paid_step_frac": float(paid.mean()),
            "pred_on_unpaid_steps": float(pred[~paid].mean()) if (~paid).any() else None,
            "pred_on_paid_steps": float(pred[paid].mean()) if paid.any() else None,
            "real_on_paid_steps": float(real[paid].mean()) if paid.any() else None,
            "corr": float(np.corrcoef(pred, real)[0, 1]) if pred.std() > 0 and real.std() > 0 else None,
            "farthest_m_median": float(np.median([r["farthest_m"] for r in rows])),
            "success_rate": float(np.mean([r["success"] for r in rows])), "cut": cut_summary(rows)}


def cut_summary(rows: list[dict]) -> dict:
    """Means of the cut statistics over on-target and off-target steps (None where there are none)."""
    cat = {k: np.concatenate([np.asarray(r[k], float) for r in rows])
           for k in ("on_target", "p_attack", "reward_attack", "reward_noop", "cont_attack")}
    on = cat["on_target"].astype(bool)
    out: dict = {"on_target_steps": int(on.sum())}
    for where, m in (("on", on), ("off", ~on)):
        for k in ("p_attack", "reward_attack", "reward_noop", "cont_attack"):
            out[f"{k}_{where}"] = float(cat[k][m].mean()) if m.any() else None
    out["cut_predicted_on"] = float((cat["reward_attack"][on] > 0.5).mean()) if on.any() else None
    return out


def markdown(report: dict) -> str:
    f = lambda x: "-" if x is None else f"{x:.4f}"  # noqa: E731
    L = ["# Intrinsic-reward head vs the gated reward the env paid", "", "```", report["command"], "```", "",
         f"Checkpoint: {report['checkpoint']} (step {report['step']}, `{report['intrinsic_reward']}` intrinsic reward, "
         f"intrinsic_scale {report['intrinsic_scale']}, "
         f"`{report['labels']}` affordance labels). Seeds {FIRST_SEED}.., at most {report['max_steps']} steps "
         f"per episode. Wall time {report['wall_s']:.0f} s.", "",
         "| policy | episodes | steps | head / step | env / step | head / episode | env / episode | steps paid (%) "
         "| head on unpaid steps | head on paid steps | env on paid steps | corr | farthest from spawn (m, median) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, d in report["summary"].items():
        L.append(f"| {name} | {d['episodes']} | {d['steps']} | {f(d['pred_per_step'])} | {f(d['real_per_step'])} "
                 f"| {d['pred_per_episode']:.2f} | {d['real_per_episode']:.2f} | {100 * d['paid_step_frac']:.1f} "
                 f"| {f(d['pred_on_unpaid_steps'])} | {f(d['pred_on_paid_steps'])} | {f(d['real_on_paid_steps'])} "
                 f"| {f(d['corr'])} | {d['farthest_m_median']:.1f} |")
    L += ["", "head = the intrinsic head's mean on the posterior state of step t; env = the intrinsic reward "
          "step t earned (gated: scale x score at a new episode best, else 0; potential: scale x (gamma s_t - s_{t-1})), "
          "0 on the reset frame as the training observer stores it.", "",
          "## The cut: does the model pay for `attack` on a target, and does the actor take it?", "",
          "| policy | on-target steps | P(attack) on / off target | reward head after attack, on / off target "
          "| after noop, on target | continue after attack, on / off target | on-target steps with predicted reward > 0.5 (%) |",
          "|---|---|---|---|---|---|---|"]
    for name, d in report["summary"].items():
        c = d["cut"]
        pct = "-" if c["cut_predicted_on"] is None else f"{100 * c['cut_predicted_on']:.0f}"
        L.append(f"| {name} | {c['on_target_steps']} | {f(c['p_attack_on'])} / {f(c['p_attack_off'])} "
                 f"| {f(c['reward_attack_on'])} / {f(c['reward_attack_off'])} | {f(c['reward_noop_on'])} "
                 f"| {f(c['cont_attack_on'])} / {f(c['cont_attack_off'])} | {pct} |")
    L += ["", "On target: a target block under the crosshair within reach, where one `attack` succeeds (the env "
          "pays 1 and ends the episode). The heads are read one prior step ahead of the filtered state, "
          "after the named action.", ""]
    return "\n".join(L)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="a run directory or checkpoint folder with an intrinsic head")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--drivers", nargs="+", choices=sorted(DRIVERS), default=["actor", "random"],
                   help="who picks the actions (the agent filters the observations in every case)")
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/reward_head_probe); "
                        "default: print the tables, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.time()
    cfg, built, ck, manifest = load_run_agent(args.checkpoint)
    if "intrinsic" not in built.agent.wm.heads:
        raise SystemExit(f"{args.checkpoint}: agent {cfg.run.agent} has no intrinsic-reward head")
    predictor = AffordancePredictor.load(labels=cfg.ls_imagine.affordance_labels)
    summary = {}
    for driver in args.drivers:
        name = DRIVERS[driver]
        rows = [episode(cfg, built, predictor, FIRST_SEED + i, driver, args.max_steps)
                for i in range(args.episodes)]
        summary[name] = summarise(rows)
        print(name, json.dumps(summary[name]), f"{time.time() - t0:.0f}s", flush=True)
    report = {"command": command_line("reward_head_probe.py", argv),
              "checkpoint": str(ck), "step": manifest.get("step"), "intrinsic_scale": cfg.ls_imagine.intrinsic_scale,
              "intrinsic_reward": cfg.ls_imagine.intrinsic_reward,
              "labels": cfg.ls_imagine.affordance_labels, "max_steps": args.max_steps, "summary": summary,
              "wall_s": time.time() - t0}
    write_report(args.out, report, markdown(report))   # without --out: printed, not written


if __name__ == "__main__":
    main()
