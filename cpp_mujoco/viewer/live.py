"""The viewer fed from a training run (``cpp-mujoco train --view``) and from a checkpoint policy
(``cpp-mujoco view --policy RUN_OR_CHECKPOINT``).

Training side, :class:`LiveFeed` (the trainer's ``hook``): after every vector-env step the trainer
calls ``feed.on_step(trainer, step, info, agent_info)``. The hook only copies env 0's small arrays
(the 64x64 frame, the info scalars, the qpos/mocap poses of its world and the forager's view
angles) into a one-frame *latest slot*; frames the viewer has not taken yet are overwritten
(dropped), so a slow or absent browser never stalls training. When env 0 starts an episode the
hook also copies its ``MjModel`` (~1 ms; the worlds are re-laid out at every reset) so the viewer
can rebuild the static scene.

Viewer side, :class:`TrainingViewer` (a :class:`~cpp_mujoco.viewer.app.Viewer` without an env of
its own): its loop takes the latest frame at :attr:`speed` frames/s on its private thread, poses a
*mirror* of env 0 (its own model copy + MjData, ``mj_kinematics`` only) and updates the 3D scene and
the panels from it. Nothing ever touches env 0's EGL context or its live ``MjData`` from another
thread; with ``--vector async`` env 0 lives in another process and only the panels are shown.
"""

from __future__ import annotations

import copy
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import mujoco
import numpy as np
import torch

from cpp_mujoco.training.episodes import evaluation_state, evaluation_step
from cpp_mujoco.training.loop import train
from cpp_mujoco.training.run_dir import load_run_agent
from cpp_mujoco.viewer.app import Viewer

PROBE_KEYS = ("reconstruction", "affordance", "imagination", "imagination_jumps", "phase", "U", "theta",
              "jump", "memories", "memory_scores", "text")


def env0_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """Env 0's entries of a gymnasium vector-env info dict (``_key`` masks respected)."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        mask = info.get("_" + k)
        if mask is not None and not bool(np.asarray(mask)[0]):
            continue
        if isinstance(v, Mapping):
            out[k] = env0_info(v)
        else:
            x = np.asarray(v)[0] if np.ndim(v) else v
            out[k] = x.item() if isinstance(x, np.generic) else x
    return out


class _Mirror:
    """Stand-in for env 0's ``scene`` (and its ``unwrapped``) on the viewer thread: a private model
    copy, its own MjData posed from the frames, and a copy of the forager (its view angles set)."""

    def __init__(self, model: mujoco.MjModel, forager):
        self.model = model
        self.data = mujoco.MjData(model)
        self.forager = copy.copy(forager)
        self.scene = self
        self.unwrapped = self

    def pose(self, world: dict[str, np.ndarray]) -> None:
        d = self.data
        d.qpos[:] = world["qpos"]
        if self.model.nmocap:
            d.mocap_pos[:] = world["mocap_pos"]
            d.mocap_quat[:] = world["mocap_quat"]
        self.forager.yaw, self.forager.pitch = world["yaw"], world["pitch"]
        mujoco.mj_kinematics(self.model, d)

    def affordance_label(self):  # no renderer here: the overlay shows the agent's map only
        return None

    def close(self) -> None:
        pass


class _NoScene:
    """Env 0 is not in this process (async vector env): panels only."""

    scene = None

    def __init__(self):
        self.unwrapped = self

    def affordance_label(self):
        return None

    def close(self) -> None:
        pass


class LiveFeed:
    """The trainer's per-step hook: copies env 0's small arrays into a latest slot (never blocks)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._slot: dict[str, Any] | None = None
        self._scene_gen = 0  # bumped at each env 0 episode start (with a model copy)
        self._model: mujoco.MjModel | None = None
        self._forager = None
        self._scene_src = None
        self._resolved = False
        self._episode_step = 0
        self.frames_in = 0  # frames offered by the trainer
        self.hook_seconds = 0.0  # total time spent in on_step (trainer side)

    def _env0_scene(self, trainer):
        if not self._resolved:
            self._resolved = True
            envs = getattr(getattr(trainer, "driver", None), "envs", None)
            sub = getattr(envs, "envs", None)  # SyncVectorEnv keeps its envs in-process
            scene = getattr(getattr(sub[0], "unwrapped", None), "scene", None) if sub else None
            self._scene_src = scene if hasattr(scene, "model") and hasattr(scene, "forager") else None
        return self._scene_src

    def on_step(self, trainer, step: Mapping[str, np.ndarray], info: Mapping[str, Any],
                agent_info: Mapping[str, Any] | None = None) -> None:
        t0 = time.perf_counter()
        first = bool(np.asarray(step["is_first"])[0])
        self._episode_step = 0 if first else self._episode_step + 1
        frame: dict[str, Any] = {"episode_step": self._episode_step,
                                 "rgb": np.array(step["rgb"][0]) if "rgb" in step else None,
                                 "reward": float(np.asarray(step["reward"])[0]),
                                 "is_first": first,
                                 "info": env0_info(info),
                                 "env_steps": int(trainer.counters["env_steps"]),
                                 "updates": int(trainer.counters["updates"]),
                                 "episodes": int(trainer.counters["episodes"]),
                                 "successes": int(trainer.counters["successes"])}
        if agent_info:
            probe = {}
            for k in PROBE_KEYS:
                if k in agent_info and agent_info[k] is not None:
                    v = agent_info[k]
                    probe[k] = np.array(v[0]) if np.ndim(v) else v
            frame["probe"] = probe
        scene = self._env0_scene(trainer)
        new_model = None
        if scene is not None:
            d = scene.data
            frame["world"] = {"qpos": d.qpos.copy(), "mocap_pos": d.mocap_pos.copy(),
                              "mocap_quat": d.mocap_quat.copy(), "yaw": float(scene.forager.yaw),
                              "pitch": float(scene.forager.pitch)}
            if frame["is_first"] or self._model is None:
                new_model = (copy.deepcopy(scene.model), copy.copy(scene.forager))
        with self._lock:
            if new_model is not None:
                self._model, self._forager = new_model
                self._scene_gen += 1
            frame["scene_gen"] = self._scene_gen
            self._slot = frame
            self.frames_in += 1
        self.hook_seconds += time.perf_counter() - t0

    def take(self) -> tuple[dict[str, Any] | None, tuple | None]:
        """The newest frame (None when nothing new) and the (gen, model, forager) of its scene."""
        with self._lock:
            frame, self._slot = self._slot, None
            scene = (self._scene_gen, self._model, self._forager) if self._model is not None else None
        return frame, scene


class _FrameProbe:
    """AgentProbe over the probe dict of the frame being shown."""

    def __init__(self):
        self.data: dict[str, Any] = {}

    def probe(self) -> Mapping[str, Any]:
        return self.data


class TrainingViewer(Viewer):
    """The viewer page of a training run: panels and the 3D world of env 0, fed by a :class:`LiveFeed`.

    The controls that would change the env (task, policy, reset, keyboard) are disabled; play/pause
    and the speed slider set how often the page takes a frame (frames/s)."""

    def __init__(self, feed: LiveFeed, task: str, port: int = 0, host: str = "127.0.0.1", speed: float = 3.0,
                 label: str = "training", verbose: bool = False):
        self.feed = feed
        self.frames_shown = 0
        self.update_total = 0.0  # seconds spent updating the page from frames
        self.label = label
        self._gen = -1
        self._mirror: _Mirror | None = None
        self.training: dict[str, int] = {}
        cpp_task = not task.startswith("dmc/")
        super().__init__(task=task if cpp_task else "HarvestLog-v0", policy="random", seed=0, port=port, host=host,
                         speed=speed, verbose=verbose)
        if not cpp_task:  # a dm_control run: no forager world to mirror, panels only
            self.task = task
        self.controls.lock_env()
        self.status.markdown.content = f"**{self.task}** · waiting for the trainer's first step..."

    # ---- env-thread overrides (no env: a mirror fed by the trainer) ---------------------------
    def _load(self, task: str, policy: str, seed: int) -> None:
        self.task = task
        self.env = _NoScene()
        self.policy_name = policy
        self.policy = None
        self._frame_probe = _FrameProbe()

    def _make_policy(self, seed: int | None) -> None:
        self.policy = None

    def _reset(self, seed: int | None) -> dict[str, Any]:
        return dict(self.info)

    def _step(self, action: int | None) -> dict[str, Any]:
        frame, scene = self.feed.take()
        if frame is None:
            return {}
        t0 = time.perf_counter()
        rebuilt = False
        if scene is not None and scene[0] != self._gen and "world" in frame:
            self._gen = scene[0]
            self._mirror = _Mirror(scene[1], scene[2])
            self.env = self._mirror
            self._mirror.pose(frame["world"])
            self.sync.rebuild(self._mirror)
            rebuilt = True
        elif self._mirror is not None and "world" in frame:
            self._mirror.pose(frame["world"])
            self.sync.update(self._mirror)
        self.obs = {"rgb": frame["rgb"]} if frame["rgb"] is not None else self.obs
        self.info = frame["info"]
        self.training = {k: frame[k] for k in ("env_steps", "updates", "episodes", "successes")}
        self.total_steps = frame["env_steps"]
        self.episode, self.successes = frame["episodes"], frame["successes"]
        self.episode_step = frame["episode_step"]
        if "probe" in frame:
            if self.probe is None:
                self._attach_probe(self._frame_probe)
            self._frame_probe.data = frame["probe"]
        self._poll_probe()
        self._push_history(frame["reward"], boundary=frame["is_first"])
        if self.obs is not None:
            self._refresh_panels()
        self.cameras.aim(reset=rebuilt)
        self.frames_shown += 1
        self.update_seconds = time.perf_counter() - t0
        self.update_total += self.update_seconds
        return dict(self.info, env_steps=frame["env_steps"])

    def _refresh_panels(self) -> None:
        # The overlay needs a label render (GL): only the agent's own map is shown here.
        self.show_affordance = self.show_affordance and "affordance" in self.probe_data
        super()._refresh_panels()

    def _status_head(self) -> str:
        return (f"**{self.task}** · {self.label} · env step {self.training['env_steps']} · "
                f"{self.training['updates']} updates")


class LiveView:
    """What ``train --view`` attaches to the trainer: a feed (the hook) and its page, served in
    background threads for the run's lifetime."""

    def __init__(self, task: str, port: int = 8080, host: str = "127.0.0.1", speed: float = 3.0):
        self.feed = LiveFeed()
        self.viewer = TrainingViewer(self.feed, task, port=port, host=host, speed=speed)
        print(f"cpp-mujoco train viewer: {self.viewer.url}", flush=True)
        self.viewer.start()

    def on_step(self, trainer, step, info, agent_info=None) -> None:
        self.feed.on_step(trainer, step, info, agent_info)

    @property
    def url(self) -> str:
        return self.viewer.url

    def close(self) -> None:
        self.viewer.close()


def train_with_view(cfg, checkpoint: str | None = None, port: int = 8080) -> dict[str, Any]:
    """`cpp-mujoco train --view`: run (or resume) training with its live page on `port`."""
    live = LiveView(cfg.env.task, port=port)
    try:
        return train(cfg, checkpoint=checkpoint, hook=live)
    finally:
        live.close()


# ---- a trained agent as a viewer policy ---------------------------------------------------------
class CheckpointPolicy:
    """A viewer policy (``policy(obs, info) -> action``, ``reset()``) acting with the actor's mode,
    and an AgentProbe showing the world model's prior reconstruction of the current frame."""

    def __init__(self, built, obs_keys: list[str] | None = None, reconstruct: bool = True):
        self.agent = built.agent
        self.evaluators = [o.evaluator(1) for o in built.observers]  # e.g. the affordance channel
        self.reconstruct = reconstruct
        self.obs_keys = obs_keys
        self.state = evaluation_state(self.agent, 1)   # CPP: a fork of the run's cognition
        self.first = True
        self.last_action = 0
        self.data: dict[str, Any] = {}
        self.steps = 0

    def reset(self) -> None:
        self.state, self.first, self.last_action = evaluation_state(self.agent, 1), True, 0

    def __call__(self, obs: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> int:
        step = {k: np.asarray(v)[None] for k, v in obs.items()}
        # The viewer hands no reward to a policy: cognition sees r_t = 0 (the task ends on the only non-zero one).
        step.update(is_first=np.array([self.first]), action=np.array([self.last_action]),
                    reward=np.zeros(1, np.float32), is_terminal=np.zeros(1, bool))
        with torch.no_grad():
            action, self.state, ainfo = evaluation_step(self.agent, self.evaluators, step, list(obs), self.state,
                                                        predict=self.reconstruct)
        self.first, self.last_action = False, int(action[0])
        self.steps += 1
        data: dict[str, Any] = {}
        recon = (ainfo.get("prior_recon") or {}).get("rgb") if self.reconstruct else None
        if recon is not None:
            data["reconstruction"] = np.clip(np.asarray(recon[0]), 0.0, 1.0)
        for k in PROBE_KEYS:
            if k in ainfo and ainfo[k] is not None and k not in data:
                v = ainfo[k]
                data[k] = np.asarray(v)[0] if np.ndim(v) else v
        self.data = data
        return int(action[0])

    def probe(self) -> Mapping[str, Any]:
        return self.data


def checkpoint_viewer(path: str | Path, task: str | None = None, seed: int = 0, port: int = 0,
                      host: str = "127.0.0.1", speed: float = 20.0) -> Viewer:
    """A :class:`Viewer` acting with a trained agent (run logdir or checkpoint folder)."""
    cfg, built, ck, manifest = load_run_agent(path)
    if cfg.env.task.startswith("dmc/"):
        raise ValueError("the viewer shows cpp_mujoco tasks only, not dmc/ tasks")
    policy = CheckpointPolicy(built)
    name = f"checkpoint@{manifest.get('step', '?')}"
    viewer = Viewer(task=task or cfg.env.task, policy=name, seed=seed, port=port, host=host, speed=speed,
                    extra_policies={name: lambda env, seed=None: policy}, probe=policy)
    viewer.checkpoint = str(ck)
    return viewer


__all__ = ["LiveFeed", "LiveView", "TrainingViewer", "CheckpointPolicy", "checkpoint_viewer",
           "env0_info"]
