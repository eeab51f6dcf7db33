"""The live browser viewer (docs/viewer.md): a viser page showing the world, the forager's view and,
when an agent is attached, its cognitive state.

:class:`Viewer` is the composition: it owns the env and its policy, the thread they live on
(`worker`), the background loop, the 3D scene (`scene_sync`) and the page's panels, each built and
refreshed by its own module: the status lines (`status`), the frame and affordance overlay
(`frame`), the phase_gt timeline and distance / reward chart (`history`), the controls
(`controls`), the agent's cognition panels (`agent_panel`) and the browsers' cameras (`cameras`).

Threading: the env (and its EGL context, which is bound to one thread) lives on a single private
worker thread. Every env operation (``step``, ``reset``, task/policy switches, GUI callbacks) is
run there, so :meth:`Viewer.step` can be called from any thread, the background loop
(:meth:`start` / :meth:`stop` / :meth:`run`) and the browser controls never race, and viser's own
threads only ever see handle updates.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any, Callable, Mapping

import gymnasium as gym
import numpy as np
import viser

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.envs.registration import get_spec, specs
from cpp_mujoco.viewer.agent_panel import AgentPanel
from cpp_mujoco.viewer.cameras import Cameras
from cpp_mujoco.viewer.controls import Controls
from cpp_mujoco.viewer.frame import FramePanel
from cpp_mujoco.viewer.history import History, HistoryPanel, push_step
from cpp_mujoco.viewer.panels import AgentProbe, read_probe
from cpp_mujoco.viewer.scene_sync import SceneSync
from cpp_mujoco.viewer.status import StatusPanel
from cpp_mujoco.viewer.worker import EnvThread

log = logging.getLogger(__name__)

POLICY_NAMES = ("random", "oracle", "keyboard")


def short_task(task: str) -> str:
    """A task's name without its namespace ("HarvestLog-v0" for "cpp_mujoco/HarvestLog-v0" or itself)."""
    return get_spec(task).id.split("/", 1)[1]


def _server(host: str, port: int, verbose: bool) -> viser.ViserServer:
    """A viser server lit and themed for the page."""
    server = viser.ViserServer(host=host, port=port, verbose=verbose)
    server.scene.set_up_direction("+z")
    # Soft, even light so the flat-shaded blocks keep their colours (the default HDRI washes them out).
    server.scene.configure_environment_map(None)
    server.scene.configure_default_lights(enabled=False)
    server.scene.add_light_ambient("/lights/ambient", color=(255, 255, 255), intensity=1.8)
    server.scene.add_light_directional("/lights/sun", color=(255, 250, 235), intensity=1.5,
                                       position=(30.0, -20.0, 60.0), cast_shadow=False)
    server.gui.configure_theme(control_width="large", show_share_button=False, dark_mode=False)
    return server


class Viewer:
    """A viser server mirroring one env. ``port=0`` picks a free port; :attr:`port` is the real one.

    Drive it from Python with :meth:`step` / :meth:`reset`, or let :meth:`start` (background thread)
    or :meth:`run` (blocking) step it at :attr:`speed` steps per second while playing.
    """

    def __init__(self, task: str = "HarvestLog-v0", policy: str = "random", seed: int = 0, port: int = 0,
                 host: str = "127.0.0.1", probe: AgentProbe | None = None, obs_size: int = 64,
                 history: int = 256, speed: float = 20.0, playing: bool = True, verbose: bool = False,
                 extra_policies: Mapping[str, Callable] | None = None):
        # extra_policies: name -> factory(env, seed=...) -> policy(obs, info) (e.g. a checkpoint).
        self.extra_policies = dict(extra_policies or {})
        self.policy_names = POLICY_NAMES + tuple(n for n in self.extra_policies if n not in POLICY_NAMES)
        if policy not in self.policy_names:
            raise ValueError(f"policy must be one of {self.policy_names}, got {policy!r}")
        self.env_thread = EnvThread()
        self.obs_size = obs_size
        self.server = _server(host, port, verbose)
        self.host, self.port = host, int(self.server.get_port())
        self.sync = SceneSync(self.server)
        self.history = History(history)
        self.probe: AgentProbe | None = None
        self.probe_data: dict[str, Any] = {}
        self.env: gym.Env | None = None
        self.task, self.policy_name, self.seed = short_task(task), policy, int(seed)
        self.policy: Callable | None = None
        self.speed, self.playing = float(speed), bool(playing)
        self.show_affordance = True
        self.obs: dict[str, np.ndarray] | None = None
        self.info: dict[str, Any] = {}
        self.episode = self.episode_step = self.total_steps = self.successes = 0
        self.episode_return = 0.0
        self.step_seconds = 0.0  # EMA of env step time and of viewer update time
        self.update_seconds = 0.0
        self._stop = threading.Event()
        self._loop_thread: threading.Thread | None = None
        self._closed = False
        self._build_gui()
        self.cameras = Cameras(self.server, lambda: self.unwrapped.scene, self.env_thread.submit)
        self.env_thread.call(self._load, self.task, policy, self.seed)
        if probe is not None:
            self.attach_probe(probe)

    # ---- public API -----------------------------------------------------------------------------
    def step(self, action: int | None = None) -> dict[str, Any]:
        """One env step (``action`` overrides the policy) and the matching page update.
        Returns the step's info plus ``action``, ``reward``, ``terminated`` and ``truncated``;
        an ended episode is reset automatically (its env RNG continues, so runs stay reproducible)."""
        return self.env_thread.call(self._step, action)

    def reset(self, seed: int | None = None) -> dict[str, Any]:
        """Start a new episode; ``seed`` reproduces a world exactly (None continues the env RNG)."""
        return self.env_thread.call(self._reset, seed)

    def set_task(self, task: str, seed: int | None = None) -> None:
        self.env_thread.call(self._load, short_task(task), self.policy_name, self.seed if seed is None else int(seed))

    def set_policy(self, name: str) -> None:
        self.env_thread.call(self._set_policy, name)

    def attach_probe(self, probe: AgentProbe | None) -> None:
        """Attach (or with None, detach) an agent probe; its panels show only while attached."""
        self.env_thread.call(self._attach_probe, probe)

    def sync_now(self) -> None:
        """Wait until every queued command (e.g. from the browser) has run."""
        self.env_thread.call(lambda: None)

    def start(self) -> "Viewer":
        """Step in a background thread at :attr:`speed` while :attr:`playing`."""
        if self._loop_thread is None or not self._loop_thread.is_alive():
            self._stop.clear()
            self._loop_thread = threading.Thread(target=self._loop, name="cpp-mujoco-viewer-loop", daemon=True)
            self._loop_thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._loop_thread is not None and self._loop_thread is not threading.current_thread():
            self._loop_thread.join(timeout=5)
        self._loop_thread = None

    def run(self) -> None:
        """Step in this thread until :meth:`stop` is called (from another thread) or Ctrl-C."""
        self._stop.clear()
        try:
            self._loop()
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.stop()
        try:
            self.env_thread.call(self._close_env)
        finally:
            self.env_thread.shutdown()
            self.server.stop()

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    @property
    def unwrapped(self):
        return self.env.unwrapped

    # The connected clients, the last frame tiles and the page's handles under the names that tests
    # and tools read; each panel owns its own.
    clients = property(lambda self: self.cameras.clients)
    ego_image = property(lambda self: self.frame.ego_image)
    affordance_source = property(lambda self: self.frame.affordance_source)
    gui_view = property(lambda self: self.frame.view)
    gui_timeline = property(lambda self: self.history_panel.timeline)
    gui_task = property(lambda self: self.controls.task)
    gui_step = property(lambda self: self.controls.step)
    gui_keys = property(lambda self: self.controls.keys)
    gui_agent_folder = property(lambda self: self.agent_panel.folder)
    gui_recon = property(lambda self: self.agent_panel.reconstruction)
    gui_imag = property(lambda self: self.agent_panel.imagination)
    gui_agent_timeline = property(lambda self: self.agent_panel.timeline)
    gui_agent_chart = property(lambda self: self.agent_panel.chart)
    gui_memories = property(lambda self: self.agent_panel.memories)

    # ---- the loop -------------------------------------------------------------------------------
    def _loop(self) -> None:
        next_t = time.perf_counter()
        while not self._stop.is_set():
            if self.playing and self.policy_name != "keyboard":
                try:
                    self.step()
                except Exception:
                    log.exception("viewer step failed; pausing")
                    self.playing = False
                    self.env_thread.call(self.controls.refresh)
                next_t = max(next_t + 1.0 / max(self.speed, 0.1), time.perf_counter() - 0.5)
                self._stop.wait(max(0.0, next_t - time.perf_counter()))
            else:
                next_t = time.perf_counter()
                self._stop.wait(0.03)

    # ---- env-thread implementations -------------------------------------------------------------
    def _close_env(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None

    def _load(self, task: str, policy: str, seed: int) -> None:
        self._close_env()
        self.task = task
        self.env = gym.make(get_spec(task).id, width=self.obs_size, height=self.obs_size)
        self.successes = 0
        self.episode = 0
        self.history.clear()
        self.policy_name = policy
        self._reset(seed)
        self.controls.refresh()

    def _make_policy(self, seed: int | None) -> None:
        factory = self.extra_policies.get(self.policy_name) or POLICIES.get(self.policy_name)
        self.policy = None if self.policy_name == "keyboard" else factory(self.env, seed=seed)

    def _set_policy(self, name: str) -> None:
        if name not in self.policy_names:
            raise ValueError(f"policy must be one of {self.policy_names}, got {name!r}")
        self.policy_name = name
        self._make_policy(self.seed + self.episode)
        self.controls.refresh()

    def _reset(self, seed: int | None) -> dict[str, Any]:
        if seed is not None:
            self.seed = int(seed)
            self.episode = 0
            self.successes = 0
            self.history.clear()
            self._make_policy(self.seed)
        elif self.policy is None and self.policy_name != "keyboard":
            self._make_policy(self.seed)
        self.obs, self.info = self.env.reset(seed=seed)
        if self.policy is not None and hasattr(self.policy, "reset"):
            self.policy.reset()
        self.episode_step = 0
        self.episode_return = 0.0
        u = self.env.unwrapped
        self.sync.rebuild(u.scene)
        self._poll_probe()
        self._push_history(reward=0.0, boundary=True)
        self._refresh_panels()
        self.cameras.aim(reset=True)
        return dict(self.info)

    def _step(self, action: int | None) -> dict[str, Any]:
        t0 = time.perf_counter()
        if action is None:
            action = self.policy(self.obs, self.info) if self.policy is not None else ACTIONS.index("noop")
        action = int(action)
        self.obs, reward, terminated, truncated, self.info = self.env.step(action)
        t1 = time.perf_counter()
        self.episode_step += 1
        self.total_steps += 1
        self.episode_return += float(reward)
        out = dict(self.info, action=action, reward=float(reward), terminated=bool(terminated),
                   truncated=bool(truncated), episode=self.episode)
        if self.info.get("success"):
            self.successes += 1
        self._poll_probe()
        self._push_history(reward=float(reward))
        self.sync.update()
        self._refresh_panels()
        self.cameras.aim()
        t2 = time.perf_counter()
        self.step_seconds = 0.9 * self.step_seconds + 0.1 * (t1 - t0) if self.total_steps > 1 else t1 - t0
        self.update_seconds = 0.9 * self.update_seconds + 0.1 * (t2 - t1) if self.total_steps > 1 else t2 - t1
        if terminated or truncated:
            self.episode += 1
            self._reset(None)
        return out

    def _attach_probe(self, probe: AgentProbe | None) -> None:
        if probe is not None and not callable(getattr(probe, "probe", None)):
            raise TypeError("an AgentProbe needs a probe() -> dict method")
        self.probe = probe
        self.probe_data = {}
        self._poll_probe()
        self._refresh_panels()

    def _poll_probe(self) -> None:
        self.probe_data = read_probe(self.probe)

    def _push_history(self, reward: float, boundary: bool = False) -> None:
        push_step(self.history, self.total_steps, self.info, self.probe_data, reward, boundary)

    # ---- the page -------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.status = StatusPanel(gui)
        with gui.add_folder("World"):
            self.frame = FramePanel(gui)
            self.history_panel = HistoryPanel(gui)
        self.controls = Controls(gui, self, sorted(short_task(t) for t in specs()))
        self.agent_panel = AgentPanel(gui)

    def _refresh_panels(self) -> None:
        info, d = self.info, self.probe_data
        with self.server.atomic():
            self.frame.refresh(self.obs["rgb"], d.get("affordance"), self.unwrapped.affordance_label,
                               self.show_affordance)
            self.history_panel.refresh(self.history, str(info.get("phase_gt", "")))
            self.status.refresh(self._status_head(), self.episode, self.episode_step, self.successes, info)
            self.agent_panel.refresh(d, self.history, attached=self.probe is not None)

    def _status_head(self) -> str:
        """The status panel's head line: the task, the policy and the seed shown."""
        return f"**{self.task}** · policy **{self.policy_name}** · seed {self.seed}"

    # ---- introspection for tests and tools ---------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Plain values of the page's state (what a browser would see), for tests and logging."""
        return self.env_thread.call(lambda: {
            "task": self.task, "policy": self.policy_name, "seed": self.seed, "episode": self.episode,
            "episode_step": self.episode_step, "successes": self.successes,
            "phase_gt": self.history_panel.phase.value, "status": self.status.markdown.content,
            "static_digest": self.sync.static_digest(), "bodies": self.sync.body_poses(),
            "agent_visible": self.agent_panel.folder.visible, "chart_len": len(self.history_panel.chart.data[0]),
            "clients": len(self.cameras.clients),
        })


def serve(task: str = "HarvestLog-v0", policy: str = "random", seed: int = 0, port: int = 8080,
          host: str = "127.0.0.1", probe: AgentProbe | None = None, speed: float = 20.0,
          block: bool = True) -> Viewer:
    """Serve the viewer for ``cpp-mujoco view``: prints the URL and steps until Ctrl-C.

    With ``block=False`` the viewer steps in a background thread and is returned (call ``close()``).
    """
    viewer = Viewer(task=task, policy=policy, seed=seed, port=port, host=host, probe=probe, speed=speed)
    print(f"cpp-mujoco viewer: {viewer.url}  (task {viewer.task}, policy {policy}, seed {seed}; Ctrl-C to stop)",
          flush=True)
    if not block:
        return viewer.start()
    try:
        viewer.run()
    finally:
        viewer.close()
    return viewer
