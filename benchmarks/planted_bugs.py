"""Planted-bug check of the fidelity fixes (docs/decisions.md "The long-term branch as LS-Imagine
weighs it", "PACC calibration", "CPP's jump labels on every task", "CPP imagines with LS-Imagine's jump
rule, not θ_t", "`dreamerv3` is plain DreamerV3", and mixed imagination in docs/ls_imagine.md).

    python benchmarks/planted_bugs.py [--out benchmarks/results/planted_bugs]

Each mutation puts one departure back (or breaks its fix) in a scratch copy of the repository; the
tests named with it must fail there, and all of them must pass on the unmutated copy. Prints one
row per mutation; ``--out OUT`` writes OUT.json and OUT.md.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

SRC = Path(__file__).resolve().parents[1]
DST = Path(tempfile.mkdtemp(prefix="planted_bugs_")) / "repo"
PY = sys.executable
MUTATIONS = [  # (finding and what goes back, file, line now, planted line, tests that must fail)
 ("1 cpp_no_dmis PACC: paper inputs by default", "cpp_mujoco/cpp/stack.py",
  'pacc: Literal["paper", "calibrated"] = "calibrated"', 'pacc: Literal["paper", "calibrated"] = "paper"',
  ["tests/cpp/test_cpp_ablation_phases.py"]),
 ("1 one score range for every task", "cpp_mujoco/training/config.py",
  "score_range = SCORE_RANGE[ls.affordance_labels][short_task(env.task)]",
  'score_range = SCORE_RANGE[ls.affordance_labels]["HarvestLog-v0"]',
  ["tests/cpp/test_cpp_ablation_phases.py", "tests/training/test_training_config.py"]),
 ("2 long-term terms at full weight", "cpp_mujoco/ls_imagine/long_term.py",
  "total = (n_rows * core + zoomed) / (n_rows + n_zoomed)",
  "total = core + zoomed / max(n_zoomed, 1.0)",
  ["tests/ls_imagine/test_ls_world_model.py"]),
 ("3 branch only on resolved labels", "cpp_mujoco/ls_imagine/long_term.py",
  'rows = torch.nonzero((data["zoom_mask"] * row_weight).reshape(-1) > 0).squeeze(-1)',
  'rows = torch.nonzero((data["long_mask"] * row_weight).reshape(-1) > 0).squeeze(-1)',
  ["tests/ls_imagine/test_ls_world_model.py"]),
 ("3 labels only for centred zooms", "cpp_mujoco/ls_imagine/jump_labels.py",
  "if is_zoomed:   # LS-Imagine resolves", "if jump:   # LS-Imagine resolves",
  ["tests/ls_imagine/test_jump_labels.py"]),
 ("4 zoomed intrinsic target = step's", "cpp_mujoco/ls_imagine/long_term.py",
  'pick(data["zoom_intrinsic"])', 'pick(data["intrinsic"])',
  ["tests/ls_imagine/test_ls_world_model.py"]),
 ("4 zoomed intrinsic ignores the zoomed best", "cpp_mujoco/affordance/score.py",
  "better = on & (z > np.maximum(previous, s)) & (z > self.zoom_best)", "better = on & (z > np.maximum(previous, s))",
  ["tests/affordance/test_affordance_score.py"]),
 ("5 CPP gate on the score's spread", "cpp_mujoco/cpp/regulator.py",
  'jump_gate_spread: Literal["step", "score"] = "step"', 'jump_gate_spread: Literal["step", "score"] = "score"',
  ["tests/cpp/test_cpp_jump_rate.py"]),
 ("6 CPP imagines at theta_t", "cpp_mujoco/ls_imagine/parts.py",
  "                            ls.jump_threshold, ls.jump_prob)\n        m = source.shape[0]",
  "                            data['theta'].reshape(-1)[source] if 'theta' in data else ls.jump_threshold, ls.jump_prob)\n        m = source.shape[0]",
  ["tests/cpp/test_cpp_agent.py"]),
 ("7 dreamerv3 with the intrinsic reward by default", "cpp_mujoco/training/config.py",
  "if settings.get(key) is True}", "if settings.get(key, not env.is_dmc)}",
  ["tests/training/test_training_config.py"]),
 ("8 deterministic jumps", "cpp_mujoco/ls_imagine/mixed_imagination.py",
  "return (indicator > threshold) & (torch.rand_like(indicator) < jump_prob)", "return indicator > threshold",
  ["tests/ls_imagine/test_ls_mixed_imagination.py"]),
 ("8 no zoomed starts", "cpp_mujoco/ls_imagine/parts.py",
  "zoomed = wm.last_zoomed if ls.zoomed_starts else None", "zoomed = None",
  ["tests/ls_imagine/test_ls_mixed_imagination.py"]),
 ("8 no branches", "cpp_mujoco/ls_imagine/parts.py",
  "        if ls.branch_sequences:", "        if False:",
  ["tests/ls_imagine/test_ls_mixed_imagination.py"]),
]

def fresh():
    if DST.exists():
        shutil.rmtree(DST)
    shutil.copytree(SRC, DST, ignore=shutil.ignore_patterns(".venv", ".git", "__pycache__", "runs"))

def run(tests):
    env = dict(os.environ, PYTHONPATH=str(DST), MUJOCO_GL="egl", OMP_NUM_THREADS="1")
    r = subprocess.run([PY, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests], cwd=DST, env=env,
                       capture_output=True, text=True)
    return r.returncode, (r.stdout.strip().splitlines() or [""])[-1]

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=None, help="write OUT.json and OUT.md; default: print only")
    args = parser.parse_args()
    fresh()
    clean_rc, _ = run(sorted({t for m in MUTATIONS for t in m[4]}))
    print(f"unmutated copy: tests {'pass' if clean_rc == 0 else 'FAIL'}", flush=True)
    rows = []
    for name, path, old, new, tests in MUTATIONS:
        fresh()
        p = DST / path
        text = p.read_text()
        assert text.count(old) == 1, f"{name}: the planted line no longer matches {path}"
        p.write_text(text.replace(old, new))
        rc, _ = run(tests)
        rows.append({"mutation": name, "file": path, "tests": tests, "caught": rc != 0})
        print(f"{'caught' if rc else 'MISSED'} | {name}", flush=True)
    shutil.rmtree(DST.parent)
    caught = sum(r["caught"] for r in rows)
    md = ["# Planted bugs", "", f"Command: `{command_line('planted_bugs.py', None, env='')}`", "",
          f"Unmutated copy: the tests {'pass' if clean_rc == 0 else 'FAIL'}. Caught: {caught} of {len(rows)}.", "",
          "| finding | mutation | file | tests | caught |", "|---|---|---|---|---|"]
    md += [f"| {r['mutation'].split()[0]} | {r['mutation'].split(' ', 1)[1]} | `{r['file']}` | "
           + ", ".join(f"`{t}`" for t in r["tests"]) + f" | {'yes' if r['caught'] else 'NO'} |" for r in rows]
    write_report(args.out, {"command": command_line("planted_bugs.py", None, env=""), "clean_pass": clean_rc == 0,
                            "rows": rows}, "\n".join(md) + "\n")
    if clean_rc != 0 or caught < len(rows):
        sys.exit(1)


if __name__ == "__main__":
    main()
