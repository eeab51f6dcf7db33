"""The ``cpp-mujoco`` command line: ``tasks | rollout | train | fork | eval | table | view | bench``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

DEFAULT_TASK = "HarvestLog-v0"


def _tasks(args) -> None:
    from cpp_mujoco.envs.registration import specs

    print(f"{'id':28s} {'max steps':>9s}  prompt")
    for spec in specs().values():
        print(f"{spec.id:28s} {spec.max_episode_steps:9d}  {spec.prompt}")


def _agents(args) -> None:
    from cpp_mujoco.agents import REGISTRY

    print(f"{'agent':14s} {'its recipes':24s} summary")
    for spec in REGISTRY.specs():
        print(f"{spec.name:14s} {' '.join(spec.recipe_names()) or '-':24s} {spec.summary}")
        for v in spec.variants:
            print(f"  {v.name:12s} {f'= {spec.name} --configs ' + ' '.join(v.recipes):24s} {v.title} (Table 4)")


def _rollout(args) -> None:
    """Run a scripted policy for a few episodes and print success and steps."""
    import gymnasium as gym
    import numpy as np

    from cpp_mujoco.envs.oracles import POLICIES
    from cpp_mujoco.envs.registration import get_spec

    spec = get_spec(args.task)
    env = gym.make(spec.id)
    results = []
    for k in range(args.episodes):
        seed = args.seed + k
        obs, info = env.reset(seed=seed)
        policy = POLICIES[args.policy](env, seed=seed)
        steps = 0
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs, info))
            steps += 1
            done = terminated or truncated
        results.append({"seed": seed, "success": info["success"], "steps": steps})
        print(f"episode {k}: seed {seed} success={info['success']} steps={steps}", flush=True)
    rate = np.mean([r["success"] for r in results])
    print(f"{spec.id} {args.policy}: success {100 * rate:.0f}% over {len(results)} episodes, "
          f"mean steps {np.mean([r['steps'] for r in results]):.1f}")
    env.close()


def _bench(args) -> None:
    if args.what == "env":
        from cpp_mujoco.evaluation.env_speed import bench_env, markdown

        rows = bench_env(args.tasks or None, steps=args.steps)
        command = "cpp-mujoco bench env" + (f" --steps {args.steps}" if args.steps != 2000 else "") + \
            (f" --out {args.out}" if args.out else "")
        table = markdown(rows, command)
        if not args.out:   # the committed results change only when asked
            print(table)
            return
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.with_suffix(".json").write_text(json.dumps(rows, indent=2))
        out.with_suffix(".md").write_text(table)
        print(f"wrote {out.with_suffix('.json')} and {out.with_suffix('.md')}")


# Flat flags of `train`: (flag, dotted config key, type, help).
TRAIN_FLAGS = [
    ("--task", "env.task", str, "cpp_mujoco task (HarvestLog-v0, ...) or dmc/<domain>-<task>"),
    ("--agent", "run.agent", str, "the agent (default cpp; `cpp-mujoco agents` lists them), or module:name for "
                                  "one that module registers (cpp_mujoco.agents.register)"),
    ("--steps", "run.steps", int, "env steps in total"),
    ("--seed", "run.seed", int, "run seed"),
    ("--num-envs", "env.num_envs", int, "parallel envs (gymnasium vector env)"),
    ("--vector", "env.vector", str, "sync | async vector env"),
    ("--logdir", "run.logdir", str, "run directory (default runs/<task>-<agent>-<seed>)"),
    ("--train-ratio", "run.train_ratio", float, "replayed steps per env step"),
    ("--prefill", "run.prefill", int, "uniform-random env steps before training"),
    ("--eval-every", "run.eval_every", int, "env steps between evaluations (0: never)"),
    ("--eval-episodes", "run.eval_episodes", int, "episodes per evaluation"),
    ("--checkpoint-every", "run.checkpoint_every", int, "env steps between checkpoints"),
    ("--log-every", "run.log_every", int, "env steps between metric writes"),
    ("--video-every", "run.video_every", int, "env steps between open-loop prediction PNGs (0: never)"),
    ("--max-episode-steps", "env.max_episode_steps", int, "override the task's time limit"),
    ("--device", "run.device", str, "auto | cpu | cuda"),
    ("--threads", "run.threads", int, "torch CPU threads (0: half the cores)"),
]


def train_config_from_args(args):
    """The resolved TrainConfig of `train`'s arguments: the recipes (--preset, then --configs), then
    the flat flags, then the --set overrides."""
    from cpp_mujoco.core.config import parse_value
    from cpp_mujoco.training.config import resolve

    overrides: dict = {}
    for _flag, key, _type, _help in TRAIN_FLAGS:
        value = getattr(args, key.replace(".", "_"))
        if value is not None:
            overrides[key] = value
    if args.no_progress:
        overrides["run.progress"] = False
    if getattr(args, "view", False):
        overrides["run.view"] = True
    for item in args.set or []:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        overrides[key.strip()] = parse_value(value)
    return resolve(overrides, [args.preset, *(args.configs or [])])


def _train(args) -> None:
    from cpp_mujoco.training.loop import train

    cfg = train_config_from_args(args)
    if args.print_config:
        print(json.dumps(cfg.to_dict(), indent=2))
        return
    print(f"train {cfg.env.task} agent={cfg.run.agent} recipes={'+'.join(cfg.recipes)} device={cfg.run.device} "
          f"steps={cfg.run.steps} num_envs={cfg.env.num_envs} logdir={cfg.run.logdir}", flush=True)
    if cfg.run.view:
        from cpp_mujoco.viewer.live import train_with_view

        report = train_with_view(cfg, checkpoint=args.checkpoint, port=args.view_port)
    else:
        report = train(cfg, checkpoint=args.checkpoint)
    print(json.dumps(report), flush=True)


def _fork(args) -> None:
    from cpp_mujoco.training.fork import fork_run

    found = fork_run(args.run, args.dest, checkpoint=args.checkpoint)
    print(f"{args.dest}: {args.run} cut at {found.name}; train it with --logdir {args.dest} to go on from there, "
          f"or evaluate it", flush=True)


def _eval(args) -> None:
    from cpp_mujoco.evaluation.evaluate import eval_path, evaluate_run
    from cpp_mujoco.training.loop import set_threads

    set_threads(args.threads)
    for run in args.runs:
        report = evaluate_run(run, episodes=args.episodes, parallel=args.parallel, checkpoint=args.checkpoint,
                              mode=args.mode, task_defaults=args.task_defaults, split=args.seeds, progress=True)
        print(f"{run}: {report['task']} {report['agent']} seed {report['seed']} @ {report['env_steps']} steps "
              f"({args.mode}): success {report['success_rate']:.1f}%, steps to first success "
              f"{report['steps_to_success']:.1f}, return {report['return']:.2f} over {report['episodes']} episodes "
              f"-> {eval_path(run, args.mode, args.task_defaults, args.seeds)}")


def _table(args) -> None:
    from cpp_mujoco.evaluation.tables import build_tables

    text = build_tables(args.runs, args.out, paper=args.paper, source=args.source, task_defaults=args.task_defaults)
    print(text)


def _view(args) -> None:
    from cpp_mujoco.envs.registration import get_spec
    from cpp_mujoco.viewer import POLICY_NAMES, serve

    if args.task is not None:
        get_spec(args.task)   # an unknown task is refused before the server starts
    if args.policy in POLICY_NAMES:
        serve(task=args.task or DEFAULT_TASK, policy=args.policy, seed=args.seed, port=args.port)
        return
    if not Path(args.policy).exists():
        raise ValueError(f"--policy must be one of {', '.join(POLICY_NAMES)} or a run/checkpoint directory; "
                         f"{args.policy!r} is neither")
    from cpp_mujoco.training.loop import set_threads
    from cpp_mujoco.viewer.live import checkpoint_viewer

    set_threads(0)   # half the cores for torch and BLAS, as train and eval: the page's renderer needs the rest
    viewer = checkpoint_viewer(args.policy, task=args.task, seed=args.seed, port=args.port)
    print(f"cpp-mujoco viewer: {viewer.url}  (task {viewer.task}, checkpoint {viewer.checkpoint}, seed {args.seed}; "
          f"Ctrl-C to stop)", flush=True)
    try:
        viewer.run()
    finally:
        viewer.close()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cpp-mujoco", description="The open-world MuJoCo foraging benchmark and its agents (DreamerV3, "
        "LS-Imagine, CPP): list tasks, roll out scripted policies, train, evaluate, tabulate, view, benchmark.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tasks", help="list the tasks with their prompts and max steps")
    p.set_defaults(fn=_tasks)

    p = sub.add_parser("agents", help="list the agents, their own recipes and their ablations")
    p.set_defaults(fn=_agents)

    p = sub.add_parser("rollout", help="run the oracle or random policy and print success and steps")
    p.add_argument("--task", default=DEFAULT_TASK)
    p.add_argument("--policy", choices=["oracle", "random"], default="oracle")
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(fn=_rollout)

    p = sub.add_parser("train", help="train an agent (resumes when the logdir holds a checkpoint)",
                       description="Train an agent. The config is built from named recipes (--preset, then "
                       "--configs, in order; cpp_mujoco/recipes/*.yaml), then the flat flags below, then "
                       "--set SECTION.FIELD=VALUE for any field of a section: run, replay, env, agent (the "
                       "DreamerV3 core: agent.world_model.rssm.deter=128), ls_imagine "
                       "(ls_imagine.jump_threshold=0.6), cpp (CPP's cognition, Table 5 included: "
                       "cpp.phase.tau_explore=0.4). --print-config shows the result. Rerunning with the "
                       "same logdir resumes; Ctrl-C writes a checkpoint first.")
    p.add_argument("--preset", default="auto", help="the base recipe, which sets the agent's sizes: debug | small | cpu | "
                                                   "paper | auto (cpu on CPU, paper on CUDA)")
    p.add_argument("--configs", nargs="+", default=[], metavar="RECIPE",
                   help="more named recipes applied in order after --preset (e.g. shaped stage_close)")
    for flag, key, typ, help_ in TRAIN_FLAGS:
        p.add_argument(flag, dest=key.replace(".", "_"), type=typ, default=None, help=help_)
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override any config field (repeatable), e.g. --set replay.capacity=50000")
    p.add_argument("--checkpoint", default=None, help="resume from this checkpoint directory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("--view", action="store_true", help="serve the live viewer page (env 0) during training")
    p.add_argument("--view-port", type=int, default=8080, help="port of the --view page (0: a free one)")
    p.set_defaults(fn=_train)

    p = sub.add_parser("fork", help="copy a run cut at one of its checkpoints into a new run directory",
                       description="Make DEST a run directory holding RUN as it was at one checkpoint (its "
                       "config with the new logdir, its metrics up to that step, the checkpoint hard-linked "
                       "or copied). Training with --logdir DEST resumes from there; RUN is left as it was.")
    p.add_argument("run", help="the source run directory")
    p.add_argument("dest", help="the new run directory (must not exist or be empty)")
    p.add_argument("--checkpoint", default=None, help="one of RUN's checkpoint directories (default: latest)")
    p.set_defaults(fn=_fork)

    p = sub.add_parser("eval", help="evaluate runs with the paper protocol; writes <run>/eval.json")
    p.add_argument("runs", nargs="+")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--parallel", type=int, default=8,
                   help="envs batched through the policy (speed only: the episodes do not depend on it)")
    p.add_argument("--checkpoint", default=None, help="a specific checkpoint directory (default: latest)")
    p.add_argument("--mode", choices=("mode", "sample"), default="mode",
                   help="act with the actor's mode (the paper's protocol, eval.json) or sample from it "
                        "(as in training, eval-sample.json)")
    p.add_argument("--task-defaults", action="store_true",
                   help="play the task's own spawn rule and episode limit, not the run's spawn_distance / "
                        "--max-episode-steps (a curriculum stage on a variant); writes eval-task[-sample].json")
    p.add_argument("--seeds", choices=("test", "validation"), default="test",
                   help="the protocol's held-out test seeds, or validation seeds apart from them, to choose "
                        "a checkpoint by without playing the test seeds (writes eval[-task]-validation.json)")
    p.add_argument("--threads", type=int, default=0,
                   help="torch and BLAS threads (0: half the cores, as train; speed only)")
    p.set_defaults(fn=_eval)

    p = sub.add_parser("table", help="Tables 2-4 (Markdown + CSV) and learning curves from evaluated runs")
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", default="tables", help="output directory")
    p.add_argument("--paper", action="store_true", help="also print the paper's reported numbers")
    p.add_argument("--source", default=None, help="a note (e.g. the commands that made the runs) for tables.md")
    p.add_argument("--task-defaults", action="store_true",
                   help="tabulate eval-task.json (runs played on the task itself by `eval --task-defaults`), "
                        "not eval.json")
    p.set_defaults(fn=_table)

    p = sub.add_parser("view", help="serve the live viser viewer on localhost")
    p.add_argument("--task", default=None, help=f"task (default {DEFAULT_TASK}, or a checkpoint's own task)")
    p.add_argument("--policy", default="oracle",
                   help="random | oracle | keyboard | a run logdir or checkpoint folder (the trained agent, actor mode)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--port", type=int, default=8080)
    p.set_defaults(fn=_view)

    p = sub.add_parser("bench", help="benchmarks (print a table; --out writes its JSON and Markdown)")
    p.add_argument("what", choices=["env"])
    p.add_argument("--tasks", nargs="*", default=[])
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md (the committed ones: "
                                               "benchmarks/results/env_speed)")
    p.set_defaults(fn=_bench)

    from cpp_mujoco.affordance import cli as affordance_cli  # collect | train | eval

    affordance_cli.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.fn(args)
    except ValueError as e:  # bad input: say what was expected, no traceback
        if os.environ.get("CPP_MUJOCO_DEBUG"):
            raise
        print(f"cpp-mujoco: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cpp-mujoco: interrupted (rerun the same command to resume from the last checkpoint)",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
