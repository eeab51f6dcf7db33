"""Does the PACC phase a CPP actor is conditioned on change what it achieves?

    MUJOCO_GL=egl python benchmarks/phase_probe.py \\
        --checkpoint runs/learning_close_tr64h10/HarvestLog-v0-cpp-0/checkpoints/ckpt-000014000 \\
        --episodes 40 --modes sample --phases own explore complete --seeds eval train \\
        --out benchmarks/results/phase_probe

CPP's actor and world model take the PACC phase as input (the one-hot eta(phi) of Eqs. 2 and 14),
so the same weights can act differently in training and in evaluation when the phases there
differ: evaluation starts its cognition stack from a copy of the run's memories on held-out seeds.
This plays episodes of one checkpoint (its cognition stack, as `cpp-mujoco eval` does; `PhaseProbe`
wraps it in the agent's acting step) under each condition:

- ``own``: the phase PACC computes (the evaluation protocol);
- ``explore`` / ``approach`` / ``complete``: that phase forced into the policy's and world model's
  conditioning on every step (the memory context c_t is left as computed);

on the held-out eval seeds or on the run's own training seeds (episodes 0.. of env 0's schedule),
with the actor's mode or its samples. Per condition it reports the success rate and how the
policy's steps split over the phases; beside them, the split the run logged in training over the
2,000 env steps before the checkpoint (``cpp/phase_*`` in metrics.jsonl).

Prints the table; ``--out OUT`` writes ``OUT.{json,md}`` (the committed ones:
``benchmarks/results/phase_probe``).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cpp_mujoco.cpp.phase import PHASES, phase_index
from cpp_mujoco.training.envs import eval_seeds, make_task_env, max_steps, train_seed
from cpp_mujoco.training.episodes import run_episodes, summarize
from cpp_mujoco.training.logging import metrics_rows
from cpp_mujoco.training.run_dir import load_run_agent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

TRAINING_WINDOW = 2_000   # env steps before the checkpoint whose logged phase split is reported


class PhaseProbe:
    """A CPP agent's cognition (its conditioner, cpp_mujoco/agent/conditioner.py) with the phase
    the networks get tallied and, when `force` is a phase index, overwritten: `begin`'s phase
    one-hot in wm_cond (Eq. 11) and in the first entries of ac_cond (Eq. 14), before the networks
    see it; the memory context c_t and all the cognition computes stay its own. Everything else is
    the inner cognition's. Its forks (evaluation's per-episode cognition) wrap the inner one's
    forks and add to the same tally, which counts the steps of active slots: it reads
    step["active"] (an input of its own; in `run_episodes`, False for a slot whose seeds ran out),
    and counts every step of a batch without it."""

    def __init__(self, inner, force: int | None, counts: np.ndarray | None = None):
        self.inner, self.force = inner, force
        self.counts = counts if counts is not None else np.zeros(len(PHASES), np.int64)
        self.num_envs, self.fields = inner.num_envs, inner.fields
        self.inputs = tuple(inner.inputs) + ("active",)

    def begin(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        record = dict(self.inner.begin(step))
        wm = np.asarray(record["wm_cond"]).copy()
        if self.force is not None:
            onehot = np.eye(len(PHASES), dtype=wm.dtype)[self.force]
            wm[:] = onehot
            ac = np.asarray(record["ac_cond"]).copy()
            ac[:, :len(PHASES)] = onehot
            record.update(wm_cond=wm, ac_cond=ac)
        active = np.asarray(step["active"], bool) if "active" in step else np.ones(len(wm), bool)
        self.counts += np.bincount(wm[active].argmax(1), minlength=len(PHASES))
        return record

    def prefetch(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.inner.prefetch(step, info)

    def end(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        return self.inner.end(step, info)

    def fork(self, num_envs: int) -> "PhaseProbe":
        return PhaseProbe(self.inner.fork(num_envs), self.force, self.counts)   # the caller reads this tally

    def state_dict(self) -> dict[str, Any]:
        return self.inner.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.inner.load_state_dict(state)


def training_phases(run: Path, step: int) -> dict[str, float] | None:
    """The phase split the run logged over the TRAINING_WINDOW env steps before `step`."""
    rows = [r for r in metrics_rows(run / "metrics.jsonl")
            if r.get("kind") == "train" and step - TRAINING_WINDOW < r["step"] <= step and "cpp/phase_explore" in r]
    if not rows:
        return None
    return {p: float(np.mean([r[f"cpp/phase_{p}"] for r in rows])) for p in PHASES}


def markdown(report: dict) -> str:
    lines = [f"# Phase probe: {report['checkpoint']} ({report['step']} env steps)", "",
             f"`{report['command']}`", "",
             f"{report['episodes']} episodes per condition, {report['max_steps']} steps at most; the phase "
             "split is over the policy's steps.", "",
             "| seeds | actions | phase given to the policy | success | steps to success | "
             + " | ".join(f"{p} steps" for p in PHASES) + " |",
             "|---|---|---|---|---|" + "---|" * len(PHASES)]
    for c in report["conditions"]:
        split = " | ".join(f"{100 * c['phase_split'][p]:.0f} %" for p in PHASES)
        lines.append(f"| {c['seeds']} | {c['actions']} | {c['phase']} | {c['success_rate']:.0f} % | "
                     f"{c['steps_to_success']:.0f} | {split} |")
    train = report["training_phase_split"]
    if train:
        split = " | ".join(f"{100 * train[p]:.0f} %" for p in PHASES)
        lines.append(f"| training, the {TRAINING_WINDOW} env steps before the checkpoint | sample | own | | "
                     f"| {split} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True,
                   help="a CPP run directory (its latest checkpoint) or checkpoint folder")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--parallel", type=int, default=5)
    p.add_argument("--modes", nargs="+", choices=["mode", "sample"], default=["sample"])
    p.add_argument("--phases", nargs="+", choices=["own", *PHASES], default=["own", *PHASES])
    p.add_argument("--seeds", nargs="+", choices=["eval", "train"], default=["eval"],
                   help="held-out eval seeds, or the run's own training seeds (env 0, episodes 0..)")
    p.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md (the committed ones: benchmarks/results/phase_probe); "
                        "default: print the table, write nothing")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.time()
    cfg, built, ck, manifest = load_run_agent(args.checkpoint)
    agent, cognition = built.agent, built.agent.conditioner   # the run's cognition, which each probe wraps
    if cognition is None:
        raise SystemExit(f"{args.checkpoint}: agent {cfg.run.agent} has no PACC phase to probe")
    seed_lists = {"eval": eval_seeds(args.episodes),
                  "train": [train_seed(cfg.run.seed, 0, k) for k in range(args.episodes)]}
    conditions = []
    for seeds, mode, phase in itertools.product(args.seeds, args.modes, args.phases):
        probe = PhaseProbe(cognition, None if phase == "own" else phase_index(phase))
        agent.conditioner = probe   # evaluation forks it; its inputs hand it "active"
        torch.manual_seed(0)
        results = run_episodes(agent, lambda: make_task_env(cfg), seed_lists[seeds], args.parallel, mode,
                               built.observers)
        total = int(probe.counts.sum())
        row = {"seeds": seeds, "actions": mode, "phase": phase, **summarize(results), "policy_steps": total,
               "phase_split": {p: int(n) / max(total, 1) for p, n in zip(PHASES, probe.counts)},
               "successes": [r["seed"] for r in results if r["success"]]}
        conditions.append(row)
        print(f"{seeds} {mode} {phase}: {row['success_rate']:.0f} % {row['phase_split']} {time.time() - t0:.0f}s",
              flush=True)
    env = make_task_env(cfg)
    limit = max_steps(env)
    env.close()
    report = {"command": command_line("phase_probe.py", argv), "checkpoint": str(ck), "step": manifest.get("step"),
              "episodes": args.episodes, "max_steps": limit, "conditions": conditions,
              "training_phase_split": training_phases(Path(cfg.run.logdir), int(manifest.get("step", 0))),
              "wall_s": time.time() - t0}
    write_report(args.out, report, markdown(report))   # without --out: printed, not written


if __name__ == "__main__":
    main()
