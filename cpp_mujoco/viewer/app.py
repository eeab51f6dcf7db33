"""The live browser viewer (docs/design.md "Viewer"): a viser page showing the world, the forager's view and,
when an agent is attached, its cognitive state.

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
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable, Mapping

import gymnasium as gym
import numpy as np
import viser
from viser import uplot

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.envs.registration import get_spec, specs
from cpp_mujoco.viewer import panels
from cpp_mujoco.viewer.panels import AgentProbe, History
from cpp_mujoco.viewer.scene_sync import SceneSync

log = logging.getLogger(__name__)

POLICY_NAMES = ("random", "oracle", "keyboard")
_ACTION_ROWS = (
    ("View", ("yaw_left", "yaw_right", "pitch_up", "pitch_down")),
    ("Move", ("forward", "back", "strafe_left", "strafe_right")),
    ("Act", ("attack", "use", "jump_forward", "noop")),
)
_CHART_MAX_DIST = 60.0


def short_task(task: str) -> str:
    return get_spec(task).id.split("/", 1)[1]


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
        self._worker = ThreadPoolExecutor(1, thread_name_prefix="cpp-mujoco-viewer-env")
        self._worker_thread: threading.Thread | None = None
        self._call(self._mark_worker)
        self.obs_size = obs_size
        self.server = viser.ViserServer(host=host, port=port, verbose=verbose)
        self.host, self.port = host, int(self.server.get_port())
        self.server.scene.set_up_direction("+z")
        # Soft, even light so the flat-shaded blocks keep their colours (the default HDRI washes them out).
        self.server.scene.configure_environment_map(None)
        self.server.scene.configure_default_lights(enabled=False)
        self.server.scene.add_light_ambient("/lights/ambient", color=(255, 255, 255), intensity=1.8)
        self.server.scene.add_light_directional("/lights/sun", color=(255, 250, 235), intensity=1.5,
                                                position=(30.0, -20.0, 60.0), cast_shadow=False)
        self.server.gui.configure_theme(control_width="large", show_share_button=False, dark_mode=False)
        self.sync = SceneSync(self.server)
        self.history = History(history)
        self.probe: AgentProbe | None = None
        self.probe_data: dict[str, Any] = {}
        self.env: gym.Env | None = None
        self.task = short_task(task)
        self.policy_name = policy
        self.policy: Callable | None = None
        self.seed = int(seed)
        self.speed = float(speed)
        self.playing = bool(playing)
        self.follow = True
        self.show_affordance = True
        self.affordance_source = "label"
        self.ego_image = self.affordance_image = None
        self.obs: dict[str, np.ndarray] | None = None
        self.info: dict[str, Any] = {}
        self.episode = 0
        self.episode_step = 0
        self.total_steps = 0
        self.successes = 0
        self.episode_return = 0.0
        self.step_seconds = 0.0  # EMA of env step time and of viewer update time
        self.update_seconds = 0.0
        self._stop = threading.Event()
        self._loop_thread: threading.Thread | None = None
        self._closed = False
        self._cam_target: np.ndarray | None = None
        self.clients: dict[int, viser.ClientHandle] = {}
        self._build_gui()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._call(self._load, self.task, policy, self.seed)
        if probe is not None:
            self.attach_probe(probe)

    # ---- worker thread ------------------------------------------------------------------------
    def _mark_worker(self) -> None:
        self._worker_thread = threading.current_thread()

    def _call(self, fn: Callable, *args, **kwargs):
        """Run ``fn`` on the env thread and return its result (directly when already there)."""
        if threading.current_thread() is self._worker_thread:
            return fn(*args, **kwargs)
        return self._worker.submit(fn, *args, **kwargs).result()

    def _submit(self, fn: Callable, *args) -> Future:
        """Queue ``fn`` on the env thread without waiting (for GUI callbacks); errors are logged."""
        def run():
            try:
                fn(*args)
            except Exception:  # a bad click must not kill the viewer
                log.exception("viewer command failed")
        return self._worker.submit(run)

    # ---- public API -----------------------------------------------------------------------------
    def step(self, action: int | None = None) -> dict[str, Any]:
        """One env step (``action`` overrides the policy) and the matching page update.
        Returns the step's info plus ``action``, ``reward``, ``terminated`` and ``truncated``;
        an ended episode is reset automatically (its env RNG continues, so runs stay reproducible)."""
        return self._call(self._step, action)

    def reset(self, seed: int | None = None) -> dict[str, Any]:
        """Start a new episode; ``seed`` reproduces a world exactly (None continues the env RNG)."""
        return self._call(self._reset, seed, True)

    def set_task(self, task: str, seed: int | None = None) -> None:
        self._call(self._load, short_task(task), self.policy_name, self.seed if seed is None else int(seed))

    def set_policy(self, name: str) -> None:
        self._call(self._set_policy, name)

    def attach_probe(self, probe: AgentProbe | None) -> None:
        """Attach (or with None, detach) an agent probe; its panels show only while attached."""
        self._call(self._attach_probe, probe)

    def sync_now(self) -> None:
        """Wait until every queued command (e.g. from the browser) has run."""
        self._call(lambda: None)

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
            self._call(self._close_env)
        finally:
            self._worker.shutdown(wait=True)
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
                    self._call(self._refresh_controls)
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
        self._reset(seed, True)
        self._refresh_controls()

    def _make_policy(self, seed: int | None) -> None:
        factory = self.extra_policies.get(self.policy_name) or POLICIES.get(self.policy_name)
        self.policy = None if self.policy_name == "keyboard" else factory(self.env, seed=seed)

    def _set_policy(self, name: str) -> None:
        if name not in self.policy_names:
            raise ValueError(f"policy must be one of {self.policy_names}, got {name!r}")
        self.policy_name = name
        self._make_policy(self.seed + self.episode)
        self._refresh_controls()

    def _reset(self, seed: int | None, explicit: bool) -> dict[str, Any]:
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
        self._cam_target = None
        self._poll_probe()
        self._push_history(reward=0.0, boundary=True)
        self._refresh_panels()
        self._aim_cameras(reset=True)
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
        self._aim_cameras()
        t2 = time.perf_counter()
        self.step_seconds = 0.9 * self.step_seconds + 0.1 * (t1 - t0) if self.total_steps > 1 else t1 - t0
        self.update_seconds = 0.9 * self.update_seconds + 0.1 * (t2 - t1) if self.total_steps > 1 else t2 - t1
        if terminated or truncated:
            self.episode += 1
            self._reset(None, False)
        return out

    def _attach_probe(self, probe: AgentProbe | None) -> None:
        if probe is not None and not callable(getattr(probe, "probe", None)):
            raise TypeError("an AgentProbe needs a probe() -> dict method")
        self.probe = probe
        self.probe_data = {}
        self._poll_probe()
        self._refresh_panels()

    def _poll_probe(self) -> None:
        if self.probe is None:
            self.probe_data = {}
            return
        try:
            data = self.probe.probe() or {}
        except Exception:
            log.exception("agent probe failed")
            data = {}
        self.probe_data = {k: v for k, v in dict(data).items() if v is not None}

    def _push_history(self, reward: float, boundary: bool = False) -> None:
        d = self.probe_data
        dist = float(self.info.get("target_distance", np.inf))
        self.history.push(
            self.total_steps,
            phase_gt="|" if boundary else self.info.get("phase_gt"),
            phase=("|" if boundary else panels.phase_name(d.get("phase"))),
            distance=min(dist, _CHART_MAX_DIST) if np.isfinite(dist) else np.nan,
            reward=reward,
            U=_scalar(d.get("U")), theta=_scalar(d.get("theta")),
            jump=None if d.get("jump") is None else float(bool(d.get("jump"))),
        )

    # ---- GUI --------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        self.gui_status = gui.add_markdown("starting...")
        with gui.add_folder("World"):
            self.gui_view = gui.add_image(np.zeros((256, 516, 3), np.uint8), label="Egocentric frame | affordance",
                                          format="png")
            self.gui_phase = gui.add_text("phase_gt", initial_value="explore", disabled=True)
            self.gui_timeline = gui.add_image(panels.timeline([[]]), label="phase_gt timeline", format="png")
            self.gui_chart = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1)),
                series=(uplot.Series(label="step"),
                        uplot.Series(label="target dist (m)", stroke="#3b6fd0", width=2),
                        uplot.Series(label="reward", stroke="#2fa14a", width=2, scale="r")),
                scales={"x": uplot.Scale(time=False, auto=True), "r": uplot.Scale(auto=False, range=(0, 1))},
                title="Target distance / reward", aspect=2.2)
        with gui.add_folder("Controls"):
            self.gui_play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.gui_step = gui.add_button("Step once", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.gui_speed = gui.add_slider("Speed (steps/s)", min=1, max=60, step=1, initial_value=20)
            self.gui_seed = gui.add_number("Seed", initial_value=0, step=1)
            self.gui_reset = gui.add_button("Reset with seed", icon=viser.Icon.REFRESH)
            names = sorted(short_task(t) for t in specs())
            self.gui_task = gui.add_dropdown("Task", names, initial_value=self.task if self.task in names else names[0])
            self.gui_policy = gui.add_dropdown("Policy", self.policy_names, initial_value=self.policy_name)
            self.gui_follow = gui.add_checkbox("Follow forager", initial_value=True)
            self.gui_roof = gui.add_checkbox("Hide cave ceiling", initial_value=True)
            self.gui_show_aff = gui.add_checkbox("Affordance overlay", initial_value=True)
        with gui.add_folder("Keyboard actions", expand_by_default=True) as self.gui_keys_folder:
            self.gui_keys = [gui.add_button_group(label, opts) for label, opts in _ACTION_ROWS]
        with gui.add_folder("Agent", visible=False) as self.gui_agent_folder:
            self.gui_agent_text = gui.add_markdown("", visible=False)
            self.gui_recon = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="World-model reconstruction",
                                           format="png", visible=False)
            self.gui_imag = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="Imagination (red: jump)",
                                          format="png", visible=False)
            self.gui_agent_timeline = gui.add_image(panels.timeline([[], []]), label="phase (top) vs phase_gt",
                                                    format="png", visible=False)
            self.gui_agent_chart = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
                series=(uplot.Series(label="step"), uplot.Series(label="U_t", stroke="#d04a3b", width=2),
                        uplot.Series(label="theta_t", stroke="#3b6fd0", width=2),
                        uplot.Series(label="jump", stroke="#2fa14a", width=1, scale="j")),
                scales={"x": uplot.Scale(time=False, auto=True), "j": uplot.Scale(auto=False, range=(0, 1))},
                title="U_t / theta_t / jump", aspect=2.2, visible=False)
            self.gui_memories = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="Retrieved memories",
                                              format="png", visible=False)

        @self.gui_play.on_click
        def _(_):
            self.playing = not self.playing
            self._submit(self._refresh_controls)

        @self.gui_step.on_click
        def _(_):
            self.playing = False
            self._submit(self._refresh_controls)
            self._submit(self._step, None)

        @self.gui_speed.on_update
        def _(_):
            self.speed = float(self.gui_speed.value)

        @self.gui_reset.on_click
        def _(_):
            self._submit(self._reset, int(self.gui_seed.value), True)

        @self.gui_task.on_update
        def _(_):
            if self.gui_task.value != self.task:
                self._submit(self._load, self.gui_task.value, self.policy_name, int(self.gui_seed.value))

        @self.gui_policy.on_update
        def _(_):
            if self.gui_policy.value != self.policy_name:
                self._submit(self._set_policy, self.gui_policy.value)

        @self.gui_follow.on_update
        def _(_):
            self.follow = bool(self.gui_follow.value)

        @self.gui_roof.on_update
        def _(_):
            self._submit(self.sync.set_hidden, ("ceiling",) if self.gui_roof.value else ())

        @self.gui_show_aff.on_update
        def _(_):
            self.show_affordance = bool(self.gui_show_aff.value)

        for group in self.gui_keys:
            @group.on_click
            def _(event):
                self._submit(self._step, ACTIONS.index(event.target.value))

    def _refresh_controls(self) -> None:
        self.gui_play.label = "Pause" if self.playing else "Play"
        self.gui_play.icon = viser.Icon.PLAYER_PAUSE if self.playing else viser.Icon.PLAYER_PLAY
        if self.gui_task.value != self.task:
            self.gui_task.value = self.task
        if self.gui_policy.value != self.policy_name:
            self.gui_policy.value = self.policy_name
        if int(self.gui_seed.value) != self.seed:
            self.gui_seed.value = self.seed
        self.gui_keys_folder.expand_by_default = self.policy_name == "keyboard"

    def _refresh_panels(self) -> None:
        u = self.env.unwrapped
        info, d = self.info, self.probe_data
        rgb = self.obs["rgb"]
        with self.server.atomic():
            self.ego_image = panels.upscale(rgb, 256)
            tiles = [self.ego_image]
            if self.show_affordance:
                amap = d.get("affordance")
                self.affordance_source = "agent" if amap is not None else "label"
                if amap is None:
                    amap = u.affordance_label()
                self.affordance_image = panels.upscale(panels.overlay(rgb, amap), 256)
                tiles += [np.full((self.ego_image.shape[0], 4, 3), 255, np.uint8), self.affordance_image]
            self.gui_view.image = np.concatenate(tiles, 1)
            self.gui_view.label = ("Egocentric frame | affordance (" + self.affordance_source + ")"
                                   if self.show_affordance else "Egocentric frame")
            phase = str(info.get("phase_gt", ""))
            self.gui_phase.value = phase
            self.gui_timeline.image = panels.timeline([self.history.list("phase_gt")], width=self.history.length)
            x = np.asarray(self.history.step, np.float64)
            self.gui_chart.data = (x, self.history.array("distance"), self.history.array("reward"))
            inv = ", ".join(f"{k} {v}" for k, v in info.get("inventory", {}).items()) or "empty"
            dist = info.get("target_distance", np.inf)
            self.gui_status.content = (
                f"**{self.task}** · policy **{self.policy_name}** · seed {self.seed}  \n"
                f"episode {self.episode} · step {self.episode_step} · successes **{self.successes}** "
                f"of {self.episode} finished episodes  \n"
                f"phase_gt **{phase}** · target {'visible' if info.get('target_visible') else 'hidden'} "
                f"({dist:.1f} m) · hit {info.get('hit', 'none')}  \n"
                f"inventory: {inv}")
            self._refresh_agent_panels(d)

    def _refresh_agent_panels(self, d: Mapping[str, Any]) -> None:
        attached = self.probe is not None
        self.gui_agent_folder.visible = attached
        if not attached:
            return
        if "text" in d:
            self.gui_agent_text.content = str(d["text"])
        self.gui_agent_text.visible = "text" in d
        if "reconstruction" in d:
            self.gui_recon.image = panels.upscale(d["reconstruction"], 256)
        self.gui_recon.visible = "reconstruction" in d
        if "imagination" in d:
            self.gui_imag.image = panels.strip(np.asarray(d["imagination"]), d.get("imagination_jumps"))
        self.gui_imag.visible = "imagination" in d
        has_phase = any(p not in (None, "|") for p in self.history.list("phase"))
        if has_phase:
            self.gui_agent_timeline.image = panels.timeline(
                [self.history.list("phase"), self.history.list("phase_gt")], width=self.history.length)
        self.gui_agent_timeline.visible = has_phase
        scalars = any(k in d for k in ("U", "theta", "jump"))
        if scalars:
            x = np.asarray(self.history.step, np.float64)
            self.gui_agent_chart.data = (x, self.history.array("U"), self.history.array("theta"),
                                         self.history.array("jump"))
        self.gui_agent_chart.visible = scalars or self.gui_agent_chart.visible
        if "memories" in d and len(d["memories"]):
            self.gui_memories.image = panels.strip(np.asarray(d["memories"]), None, size=48, max_frames=8)
            scores = d.get("memory_scores")
            if scores is not None:
                self.gui_memories.label = "Retrieved memories (" + ", ".join(f"{float(s):.2f}" for s in scores) + ")"
        self.gui_memories.visible = "memories" in d and len(d["memories"]) > 0

    # ---- clients and cameras --------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        self.clients[client.client_id] = client
        self._submit(self._aim_client, client)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.clients.pop(client.client_id, None)

    def _forager_view(self) -> tuple[np.ndarray, np.ndarray]:
        f, data = self.env.unwrapped.scene.forager, self.env.unwrapped.scene.data
        target = f.position(data).copy() + np.array([0.0, 0.0, 1.0])
        back = -np.array([np.cos(f.yaw), np.sin(f.yaw), 0.0])
        return target, target + 14.0 * back + np.array([0.0, 0.0, 10.0])

    def _aim_client(self, client: viser.ClientHandle) -> None:
        try:
            target, eye = self._forager_view()
            with client.atomic():
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.position = eye
                client.camera.look_at = target
        except Exception:  # the client left before we got to it
            log.debug("could not aim a client camera", exc_info=True)

    def _aim_cameras(self, reset: bool = False) -> None:
        """Keep every client's orbit centred on the forager (cheap: only when it moved)."""
        if not self.clients:
            return
        target, _ = self._forager_view()
        if reset or self._cam_target is None:
            self._cam_target = target
            if reset:
                for c in list(self.clients.values()):
                    self._aim_client(c)
            return
        delta = target - self._cam_target
        if not self.follow or np.abs(delta).max() < 0.05:
            return
        self._cam_target = target
        for c in list(self.clients.values()):
            try:
                with c.atomic():
                    c.camera.position = np.asarray(c.camera.position) + delta
                    c.camera.look_at = np.asarray(c.camera.look_at) + delta
            except Exception:
                log.debug("client camera update failed", exc_info=True)

    # ---- introspection for tests and tools ---------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Plain values of the page's state (what a browser would see), for tests and logging."""
        return self._call(lambda: {
            "task": self.task, "policy": self.policy_name, "seed": self.seed, "episode": self.episode,
            "episode_step": self.episode_step, "successes": self.successes, "phase_gt": self.gui_phase.value,
            "status": self.gui_status.content, "static_digest": self.sync.static_digest(),
            "bodies": self.sync.body_poses(), "agent_visible": self.gui_agent_folder.visible,
            "chart_len": len(self.gui_chart.data[0]), "clients": len(self.clients),
        })


def _scalar(v) -> float | None:
    if v is None:
        return None
    return float(np.asarray(v).reshape(-1)[0])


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
