"""How fast does a world model's reward head learn a run's few rewarded steps, per replay sampling?

    MUJOCO_GL=egl python benchmarks/reward_learning.py --checkpoint runs/learning_close/HarvestLog-v0-cpp-0/checkpoints/ckpt-000008000 \
        --out benchmarks/results/reward_learning

From one checkpoint (agent and replay), continue the world-model update alone for `--updates`
updates, once per sampling mode, each from the same weights and optimiser state:

  uniform      DreamerV3's replay (rewarded_fraction 0),
  oversampled  `--fraction` of every batch drawn around rewarded steps, the batch unweighted
               (rewarded_beta 0),
  weighted     the same windows with their importance weights as loss_mask (rewarded_beta 1,
               the default of `--set rewarded_fraction`).

`--head-lr-scale s` trains the world model's heads at s times its learning rate (the agent option
`head_lr_scale`), the Adam moments carried over from the checkpoint.

Every `--every` updates it reads the reward head (posterior mean) on the replay's own rewarded
steps, and on every other step of the same windows and of a fixed uniform sample: a head that has
learned the cut predicts ~1 at the rewarded steps and ~0 elsewhere; one that has learned only the
batch's reward rate predicts the same small number everywhere.

Prints the table; ``--out OUT`` writes ``OUT.{json,md}`` (the committed ones:
``benchmarks/results/reward_learning``).
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np
import torch

from cpp_mujoco.agent.optim import Optimizer
from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training.replay import Replay
from cpp_mujoco.training.run_dir import load_run_agent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

MODES = ("uniform", "oversampled", "weighted")


def load_replay(checkpoint: Path, length: int, fraction: float, seed: int, beta: float = 1.0) -> Replay:
    """The checkpoint's replay, sampling with `fraction` of each batch around rewarded steps."""
    state = ckpt.load(checkpoint)[2]
    if state is None:
        raise SystemExit(f"{checkpoint} holds no replay")
    data = state["data"]
    num_envs = next(iter(data.values())).shape[0]
    spec = {k: (v.shape[2:], v.dtype) for k, v in data.items()}
    replay = Replay(spec, int(state["cap"]) * num_envs, num_envs, length, seed=seed, rewarded_fraction=fraction,
                    rewarded_beta=beta)
    replay.load_state_dict(state)
    return replay


def probe_batch(replay: Replay, length: int, uniform: int, seed: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Windows ending at each rewarded step, then `uniform` uniform windows; and the (B, T) mask of
    the rewarded steps."""
    oldest = np.where(replay.count == replay.cap, replay.pos, 0)
    env, pos = np.nonzero(replay.data["reward"] != 0)
    age = (pos - oldest[env]) % replay.cap
    keep = (age < replay.count[env]) & (age >= length - 1)
    env, age = env[keep], age[keep]
    t = (oldest[env, None] + age[:, None] - length + 1 + np.arange(length)) % replay.cap
    ends = {k: arr[env[:, None], t] for k, arr in replay.data.items()}
    sampler = copy.copy(replay)                # the same arrays; its own RNG, uniform windows
    sampler.rng, sampler.rewarded_fraction = np.random.default_rng(seed), 0.0
    rest = sampler.sample(uniform)
    batch = {k: np.concatenate([ends[k], rest[k]]) for k in ends}
    return batch, batch["reward"] != 0


@torch.no_grad()
def read_heads(agent, batch: dict[str, np.ndarray], rewarded: np.ndarray) -> dict[str, float]:
    wm = agent.wm
    data = wm.preprocess(agent.to_torch(batch))
    post = wm.rssm.observe(wm.encode(data), wm.action_input(data["action"]), data["is_first"], data.get("wm_cond"))[0]
    cond = data.get("wm_cond")
    reward = wm.head_dist("reward", wm.head_input("reward", post.feat(), cond)).mean.float().numpy()
    cont = wm.continue_prob(post.feat(), cond).float().numpy()
    other = reward[~rewarded]
    return {"reward_at_rewarded": float(reward[rewarded].mean()), "reward_elsewhere": float(other.mean()),
            "reward_elsewhere_p99": float(np.percentile(other, 99)),
            "cont_at_rewarded": float(cont[rewarded].mean()), "cont_elsewhere": float(cont[~rewarded].mean())}


def run_mode(checkpoint: Path, mode: str, args) -> tuple[list[dict], int]:
    """The head readings every `args.every` updates, and how many rewarded steps the replay holds."""
    cfg, built, _, _ = load_run_agent(checkpoint)
    agent = built.agent
    acfg = agent.config
    if args.head_lr_scale != acfg.head_lr_scale:
        moments = agent.wm_opt.opt.state
        agent.wm_opt = Optimizer(agent.wm.parameters(), acfg.wm_opt, scaled=agent.wm.heads.parameters(),
                                 lr_scale=args.head_lr_scale)
        agent.wm_opt.opt.state.update({p: moments[p] for p in agent.wm_opt.params if p in moments})
    replay = load_replay(checkpoint, acfg.batch_length, 0.0 if mode == "uniform" else args.fraction, args.seed,
                         beta=0.0 if mode == "oversampled" else 1.0)
    batch, rewarded = probe_batch(replay, acfg.batch_length, args.probe_windows, args.seed + 1)
    if not rewarded.any():
        raise SystemExit(f"{checkpoint}: its replay holds no rewarded step, so there is no reward to learn")
    rows = []
    torch.manual_seed(args.seed)
    for update in range(args.updates + 1):
        if update % args.every == 0:
            rows.append({"update": update, **read_heads(agent, batch, rewarded)})
            print(mode, rows[-1], flush=True)
        if update == args.updates:
            break
        agent.train_world_model(agent.wm.preprocess(agent.to_torch(replay.sample(acfg.batch_size))))
    return rows, int((replay.data["reward"] != 0).sum())


def markdown(report: dict) -> str:
    L = ["# Reward-head learning per replay sampling", "", "```", report["command"], "```", "",
         f"Checkpoint {report['checkpoint']} (step {report['step']}): {report['rewarded_steps']} rewarded steps in "
         f"replay, rewarded fraction {report['fraction']}, heads at {report['head_lr_scale']}x the world model's "
         "learning rate, world-model updates only, one thread. "
         f"Wall time {report['wall_s']:.0f} s.", "",
         "| mode | update | reward head at the rewarded steps | elsewhere (mean) | elsewhere (p99) "
         "| continue at the rewarded steps | elsewhere |",
         "|---|---|---|---|---|---|---|"]
    for mode, rows in report["modes"].items():
        for r in rows:
            L.append(f"| {mode} | {r['update']} | {r['reward_at_rewarded']:.3f} | {r['reward_elsewhere']:.4f} | "
                     f"{r['reward_elsewhere_p99']:.3f} | {r['cont_at_rewarded']:.2f} | {r['cont_elsewhere']:.3f} |")
    L += ["", "The env pays 1 at a rewarded step (a cut, which ends the episode: continue 0) and 0 elsewhere.", ""]
    return "\n".join(L)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="a checkpoint folder (with its replay)")
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--every", type=int, default=50)
    p.add_argument("--fraction", type=float, default=0.25)
    p.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    p.add_argument("--head-lr-scale", type=float, default=1.0, help="the heads' learning rate over the world model's")
    p.add_argument("--probe-windows", type=int, default=16, help="uniform windows read besides the rewarded ones")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/reward_learning); "
                        "default: print the table, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.time()
    checkpoint = Path(args.checkpoint)
    manifest = ckpt.verify(checkpoint)
    runs = {mode: run_mode(checkpoint, mode, args) for mode in args.modes}
    report = {"command": command_line("reward_learning.py", argv), "checkpoint": str(checkpoint),
              "step": manifest.get("step"), "fraction": args.fraction, "head_lr_scale": args.head_lr_scale,
              "rewarded_steps": next(iter(runs.values()))[1], "modes": {m: rows for m, (rows, _) in runs.items()},
              "wall_s": time.time() - t0}
    write_report(args.out, report, markdown(report))   # without --out: printed, not written


if __name__ == "__main__":
    main()
