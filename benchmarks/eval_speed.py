"""Evaluation throughput: env steps/s of held-out episodes played one at a time and in batches.

A run of `--agent` at the `cpu` sizes is made with no updates (its networks as initialised: the
cost of a step does not depend on what the weights learned), then its checkpoint plays the same
`--episodes` held-out seeds with `--parallel` envs batched (training.episodes.run_episodes: the
policy once per step on the whole batch, each row drawing from its episode's own generator; the
evaluators, U-Net and cognition, per episode), one torch thread and one BLAS thread for numpy
(`--blas-threads`: a campaign cell evaluates with OMP_NUM_THREADS=1, and on a busy CPU numpy's
default, a thread per core, makes a big gemv several times slower). It reports env steps/s per batch
size, the speed-up over one env, and whether the episodes came out the same as with one env
(returns, lengths and how often each action was taken; they should be, whatever the batch:
docs/design.md "Training and evaluation").

It also splits each run's time per env step into its pieces (`PIECES`, timed by wrapping those
functions for the run): the env (step, reset, render), the policy (its networks, of which the
prior's decode o_hat_t that CPP's epsilon_o needs), the U-Net maps, CPP's cognition, which runs in
the policy's acting step and is counted apart from it (commit and reset; observe, of which the
cosines with the episodic memory, one pass over its f(o) rows for the episodes of a step) and
building each episode's evaluators and cognition (CPP: forking the run's episodic memory); the rest
is the loop itself. An untrained run's episodic memory is empty; `--memory-fill 1` fills it to its
capacity first (unit random features), the state of a trained run's memory, whose cosines are then
part of every step. `--baseline` shows another report's env steps/s beside these (the same command
on the code before a change, in the same sitting: the figures move with the machine's load).

    MUJOCO_GL=egl python benchmarks/eval_speed.py --agents dreamerv3 cpp --memory-fill 0 1 --out benchmarks/results/eval_speed
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

if __name__ == "__main__":  # BLAS threads must be fixed before numpy loads (see --blas-threads)
    _n = next((sys.argv[i + 1] for i, x in enumerate(sys.argv[:-1]) if x == "--blas-threads"), "1")
    if _n != "0":
        for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(_var, _n)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402
from training_speed import cpu_name  # noqa: E402


def make_run(agent: str, task: str, preset: str, limit: int, logdir: Path) -> None:
    """A run directory with one checkpoint and no updates (the whole run is prefill)."""
    cmd = [sys.executable, "-m", "cpp_mujoco.cli", "train", "--agent", agent, "--task", task, "--preset", preset,
           "--steps", "32", "--prefill", "32", "--eval-episodes", "0", "--video-every", "0", "--threads", "1",
           "--no-progress", "--set", f"env.max_episode_steps={limit}", "--logdir", str(logdir)]
    subprocess.run(cmd, check=True, capture_output=True)


# The timed pieces: name -> the functions timed as it, "module:Class.method" or "module:function".
# A sub-piece ("of which") names its parent after a "/" and is counted in it too. The top-level
# pieces are counted apart: time one spends in another (the cognition inside the policy's acting
# step) is that other's only, so they do not overlap and the rest is the loop's own.
PIECES = {
    "env": ("cpp_mujoco.envs.forage_env:ForageEnv.step",),
    "env reset": ("cpp_mujoco.envs.forage_env:ForageEnv.reset",),
    "policy": ("cpp_mujoco.agent.agent:Agent.policy",),
    "policy/prior decode": ("cpp_mujoco.agent.agent:Agent.decode",),
    "U-Net maps": ("cpp_mujoco.ls_imagine.observer:AffordanceEval.maps",),
    "cognition commit": ("cpp_mujoco.cpp.stack:CognitionBatch.commit", "cpp_mujoco.cpp.stack:CognitionBatch.reset"),
    "cognition observe": ("cpp_mujoco.cpp.acting:Cognition.end",),
    "cognition observe/memory gemv": ("cpp_mujoco.cpp.memory:EpisodicMemory.cosines_all",),
    # The per-episode evaluators and forks of the run's cognition, at the start and at every restart.
    "evaluators built": tuple(f"cpp_mujoco.training.episodes:{cls}.{fn}" for cls in ("PerEpisode", "PerEpisodeConditioner")
                              for fn in ("__init__", "restart")),
}


@contextlib.contextmanager
def timed_pieces():
    """Seconds spent in each of PIECES while the block runs (a dict filled as it goes)."""
    seconds: dict[str, float] = defaultdict(float)
    running: list[str] = []   # the top-level pieces now running, innermost last
    restore = []
    for name, targets in PIECES.items():
        for target in targets:
            module, attr = target.split(":")
            owner = importlib.import_module(module)
            *cls, fn = attr.split(".")
            if cls:
                owner = getattr(owner, cls[0])
            original = owner.__dict__[fn]

            def timed(*args, _f=original, _name=name, **kwargs):
                top = "/" not in _name
                if top:
                    running.append(_name)
                start = time.perf_counter()
                try:
                    return _f(*args, **kwargs)
                finally:
                    spent = time.perf_counter() - start
                    seconds[_name] += spent
                    if top:
                        running.pop()
                        if running:   # not the enclosing piece's own time
                            seconds[running[-1]] -= spent

            setattr(owner, fn, timed)
            restore.append((owner, fn, original))
    try:
        yield seconds
    finally:
        for owner, fn, original in restore:
            setattr(owner, fn, original)


def fill_memory(agent, fraction: float) -> int:
    """Fill the run's episodic memory (the CPP agent's cognition, `agent.conditioner.cog`) to
    `fraction` of its capacity with unit random features above any surprise threshold; returns its
    size (0 for agents without one)."""
    import numpy as np

    cog = getattr(agent.conditioner, "cog", None)
    if cog is None:
        return 0
    rng = np.random.default_rng(0)
    for mem in {id(m.episodic): m.episodic for m in cog.memory}.values():
        while mem.size < int(fraction * mem.capacity):
            f = rng.standard_normal(mem.feature_dim).astype(np.float32)
            mem.insert(f / np.linalg.norm(f), np.eye(mem.action_dim, dtype=np.float32)[mem.size % mem.action_dim],
                       float(rng.random()), 2.0 + float(rng.random()), mem.size % 3, owner=0, episode=1,
                       step=mem.size)
    return cog.memory[0].episodic.size


def time_eval(logdir: Path, episodes: int, parallel: int, memory_fill: float = 0.0) -> dict:
    import torch

    from cpp_mujoco.training.envs import eval_seeds, make_task_env
    from cpp_mujoco.training.episodes import run_episodes
    from cpp_mujoco.training.run_dir import load_run_agent

    torch.set_num_threads(1)
    cfg, built, _, _ = load_run_agent(logdir)
    memory = fill_memory(built.agent, memory_fill)
    envs = [make_task_env(cfg) for _ in range(parallel)]   # built before the clock starts, as training keeps them
    torch.manual_seed(0)
    with timed_pieces() as pieces:
        start = time.perf_counter()
        results = run_episodes(built.agent, lambda: make_task_env(cfg), eval_seeds(episodes), mode="mode",
                               observers=built.observers, envs=envs)
        seconds = time.perf_counter() - start
    for env in envs:
        env.close()
    steps = sum(r["steps"] for r in results)
    ms = {k: 1000 * v / steps for k, v in pieces.items()}
    ms["rest"] = 1000 * seconds / steps - sum(v for k, v in ms.items() if "/" not in k)
    return {"parallel": parallel, "memory_size": memory, "env_steps": steps, "seconds": seconds,
            "env_steps_per_s": steps / seconds, "ms_per_step": ms,
            "returns": [r["return"] for r in results], "lengths": [r["steps"] for r in results],
            "actions": [r.get("actions") for r in results]}


def markdown(report: dict) -> str:
    a = report["args"]
    lines = ["# Evaluation throughput", "", f"Command: `{report['command']}`", "",
             f"Machine: {report['cpu']}, one torch thread, "
             f"{'BLAS threads ' + report['blas_threads'] if report.get('blas_threads') else 'BLAS threads by default'}; "
             f"load average {report['load'][0]:.1f} before, "
             f"{report['load'][1]:.1f} after. {a['task']}, `{a['preset']}` recipe, untrained networks, "
             f"{a['episodes']} held-out episodes of at most {a['limit']} steps, played by the actor's mode with "
             "N envs batched. Memory: the episodic memory's entries at the start of each episode (a trained "
             "run's is full). Same episodes: the per-episode returns, lengths and action counts equal those of "
             "N = 1.", "",
             "| agent | memory | N envs | env steps | seconds | env steps/s | vs N = 1 | same episodes |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for name, rows in report["runs"].items():
        one = rows[0]
        for r in rows:
            same = (r["lengths"] == one["lengths"] and r["actions"] == one["actions"]
                    and all(abs(x - y) < 1e-3 for x, y in zip(r["returns"], one["returns"])))
            lines.append(f"| {name.split('@')[0]} | {r['memory_size']} | {r['parallel']} | {r['env_steps']} | "
                         f"{r['seconds']:.1f} | {r['env_steps_per_s']:.1f} | "
                         f"{r['env_steps_per_s'] / one['env_steps_per_s']:.2f}x | {'yes' if same else 'no'} |")
    pieces = list(PIECES) + ["rest"]
    lines += ["", "Where a step goes, ms per env step (an \"of which\" column is part of the column before it; "
              "the rest is the loop itself):", "",
              "| agent | memory | N envs | total | " + " | ".join(p.split("/")[-1] if "/" not in p
                                                                else f"of which {p.split('/')[-1]}"
                                                                for p in pieces) + " |",
              "|---|---:|---:|---:|" + "---:|" * len(pieces)]
    for name, rows in report["runs"].items():
        for r in rows:
            ms = r["ms_per_step"]
            lines.append(f"| {name.split('@')[0]} | {r['memory_size']} | {r['parallel']} | "
                         f"{1000 / r['env_steps_per_s']:.2f} | " + " | ".join(f"{ms.get(p, 0.0):.2f}" for p in pieces)
                         + " |")
    if "baseline" in report:
        lines += baseline_table(report)
    return "\n".join(lines) + "\n"


def baseline_table(report: dict) -> list[str]:
    """Markdown lines: env steps/s of the baseline report (`--baseline`) and of this one, row by row,
    and whether both played the same episodes (returns, lengths, action counts)."""
    base = report["baseline"]
    lines = ["", f"Against the baseline, {base['label']} (`{base['command']}`; load average {base['load'][0]:.1f} "
             f"before, {base['load'][1]:.1f} after): env steps/s, and ms per env step of cognition observe plus "
             "evaluators built:", "",
             "| agent | memory | N envs | baseline env steps/s | env steps/s | speed-up | baseline observe + built ms "
             "| observe + built ms | same episodes |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    cost = ("cognition observe", "evaluators built")
    for name, rows in report["runs"].items():
        for r, b in zip(rows, base["runs"].get(name, [])):
            same = r["lengths"] == b["lengths"] and r["actions"] == b["actions"] and r["returns"] == b["returns"]
            lines.append(f"| {name.split('@')[0]} | {r['memory_size']} | {r['parallel']} | {b['env_steps_per_s']:.1f} | "
                         f"{r['env_steps_per_s']:.1f} | {r['env_steps_per_s'] / b['env_steps_per_s']:.2f}x | "
                         f"{sum(b['ms_per_step'].get(k, 0.0) for k in cost):.2f} | "
                         f"{sum(r['ms_per_step'].get(k, 0.0) for k in cost):.2f} | {'yes' if same else 'no'} |")
    return lines


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", nargs="+", default=["dreamerv3", "cpp"])
    p.add_argument("--task", default="HarvestLog-v0")
    p.add_argument("--preset", default="cpu", help="the recipe (and its agent sizes) of the run")
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--limit", type=int, default=200, help="episode step limit (env.max_episode_steps)")
    p.add_argument("--parallel", nargs="+", type=int, default=[1, 4, 8])
    p.add_argument("--memory-fill", nargs="+", type=float, default=[0.0],
                   help="fill CPP's episodic memory to these fractions of its capacity, one set of runs each "
                        "(0: as the untrained run left it, empty)")
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    p.add_argument("--blas-threads", default="1",
                   help="numpy's BLAS threads (OPENBLAS/OMP/MKL_NUM_THREADS unless already set; 0: the library's "
                        "default, every core), as the campaign's evaluations run (OMP_NUM_THREADS=1 per cell); "
                        "takes effect when run as a script")
    p.add_argument("--baseline", default=None, metavar="JSON",
                   help="an earlier report of the same command (e.g. on the code before a change) to compare with")
    p.add_argument("--baseline-label", default="baseline", help="what the baseline is, for the table")
    args = p.parse_args(argv)
    if args.parallel[0] != 1:
        p.error("--parallel must start with 1: the speed-ups are against one env")
    if not all(0.0 <= f <= 1.0 for f in args.memory_fill):
        p.error("--memory-fill takes fractions of the capacity, in [0, 1]")
    runs = {}
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="eval_speed-") as tmp:
        for agent in args.agents:
            logdir = Path(tmp) / agent
            make_run(agent, args.task, args.preset, args.limit, logdir)
            # Agents without an episodic memory play once: the fill does not concern them.
            for fill in args.memory_fill if agent.startswith("cpp") else args.memory_fill[:1]:
                name = f"{agent}@{fill:g}"
                runs[name] = [time_eval(logdir, args.episodes, n, fill) for n in args.parallel]
                print(name, [round(r["env_steps_per_s"], 1) for r in runs[name]], flush=True)
    quoted = [shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])]
    report = {"command": command_line("eval_speed.py", quoted), "cpu": cpu_name(), "args": vars(args),
              "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"), "load": [load, os.getloadavg()[0]], "runs": runs}
    if args.baseline:
        base = json.loads(Path(args.baseline).read_text())
        report["baseline"] = {"label": args.baseline_label, "command": base["command"], "load": base["load"],
                              "runs": base["runs"]}
    write_report(args.out, report, markdown(report))


if __name__ == "__main__":
    main()
