"""A campaign: the paper's comparison (Tables 2-4) as a grid of cells, run cell by cell, its state
the committed per-cell result files.

    python benchmarks/campaign.py run benchmarks/campaigns/baseline.yaml --max-cells 2
    python benchmarks/campaign.py run SPEC --address auto        # the whole grid on a Ray cluster
    python benchmarks/campaign.py report benchmarks/campaigns/baseline.yaml

A spec (YAML, benchmarks/campaigns/) names the grid and ONE recipe and evaluation for every cell:

    agents: [dreamerv3, ls_imagine, cpp]        # names cpp_mujoco.agents.REGISTRY knows
    tasks: [HarvestLog-v0, ShearSheep-v0]       # the cpp_mujoco tasks
    levels: [easy]                              # easy | medium | hard
    seeds: [0, 1, 2]
    recipe: {preset: cpu, configs: [], steps: 20000, set: {run.eval_every: 5000}}
    evaluation: {episodes: 100, seeds: test}    # the held-out split `cpp-mujoco eval` plays

A cell is (agent, task, level, seed), named `<agent>-<task>-<level>-s<seed>`. `run` trains every
cell that has no result file (seed-major, then level, task, agent: a grid cut short has seed 0
of every comparison first), each as one job of benchmarks/learning.py's Ray sweep holding
`--cpus-per-job` CPUs (`--in-process`: one after another in this process, without Ray): `cpp-mujoco
train` into `<runs>/<cell>` (a rerun resumes a killed cell from its last checkpoint, and skips
training a finished one), then `cpp-mujoco eval <run> --episodes E --seeds SPLIT` on the final
checkpoint (no checkpoint is picked on the test seeds). As each cell finishes, its result file
`benchmarks/results/campaigns/<spec>/<cell>.json` is written (see `cell_record`); commit these.

`report` builds report.md / report.json (and learning_curves_<level>.png) beside the cell files
from those files alone: per level Tables 2-4 (mean ± std over seeds) with the random and oracle
policies at the same level from benchmarks/results/levels.json (where it exists), steps to first
success, the modules' training statistics per agent and task, and the cost in core-hours.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import learning  # noqa: E402  (the Ray sweep and the train job)

REPO = learning.REPO
RESULTS = REPO / "benchmarks" / "results" / "campaigns"
LEVELS_FILE = REPO / "benchmarks" / "results" / "levels.json"
# Fields each cell sets itself: a spec's recipe may not override them.
CELL_KEYS = ("run.agent", "run.seed", "run.steps", "run.logdir", "env.task", "env.level")
SPEC_KEYS = ("name", "agents", "tasks", "levels", "seeds", "recipe", "evaluation")


@dataclass(frozen=True)
class Recipe:
    """The one training recipe of every cell of a grid."""

    preset: str = "cpu"                          # the base recipe (cpp_mujoco/recipes/<preset>.yaml); not "auto"
    configs: tuple[str, ...] = ()                # more named recipes, in order
    steps: int = 20_000                          # env steps per cell
    set: dict[str, Any] = field(default_factory=dict)   # dotted config overrides (`train --set`)

    def train_args(self, level: str) -> tuple[str, ...]:
        args = ["--preset", self.preset, *(["--configs", *self.configs] if self.configs else [])]
        for key, value in [*self.set.items(), ("env.level", level)]:
            args += ["--set", f"{key}={value if isinstance(value, str) else json.dumps(value)}"]
        return tuple(args)


@dataclass(frozen=True)
class Evaluation:
    """The evaluation of every cell's final checkpoint."""

    episodes: int = 100                          # held-out episodes per cell
    seeds: str = "test"                          # the seed split (cpp_mujoco.training.envs.SEED_SPLITS)


@dataclass(frozen=True)
class Cell:
    agent: str
    task: str                                    # short name, e.g. HarvestLog-v0
    level: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.agent}-{self.task}-{self.level}-s{self.seed}"


@dataclass(frozen=True)
class Spec:
    name: str                                    # the results folder: benchmarks/results/campaigns/<name>
    agents: tuple[str, ...]
    tasks: tuple[str, ...]
    levels: tuple[str, ...]
    seeds: tuple[int, ...]
    recipe: Recipe
    evaluation: Evaluation

    def cells(self) -> list[Cell]:
        return [Cell(agent, task, level, seed) for seed in self.seeds for level in self.levels
                for task in self.tasks for agent in self.agents]


@dataclass(frozen=True)
class CellJob:
    """What a worker needs for one cell: the training job and the evaluation."""

    cell: Cell
    job: learning.Job
    evaluation: Evaluation
    cpus: float
    spec_set: dict[str, Any]

    @property
    def name(self) -> str:
        return self.cell.name


def _choices(what: str, given: list, valid: tuple) -> None:
    bad = [v for v in given if v not in valid]
    if bad:
        raise ValueError(f"unknown {what} {', '.join(map(repr, bad))}; valid {what}s: {', '.join(map(str, valid))}")


def _list(data: dict, key: str, path: Path) -> list:
    value = data.get(key)
    if not isinstance(value, list) or not value:
        raise ValueError(f"{path}: '{key}' must be a non-empty list, got {value!r}")
    if len(set(map(str, value))) != len(value):
        raise ValueError(f"{path}: '{key}' lists a value twice: {value}")
    return value


def load_spec(path: str | Path) -> Spec:
    """The validated grid spec at `path`; ValueError naming the valid choices for a bad agent, task,
    level, recipe or seed split, and the config error for a bad override."""
    from cpp_mujoco.envs.registration import specs
    from cpp_mujoco.envs.spec import LEVELS
    from cpp_mujoco.agents import REGISTRY
    from cpp_mujoco.training.config import recipe_names, resolve
    from cpp_mujoco.training.envs import SEED_SPLITS

    path = Path(path)
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a spec is a mapping with keys {', '.join(SPEC_KEYS)}")
    _choices("spec key", list(data), SPEC_KEYS)
    tasks = tuple(t.split("/")[-1] for t in specs())
    agents, task_list, levels = _list(data, "agents", path), _list(data, "tasks", path), _list(data, "levels", path)
    _choices("agent", agents, REGISTRY.names())
    _choices("task", [t.split("/")[-1] for t in task_list], tasks)
    _choices("level", levels, LEVELS)
    seeds = _list(data, "seeds", path)
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ValueError(f"{path}: seeds must be integers >= 0, got {seeds}")
    raw = data.get("recipe") or {}
    _choices("recipe key", list(raw), tuple(f.name for f in fields(Recipe)))
    recipe = Recipe(preset=raw.get("preset", Recipe.preset), configs=tuple(raw.get("configs") or ()),
                    steps=int(raw.get("steps", Recipe.steps)), set=dict(raw.get("set") or {}))
    if recipe.preset == "auto":
        raise ValueError(f"{path}: recipe.preset 'auto' would give a CPU cell and a GPU cell different recipes; "
                         f"name one (cpu, paper, ...)")
    _choices("recipe", [recipe.preset, *recipe.configs], tuple(n for n in recipe_names() if n != "auto"))
    if recipe.steps <= 0:
        raise ValueError(f"{path}: recipe.steps must be > 0, got {recipe.steps}")
    owned = sorted(set(recipe.set) & set(CELL_KEYS))
    if owned:
        raise ValueError(f"{path}: recipe.set may not set {', '.join(owned)}: each cell sets {', '.join(CELL_KEYS)}")
    raw_eval = data.get("evaluation") or {}
    _choices("evaluation key", list(raw_eval), ("episodes", "seeds"))
    evaluation = Evaluation(episodes=int(raw_eval.get("episodes", Evaluation.episodes)),
                            seeds=raw_eval.get("seeds", Evaluation.seeds))
    if evaluation.episodes <= 0:
        raise ValueError(f"{path}: evaluation.episodes must be > 0, got {evaluation.episodes}")
    _choices("seed split", [evaluation.seeds], tuple(SEED_SPLITS))
    spec = Spec(name=str(data.get("name", path.stem)), agents=tuple(agents),
                tasks=tuple(t.split("/")[-1] for t in task_list), levels=tuple(levels), seeds=tuple(seeds),
                recipe=recipe, evaluation=evaluation)
    # Every (agent, task, level) resolves: the overrides' keys and types, the level on the task.
    for agent in spec.agents:
        for task in spec.tasks:
            for level in spec.levels:
                try:
                    resolve({**recipe.set, "run.agent": agent, "env.task": task, "env.level": level},
                            [recipe.preset, *recipe.configs])
                except ValueError as e:
                    raise ValueError(f"{path}: {agent} on {task} at level {level}: {e}") from None
    return spec


def cell_jobs(spec: Spec, runs: Path, cpus: float, cells: list[Cell] | None = None) -> list[CellJob]:
    """The jobs of `cells` (default: all of the spec's), each run directory `<runs>/<cell>`."""
    return [CellJob(cell, learning.Job(cell.task, cell.agent, cell.seed, spec.recipe.steps, str(runs / cell.name),
                                       spec.recipe.train_args(cell.level)), spec.evaluation, cpus, spec.recipe.set)
            for cell in (spec.cells() if cells is None else cells)]


# -- one cell -----------------------------------------------------------------------------------
def code_version() -> dict[str, Any]:
    """This checkout's commit and whether tracked files differ from it."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, check=True).stdout.strip()

    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}


def _weighted_mean(rows: list[dict], key: str) -> float | None:
    """The mean of a per-window metric over the training rows that log it, each weighted by the env
    steps of its window (since the previous training row)."""
    total = weight = 0.0
    prev = 0
    for row in rows:
        if key in row:
            total += row[key] * (row["step"] - prev)
            weight += row["step"] - prev
        prev = row["step"]
    return total / weight if weight else None


def module_stats(agent: str, rows: list[dict], config: dict) -> dict[str, Any]:
    """What the agent's modules did in training, from its metrics.jsonl rows (training rows; each a
    window of env steps): for LS-Imagine and the CPP agents the jump labels per 1,000 env steps and
    the long-term branch's share of world-model rows (train/long/fraction); for the CPP agents also
    PACC's phase against the env's phase_gt (agreement rate, both phase shares), UMPR's θ_t
    quantiles (the windows' percentiles, step-weighted means), Eq. 12 jump decisions (the zooms
    that may become labels) per 1,000 steps and DMIS's episodic memory fill at the end (size /
    capacity). None: not logged."""
    from cpp_mujoco.agents import REGISTRY
    from cpp_mujoco.envs.spec import PHASES

    def mean(key: str, scale: float = 1.0) -> float | None:
        value = _weighted_mean(rows, key)
        return None if value is None else value * scale

    sections = REGISTRY.resolve(agent)[0].sections
    if "ls_imagine" not in sections:
        return {}
    out: dict[str, Any] = {"jump_labels_per_1k": mean("affordance/jump_frac", 1000.0),
                           "long_fraction": mean("train/long/fraction")}
    if "cpp" in sections:
        memory = [r["cpp/memory_size"] for r in rows if "cpp/memory_size" in r]
        capacity = config["cpp"]["memory"]["episodic_capacity"]
        out.update({"phase_agreement": mean("cpp/phase_agreement"),
                    "phase_share": {p: mean(f"cpp/phase_{p}") for p in PHASES},
                    "phase_gt_share": {p: mean(f"cpp/phase_gt_{p}") for p in PHASES},
                    "theta_quantiles": {q: mean(f"cpp/theta_{q}") for q in ("q10", "q50", "q90")},
                    "jump_decisions_per_1k": mean("cpp/jump_frac", 1000.0),
                    "memory_fill": memory[-1] / capacity if memory else None})
    return out


def cell_record(job: CellJob, seconds: float, version: dict[str, Any]) -> dict[str, Any]:
    """A finished cell's result file: the evaluation (eval.json), the run's size (env steps,
    updates), its cost (wall time of this job x its CPUs; a killed earlier attempt's time is not
    included), the code version, the resolved config's recipe, the modules' statistics and the
    learning curves (periodic eval success and training return against env steps)."""
    from cpp_mujoco.evaluation.tables import run_curves
    from cpp_mujoco.training.logging import metrics_rows

    logdir = Path(job.job.logdir)
    ev = json.loads((logdir / "eval.json").read_text())
    config = json.loads((logdir / "config.json").read_text())
    train_rows = [r for r in metrics_rows(logdir / "metrics.jsonl") if r.get("kind") == "train"]
    curves = run_curves(logdir / "metrics.jsonl")
    cell = job.cell
    return {"cell": cell.name, **asdict(cell), "task_id": config["env"]["task"],
            "success_rate": ev["success_rate"], "steps_to_success": ev["steps_to_success"], "return": ev["return"],
            "eval": {"episodes": ev["protocol"]["episodes"], "split": ev["protocol"]["split"],
                     "max_steps": ev["protocol"]["max_steps"], "checkpoint": Path(ev["checkpoint"]).name},
            "env_steps": ev["env_steps"],
            "updates": next((r["counters/updates"] for r in reversed(train_rows) if "counters/updates" in r), 0),
            "wall_s": seconds, "cpus": job.cpus, "core_hours": seconds * job.cpus / 3600.0,
            "code": version, "recipe": {"recipes": config["recipes"], "steps": config["run"]["steps"],
                                        "set": job.spec_set},
            "modules": module_stats(cell.agent, train_rows, config),
            "curves": {k: sorted([int(s), v] for s, v in c.items()) for k, c in curves.items()}}


def run_cell(job: CellJob, threads: int) -> dict[str, Any]:
    """Train (or resume) one cell, evaluate its final checkpoint, and return learning.run_job's
    result with the cell's record under "cell"."""
    version = code_version()
    t0 = time.time()
    learning.run_job(job.job, threads)
    logdir = Path(job.job.logdir)
    learning.run_cli(["eval", str(logdir), "--episodes", str(job.evaluation.episodes), "--seeds", job.evaluation.seeds],
                     threads, logdir / "eval.log", job.name)
    record = cell_record(job, time.time() - t0, version)
    return {"job": asdict(job.job), "seconds": record["wall_s"],
            "eval": {k: record[k] for k in learning.SUMMARY}, "cell": record}


def write_cell(out: Path, record: dict[str, Any]) -> Path:
    """Write a cell's result file `<out>/<cell>.json` (atomically); returns its path."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{record['cell']}.json"
    tmp = path.with_suffix(".tmp")
    # One top-level field a line: readable, and the curves stay a line each.
    tmp.write_text("{\n" + ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in record.items()) + "\n}\n")
    tmp.replace(path)   # a killed campaign leaves no half-written cell
    return path


def run(spec_path: str | Path, runs: str | Path | None = None, results: str | Path = RESULTS,
        address: str | None = None, num_cpus: int | None = None, cpus_per_job: float = 1.0, threads: int = 1,
        max_cells: int | None = None, in_process: bool = False) -> list[Path]:
    """Run the spec's cells that have no result file in `results/<spec>` (at most `max_cells` of
    them), on Ray or `in_process`; returns the result files written."""
    spec = load_spec(spec_path)
    out = Path(results) / spec.name
    runs = Path(runs) if runs else REPO / "runs" / "campaigns" / spec.name
    cells = spec.cells()
    todo = [c for c in cells if not (out / f"{c.name}.json").exists()]
    print(f"{spec.name}: {len(cells) - len(todo)} of {len(cells)} cells have results in {out}; "
          f"{len(todo)} to run" + (f", this time at most {max_cells}" if max_cells else ""), flush=True)
    jobs = cell_jobs(spec, runs.resolve(), cpus_per_job, todo[:max_cells] if max_cells else todo)
    written: list[Path] = []

    def on_done(result: dict) -> None:
        written.append(write_cell(out, result["cell"]))

    if in_process:
        for i, job in enumerate(jobs, 1):
            learning.report_done(run_cell(job, threads), i, len(jobs), on_done)
    elif jobs:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError('the cells run on Ray (pip install -e ".[bench]"), '
                             'or without it with --in-process') from None
        learning.run_sweep(jobs, address, cpus_per_job, num_cpus, threads, work=run_cell, on_done=on_done)
    return written


# -- the report ---------------------------------------------------------------------------------
def load_cells(spec: Spec, results: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """(the spec's cell records found in `results`, the names of its cells without one)."""
    records, missing = [], []
    for cell in spec.cells():
        path = results / f"{cell.name}.json"
        if path.exists():
            records.append(json.loads(path.read_text()))
        else:
            missing.append(cell.name)
    return records, missing


def reference_rows(levels_file: Path, level: str) -> dict[str, dict[str, dict[str, Any]]]:
    """{policy: {task id: its levels.json row at `level`}} for the random and oracle policies."""
    if not levels_file.exists():
        return {}
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for row in json.loads(levels_file.read_text()):
        if row.get("level") == level and row.get("policy") in ("random", "oracle"):
            out.setdefault(row["policy"], {})[row["task"]] = row
    return out


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, dict):
        return " / ".join(_fmt(v, digits) for v in value.values())
    return f"{value:.{digits}f}"


def _stat_dict(stat: tuple[float, float, int] | None) -> dict[str, float] | None:
    return None if stat is None else {"mean": stat[0], "std": stat[1], "n": stat[2]}


def _seed_mean(values: list[Any]) -> Any:
    """The mean over seeds of a module statistic (a number, a dict of numbers, or None)."""
    values = [v for v in values if v is not None]
    if not values:
        return None
    if isinstance(values[0], dict):
        return {k: _seed_mean([v.get(k) for v in values]) for k in values[0]}
    return float(np.mean(values))


MODULE_COLUMNS = [("jump_labels_per_1k", "jump labels / 1k steps"), ("long_fraction", "long fraction"),
                  ("phase_agreement", "PACC phase = phase_gt"),
                  ("phase_share", "φ share explore / approach / complete"),
                  ("phase_gt_share", "phase_gt share explore / approach / complete"),
                  ("theta_quantiles", "θ_t q10 / q50 / q90"), ("jump_decisions_per_1k", "Eq. 12 decisions / 1k steps"),
                  ("memory_fill", "episodic memory fill")]


def report(spec_path: str | Path, results: str | Path = RESULTS, levels_file: str | Path = LEVELS_FILE) -> str:
    """Write report.md, report.json and learning_curves_<level>.png into `results/<spec>` from its
    cell files alone; returns the Markdown."""
    from cpp_mujoco.evaluation.tables import (ABLATION_ROWS, MAIN_ROWS, TABLE2_COLUMNS, TABLE3_COLUMNS, TASKS,
                                              format_cell, learning_curves, table_stats)

    spec = load_spec(spec_path)
    out = Path(results) / spec.name
    records, missing = load_cells(spec, out)
    code = sorted({(r["code"]["commit"][:10], r["code"]["dirty"]) for r in records})
    md = [f"# Campaign {spec.name}", "",
          f"Spec: `{Path(spec_path).name}`: agents {', '.join(spec.agents)}; tasks {', '.join(spec.tasks)}; levels "
          f"{', '.join(spec.levels)}; seeds {', '.join(map(str, spec.seeds))}. Recipe: {spec.recipe.preset}"
          f"{''.join('+' + c for c in spec.recipe.configs)}, {spec.recipe.steps} env steps, overrides "
          f"{json.dumps(spec.recipe.set) if spec.recipe.set else '-'}. Evaluation: the final checkpoint, "
          f"{spec.evaluation.episodes} episodes on the {spec.evaluation.seeds} seeds (actor mode).", "",
          f"{len(records)} of {len(records) + len(missing)} cells done. Code: "
          + (", ".join(f"{c}{' (dirty tree)' if d else ''}" for c, d in code) or "-") + ".", ""]
    summary: dict[str, Any] = {"spec": spec.name, "cells_done": len(records), "missing": missing, "levels": {}}
    for level in spec.levels:
        cells = [r for r in records if r["level"] == level]
        runs = [{"agent": r["agent"], "task": r["task_id"], "eval": r, "path": r["cell"],
                 "curves": {k: dict(map(tuple, v)) for k, v in r["curves"].items()}} for r in cells]
        refs = reference_rows(Path(levels_file), level)
        level_json: dict[str, Any] = {}
        md += [f"## Level {level}", ""]
        for key, title, metric, rows, columns, first in (
                ("table2", "Table 2: success rate (%)", "success_rate", MAIN_ROWS, TABLE2_COLUMNS, "Model"),
                ("table3", "Table 3: steps to first success (failures count as the episode limit)",
                 "steps_to_success", MAIN_ROWS, TABLE3_COLUMNS, "Model"),
                ("table4", "Table 4: ablations, success rate (%)", "success_rate", ABLATION_ROWS, TABLE2_COLUMNS,
                 "Model Variant")):
            stats = table_stats(runs, metric, rows)
            lines = ["| " + " | ".join([first] + columns) + " |", "|" + "---|" * (len(columns) + 1)]
            lines += ["| " + " | ".join([label] + [format_cell(s) for s in row]) + " |" for label, row in stats]
            ref_json = {}
            for policy, by_task in refs.items():
                values = [by_task.get(task) for task in TASKS]
                values = [None if v is None else 100.0 * v["success_rate"] if metric == "success_rate"
                          else v["mean_steps_failures_as_max"] for v in values]
                lines.append("| " + " | ".join([f"{policy} policy"] + [_fmt(v) for v in values]) + " |")
                ref_json[policy] = dict(zip(TASKS, values))
            md += [f"{title}, mean ± std over seeds.", "", *lines, ""]
            level_json[key] = {label: dict(zip(TASKS, map(_stat_dict, row))) for label, row in stats}
            level_json[key + "_reference"] = ref_json
        if refs:
            md += [f"Random and oracle policies: benchmarks/results/levels.json at level {level} (their own episode "
                   "limit and seeds; a cell with an `env.max_episode_steps` override plays a shorter limit).", ""]
        else:
            md += ["No random / oracle rows: benchmarks/results/levels.json is not there.", ""]
        modules: dict[str, Any] = {}
        for agent in spec.agents:
            for task in spec.tasks:
                stats = [r["modules"] for r in cells if r["agent"] == agent and r["task"] == task]
                if stats and stats[0]:
                    modules[f"{agent}/{task}"] = {k: _seed_mean([s.get(k) for s in stats]) for k in stats[0]}
        if modules:
            used = [(k, h) for k, h in MODULE_COLUMNS if any(k in m for m in modules.values())]
            md += ["Modules in training (mean over seeds; metrics.jsonl windows weighted by their env steps).", "",
                   "| agent / task | " + " | ".join(h for _, h in used) + " |", "|---|" + "---|" * len(used)]
            md += [f"| {name} | " + " | ".join(_fmt(m.get(k)) for k, _ in used) + " |" for name, m in modules.items()]
            md += [""]
        level_json["modules"] = modules
        if any(r["curves"].get("eval") for r in cells):
            png = learning_curves(runs, out / f"learning_curves_{level}.png")
            md += [f"![learning curves, level {level}]({png.name})", ""]
        summary["levels"][level] = level_json
    cost = {r["cell"]: r["core_hours"] for r in records}
    total = sum(cost.values())
    summary["cost"] = {"core_hours": cost, "total_core_hours": total}
    md += ["## Cost", "", f"{total:.3f} core-hours in all ({len(records)} cells; wall time x CPUs per cell).", "",
           "| cell | env steps | updates | wall (min) | CPUs | core-hours |", "|---|---|---|---|---|---|"]
    md += [f"| {r['cell']} | {r['env_steps']} | {r['updates']} | {r['wall_s'] / 60:.1f} | {r['cpus']:g} | "
           f"{r['core_hours']:.3f} |" for r in records]
    if missing:
        md += ["", f"Cells without results ({len(missing)}): {', '.join(missing)}"]
    text = "\n".join(md) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(text)
    (out / "report.json").write_text(json.dumps(summary, indent=1) + "\n")
    return text


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="train and evaluate the cells without a result file")
    r.add_argument("spec")
    r.add_argument("--runs", default=None, help="run directories (default: runs/campaigns/<spec>)")
    r.add_argument("--results", default=str(RESULTS), help="the cell files go to RESULTS/<spec>")
    r.add_argument("--max-cells", type=int, default=None, help="run at most N cells (what fits the sitting)")
    r.add_argument("--cpus-per-job", type=float, default=1.0, help="CPUs each cell holds (and is charged for)")
    r.add_argument("--threads", type=int, default=1, help="torch threads per cell")
    r.add_argument("--address", default=None, help="Ray cluster to join ('auto' or host:port); default: a local Ray")
    r.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    r.add_argument("--in-process", action="store_true", help="run the cells one after another here, without Ray")
    q = sub.add_parser("report", help="tables, module statistics and cost from the cell files")
    q.add_argument("spec")
    q.add_argument("--results", default=str(RESULTS))
    q.add_argument("--levels-file", default=str(LEVELS_FILE), help="random / oracle rows per level")
    args = p.parse_args(argv)
    try:
        if args.command == "run":
            if args.max_cells is not None and args.max_cells < 1:
                raise ValueError(f"--max-cells must be >= 1, got {args.max_cells}")
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            written = run(args.spec, args.runs, args.results, args.address, args.num_cpus, args.cpus_per_job,
                          args.threads, args.max_cells, args.in_process)
            print("\n".join(f"wrote {w}" for w in written) or "no cell to run")
        else:
            print(report(args.spec, args.results, args.levels_file))
    except ValueError as e:
        sys.exit(f"campaign.py: {e}")


if __name__ == "__main__":
    main()
