"""Per-step cost (microseconds) of the CPP cognition modules for one env.

    python benchmarks/cognition_cost.py --feature-dim 256 --out benchmarks/results

Prints the table; --out DIR writes DIR/cognition_cost.json and .md (the committed ones: benchmarks/results).
Each number is the median over --repeats of the mean per-step time over --steps steps, measured with
time.perf_counter on synthetic inputs.  The episodic memory is measured empty, at 20% and at 100% of
--capacity (retrieval is linear in its size).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

if __name__ == "__main__":  # BLAS threads must be fixed before numpy loads (see --blas-threads)
    _n = next((sys.argv[i + 1] for i, x in enumerate(sys.argv[:-1]) if x == "--blas-threads"), "1")
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, _n)

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cpp_mujoco.cpp import (  # noqa: E402
    CognitionBatch,
    CognitionConfig,
    DualMemory,
    FeatureNormalizer,
    MemoryConfig,
    PhaseController,
    Regulator,
)


def per_step_us(fn, steps, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(steps):
            fn(i)
        times.append((time.perf_counter() - t0) / steps * 1e6)
    return float(np.median(times))


def fill(mem, n, rng, D, A):
    feats = rng.normal(size=(n, D)).astype(np.float32)
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    for i in range(n):
        mem.episodic.insert(feats[i], np.eye(A, dtype=np.float32)[i % A], 0.0, float(rng.random()), i % 3, owner=99)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--feature-dim", type=int, default=256)
    p.add_argument("--action-dim", type=int, default=12)
    p.add_argument("--capacity", type=int, default=MemoryConfig().episodic_capacity)
    p.add_argument("--map-size", type=int, default=64, help="affordance map H = W")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--blas-threads", default="1",
                   help="OPENBLAS/OMP/MKL_NUM_THREADS unless already set (multi-threaded gemv on a busy 2-core "
                        "CPU is several times slower)")
    p.add_argument("--out", default=None,
                   help="write OUT/cognition_cost.json and OUT/cognition_cost.md (the committed ones: "
                        "benchmarks/results); default: print the table, write nothing")
    a = p.parse_args(argv)
    D, A, C = a.feature_dim, a.action_dim, a.capacity
    rng = np.random.default_rng(0)
    S = a.steps
    emb = rng.normal(size=(S, D)).astype(np.float32) + 1.0
    feats = emb / np.linalg.norm(emb, axis=1, keepdims=True)
    rewards = rng.random(S) * 0.3
    maps = rng.random((8, a.map_size, a.map_size)).astype(np.float32)
    results = {}

    fn = FeatureNormalizer(D)
    results["features f(o)"] = per_step_us(lambda i: fn(emb[i]), S, a.repeats)

    pc = PhaseController()
    results["PACC update"] = per_step_us(lambda i: pc.update(rewards[i], 0.1), S, a.repeats)

    reg = Regulator()
    def reg_step(i):
        reg.update(rewards[i], 0.1, 0.05, 0.6)
        reg.jump(maps[i % 8])
    results["UMPR update + jump flag"] = per_step_us(reg_step, S, a.repeats)

    for frac in (0.0, 0.2, 1.0):
        n = int(C * frac)
        cfg = MemoryConfig(episodic_capacity=C, tau_0=1e9)   # measure read + write; keep the fill level fixed
        mem = DualMemory(cfg, D, A)
        fill(mem, n, rng, D, A)
        def mem_step(i):
            cos = mem.cosines(feats[i])
            mem.max_similarity(cos)
            mem.context(feats[i], i % 3, cos)
            mem.write(feats[i], i % A, rewards[i], 0.5, i % 3)
        results[f"DMIS read + write, episodic {n}/{C}"] = per_step_us(mem_step, S, a.repeats)

    for frac in (0.0, 1.0):
        n = int(C * frac)
        cfg = CognitionConfig()
        cfg.memory.episodic_capacity = C
        b = CognitionBatch(cfg, 1, D, A)
        fill(b.memory[0], n, rng, D, A)
        b.memory[0].episodic.tau = 1e9
        b.memory[0].episodic.cfg.tau_beta = 1.0            # freeze tau so the fill level stays put
        def batch_step(i):
            b.observe(emb[i:i + 1], rewards[i:i + 1], rewards[i:i + 1], [0.0], [0.1], maps[i % 8][None])
            b.commit([i % A])
        results[f"CognitionBatch observe + commit (1 env), episodic {n}/{C}"] = per_step_us(batch_step, S, a.repeats)

    command = "python benchmarks/cognition_cost.py " + " ".join(argv if argv is not None else sys.argv[1:])
    meta = {"command": command.strip(), "feature_dim": D, "action_dim": A, "episodic_capacity": C,
            "map_size": a.map_size, "steps": S, "repeats": a.repeats, "numpy": np.__version__,
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"), "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "machine": platform.machine(), "processor": platform.processor()}
    lines = [f"`{meta['command']}`", "",
             f"Per-step cost of the cognition modules, one env, feature dim {D}, action dim {A}, "
             f"episodic capacity {C}, affordance map {a.map_size}x{a.map_size} "
             f"(median of {a.repeats} x {S} steps; numpy {np.__version__}, Python {meta['python']}, "
             f"BLAS threads {meta['blas_threads']}, {meta['cpu_count']} CPUs).", "",
             "| part | us / step |", "|---|---:|"]
    lines += [f"| {k} | {v:.1f} |" for k, v in results.items()]
    print("\n".join(lines))
    if a.out is None:   # the committed results change only when asked
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "cognition_cost.json").write_text(json.dumps({"meta": meta, "us_per_step": results}, indent=2) + "\n")
    (out / "cognition_cost.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
