"""The learning benchmark: agent x task x seed training runs at a fixed budget, scheduled on Ray.

    MUJOCO_GL=egl python benchmarks/learning.py \
        --tasks HarvestLog-v0 ShearSheep-v0 --agents dreamerv3 ls_imagine cpp --seeds 0 1 --steps 20000 \
        --out benchmarks/results/learning
    python benchmarks/learning.py ... --address auto        # join a running cluster (`ray start --head`)

Every job is one `cpp-mujoco train` process (the `cpu` recipe unless `-- --preset ...`), run by a
Ray task that holds `--cpus-per-job` CPUs; Ray decides where and when each runs. A job's run
directory is `<runs>/<task>-<agent>-<seed>`, so rerunning the same sweep resumes every unfinished
run from its last checkpoint and skips finished ones (`train` itself does that), and a job whose
process dies is retried once by Ray, resuming the same way.

When all jobs are done the results are collected into `--out` (the committed ones:
`benchmarks/results/learning`; without it, into `<runs>/collected`, outside the repository unless
`--runs` is inside it): each run's config.json, eval.json and metrics.jsonl (not its
checkpoints), and eval-sample.json / eval-task[-sample].json where
`cpp-mujoco eval --mode sample` / `--task-defaults` wrote them, under `runs/`; Tables 2-4 and
learning curves built by `cpp-mujoco table` under `tables/` (and from the evaluations on the task
itself under `tables_on_task/`, where there are any); the uniform random policy evaluated on
the same held-out seeds (`random.json`: on each run's env, and on the task itself where a run was
played there); and `learning.json` / `learning.md` (per run: eval success, steps to success, the
training episodes' successes, training throughput, wall time; the exact command).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

REPO = Path(__file__).resolve().parents[1]
COPIED = ("config.json", "eval.json", "metrics.jsonl")
# Copied too where they exist, each with a table column: `cpp-mujoco eval --mode sample` (the
# sampled policy) and `--task-defaults` (a variant's run played on the task itself), as
# `eval_path(run, mode, task_defaults)` names them.
EXTRA_EVALS = {"sampled": (("sample", False), "sampled policy"),
               "on_task": (("mode", True), "on the task itself"),
               "on_task_sampled": (("sample", True), "on the task itself, sampled")}
SUMMARY = ("success_rate", "steps_to_success", "return")
ENV_OVERRIDES = ("level", "spawn_distance", "max_episode_steps")  # env-section fields that change the task's env


@dataclass(frozen=True)
class Job:
    task: str
    agent: str
    seed: int
    steps: int
    logdir: str
    extra: tuple[str, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return Path(self.logdir).name

    def train_args(self) -> list[str]:
        return ["train", "--task", self.task, "--agent", self.agent, "--seed", str(self.seed),
                "--steps", str(self.steps), "--logdir", self.logdir, "--no-progress", *self.extra]


def job_args(extra: list[str], task: str, agent: str, seed: int) -> tuple[str, ...]:
    """The extra train arguments of one job: `{task}`, `{agent}` and `{seed}` filled in (e.g. a
    curriculum stage's `--set run.init_from=runs/near/{task}-{agent}-{seed}`)."""
    fields = {"{task}": task, "{agent}": agent, "{seed}": str(seed)}
    out = []
    for arg in extra:
        for key, value in fields.items():
            arg = arg.replace(key, value)
        out.append(arg)
    return tuple(out)


def make_jobs(tasks: list[str], agents: list[str], seeds: list[int], steps: int, runs: Path,
              extra: list[str]) -> list[Job]:
    # Seed-major order: Ray starts jobs in submission order, so a sweep cut short still has one
    # seed of every (task, agent) cell before any second seed.
    return [Job(task, agent, seed, steps, str(runs / f"{task}-{agent}-{seed}"), job_args(extra, task, agent, seed))
            for seed in seeds for task in tasks for agent in agents]


def run_cli(args: list[str], threads: int, log_path: Path, name: str) -> None:
    """Run `cpp-mujoco ARGS` in a child process with `threads` torch threads, appending its output
    to `log_path`; raises (with the log's tail) if it fails."""
    # The job runs this checkout's code (PYTHONPATH), whatever copy of cpp_mujoco is installed.
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS=str(threads),
               PYTHONPATH=os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))
    with open(log_path, "a") as log:
        proc = subprocess.run([sys.executable, "-m", "cpp_mujoco.cli", *args], cwd=REPO, env=env, stdout=log,
                              stderr=subprocess.STDOUT)
    if proc.returncode != 0:
        tail = Path(log_path).read_text()[-2000:]
        raise RuntimeError(f"job {name} exited with {proc.returncode}; log tail:\n{tail}")


def run_job(job: Job, threads: int) -> dict:
    """Run (or resume) one training job to completion in a child process; raises if it fails so
    that Ray retries it (the retry resumes from the job's last checkpoint)."""
    logdir = Path(job.logdir)
    logdir.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    run_cli([*job.train_args(), "--threads", str(threads)], threads, logdir / "train.log", job.name)
    report = json.loads((logdir / "eval.json").read_text())
    return {"job": asdict(job), "seconds": time.time() - t0, "eval": {k: report[k] for k in SUMMARY}}


def run_sweep(jobs: list[Job], address: str | None, cpus_per_job: float, num_cpus: int | None,
              threads: int, work: Callable[[Job, int], dict] = run_job,
              on_done: Callable[[dict], None] | None = None) -> list[dict]:
    """Submit every job as a Ray task running `work(job, threads)` (default: `run_job`; a result
    holds the job, its "seconds" and its "eval" summary) and wait for all of them, printing each
    and handing it to `on_done` as it finishes."""
    import ray

    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        # Ray starts worker processes at nice 15 (background work beside a driver); here the jobs
        # are the work, so a local Ray runs them at normal priority.
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=cpus_per_job, max_retries=1, retry_exceptions=True)(work)
        pending = {remote.remote(job, threads): job for job in jobs}
        results = []
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            pending.pop(done[0])
            results.append(ray.get(done[0]))
            report_done(results[-1], len(results), len(jobs), on_done)
        return results
    finally:
        ray.shutdown()


def report_done(result: dict, done: int, total: int, on_done: Callable[[dict], None] | None = None) -> None:
    """Print a finished job's line and hand its result to `on_done`."""
    name = Path(result["job"]["logdir"]).name
    print(f"[{done}/{total}] {name}: success {result['eval']['success_rate']:.0f}% "
          f"in {result['seconds'] / 60:.1f} min", flush=True)
    if on_done is not None:
        on_done(result)


class RandomAgent:
    """The uniform random policy with the agents' `policy` interface (for run_episodes): no
    conditioner, no step inputs beyond the observation, nothing recorded."""

    conditioner = None
    inputs: tuple[str, ...] = ()
    fields: dict = {}

    def __init__(self, num_actions: int, seed: int):
        self.n, self.rng = num_actions, np.random.default_rng(seed)

    def policy(self, obs, state=None, mode="mode", predict=False, generator=None):
        return self.rng.integers(self.n, size=len(obs["is_first"])), state, {}


def env_variant(config: dict) -> dict:
    """The env overrides in a run's saved config that make its task differ from the benchmark's."""
    return {k: config["env"][k] for k in ENV_OVERRIDES if config["env"].get(k) is not None}


def overrides(row: dict) -> str:
    """A result row's env overrides for a table cell ("-": the benchmark's task)."""
    return ", ".join(f"{k}={row[k]}" for k in ENV_OVERRIDES if k in row) or "-"


def random_baseline(config: dict, episodes: int) -> dict:
    """The random policy on the env a run was trained and evaluated on (its saved config: the task
    and any spawn or time-limit override), over the same held-out seeds."""
    from cpp_mujoco.training.config import TrainConfig
    from cpp_mujoco.training.envs import eval_seeds, make_task_env, space_of
    from cpp_mujoco.training.episodes import run_episodes, summarize

    cfg = TrainConfig.from_dict(config)
    n = space_of(cfg)[1].n
    results = run_episodes(RandomAgent(n, seed=0), lambda: make_task_env(cfg), eval_seeds(episodes))
    return {"task": cfg.env.task, **env_variant(config), **summarize(results), "per_episode": results}


def collect(jobs: list[Job], results: list[dict], out: Path, command: str, random_episodes: int) -> str:
    from cpp_mujoco.evaluation.evaluate import eval_path
    from cpp_mujoco.evaluation.tables import build_tables
    from cpp_mujoco.training.logging import training_successes, training_throughput

    runs_out = out / "runs"
    rows, configs = [], {}
    for job in jobs:
        dst = runs_out / job.name
        dst.mkdir(parents=True, exist_ok=True)
        for name in COPIED:
            shutil.copy2(Path(job.logdir) / name, dst / name)
        extra_fields = {}   # per optional evaluation: success rate and episodes, None where not run
        for key, (how, _) in EXTRA_EVALS.items():
            ev, src = None, eval_path(job.logdir, *how)
            if src.exists():
                shutil.copy2(src, dst / src.name)
                ev = json.loads((dst / src.name).read_text())
            extra_fields[f"{key}_success_rate"] = ev and ev["success_rate"]
            extra_fields[f"{key}_episodes"] = ev and ev["protocol"]["episodes"]
        config = json.loads((dst / "config.json").read_text())
        evaluation = json.loads((dst / "eval.json").read_text())
        seconds = next((r["seconds"] for r in results if r["job"]["logdir"] == job.logdir), None)
        variant = env_variant(config)
        configs.setdefault(json.dumps([config["env"]["task"], variant], sort_keys=True), config)
        rows.append({"run": job.name, "task": config["env"]["task"], **variant, "agent": job.agent, "seed": job.seed,
                     "env_steps": evaluation["env_steps"], "eval_episodes": evaluation["protocol"]["episodes"],
                     **{k: evaluation[k] for k in SUMMARY},
                     **extra_fields,
                     **training_successes(dst / "metrics.jsonl"),
                     **training_throughput(dst / "metrics.jsonl", config["run"]["prefill"]), "job_seconds": seconds,
                     "init_from": config["run"]["init_from"]})
    # Episodes played on the task itself (eval-task*.json) get the random policy there as reference.
    on_task = [r[f"{key}_episodes"] or 0 for r in rows for key in ("on_task", "on_task_sampled")]
    if any(on_task):
        for config in list(configs.values()):
            plain = {**config, "env": {**config["env"], **{k: None for k in ENV_OVERRIDES}}}
            configs.setdefault(json.dumps([plain["env"]["task"], {}], sort_keys=True), plain)
    episodes = max([r["eval_episodes"] for r in rows] + on_task) if random_episodes < 0 else random_episodes
    baselines = [random_baseline(configs[key], episodes) for key in sorted(configs)]
    (out / "random.json").write_text(json.dumps(baselines, indent=2))
    source = f"Command: `{command}`"
    variants = sorted({overrides(r) for r in rows} - {"-"})
    if variants:  # Tables 2-4 name tasks, not variants: say that these cells are not the benchmark's
        source += f". **Not the benchmark tasks**: runs with env overrides {'; '.join(variants)}"
    if any(r["init_from"] for r in rows):  # nor the benchmark's from-scratch protocol
        source += ". **Curriculum runs**: agents initialised from other runs (learning.md names them)"
    tables = build_tables([runs_out], out / "tables", source=source)
    played_on_task = any(r["on_task_episodes"] for r in rows)
    if played_on_task:  # a curriculum's cells on the task it trains for
        tables += build_tables([runs_out], out / "tables_on_task", source=source, task_defaults=True)
    (out / "learning.json").write_text(json.dumps({"command": command, "runs": rows,
                                                   "random": [{k: v for k, v in b.items() if k != "per_episode"}
                                                              for b in baselines]}, indent=2))
    md = [f"# Learning benchmark\n\nCommand: `{command}`\n",
          "| run | env overrides | env steps | eval episodes | success (%) | steps to success | return | "
          + "".join(f"{header}: success (%) / episodes | " for _, header in EXTRA_EVALS.values())
          + "training episodes: successes / all | env steps/s | updates/s | wall (min) | initialised from |",
          "|---|---|---|---|---|---|---|" + "---|" * len(EXTRA_EVALS) + "---|---|---|---|---|"]
    for r in rows:
        wall = f"{r['job_seconds'] / 60:.1f}" if r["job_seconds"] else "-"
        extra_cells = "".join("- | " if r[f"{key}_episodes"] is None else
                              f"{r[f'{key}_success_rate']:.1f} / {r[f'{key}_episodes']} | " for key in EXTRA_EVALS)
        training = f"{r['training_successes']} / {r['training_episodes']}" if "training_episodes" in r else "-"
        md.append(f"| {r['run']} | {overrides(r)} | {r['env_steps']} | {r['eval_episodes']} | {r['success_rate']:.1f} | "
                  f"{r['steps_to_success']:.0f} | {r['return']:.3f} | {extra_cells}{training} | "
                  f"{r.get('env_steps_per_s', float('nan')):.2f} | "
                  f"{r.get('updates_per_s', float('nan')):.3f} | {wall} | {r['init_from'] or '-'} |")
    md += ["", "Uniform random policy on the same held-out seeds (and the runs' env overrides, if any):", "",
           "| task | env overrides | episodes | success (%) | steps to success |", "|---|---|---|---|---|"]
    md += [f"| {b['task']} | {overrides(b)} | {b['episodes']} | "
           f"{b['success_rate']:.1f} | {b['steps_to_success']:.0f} |" for b in baselines]
    md += ["", "Tables 2-4 and learning curves: [tables/tables.md](tables/tables.md)", ""]
    if played_on_task:
        md += ["The same tables from the evaluations on the task itself: "
               "[tables_on_task/tables.md](tables_on_task/tables.md)", ""]
    (out / "learning.md").write_text("\n".join(md))
    return "\n".join(md) + "\n" + tables


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["HarvestLog-v0", "ShearSheep-v0"])
    p.add_argument("--agents", nargs="+", default=["dreamerv3", "ls_imagine", "cpp"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--steps", type=int, default=20_000, help="env steps per run (the budget)")
    p.add_argument("--runs", default="runs/learning", help="directory of the run directories")
    p.add_argument("--out", default=None,
                   help="the folder the results are collected into (the committed ones: benchmarks/results/learning); "
                        "default: <runs>/collected")
    p.add_argument("--address", default=None, help="Ray cluster to join ('auto' or host:port); default: a local Ray")
    p.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    p.add_argument("--cpus-per-job", type=float, default=1.0)
    p.add_argument("--threads", type=int, default=1, help="torch threads per job")
    p.add_argument("--random-episodes", type=int, default=-1,
                   help="episodes of the random baseline per task (default: as many as the runs' evals)")
    p.add_argument("--collect-only", action="store_true", help="skip training; collect existing runs")
    p.add_argument("train_args", nargs="*", help="more `cpp-mujoco train` arguments, after --")
    args = p.parse_args(argv)
    runs = Path(args.runs).resolve()
    out = Path(args.out) if args.out else runs / "collected"   # the committed results change only when asked
    jobs = make_jobs(args.tasks, args.agents, args.seeds, args.steps, runs, args.train_args)
    results = [] if args.collect_only else run_sweep(jobs, args.address, args.cpus_per_job, args.num_cpus,
                                                     args.threads)
    command = "python benchmarks/learning.py " + " ".join(argv if argv is not None else sys.argv[1:])
    print(collect(jobs, results, out, command, args.random_episodes))
    if args.out is None:
        print(f"collected into {out} (--out writes them elsewhere, e.g. benchmarks/results/learning)")


if __name__ == "__main__":
    main()
