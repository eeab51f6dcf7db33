"""The training run loop.

`train(cfg)` wires the default factories (envs from the task, the agent from the registry, a
numpy replay) and runs; `Trainer` takes the factories explicitly so tests and later agents can
swap any of them:

    Trainer(cfg, env_fns=..., build_agent=..., make_eval_env=...).run()

Schedule, all in env steps (summed over envs):
  - the first `prefill` steps act uniformly at random (no updates);
  - afterwards updates keep `updates * batch_size * batch_length ~= (steps - prefill) * train_ratio`
    (train_ratio = replayed steps per env step, DreamerV3's definition);
  - every `log_every` metrics are written, every `eval_every` an evaluation on held-out seeds runs,
    every `video_every` an open-loop prediction PNG is saved, every `checkpoint_every` a checkpoint.
At the end: a final checkpoint and an evaluation written to <logdir>/eval.json. Ctrl-C (SIGINT)
or SIGTERM (`timeout`, Slurm preemption, `docker stop`) finishes the current step, writes a
checkpoint and stops (`Interrupt`; the CLI exits 130 for both); a second signal stops at once.

Resume: if <logdir> holds a checkpoint, the run continues from it (refusing an incompatible
config, naming the differing fields). Env episodes in progress at the checkpoint are not
restored: every env starts its next scheduled episode (is_first=True), so replay windows stay
valid; everything else (replay, counters, optimisers, RNGs, seed schedule) is restored exactly.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import threading
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch
from threadpoolctl import threadpool_limits

from cpp_mujoco import agents as agent_registry
from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training import replay_files
from cpp_mujoco.training.config import TrainConfig, config_diff
from cpp_mujoco.training.driver import Driver
from cpp_mujoco.training.envs import eval_seeds, make_task_env, max_steps, train_env_fns
from cpp_mujoco.training.episodes import write_report
from cpp_mujoco.training.logging import Logger
from cpp_mujoco.training.replay import Replay, base_fields
from cpp_mujoco.training.replay_files import ReplayFiles

COUNTERS = ("env_steps", "updates", "episodes", "successes", "iteration")


def set_threads(threads: int) -> None:
    """torch intra-op threads and numpy's BLAS threads (CPP's memory reads). Auto: half the cores.
    On a 2-core CPU torch's spinning OpenMP threads fight the renderer's (Mesa llvmpipe) threads:
    2 threads made a debug update ~6x slower than 1 in the full loop, and numpy's default BLAS
    threads cost CPP's evaluation 3-10 % beside a busy core
    (benchmarks/results/eval_speed_blas_threads.md)."""
    n = threads if threads > 0 else max(1, (os.cpu_count() or 2) // 2)
    torch.set_num_threads(n)
    threadpool_limits(n, user_api="blas")


class IncompatibleConfig(ValueError):
    pass


def _due(every: int | None, now: int, before: int) -> bool:
    return bool(every) and now // every > before // every


def replay_spec(obs_space: gym.spaces.Dict, actions: ActionSpec, observers: list, agent_fields: dict) -> dict:
    spec = {k: (s.shape, s.dtype) for k, s in obs_space.spaces.items()}
    spec.update(base_fields(actions))
    spec.update(agent_fields)   # what the agent's acting step records (CPP's cognition)
    for o in observers:
        spec.update(o.fields)
    return spec


class Interrupt:
    """SIGINT (Ctrl-C) or SIGTERM (`timeout`, Slurm preemption, `docker stop`) during training,
    deferred to a step boundary: the loop finishes the step it is in, writes a checkpoint and stops,
    so a stop never loses more than one step (a second signal stops at once). `requested` is the
    first signal's name. The handlers are installed only in the main thread, the one signal
    handlers run in, and only inside the `with` block: the previous ones are restored on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.requested: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> "Interrupt":
        self.requested = None
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = signal.Signals(signum).name

    def __exit__(self, *exc) -> None:
        for s, previous in self._previous.items():
            # None: a handler installed outside Python, which cannot be reinstalled; the default
            # action at least still stops the process.
            signal.signal(s, signal.SIG_DFL if previous is None else previous)
        self._previous = {}


class Trainer:
    def __init__(self, cfg: TrainConfig, env_fns: Callable[[list[int] | None], list] | None = None,
                 build_agent: Callable | None = None, make_eval_env: Callable[[], gym.Env] | None = None,
                 checkpoint: str | None = None, hook: Any = None):
        self.cfg = cfg
        # hook.on_step(trainer, step, info, agent_info) after every env step (e.g. the live viewer's
        # feed, cpp_mujoco.viewer.live); it must be cheap and must not block.
        self.hook = hook
        self.logdir = Path(cfg.run.logdir)
        self.env_fns = env_fns or (lambda episodes: train_env_fns(cfg, episodes))
        self.build_agent = build_agent or agent_registry.build
        self.make_eval_env = make_eval_env or (lambda: make_task_env(cfg))
        self.checkpoint_path = checkpoint
        self.counters = {k: 0 for k in COUNTERS}
        self.rng = np.random.default_rng(cfg.run.seed)
        self.interrupt = Interrupt()

    # -- setup --------------------------------------------------------------------------------
    def _find_resume(self) -> Path | None:
        if self.checkpoint_path:
            return Path(self.checkpoint_path)
        return ckpt.latest(self.logdir / "checkpoints")

    def _check_compatible(self, saved: dict[str, Any]) -> None:
        try:
            diff = config_diff(saved, self.cfg.to_dict())
        except ValueError as e:   # not readable as today's config
            raise IncompatibleConfig(f"{self.logdir} holds a run whose config cannot be read ({e}); refusing "
                                     f"to resume. Use another --logdir.") from None
        if diff:
            raise IncompatibleConfig(
                f"{self.logdir} holds a run with a different config; refusing to resume. Differing "
                f"fields: {'; '.join(diff)}. Use another --logdir, or rerun with the saved values.")

    def _warm_start(self, source: str) -> Path:
        """Load the agent of another run's checkpoint (the newest of a run directory, or the one
        named): networks, optimisers and return normalisers, and with `init_replay` its replay's
        steps. Counters and the observers' state (cognition memory, feature statistics) start fresh:
        they belong to the other run's env streams. Refuses another agent, an agent config that
        differs beyond the training hyperparameters (agent.config.TUNABLE_FIELDS), or (with
        `init_replay`) a replay that does not fit; the run then does not start. The observers
        rewrite what they label in the loaded replay where this run labels it differently
        (`Observer.relabel`: e.g. another intrinsic reward)."""
        try:
            found = ckpt.find(source)
        except ValueError as e:
            raise ValueError(f"init_from={source}: no checkpoint there ({e})") from None
        manifest, state, replay = ckpt.load(found, with_replay=self.cfg.run.init_replay)
        try:
            source_cfg = TrainConfig.from_dict(manifest["config"])
        except ValueError as e:
            raise IncompatibleConfig(f"init_from={found}: its config cannot be read ({e}); nothing was loaded") from None
        saved_agent = source_cfg.run.agent
        if saved_agent != self.cfg.run.agent:
            raise IncompatibleConfig(f"init_from={found} holds a {saved_agent!r} agent; this run trains {self.cfg.run.agent!r}")
        if self.cfg.run.init_replay and replay is None:
            raise IncompatibleConfig(f"init_replay: {found} holds no replay; nothing was loaded")
        try:
            self.agent.load_state_dict(state["agent"], warm_start=True)
        except ValueError as e:
            raise IncompatibleConfig(f"init_from={found}: {e}; nothing was loaded") from None
        if replay is not None:
            try:
                self.replay.extend(replay)
                for o in self.observers:
                    o.relabel(self.replay, source_cfg)
            except ValueError as e:
                raise IncompatibleConfig(f"init_replay from {found}: {e}") from None
        return found

    def setup(self) -> None:
        cfg = self.cfg
        resume = self._find_resume()
        loaded = None
        if resume is not None:
            manifest, state, replay_state = ckpt.load(resume)  # verifies; raises on corruption
            self._check_compatible(manifest["config"])
            loaded = (manifest, state, replay_state)
        elif (self.logdir / "config.json").exists():
            self._check_compatible(json.loads((self.logdir / "config.json").read_text()))
        self.logdir.mkdir(parents=True, exist_ok=True)
        cfg.save(self.logdir / "config.json")
        set_threads(cfg.run.threads)
        torch.manual_seed(cfg.run.seed)
        random.seed(cfg.run.seed)
        np.random.seed(cfg.run.seed % 2 ** 32)
        episodes = loaded[1]["env_episodes"] if loaded else None
        self.driver = Driver(self.env_fns(episodes), cfg.env.vector)
        self.built = self.build_agent(cfg, self.driver.obs_space, self.driver.act_space)
        self.agent, self.observers = self.built.agent, self.built.observers
        acfg = self.agent.config
        self.batch_size, self.batch_length = acfg.batch_size, acfg.batch_length
        obs_space = agent_registry.agent_obs_space(self.driver.obs_space, self.observers)
        self.obs_keys = list(self.driver.obs_space.spaces) + [k for o in self.observers for k in o.policy_keys]
        self.obs_keys += [k for k in self.agent.inputs if k not in self.obs_keys]
        self.replay = Replay(replay_spec(obs_space, self.driver.actions, self.observers, self.agent.fields),
                             cfg.replay.capacity,
                             cfg.env.num_envs, self.batch_length, seed=cfg.run.seed,
                             rewarded_fraction=cfg.replay.rewarded_fraction, rewarded_beta=cfg.replay.rewarded_beta)
        self.replay_files = ReplayFiles(self.logdir / "checkpoints" / replay_files.FOLDER)
        self.resumed_from = self.initialised_from = None
        if not loaded and cfg.run.init_from:
            self.initialised_from = str(self._warm_start(cfg.run.init_from))
        if loaded:
            manifest, state, replay_state = loaded
            self.agent.load_state_dict(state["agent"])
            for o, s in zip(self.observers, state["observers"]):
                o.load_state_dict(s)
            self.counters.update(state["counters"])
            self.rng.bit_generator.state = state["loop_rng"]
            if replay_state is not None:
                self.replay.load_state_dict(replay_state)
                if "files" in replay_state:   # the replay is those files again: only later changes get written
                    self.replay_files.adopt(replay_state["files"])
                    self.replay.dirty[:] = False
            ckpt.set_rng_state(state["rng"])
            self.resumed_from = str(resume)
        self.logger = Logger(self.logdir, cfg.run.steps, self.counters["env_steps"],
                             resume_step=self.counters["env_steps"] if loaded else None, progress=cfg.run.progress,
                             prefill=cfg.run.prefill)
        if loaded:
            self.logger.episodes = self.counters["episodes"]
            self.logger.message(f"resumed from {resume} at env step {self.counters['env_steps']}, "
                                f"{self.counters['updates']} updates")
            self.logger.write(self.counters["env_steps"], {"resumed_from": str(resume)}, kind="resume")
        elif self.initialised_from:
            self.logger.message(f"agent initialised from {self.initialised_from}")
            self.logger.write(0, {"initialised_from": self.initialised_from}, kind="init")
        self._eval_envs: list[gym.Env] | None = None

    # -- checkpoints --------------------------------------------------------------------------
    def save_checkpoint(self) -> Path:
        state = {"agent": self.agent.state_dict(), "observers": [o.state_dict() for o in self.observers],
                 "counters": dict(self.counters), "loop_rng": self.rng.bit_generator.state,
                 "rng": ckpt.rng_state(), "env_episodes": self.driver.episodes_started()}
        return ckpt.save(self.logdir / "checkpoints", self.counters["env_steps"], state,
                         self.replay_files.write(self.replay), self.cfg.to_dict(), keep=self.cfg.run.keep_checkpoints)

    # -- evaluation and images ----------------------------------------------------------------
    def evaluate(self, episodes: int) -> dict[str, Any]:
        from cpp_mujoco.training.episodes import run_episodes, summarize

        if self._eval_envs is None:
            self._eval_envs = [self.make_eval_env() for _ in range(max(1, min(episodes, 4)))]
        torch_state = torch.get_rng_state()
        results = run_episodes(self.agent, self.make_eval_env, eval_seeds(episodes), mode="mode",
                               observers=self.observers, envs=self._eval_envs, progress=self.cfg.run.progress)
        torch.set_rng_state(torch_state)  # evaluation does not perturb training's RNG stream
        return {"summary": summarize(results), "per_episode": results}

    def open_loop_png(self) -> None:
        from cpp_mujoco.training.openloop import grid, open_loop, save_png

        if not self.replay.can_sample():
            return
        length = min(self.batch_length, 16)
        state = self.replay.rng.bit_generator.state
        batch = self.replay.sample(4, length)
        self.replay.rng.bit_generator.state = state  # keep the training sample stream unchanged
        context = min(5, length - 1)
        truth, pred = open_loop(self.agent, batch, context)
        image = grid(truth, pred, context)
        step = self.counters["env_steps"]
        save_png(image, self.logdir / "openloop" / f"openloop_{step:09d}.png")
        self.logger.image("openloop", image, step)

    # -- the loop -----------------------------------------------------------------------------
    def policy_obs(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {k: step[k] for k in self.obs_keys + ["is_first"]}

    def run(self) -> dict[str, Any]:
        self.setup()
        try:
            with self.interrupt:
                return self._run()
        finally:
            self.close()

    def _run(self) -> dict[str, Any]:
        cfg, c = self.cfg, self.counters
        if c["env_steps"] >= cfg.run.steps and (self.logdir / "eval.json").exists():
            self.logger.message(f"{self.logdir} is complete ({c['env_steps']} env steps); raise --steps to go on")
            return {"env_steps": c["env_steps"], "updates": c["updates"], "episodes": c["episodes"],
                    "complete": True}
        step, info = self.driver.reset()
        for o in self.observers:
            step.update(o.on_step(step, info))
        state, agent_info = None, None
        obs = self.policy_obs(step)
        self.agent.settle(obs, state)
        hook = self.hook
        if hook is not None:
            hook.on_step(self, step, info, None)
        train_metrics: dict[str, list[float]] = {}
        update_seconds: list[float] = []
        episode_rows: list[dict[str, float]] = []
        per_update = self.batch_size * self.batch_length
        last_ckpt_step = -1
        while c["env_steps"] < cfg.run.steps:
            # Act on the current step, then store it (the stored action is the one that led here).
            if c["env_steps"] < cfg.run.prefill:
                action, state, agent_info = self.agent.random_step(obs, state, self.rng)
            else:
                action, state, agent_info = self.agent.policy(obs, state)
            step.update(agent_info.get("record", {}))
            for o in self.observers:
                step.update(o.on_policy(step, agent_info))
            index = self.replay.add(step)
            for o in self.observers:
                o.on_added(index, step, agent_info, self.replay)
            before = c["env_steps"]
            step, info, episodes = self.driver.step(action)
            for o in self.observers:
                step.update(o.on_step(step, info))
            obs = self.policy_obs(step)
            self.agent.settle(obs, state)   # before anything reads the agent's state
            c["env_steps"] += cfg.env.num_envs
            c["iteration"] += 1
            if hook is not None:
                hook.on_step(self, step, info, agent_info)
            now = c["env_steps"]
            for ep in episodes:
                c["episodes"] += 1
                c["successes"] += int(ep.success)
                self.logger.episode(ep.success)
                episode_rows.append({"episode/return": ep.ret, "episode/length": ep.length,
                                     "episode/success": float(ep.success)})
            # Train: replayed steps per env step = train_ratio.
            if now >= cfg.run.prefill and self.replay.can_sample():
                due = math.floor((now - cfg.run.prefill) * cfg.run.train_ratio / per_update)
                while c["updates"] < due:
                    batch = self.replay.sample(self.batch_size)
                    started = time.perf_counter()
                    metrics = self.agent.train(batch)
                    # The gradient step alone, sampling excluded (sheeprl's Time/sps_train measures the same).
                    update_seconds.append(time.perf_counter() - started)
                    c["updates"] += 1
                    for k, v in metrics.items():
                        train_metrics.setdefault(k, []).append(v)
            rates = self.logger.progress(now, c["updates"])
            if _due(cfg.run.log_every, now, before) or now >= cfg.run.steps:
                row = {f"train/{k}": float(np.mean(v)) for k, v in train_metrics.items()}
                if episode_rows:
                    row.update({k: float(np.mean([r[k] for r in episode_rows])) for k in episode_rows[0]})
                if update_seconds:
                    row["perf/update_s"] = float(np.mean(update_seconds))
                if self.agent.device.type == "cuda":
                    row["perf/cuda_max_memory_gb"] = torch.cuda.max_memory_allocated(self.agent.device) / 2 ** 30
                row.update({"perf/env_sps": rates["env_sps"], "perf/updates_per_s": rates["updates_per_s"],
                            "counters/updates": c["updates"], "counters/episodes": c["episodes"],
                            "counters/replay_steps": len(self.replay)})
                for o in self.observers:
                    row.update(o.metrics())
                self.logger.write(now, row)
                train_metrics, episode_rows, update_seconds = {}, [], []
            if _due(cfg.run.video_every, now, before):
                self.open_loop_png()
            if _due(cfg.run.eval_every, now, before) and now < cfg.run.steps:
                ev = self.evaluate(cfg.run.eval_episodes)
                self.logger.write(now, {f"eval/{k}": v for k, v in ev["summary"].items()}, kind="eval")
            if _due(cfg.run.checkpoint_every, now, before):
                self.save_checkpoint()
                last_ckpt_step = now
            if self.interrupt.requested:
                if last_ckpt_step != now:
                    self.save_checkpoint()
                self.logger.message(f"interrupted: checkpoint written at env step {now} ({self.interrupt.requested})")
                raise KeyboardInterrupt
        # End of run: final checkpoint and evaluation (eval.json).
        if last_ckpt_step != c["env_steps"]:
            self.save_checkpoint()
        report: dict[str, Any] = {"env_steps": c["env_steps"], "updates": c["updates"], "episodes": c["episodes"]}
        if cfg.run.eval_episodes:
            t0 = time.time()
            ev = self.evaluate(cfg.run.eval_episodes)
            self.logger.write(c["env_steps"], {f"eval/{k}": v for k, v in ev["summary"].items()}, kind="eval")
            env = self.make_eval_env()
            limit = max_steps(env)
            env.close()
            write_report(self.logdir / "eval.json", cfg, ckpt.latest(self.logdir / "checkpoints"), c["env_steps"],
                         cfg.run.eval_episodes, "mode", limit, ev["summary"], ev["per_episode"], time.time() - t0)
            report["eval"] = ev["summary"]
        return report

    def close(self) -> None:
        if getattr(self, "logger", None) is not None:
            self.logger.close()
        if getattr(self, "driver", None) is not None:
            self.driver.close()
        for env in getattr(self, "_eval_envs", None) or []:
            env.close()
        self._eval_envs = None


def train(cfg: TrainConfig, checkpoint: str | None = None, hook: Any = None) -> dict[str, Any]:
    """Run (or resume) training for a resolved config. `hook`: see `Trainer` (the live viewer's
    feed: `cpp_mujoco.viewer.live.train_with_view`, which `train --view` uses)."""
    return Trainer(cfg, checkpoint=checkpoint, hook=hook).run()


__all__ = ["Trainer", "train", "IncompatibleConfig", "replay_spec"]
