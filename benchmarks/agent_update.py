"""Seconds per `agent.train(batch)` for presets, with and without torch.compile, in float32 and
bfloat16 (AgentConfig.precision).

    python benchmarks/agent_update.py [--presets cpu paper] [--precisions float32 bfloat16] [--threads 2]
                                      [--agents dreamerv3 ls_imagine cpp] [--no-compile]
                                      --out benchmarks/results [--name agent_update]

Each case runs in its own process (so a crash, a compile failure or running out of memory is
recorded instead of ending the benchmark) on random data of the forager's spaces: rgb 64x64x3,
inventory (8,), Discrete(12), batch batch_size x batch_length of the preset, with the batch keys
each agent trains on (ls_imagine: affordance map, zoomed pair, jump labels on 30 % of the steps;
cpp: also φ, the memory context and θ). `--agents` defaults to dreamerv3, the core. The first
`warmup` updates (which include compilation) are timed separately from the next `updates`.
Against the floor: the update's GFLOP (matmuls and convolutions, forward and backward, counted by
torch.utils.flop_counter) over the GFLOP/s of a 1024x1024 matmul in the same process, precision
and threads; `s / floor` is the update time over that ideal (1.0 would be a dense GEMM's speed).
Prints the table; `--out DIR` writes DIR/<name>.json and DIR/<name>.md (the committed ones:
benchmarks/results).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

CASES = {"cpu": (2, 5), "paper": (1, 1)}  # preset -> (warmup, timed updates)


def build_agent(agent_name: str, obs_space, act_space, cfg):
    from cpp_mujoco.agent import Agent
    from cpp_mujoco.cpp.conditioning import cpp_agent
    from cpp_mujoco.ls_imagine.parts import ls_imagine_agent

    if agent_name == "dreamerv3":
        return Agent(obs_space, act_space, cfg)
    if agent_name == "ls_imagine":
        return ls_imagine_agent(obs_space, act_space, cfg)
    return cpp_agent(obs_space, act_space, cfg, agent_name=agent_name)


def make_batch(agent_name: str, agent, b: int, t: int, rng) -> dict:
    """Random data with the keys `agent_name` trains on (module docstring)."""
    import numpy as np

    batch = {"rgb": rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),
             "inventory": rng.random((b, t, 8), dtype=np.float32), "action": rng.integers(0, 12, (b, t)),
             "reward": rng.random((b, t), dtype=np.float32), "is_first": np.zeros((b, t), bool),
             "is_terminal": np.zeros((b, t), bool)}
    batch["is_first"][:, 0] = True
    if agent_name == "dreamerv3":
        return batch
    jump = (rng.random((b, t)) < 0.3).astype(np.float32)
    batch.update(affordance=rng.integers(0, 256, (b, t, 64, 64, 1), dtype=np.uint8),
                 zoom_rgb=rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),
                 zoom_affordance=rng.integers(0, 256, (b, t, 64, 64, 1), dtype=np.uint8),
                 jump=jump, jump_mask=np.ones((b, t), np.float32), zoom_mask=jump.copy(), long_mask=jump.copy(),
                 delta=rng.integers(1, 30, (b, t)).astype(np.float32), long_return=rng.random((b, t), dtype=np.float32),
                 intrinsic=0.01 * rng.random((b, t), dtype=np.float32),
                 zoom_intrinsic=0.01 * jump * rng.random((b, t), dtype=np.float32))
    if agent_name != "ls_imagine":
        cond = agent.config.behavior.cond_dim   # [φ, c]: 3 + the memory context's size
        batch.update(wm_cond=np.eye(3, dtype=np.float32)[rng.integers(0, 3, (b, t))],
                     ac_cond=rng.random((b, t, cond), dtype=np.float32),
                     theta=rng.uniform(0.25, 0.8, (b, t)).astype(np.float32),
                     entropy_scale=np.ones((b, t), np.float32))
    return batch


def gemm_floor(precision: str, n: int = 1024, reps: int = 10) -> float:
    """GFLOP/s of an n x n matmul in `precision`: what dense work reaches on this CPU."""
    import torch

    dtype = torch.bfloat16 if precision == "bfloat16" else torch.float32
    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    a @ b
    best = float("inf")
    for _ in range(reps):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return 2 * n ** 3 / best / 1e9


def update_gflop(agent, batch) -> float:
    """Matmul and convolution GFLOP of one update, forward and backward: torch's own FLOP formulas
    (flop_registry) applied to every op dispatched. FlopCounterMode itself cannot be used: its
    module tracker fails on modules called under no_grad inside a graph."""
    from torch.utils._python_dispatch import TorchDispatchMode
    from torch.utils.flop_counter import flop_registry

    class Count(TorchDispatchMode):
        flops = 0

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            out = func(*args, **(kwargs or {}))
            formula = flop_registry.get(func._overloadpacket)
            if formula is not None:
                self.flops += formula(*args, **(kwargs or {}), out_val=out)
            return out

    with Count() as counter:
        agent.train(batch)
    return counter.flops / 1e9


def run_case(preset_name: str, compile_: bool, precision: str, warmup: int, updates: int, threads: int,
             agent_name: str = "dreamerv3") -> dict:
    import dataclasses

    import gymnasium as gym
    import numpy as np
    import torch

    from cpp_mujoco.training.config import agent_config

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    cfg = dataclasses.replace(agent_config(preset_name), device="cpu", compile=compile_, precision=precision)
    obs_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
                                 "inventory": gym.spaces.Box(0, np.inf, (8,), np.float32)})
    agent = build_agent(agent_name, obs_space, gym.spaces.Discrete(12), cfg)
    b, t = cfg.batch_size, cfg.batch_length
    batch = make_batch(agent_name, agent, b, t, np.random.default_rng(0))
    start = time.perf_counter()
    for _ in range(warmup):
        agent.train(batch)
    warm_s = time.perf_counter() - start
    times = []
    for _ in range(updates):
        start = time.perf_counter()
        agent.train(batch)
        times.append(time.perf_counter() - start)
    floor = {}
    if not compile_:   # the count is the same compiled or not; the counter does not trace compiled graphs
        floor = {"gflop": update_gflop(agent, batch), "floor_gflop_s": gemm_floor(precision)}
        floor["s_over_floor"] = (sum(times) / len(times)) / (floor["gflop"] / floor["floor_gflop_s"])
    return {**floor, "warmup_updates": warmup, "warmup_s": warm_s, "updates": updates, "s_per_update": sum(times) / len(times),
            "min_s": min(times), "batch": f"{b}x{t}", "ac_cond_dim": int(agent.config.behavior.cond_dim),
            "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=list(CASES))
    parser.add_argument("--precisions", nargs="+", default=["float32", "bfloat16"])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--agents", nargs="+", default=["dreamerv3"],
                        choices=["dreamerv3", "ls_imagine", "cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr"])
    parser.add_argument("--no-compile", action="store_true", help="skip the torch.compile cases")
    parser.add_argument("--timeout", type=float, default=1800, help="seconds per case")
    parser.add_argument("--out", type=Path, default=None,
                        help="write OUT/<name>.json and OUT/<name>.md (the committed ones: benchmarks/results); "
                             "default: print the table, write nothing")
    parser.add_argument("--name", default="agent_update", help="output file stem")
    parser.add_argument("--case", nargs=5, metavar=("PRESET", "COMPILE", "PRECISION", "THREADS", "AGENT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:  # child process: one case, JSON on the last stdout line
        name, compile_, precision, threads = args.case[0], args.case[1] == "1", args.case[2], int(args.case[3])
        print(json.dumps(run_case(name, compile_, precision, *CASES.get(name, (2, 5)), threads, args.case[4])))
        return

    import torch

    results = []
    cases = [(agent, name, compile_, precision) for agent in args.agents for name in args.presets
             for compile_ in ((False,) if args.no_compile else (False, True)) for precision in args.precisions]
    for agent, name, compile_, precision in cases:
        cmd = [sys.executable, __file__, "--case", name, str(int(compile_)), precision, str(args.threads), agent]
        row = {"agent": agent, "preset": name, "compile": compile_, "precision": precision,
               "load_before": os.getloadavg()[0]}
        print(f"running {row} ...", flush=True)
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
            if proc.returncode == 0:
                row.update(json.loads(proc.stdout.strip().splitlines()[-1]))
            else:
                row["error"] = f"exit {proc.returncode}: " + proc.stderr.strip()[-1500:]
        except subprocess.TimeoutExpired:
            row["error"] = f"timed out after {args.timeout:.0f} s"
        row["load_after"] = os.getloadavg()[0]
        print(row, flush=True)
        results.append(row)

    machine = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
               "torch": torch.__version__, "threads": args.threads, "device": "cpu"}
    command = "python benchmarks/agent_update.py " + " ".join(sys.argv[1:])
    lines = ["# Agent update time", "", f"Command: `{command.strip()}`", "",
             f"Machine: {machine['platform']}, torch {machine['torch']}, CPU, {args.threads} threads.", "",
             "Seconds per `agent.train(batch)` (world model + imagination + actor + critic) on random",
             "64x64 data; warm-up updates (which include torch.compile's compilation) are excluded.",
             "The machine is shared: the 1-minute load average before/after each case is shown (2 cores;",
             "a load above 2 means other processes competed for the CPU and slowed the case down).", "",
             "| agent | preset | compile | precision | batch | ac_cond dims | s / update | min s | GFLOP | floor GFLOP/s | s / floor | warm-up (updates, s) | peak RSS GiB | load | note |",
             "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|---|---:|---|---|"]
    for r in results:
        load = f"{r['load_before']:.1f} / {r['load_after']:.1f}"
        head = f"| {r['agent']} | {r['preset']} | {r['compile']} | {r['precision']} |"
        if "error" in r:
            note = r["error"].replace("\n", " ").replace("|", "/")[-300:]
            lines.append(f"{head} | | | | | | | | | {load} | failed: {note} |")
        else:
            floor = (f"{r['gflop']:.1f} | {r['floor_gflop_s']:.0f} | {r['s_over_floor']:.1f}x" if "gflop" in r
                     else "| |")
            lines.append(f"{head} {r['batch']} | {r['ac_cond_dim']} | {r['s_per_update']:.2f} | "
                         f"{r['min_s']:.2f} | {floor} | {r['warmup_updates']}, {r['warmup_s']:.1f} | "
                         f"{r['peak_rss_gib']:.1f} | {load} | |")
    print("\n".join(lines))
    if args.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.name}.json").write_text(json.dumps({"machine": machine, "results": results}, indent=2) + "\n")
    (args.out / f"{args.name}.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
