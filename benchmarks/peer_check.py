"""Our DreamerV3 core against a peer implementation on dm_control pixel tasks, at matched settings.

The peer is sheeprl's DreamerV3, installed from PyPI in the `peer` extra (`pip install -e ".[peer]"`)
and only called: its `sheeprl` command trains, and its own player (`build_agent`, `make_env`) plays
the evaluation episodes of its checkpoints. For every task and seed the two trainings run side by
side, one process per core, one torch thread each:

  ours  `cpp-mujoco train --agent dreamerv3 --task dmc/<domain>-<task> --preset cpu ...`
        (plain DreamerV3: dmc runs have no LS-Imagine section; continuous actions)
  peer  `sheeprl exp=dreamer_v3_dmc_walker_walk ...` with the overrides of `peer_overrides`

What is matched (`Matched`): the network sizes and the batch of one of our agent presets
(`--sizes`: `cpu`, CNN depth 16, GRU 256, 16x16 latents, MLPs 2x256; `small`, the same at half
width; both batch 16 x 32), the train ratio (replayed steps per agent step; sheeprl's
`replay_ratio` = train_ratio / (16 x 32) gradient steps per policy step), the uniform-random prefill,
action repeat 2, 64x64 RGB, float32 on the CPU, the REINFORCE actor gradient for continuous actions
(sheeprl's `objective_mix=1`; its default backpropagates through the dynamics), and the budget.
Step counts are agent steps (env.step calls) in the arguments and env steps (physics frames, 2 per
agent step) in the report, as the DreamerV3 papers count them.

Evaluation, the same for both: every `eval_every` agent steps, the mean return of `eval_episodes`
episodes in the actor's mode (ours: the run's periodic evaluations and its final eval.json; the
peer: its checkpoints at the same steps, played here), each on its own implementation's DMC env.
Update time: ours the run's `perf/update_s` (the gradient step alone), the peer's the inverse of
its TensorBoard `Time/sps_train`, both measured in the same side-by-side runs.

    MUJOCO_GL=egl python benchmarks/peer_check.py --tasks cartpole-swingup --seeds 0 \\
        --root runs/peer_check --out benchmarks/results/peer_check/peer_check

A killed run picks up where it stopped: ours resumes its run directory, the peer its last
checkpoint (`checkpoint.resume_from`); finished runs are not trained again. A larger
`--agent-steps` trains finished runs on, so a budget longer than one sitting is reached over
several (give `--replay` the replay size the runs started with: both keep it). Campaigns of
different seeds may share a `--root` and run at once (their wall-clock files merge), but on two
cores four trainings at once were seen to update more slowly than the 2x that sharing explains:
run one pair at a time.

The peer's evaluation is the slow part of a report: sheeprl's DMC wrapper renders every physics
frame with a new camera, where ours renders once per agent step. What a walker-walk pair took:
docs/experiments/2026-12-23-peer-check-walker.md.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import fmean, stdev

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

from cpp_mujoco.training.config import SIZE_RECIPES, agent_config  # noqa: E402
from cpp_mujoco.training.envs import EVAL_SEED_BASE  # noqa: E402

IMPLEMENTATIONS = ("ours", "peer")
LOG_EVERY = 500   # agent steps per logged window of training metrics, in both


@dataclass(frozen=True)
class Matched:
    """The settings both implementations train with. The network sizes and the batch are those of
    our size recipe `sizes` (`cpp_mujoco.training.config.agent_config`), handed to the peer as numbers."""

    agent_steps: int = 15_000
    prefill: int = 1_000
    train_ratio: float = 64.0
    eval_every: int = 5_000
    eval_episodes: int = 10
    action_repeat: int = 2
    sizes: str = "cpu"
    replay: int | None = None   # steps each keeps (a FIFO window); None: the whole budget

    @property
    def replay_steps(self) -> int:
        return self.replay if self.replay is not None else self.agent_steps

    def __post_init__(self) -> None:
        cfg = agent_config(self.sizes)
        mlps = {cfg.world_model.encoder_mlp, cfg.world_model.decoder_mlp, cfg.behavior.actor, cfg.behavior.critic,
                *(h.mlp for h in cfg.world_model.heads)}
        # sheeprl has one `dense_units` x `mlp_layers` for all of them, and one CNN multiplier
        assert len(mlps) == 1 and cfg.world_model.encoder_cnn.depth == cfg.world_model.decoder_cnn.depth, \
            f"recipe {self.sizes!r} has sizes the peer cannot be given"

    @property
    def net(self) -> dict[str, int]:
        cfg = agent_config(self.sizes)
        wm, rssm = cfg.world_model, cfg.world_model.rssm
        return {"batch_size": cfg.batch_size, "batch_length": cfg.batch_length, "cnn_depth": wm.encoder_cnn.depth,
                "deter": rssm.deter, "hidden": rssm.hidden, "stoch": rssm.stoch, "classes": rssm.classes,
                "units": cfg.behavior.actor.units, "layers": cfg.behavior.actor.layers}

    @property
    def replay_ratio(self) -> float:
        """sheeprl's gradient steps per policy step."""
        n = self.net
        return self.train_ratio / (n["batch_size"] * n["batch_length"])

    def eval_steps(self) -> list[int]:
        return list(range(self.eval_every, self.agent_steps + 1, self.eval_every))


def ours_command(task: str, seed: int, m: Matched, logdir: Path) -> list[str]:
    return ["cpp-mujoco", "train", "--agent", "dreamerv3", "--task", f"dmc/{task}", "--preset", m.sizes,
            "--seed", str(seed), "--steps", str(m.agent_steps), "--prefill", str(m.prefill),
            "--train-ratio", str(m.train_ratio), "--eval-every", str(m.eval_every),
            "--eval-episodes", str(m.eval_episodes), "--checkpoint-every", str(m.eval_every),
            "--video-every", "0", "--log-every", str(LOG_EVERY), "--threads", "1", "--no-progress",
            "--set", f"env.action_repeat={m.action_repeat}", "--set", "agent.precision=float32",
            "--set", f"replay.capacity={m.replay_steps}",
            "--logdir", str(logdir)]


def peer_overrides(task: str, seed: int, m: Matched, logdir: Path) -> list[str]:
    """sheeprl's hydra overrides: its DMC experiment, re-sized and re-scheduled to `m`."""
    domain, name = task.split("-", 1)
    n = m.net
    algo = {
        "total_steps": m.agent_steps, "learning_starts": m.prefill, "replay_ratio": m.replay_ratio,
        "per_rank_batch_size": n["batch_size"], "per_rank_sequence_length": n["batch_length"],
        "dense_units": n["units"], "mlp_layers": n["layers"],
        "world_model.encoder.cnn_channels_multiplier": n["cnn_depth"],
        "world_model.recurrent_model.recurrent_state_size": n["deter"],
        "world_model.transition_model.hidden_size": n["hidden"],
        "world_model.representation_model.hidden_size": n["hidden"],
        "world_model.discrete_size": n["classes"], "world_model.stochastic_size": n["stoch"],
        "actor.objective_mix": 1, "run_test": False,
    }
    return ["exp=dreamer_v3_dmc_walker_walk", f"env.wrapper.domain_name={domain}",
            f"env.wrapper.task_name={name.replace('-', '_')}", "env.num_envs=1", "env.sync_env=True",
            f"env.action_repeat={m.action_repeat}", "env.capture_video=False", "fabric.accelerator=cpu",
            "fabric.precision=32-true", *(f"algo.{k}={v}" for k, v in algo.items()),
            f"buffer.size={m.replay_steps}", f"checkpoint.every={m.eval_every}", "checkpoint.keep_last=1000",
            f"metric.log_every={LOG_EVERY}", "model_manager.disabled=True", "num_threads=1", f"seed={seed}",
            f"log_root={logdir.parent}", f"root_dir={logdir.name}", "run_name=run"]


# -- the peer's files ---------------------------------------------------------------------------
def peer_checkpoints(logdir: Path) -> dict[int, Path]:
    """policy step -> checkpoint file, over every version of the run (a resume starts a new one)."""
    out = {}
    for path in glob.glob(str(logdir / "run" / "version_*" / "checkpoint" / "ckpt_*_0.ckpt")):
        out[int(Path(path).name.split("_")[1])] = Path(path)
    return dict(sorted(out.items()))


def peer_scalars(logdir: Path, tag: str) -> list[tuple[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows = []
    for path in sorted(glob.glob(str(logdir / "run" / "version_*" / "events.out.tfevents.*"))):
        acc = EventAccumulator(path, size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags()["scalars"]:
            rows += [(e.step, e.value) for e in acc.Scalars(tag)]
    return rows


@dataclass
class PeerPlayer:
    """A sheeprl checkpoint's player on sheeprl's own env for the run's task."""

    checkpoint: Path

    def returns(self, seeds: list[int]) -> list[float]:
        import gymnasium as gym
        import torch
        from lightning import Fabric
        from omegaconf import OmegaConf
        from sheeprl.algos.dreamer_v3.agent import build_agent
        from sheeprl.algos.dreamer_v3.utils import prepare_obs
        from sheeprl.utils.env import make_env
        from sheeprl.utils.utils import dotdict

        torch.set_num_threads(1)   # as the trainings: a second thread collapses under any other load
        cfg = dotdict(OmegaConf.to_container(OmegaConf.load(self.checkpoint.parents[1] / "config.yaml"), resolve=True))
        fabric = Fabric(accelerator="cpu", devices=1, precision="32-true")
        state = torch.load(self.checkpoint, map_location="cpu", weights_only=False)
        env = make_env(cfg, seeds[0], 0, None, "eval")()
        space = env.action_space
        continuous = isinstance(space, gym.spaces.Box)
        dims = tuple(space.shape) if continuous else (space.n,)
        *_, player = build_agent(fabric, dims, continuous, cfg, env.observation_space, state["world_model"], state["actor"])
        player.num_envs = 1
        out = []
        with torch.no_grad():
            for seed in seeds:
                obs, _ = env.reset(seed=seed)
                player.init_states()
                done, total = False, 0.0
                while not done:
                    actions = player.get_actions(prepare_obs(fabric, obs, cnn_keys=cfg.algo.cnn_keys.encoder), greedy=True)
                    act = torch.stack(actions, -1) if continuous else torch.stack([a.argmax(-1) for a in actions], -1)
                    obs, reward, terminated, truncated, _ = env.step(act.cpu().numpy().reshape(space.shape))
                    total += float(reward)
                    done = terminated or truncated
                out.append(total)
        env.close()
        return out


# -- one task and seed --------------------------------------------------------------------------
def ours_done(logdir: Path, m: Matched) -> bool:
    path = logdir / "eval.json"
    return path.exists() and json.loads(path.read_text())["env_steps"] >= m.agent_steps


def peer_done(logdir: Path, m: Matched) -> bool:
    return m.agent_steps in peer_checkpoints(logdir)


def extend_peer(checkpoint: Path, agent_steps: int) -> None:
    """Raise the budget of the peer run that `checkpoint` belongs to: sheeprl resumes with the run's
    own config.yaml, whose `algo.total_steps` would end it at the old budget. Its replay keeps its
    size, as ours does (`replay.capacity` is fixed when a run starts)."""
    from omegaconf import OmegaConf

    path = checkpoint.parents[1] / "config.yaml"
    cfg = OmegaConf.load(path)
    if cfg.algo.total_steps < agent_steps:
        cfg.algo.total_steps = agent_steps
        OmegaConf.save(cfg, path)


def start(cmd: list[str], log: Path) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    log.parent.mkdir(parents=True, exist_ok=True)
    print("$", " ".join(cmd), f"> {log}", flush=True)
    return subprocess.Popen(cmd, stdout=log.open("a"), stderr=subprocess.STDOUT, env=env, cwd=log.parent)


class Walls:
    """Training wall-clock seconds per run (`<task>-<impl>-<seed>`), summed over sittings, in
    `root/wall_s.json`. Saved while the runs train, so a sitting that is killed (a session's end)
    still counts up to its last save. Each save merges into what the file holds then, so campaigns
    of different seeds may share a root and run at the same time."""

    def __init__(self, root: Path):
        self.path = root / "wall_s.json"

    @property
    def seconds(self) -> dict[str, float]:
        return json.loads(self.path.read_text()) if self.path.exists() else {}

    def set(self, run: str, seconds: float) -> None:
        merged = {**self.seconds, run: seconds}
        tmp = self.path.with_suffix(f".{os.getpid()}.tmp")   # atomic: the other campaign may read it now
        tmp.write_text(json.dumps(merged))
        tmp.replace(self.path)


def train_pair(task: str, seed: int, m: Matched, root: Path, walls: Walls, poll_s: float = 30.0) -> None:
    """Train both (side by side) unless already done, adding each one's wall-clock time to `walls`."""
    ours_dir, peer_dir = root / f"{task}-ours-{seed}", root / f"{task}-peer-{seed}"
    running, started = {}, time.time()
    if not ours_done(ours_dir, m):
        running["ours"] = start(ours_command(task, seed, m, ours_dir), root / f"{task}-ours-{seed}.log")
    if not peer_done(peer_dir, m):
        cmd = ["sheeprl", *peer_overrides(task, seed, m, peer_dir)]
        ckpts = peer_checkpoints(peer_dir)
        if ckpts:  # resume the last checkpoint, with the run's own config (a larger budget patched in)
            last = list(ckpts.values())[-1]
            extend_peer(last, m.agent_steps)
            cmd = ["sheeprl", f"checkpoint.resume_from={last}", *cmd[1:]]
        running["peer"] = start(cmd, root / f"{task}-peer-{seed}.log")
    before = {name: walls.seconds.get(f"{task}-{name}-{seed}", 0.0) for name in running}
    while running:
        for name, proc in list(running.items()):
            code = proc.poll()
            walls.set(f"{task}-{name}-{seed}", before[name] + time.time() - started)
            if code is None:
                continue
            del running[name]
            if code != 0:
                raise RuntimeError(f"{name} training of {task} seed {seed} failed (exit {code}); "
                                   f"see {root / f'{task}-{name}-{seed}.log'}")
        if running:
            time.sleep(poll_s)


def ours_curve(logdir: Path) -> dict[int, float]:
    """agent step -> mean eval return: the periodic evaluations and the final eval.json."""
    curve = {}
    for line in (logdir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("kind") == "eval":
            curve[int(row["step"])] = float(row["eval/return"])
    if (logdir / "eval.json").exists():   # not yet, in a run still under way
        final = json.loads((logdir / "eval.json").read_text())
        curve[int(final["env_steps"])] = float(final["return"])
    return dict(sorted(curve.items()))


def ours_update_s(logdir: Path) -> float:
    """Mean seconds per gradient step, weighted by the updates of each logged window."""
    total = updates = 0.0
    last = 0
    for line in (logdir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        # perf/update_s; train/update_s in runs made before it moved to the wall-clock namespace (a305a45)
        seconds = row.get("perf/update_s", row.get("train/update_s"))
        if row.get("kind") == "train" and seconds is not None:
            n = row["counters/updates"] - last
            total, updates = total + n * seconds, updates + n
        if row.get("kind") == "train":
            last = row["counters/updates"]
    return total / updates if updates else float("nan")


def peer_curve(logdir: Path, m: Matched, cache: Path) -> dict[int, float]:
    """policy step -> mean return of the checkpoint there, played once and cached."""
    done = json.loads(cache.read_text()) if cache.exists() else {}
    seeds = [EVAL_SEED_BASE + k for k in range(m.eval_episodes)]
    for step, path in peer_checkpoints(logdir).items():
        if step in m.eval_steps() and str(step) not in done:
            done[str(step)] = PeerPlayer(path).returns(seeds)
            cache.write_text(json.dumps(done))
    return {int(k): sum(v) / len(v) for k, v in sorted(done.items(), key=lambda kv: int(kv[0]))}


# What each logs of its world model and its training episodes, under the same meaning: the image
# loss (-log p of the 64x64x3 image in [-0.5, 0.5], summed over pixels), the reward loss, the
# dynamics KL before free nats, and the return of the sampled policy's training episodes.
TRACES = {"recon": ("train/loss/recon", "Loss/observation_loss"), "reward": ("train/loss/reward", "Loss/reward_loss"),
          "dyn_kl": ("train/dyn_kl", "State/kl"), "train_return": ("episode/return", "Rewards/rew_avg")}


def ours_traces(logdir: Path) -> dict[str, dict[int, float]]:
    """name -> agent step -> the logged window's mean, from metrics.jsonl's train rows."""
    out: dict[str, dict[int, float]] = {name: {} for name in TRACES}
    for line in (logdir / "metrics.jsonl").read_text().splitlines():
        row = json.loads(line)
        for name, (key, _) in TRACES.items():
            if row.get("kind") == "train" and key in row:
                out[name][int(row["step"])] = float(row[key])
    return out


def peer_traces(logdir: Path) -> dict[str, dict[int, float]]:
    """name -> policy step -> the logged window's mean, from sheeprl's TensorBoard scalars."""
    return {name: {int(step): value for step, value in peer_scalars(logdir, tag)} for name, (_, tag) in TRACES.items()}


def peer_update_s(logdir: Path) -> float:
    rates = [v for _, v in peer_scalars(logdir, "Time/sps_train") if v > 0]
    return len(rates) / sum(rates) if rates else float("nan")   # harmonic mean: each window has equal weight


# -- our env under the peer ------------------------------------------------------------------------
SMOKE_SIZES = {"dense_units": 64, "mlp_layers": 1, "world_model.encoder.cnn_channels_multiplier": 8,
               "world_model.recurrent_model.recurrent_state_size": 64, "world_model.transition_model.hidden_size": 64,
               "world_model.representation_model.hidden_size": 64, "world_model.discrete_size": 8,
               "world_model.stochastic_size": 8, "per_rank_batch_size": 8, "per_rank_sequence_length": 16}


def smoke_overrides(task: str, steps: int, logdir: Path) -> list[str]:
    """sheeprl's DreamerV3 on a cpp_mujoco task through `gymnasium.make("cpp_mujoco:<id>")` (the
    module prefix makes gymnasium import our package, which registers the tasks), at small sizes:
    RGB into the CNN, the inventory vector into the MLP encoder."""
    algo = {"total_steps": steps, "learning_starts": steps // 2, "replay_ratio": 0.125, "run_test": False,
            "cnn_keys.encoder": "[rgb]", "mlp_keys.encoder": "[inventory]", **SMOKE_SIZES}
    return ["exp=dreamer_v3", "env=gym", f"env.id=cpp_mujoco:cpp_mujoco/{task}", "env.num_envs=1",
            "env.sync_env=True", "env.capture_video=False", "fabric.accelerator=cpu", "fabric.precision=32-true",
            *(f"algo.{k}={v}" for k, v in algo.items()), f"buffer.size={steps}", f"checkpoint.every={steps}",
            f"metric.log_every={LOG_EVERY}", "model_manager.disabled=True", "num_threads=1", "seed=0",
            f"log_root={logdir.parent}", f"root_dir={logdir.name}", "run_name=run"]


def smoke(task: str, steps: int, episodes: int, root: Path) -> dict:
    """Train the peer on `task` for `steps`, then play its last checkpoint for `episodes` episodes."""
    logdir = root / f"smoke-{task}"
    started = time.time()
    if not peer_done(logdir, Matched(agent_steps=steps)):
        proc = start(["sheeprl", *smoke_overrides(task, steps, logdir)], root / f"smoke-{task}.log")
        if proc.wait() != 0:
            raise RuntimeError(f"the peer's smoke run on {task} failed; see {root / f'smoke-{task}.log'}")
    wall = time.time() - started
    ckpt = peer_checkpoints(logdir)[steps]
    returns = PeerPlayer(ckpt).returns([EVAL_SEED_BASE + k for k in range(episodes)])
    interaction = [v for _, v in peer_scalars(logdir, "Time/sps_env_interaction")]
    return {"task": f"cpp_mujoco/{task}", "steps": steps, "wall_s": wall, "checkpoint": ckpt.name,
            "eval_returns": returns, "env_sps": sum(interaction) / len(interaction) if interaction else None,
            "update_s": peer_update_s(logdir), "sizes": SMOKE_SIZES}


def smoke_markdown(report: dict) -> str:
    r = report["smoke"]
    return "\n".join([
        f"# sheeprl's DreamerV3 on {r['task']}", "",
        f"Made by `{report['command']}` on {report['cpu']}: the peer trained through "
        f"`gymnasium.make(\"cpp_mujoco:{r['task']}\")` for {r['steps']} steps (half of them uniform-random "
        f"prefill), at small sizes, then its last checkpoint played {len(r['eval_returns'])} held-out episodes "
        "in the actor's mode. It shows the env working under a library that is not ours, not learning.", "",
        "| steps | wall-clock (min) | env steps/s while acting | s per update | eval returns |",
        "|---:|---:|---:|---:|---|",
        f"| {r['steps']} | {r['wall_s'] / 60:.1f} | {r['env_sps'] or float('nan'):.1f} | {r['update_s']:.2f} | "
        f"{', '.join(f'{x:g}' for x in r['eval_returns'])} |", ""])


# -- the report ---------------------------------------------------------------------------------
def markdown(report: dict) -> str:
    m, n = report["matched"], report["net"]
    lines = [
        "# DreamerV3: ours against sheeprl's at matched settings",
        "",
        f"Made by `{report['command']}` on {report['cpu']}, the two trainings of a task and seed side by side, "
        f"one torch thread each. Sizes: our `{m['sizes']}` preset (CNN depth {n['cnn_depth']}, GRU {n['deter']}, "
        f"{n['stoch']}x{n['classes']} latents, MLPs {n['layers']}x{n['units']}); "
        f"batch {n['batch_size']}x{n['batch_length']}, train ratio {m['train_ratio']:g} "
        f"(sheeprl replay_ratio {report['replay_ratio']:g}), prefill "
        f"{m['prefill']} agent steps, action repeat {m['action_repeat']}, float32, REINFORCE actor gradient. "
        f"Return: the mean of {m['eval_episodes']} episodes in the actor's mode, held-out seeds, at each "
        "number of env steps; - where a run has not reached it yet.",
        "",
        "| task | implementation | seed | " + " | ".join(f"return @ {2 * s // 1000}k" for s in report["eval_steps"])
        + " | s per update | training wall-clock (min) |",
        "|---|---|---:|" + "---:|" * len(report["eval_steps"]) + "---:|---:|",
    ]
    for r in report["runs"]:
        cells = [f"{r['returns'][str(s)]:.1f}" if str(s) in r["returns"] else "-" for s in report["eval_steps"]]
        wall = f"{r['wall_s'] / 60:.0f}" if r.get("wall_s") else "-"
        lines.append(f"| {r['task']} | {r['impl']} | {r['seed']} | " + " | ".join(cells)
                     + f" | {r['update_s']:.2f} | {wall} |")
    lines += ["", "| task | update time, peer / ours |", "|---|---:|"]
    for task, ratio in report["update_ratio"].items():
        lines.append(f"| {task} | {ratio:.2f}x |")
    lines += ["", f"What each logged while training (the mean of the {LOG_EVERY}-step window ending at each step): "
              "the image loss (-log p of the image, summed over its pixels), the reward loss, the dynamics KL before free nats, "
              "and the return of the training episodes, played by the sampled policy.", "",
              "| task | seed | trace | implementation | " + " | ".join(f"{2 * s // 1000}k" for s in report["eval_steps"])
              + " |", "|---|---:|---|---|" + "---:|" * len(report["eval_steps"])]
    for r in sorted(report["runs"], key=lambda r: (r["task"], r["seed"])):
        for name in TRACES:
            cells = [f"{v:.2f}" if (v := trace_at(r["traces"][name], s)) is not None else "-" for s in report["eval_steps"]]
            lines.append(f"| {r['task']} | {r['seed']} | {name} | {r['impl']} | " + " | ".join(cells) + " |")
    span = 10_000   # agent steps
    last = max(report["eval_steps"])
    lines += ["", f"The training episodes' return, mean ± standard error (episodes) per {2 * span // 1000}k env steps:",
              "", "| task | seed | implementation | " + " | ".join(
                  f"{2 * a // 1000}-{2 * min(a + span, last) // 1000}k" for a in range(0, last, span)) + " |",
              "|---|---:|---|" + "---:|" * len(range(0, last, span))]
    for r in report["runs"]:
        trace = {int(k): v for k, v in r["traces"]["train_return"].items()}
        cells = []
        for a in range(0, last, span):
            x = [v for k, v in trace.items() if a < k <= a + span]
            cells.append(f"{fmean(x):.1f} ± {stdev(x) / len(x) ** 0.5:.1f} ({len(x)})" if len(x) > 1 else "-")
        lines.append(f"| {r['task']} | {r['seed']} | {r['impl']} | " + " | ".join(cells) + " |")
    lines += ["", f"![returns]({report['plot']})", ""]
    return "\n".join(lines)


def trace_at(trace: dict[str, float], step: int) -> float | None:
    """The value of the window that ends at `step` (the last one logged in (step - LOG_EVERY, step]);
    None before a run's first window and past the step a run still under way has reached."""
    logged = [int(k) for k in trace if step - LOG_EVERY < int(k) <= step]
    return trace[str(max(logged))] if logged else None


def plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({r["task"] for r in report["runs"]})
    panels = [("returns", f"eval return ({report['matched']['eval_episodes']} episodes, mode)", "linear"),
              ("recon", "image loss (training)", "log"), ("train_return", "training episode return", "linear")]
    fig, axes = plt.subplots(len(panels), len(tasks), figsize=(5 * len(tasks), 3.2 * len(panels)), squeeze=False)
    colours = {"ours": "tab:blue", "peer": "tab:orange"}
    for col, task in enumerate(tasks):
        for row, (name, label, scale) in enumerate(panels):
            ax = axes[row][col]
            for r in (r for r in report["runs"] if r["task"] == task):
                series = r["returns"] if name == "returns" else r["traces"][name]
                # the budget's part: a run trained on to a larger budget has logged further
                steps = sorted(int(s) for s in series if int(s) <= report["matched"]["agent_steps"])
                ax.plot([2 * s for s in steps], [series[str(s)] for s in steps], marker="o" if name == "returns" else None,
                        color=colours[r["impl"]], linestyle="-" if r["seed"] == 0 else "--",
                        label=f"{'ours' if r['impl'] == 'ours' else 'sheeprl'} seed {r['seed']}")
            ax.set_yscale(scale)
            ax.set_title(f"dmc/{task}")
            ax.set_xlabel("env steps")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["cartpole-swingup", "walker-walk"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    p.add_argument("--root", default="runs/peer_check", help="where the runs live (reused across invocations)")
    p.add_argument("--out", default=None, help="write OUT.json, OUT.md and OUT.png")
    defaults = Matched()
    for name in ("agent_steps", "prefill", "train_ratio", "eval_every", "eval_episodes"):
        p.add_argument(f"--{name.replace('_', '-')}", type=type(getattr(defaults, name)), default=getattr(defaults, name))
    p.add_argument("--replay", type=int, default=None,
                   help="replay steps each keeps (default: the whole budget); a run raised to a larger "
                        "--agent-steps keeps the replay it started with, so give that size here")
    p.add_argument("--sizes", default=defaults.sizes, choices=SIZE_RECIPES,
                   help="the size recipe whose network sizes and batch both implementations get")
    p.add_argument("--no-train", action="store_true",
                   help="only report what the runs under --root hold so far (runs still under way included)")
    p.add_argument("--smoke", default=None, metavar="TASK",
                   help="instead: train the peer on cpp_mujoco/TASK (e.g. ShearSheep-v0) for --smoke-steps")
    p.add_argument("--smoke-steps", type=int, default=3000)
    args = p.parse_args(argv)
    from training_speed import cpu_name

    if args.smoke:
        root = Path(args.root).resolve()
        report = {"command": command_line("peer_check.py", argv), "cpu": cpu_name(),
                  "smoke": smoke(args.smoke, args.smoke_steps, 2, root)}
        write_report(args.out, report, smoke_markdown(report))
        return
    m = Matched(agent_steps=args.agent_steps, prefill=args.prefill, train_ratio=args.train_ratio,
                eval_every=args.eval_every, eval_episodes=args.eval_episodes, sizes=args.sizes, replay=args.replay)
    root = Path(args.root).resolve()
    root.mkdir(parents=True, exist_ok=True)
    walls = Walls(root)
    # Seed-major: every task gets its first seed before any gets a second, and the report is rewritten
    # after each pair, so a campaign stopped part-way still has both tasks and what it finished.
    pairs = [(task, seed) for seed in args.seeds for task in args.tasks]

    def write() -> None:
        report = build_report(pairs, m, root, walls.seconds, command_line("peer_check.py", argv), cpu_name())
        report["plot"] = f"{Path(args.out).name}.png" if args.out else None
        out = write_report(args.out, report, markdown(report))
        if out is not None:
            plot(report, out.with_suffix(".png"))

    if args.no_train:
        write()
        return
    for task, seed in pairs:
        train_pair(task, seed, m, root, walls)
        write()


def build_report(pairs: list[tuple[str, int]], m: Matched, root: Path, walls: dict[str, float], command: str,
                 cpu: str) -> dict:
    """Curves, update times, traces and walls of the pairs under `root` that have started."""
    runs = []
    for task, seed in pairs:
        ours_dir, peer_dir = root / f"{task}-ours-{seed}", root / f"{task}-peer-{seed}"
        if not ((ours_dir / "metrics.jsonl").exists() and peer_dir.exists()):
            continue
        curves = {"ours": ours_curve(ours_dir), "peer": peer_curve(peer_dir, m, root / f"{task}-peer-{seed}-eval.json")}
        updates = {"ours": ours_update_s(ours_dir), "peer": peer_update_s(peer_dir)}
        traces = {"ours": ours_traces(ours_dir), "peer": peer_traces(peer_dir)}
        for impl in IMPLEMENTATIONS:
            runs.append({"task": task, "impl": impl, "seed": seed, "update_s": updates[impl],
                         "wall_s": walls.get(f"{task}-{impl}-{seed}"),
                         "returns": {str(k): v for k, v in curves[impl].items() if k in m.eval_steps()},
                         "traces": {name: {str(k): v for k, v in t.items()} for name, t in traces[impl].items()}})
    ratio = {}
    for task in dict.fromkeys(r["task"] for r in runs):
        mean = {impl: fmean(r["update_s"] for r in runs if r["task"] == task and r["impl"] == impl)
                for impl in IMPLEMENTATIONS}
        ratio[task] = mean["peer"] / mean["ours"]
    return {"command": command, "cpu": cpu, "matched": asdict(m), "net": m.net, "replay_ratio": m.replay_ratio,
            "eval_steps": m.eval_steps(), "step_unit": "agent steps (env steps = 2x)",
            "runs": runs, "update_ratio": ratio}


if __name__ == "__main__":
    main()
