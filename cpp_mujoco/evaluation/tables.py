"""The paper's Tables 2-4 for our runs, and learning curves.

    cpp-mujoco table runs/* --out tables/

reads every run's config.json and eval.json (written by `train` at the end and by `cpp-mujoco
eval`), groups runs by (agent, task) and reports mean ± std over seeds (sample std; a cell of
one run shows the mean alone). `--task-defaults` reads eval-task.json instead: a curriculum stage
trained on a variant of its task, played on the task itself (`cpp-mujoco eval RUN --task-defaults`):
  Table 2  success rate (%)                    rows DreamerV3, LS-Imagine, CPP (Ours)
  Table 3  average steps to first success      same rows, failures count as the task's max steps
  Table 4  ablations, success rate (%)         rows Full CPP, w/o PACC, w/o DMIS, w/o UMPR
columns in the paper's order (Cut a tree, Obtain water, Obtain sand, Obtain wool, Mine iron
ore). Runs on other tasks (dm_control, ...) go to an extra table (return and success). Writes
tables.md, table2.csv, table3.csv, table4.csv (and other_tasks.csv) and learning_curves.png
(eval success rate and training return against env steps, mean ± std over seeds, from
metrics.jsonl).
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.evaluation.evaluate import eval_path
from cpp_mujoco.training.config import TrainConfig

TASKS = ["cpp_mujoco/HarvestLog-v0", "cpp_mujoco/HarvestWater-v0", "cpp_mujoco/HarvestSand-v0",
         "cpp_mujoco/ShearSheep-v0", "cpp_mujoco/MineIronOre-v0"]
TABLE2_COLUMNS = ["Cut a tree", "Obtain water", "Obtain sand", "Obtain wool", "Mine iron ore"]
TABLE3_COLUMNS = ["Cut tree", "Get water", "Get sand", "Get wool", "Mine iron"]
MAIN_ROWS, ABLATION_ROWS = REGISTRY.table_rows()   # (agent name, row title): Tables 2-3 and Table 4

# The paper's reported numbers (MineDojo), for reference with --paper: (mean, std or None).
PAPER = {
    "table2": {"VPT [1]": [6.97, 0.61, 12.99, 1.94, 0.00], "STEVE-1 [31]": [57.00, 6.00, 37.00, 3.00, 0.00],
               "DreamerV3 [16]": [53.33, 55.72, 59.88, 25.13, 16.79],
               "LS-Imagine [28]": ["88.33±3.21", "75.67±3.93", "57.33±4.69", "56.67±4.43", "10.66±1.51"],
               "CPP (Ours)": ["90.00±2.65", "80.33±3.79", "60.00±4.58", "69.33±6.04", "12.00±1.83"]},
    "table3": {"VPT [1]": [963.32, 987.65, 880.54, 987.49, "-"], "STEVE-1 [31]": [752.47, 989.07, 770.40, 992.36, "-"],
               "DreamerV3 [16]": [711.22, 628.79, 548.76, 841.14, 1789.06],
               "LS-Imagine [28]": ["363.27±28.45", "473.05±35.62", "612.27±42.18", "558.04±31.27", "1874.07±127.35"],
               "CPP (Ours)": ["340.48±22.13", "455.81±29.84", "567.84±38.76", "456.45±39.52", "1867.53±115.68"]},
    "table4": {"Full CPP": ["90.00±2.65", "80.33±3.79", "60.00±4.58", "69.33±6.04", "12.00±1.83"],
               "w/o PACC": ["84.33±4.16", "72.67±5.28", "54.33±6.12", "52.00±7.35", "7.33±3.21"],
               "w/o DMIS": ["86.67±3.51", "75.00±4.73", "57.67±5.46", "61.67±5.89", "8.67±3.06"],
               "w/o UMPR": ["87.33±3.28", "76.67±4.52", "55.00±5.83", "63.00±5.24", "9.33±2.94"]},
}


def find_runs(paths: list[str | Path]) -> list[Path]:
    """Run directories (holding config.json) among `paths` or one level below them."""
    runs = []
    for p in map(Path, paths):
        if (p / "config.json").exists():
            runs.append(p)
        elif p.is_dir():
            runs += sorted(q for q in p.iterdir() if (q / "config.json").exists())
    return sorted(set(runs))


def load_runs(paths: list[str | Path], task_defaults: bool = False) -> tuple[list[dict[str, Any]], list[str]]:
    """(evaluated runs, warnings). Each run: config, eval, path. The eval is the protocol's
    eval.json, or with `task_defaults` the run played on its task's own spawn and limit."""
    runs, warnings = [], []
    for run in find_runs(paths):
        try:
            cfg = TrainConfig.load(run / "config.json")
        except ValueError as e:
            warnings.append(f"{run}: {e}; skipped")
            continue
        report = eval_path(run, task_defaults=task_defaults)
        if not report.exists():
            how = " --task-defaults" if task_defaults else ""
            warnings.append(f"{run}: no {report.name} (run `cpp-mujoco eval {run}{how}`); skipped")
            continue
        runs.append({"path": run, "agent": REGISTRY.label(cfg.run.agent, cfg.recipes), "task": cfg.env.task, "eval": json.loads(report.read_text())})
    if not runs and not warnings:
        warnings.append(f"no run directories (with config.json) found in {', '.join(map(str, paths))}")
    return runs, warnings


def _stats(values: list[float]) -> tuple[float, float, int] | None:
    if not values:
        return None
    arr = np.asarray(values, float)
    return float(arr.mean()), float(arr.std(ddof=1)) if len(arr) > 1 else 0.0, len(arr)


def format_cell(stat: tuple[float, float, int] | None) -> str:
    if stat is None:
        return "-"
    mean, std, n = stat
    return f"{mean:.2f}" if n == 1 else f"{mean:.2f}±{std:.2f}"


def _group(runs: list[dict[str, Any]], metric: str) -> dict[tuple[str, str], list[float]]:
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for r in runs:
        out[(r["agent"], r["task"])].append(float(r["eval"][metric]))
    return out


def _markdown(title: str, header: list[str], rows: list[list[str]]) -> str:
    lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _write_csv(path: Path, first: str, columns: list[str], rows: list[tuple[str, list[Any]]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([first] + [f"{c} {s}" for c in columns for s in ("mean", "std", "n")])
        for name, stats in rows:
            cells = []
            for st in stats:
                cells += ["", "", 0] if st is None else [f"{st[0]:.4f}", f"{st[1]:.4f}", st[2]]
            w.writerow([name] + cells)


def table_stats(runs: list[dict[str, Any]], metric: str,
                row_defs: list[tuple[str, str]]) -> list[tuple[str, list[tuple[float, float, int] | None]]]:
    """Per row (agent, label) of `row_defs`: its label and, per task in TASKS, (mean, sample std, n)
    of `metric` over the runs' `eval` (None where the agent has no run on the task). A run is a
    dict with "agent", "task" and "eval" (load_runs' or any record of that shape)."""
    groups = _group(runs, metric)
    return [(label, [_stats(groups.get((agent, task), [])) for task in TASKS]) for agent, label in row_defs]


def _table(runs, metric, row_defs, columns, first: str, out: Path, csv_name: str) -> tuple[str, set[int]]:
    rows_csv = table_stats(runs, metric, row_defs)
    rows_md = [[label] + [format_cell(s) for s in stats] for label, stats in rows_csv]
    counts = {s[2] for _, stats in rows_csv for s in stats if s}
    _write_csv(out / csv_name, first, columns, rows_csv)
    lines = ["| " + " | ".join([first] + columns) + " |", "|" + "---|" * (len(columns) + 1)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows_md]), counts


def _seeds_note(counts: set[int]) -> str:
    if not counts:
        return "no runs"
    return f"{'/'.join(map(str, sorted(counts)))} run(s) per cell"


def run_curves(metrics: Path) -> dict[str, dict[int, float]] | None:
    """A run's learning curves from its metrics.jsonl: {"eval": {env step: eval success rate (%)},
    "train": {env step: training episode return}}; None without the file."""
    if not metrics.exists():
        return None
    ev, tr = {}, {}
    for line in metrics.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if row.get("kind") == "eval" and "eval/success_rate" in row:
            ev[row["step"]] = row["eval/success_rate"]
        if row.get("kind") == "train" and "episode/return" in row:
            tr[row["step"]] = row["episode/return"]
    return {"eval": ev, "train": tr}


def learning_curves(runs: list[dict[str, Any]], path: Path) -> Path | None:
    """Eval success rate and training episode return vs env steps, per task, one line per agent.
    A run's curves are its "curves" (run_curves' shape) where it carries them, else read from its
    path's metrics.jsonl."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series: dict[tuple[str, str], dict[str, list[dict[int, float]]]] = defaultdict(lambda: {"eval": [], "train": []})
    for r in runs:
        curves = r.get("curves") or run_curves(Path(r["path"]) / "metrics.jsonl")
        if curves is None:
            continue
        ev, tr = curves["eval"], curves["train"]
        key = (r["task"], r["agent"])
        series[key]["eval"].append(ev)
        series[key]["train"].append(tr)
    if not series:
        return None
    tasks = sorted({t for t, _ in series}, key=lambda t: (TASKS.index(t) if t in TASKS else 99, t))
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.4), squeeze=False)
    for j, task in enumerate(tasks):
        for agent in sorted({a for t, a in series if t == task}):
            for i, (kind, label) in enumerate((("eval", "eval success rate (%)"), ("train", "train episode return"))):
                ax = axes[i, j]
                per_seed = series[(task, agent)][kind]
                steps = sorted({s for d in per_seed for s in d})
                if not steps:
                    continue
                vals = [[d[s] for d in per_seed if s in d] for s in steps]
                mean = np.array([np.mean(v) for v in vals])
                std = np.array([np.std(v) for v in vals])
                ax.plot(steps, mean, marker="o" if len(steps) < 20 else None, ms=3,
                        label=f"{agent} (n={len(per_seed)})")
                ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
                ax.set_ylabel(label)
                ax.set_xlabel("env steps")
                ax.grid(alpha=0.3)
        axes[0, j].set_ylim(-3, 103)
        axes[0, j].set_title(task.replace("cpp_mujoco/", ""))
        axes[0, j].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def build_tables(paths: list[str | Path], out: str | Path = "tables", paper: bool = False,
                 source: str | None = None, task_defaults: bool = False) -> str:
    """Write tables.md, table{2,3,4}.csv, other_tasks.csv and learning_curves.png into `out`;
    return the Markdown. `task_defaults` tabulates the runs' evaluations on the task itself
    (eval-task.json) rather than the protocol's eval.json."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs, warnings = load_runs(paths, task_defaults)
    t2, c2 = _table(runs, "success_rate", MAIN_ROWS, TABLE2_COLUMNS, "Model", out, "table2.csv")
    t3, c3 = _table(runs, "steps_to_success", MAIN_ROWS, TABLE3_COLUMNS, "Model", out, "table3.csv")
    t4, c4 = _table(runs, "success_rate", ABLATION_ROWS, TABLE2_COLUMNS, "Model Variant", out, "table4.csv")
    parts = ["# Results", ""]
    if source:
        parts += [source, ""]
    episodes = sorted({r["eval"]["protocol"]["episodes"] for r in runs})
    steps = sorted({r["eval"]["env_steps"] for r in runs})
    played = (" Played on the task itself (its own spawn and step limit), whatever variant the runs trained "
              "on; the learning curves are the runs' own (evaluations and episodes on their training env)."
              if task_defaults else "")
    parts += [f"{len(runs)} evaluated runs; eval episodes per run: {episodes or '-'}; env steps per run: "
              f"{steps or '-'}. Protocol: actor mode, held-out seeds; steps to first success count a "
              f"failure as the task's max steps.{played}", ""]
    parts += [f"Table 2: Success rates (%) across tasks (mean ± std over seeds; {_seeds_note(c2)}).",
              "", t2, "",
              f"Table 3: Average steps to first success across tasks (mean ± std over seeds; {_seeds_note(c3)}).",
              "", t3, "",
              f"Table 4: Ablation results showing success rates (%) across tasks (mean ± std over seeds; "
              f"{_seeds_note(c4)}). \"PACC\": Phase-Adaptive Cognitive Controller. \"DMIS\": Dual-Memory "
              f"Integration System. \"UMPR\": Uncertainty-Modulated Prediction Regulator.",
              "", t4, ""]
    other = [r for r in runs if r["task"] not in TASKS]
    if other:
        ret, succ = _group(other, "return"), _group(other, "success_rate")
        keys = sorted(ret)
        rows = [[a, t, format_cell(_stats(ret[(a, t)])), format_cell(_stats(succ[(a, t)])), str(len(ret[(a, t)]))]
                for a, t in keys]
        parts += ["Other tasks (not in the paper): episode return and success rate (mean ± std over seeds).", "",
                  "| agent | task | return | success (%) | runs |", "|---|---|---|---|---|"]
        parts += ["| " + " | ".join(r) + " |" for r in rows] + [""]
        with open(out / "other_tasks.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["agent", "task", "return mean", "return std", "success mean", "success std", "n"])
            for a, t in keys:
                rs, ss = _stats(ret[(a, t)]), _stats(succ[(a, t)])
                w.writerow([a, t, f"{rs[0]:.4f}", f"{rs[1]:.4f}", f"{ss[0]:.4f}", f"{ss[1]:.4f}", rs[2]])
    if paper:
        for key, title, cols in (("table2", "Paper Table 2 (MineDojo, success %)", TABLE2_COLUMNS),
                                 ("table3", "Paper Table 3 (MineDojo, steps to first success)", TABLE3_COLUMNS),
                                 ("table4", "Paper Table 4 (MineDojo, ablations, success %)", TABLE2_COLUMNS)):
            rows = [[name] + [f"{v:.2f}" if isinstance(v, float) else str(v) for v in vals]
                    for name, vals in PAPER[key].items()]
            parts += [_markdown(title, ["Model Variant" if key == "table4" else "Model"] + cols, rows), ""]
    png = learning_curves(runs, out / "learning_curves.png")
    if png:
        parts += ["![learning curves](learning_curves.png)", ""]
    parts += [f"Runs: {', '.join(str(r['path']) for r in runs) or '-'}"]
    if warnings:
        parts += ["", "Warnings:"] + [f"- {w}" for w in warnings]
    text = "\n".join(parts) + "\n"
    (out / "tables.md").write_text(text)
    return text
