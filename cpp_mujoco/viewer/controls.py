"""The "Controls" and "Keyboard actions" folders: play/pause, step once, speed, seed + reset, task
and policy dropdowns, the display toggles and the 12 action buttons.

The callbacks run on viser's threads. They set the viewer's plain settings (``playing``, ``speed``,
``show_affordance``, the cameras' ``follow``) directly and queue everything that touches the env on
the viewer's env thread (``Viewer.env_thread``), so a click never races a step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import viser

from cpp_mujoco.envs.forager import ACTIONS

if TYPE_CHECKING:
    from cpp_mujoco.viewer.app import Viewer

# The keyboard actions, one button row per kind (names from cpp_mujoco.envs.forager.ACTIONS).
ACTION_ROWS = (
    ("View", ("yaw_left", "yaw_right", "pitch_up", "pitch_down")),
    ("Move", ("forward", "back", "strafe_left", "strafe_right")),
    ("Act", ("attack", "use", "jump_forward", "noop")),
)


class Controls:
    """The controls of ``viewer``, choosing among ``tasks`` (short task names) and the viewer's policies."""

    def __init__(self, gui: viser.GuiApi, viewer: Viewer, tasks: Sequence[str]):
        self.viewer = viewer
        self.env_locked = False  # set by lock_env: the page has no env of its own
        with gui.add_folder("Controls"):
            self.play = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.step = gui.add_button("Step once", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.speed = gui.add_slider("Speed (steps/s)", min=1, max=60, step=1, initial_value=20)
            self.seed = gui.add_number("Seed", initial_value=0, step=1)
            self.reset = gui.add_button("Reset with seed", icon=viser.Icon.REFRESH)
            self.task = gui.add_dropdown("Task", tasks, initial_value=viewer.task if viewer.task in tasks else tasks[0])
            self.policy = gui.add_dropdown("Policy", viewer.policy_names, initial_value=viewer.policy_name)
            self.follow = gui.add_checkbox("Follow forager", initial_value=True)
            self.hide_ceiling = gui.add_checkbox("Hide cave ceiling", initial_value=True)
            self.show_affordance = gui.add_checkbox("Affordance overlay", initial_value=True)
        with gui.add_folder("Keyboard actions", expand_by_default=True) as self.keys_folder:
            self.keys = [gui.add_button_group(label, names) for label, names in ACTION_ROWS]
        self._bind()

    def _bind(self) -> None:
        v = self.viewer

        @self.play.on_click
        def _(_):
            v.playing = not v.playing
            v.env_thread.submit(self.refresh)

        @self.step.on_click
        def _(_):
            v.playing = False
            v.env_thread.submit(self.refresh)
            v.env_thread.submit(v._step, None)

        @self.speed.on_update
        def _(_):
            v.speed = float(self.speed.value)

        @self.reset.on_click
        def _(_):
            v.env_thread.submit(v._reset, int(self.seed.value))

        @self.task.on_update
        def _(_):
            if self.task.value != v.task:
                v.env_thread.submit(v._load, self.task.value, v.policy_name, int(self.seed.value))

        @self.policy.on_update
        def _(_):
            if self.policy.value != v.policy_name:
                v.env_thread.submit(v._set_policy, self.policy.value)

        @self.follow.on_update
        def _(_):
            v.cameras.follow = bool(self.follow.value)

        @self.hide_ceiling.on_update
        def _(_):
            v.env_thread.submit(v.sync.set_hidden, ("ceiling",) if self.hide_ceiling.value else ())

        @self.show_affordance.on_update
        def _(_):
            v.show_affordance = bool(self.show_affordance.value)

        for group in self.keys:
            @group.on_click
            def _(event):
                v.env_thread.submit(v._step, ACTIONS.index(event.target.value))

    def refresh(self) -> None:
        """Match the controls to the viewer (after a load, a reset, a policy switch or play/pause)."""
        v = self.viewer
        self.play.label = "Pause" if v.playing else "Play"
        self.play.icon = viser.Icon.PLAYER_PAUSE if v.playing else viser.Icon.PLAYER_PLAY
        if self.env_locked:
            return
        if self.task.value != v.task:
            self.task.value = v.task
        if self.policy.value != v.policy_name:
            self.policy.value = v.policy_name
        if int(self.seed.value) != v.seed:
            self.seed.value = v.seed
        self.keys_folder.expand_by_default = v.policy_name == "keyboard"

    def lock_env(self) -> None:
        """For a page that mirrors an env it does not own (the training page): disable every control
        that would change the env, hide the keyboard actions and turn the overlay off (it would need
        a label render of that env)."""
        self.env_locked = True
        self.show_affordance.value = False
        for h in (self.seed, self.reset, self.task, self.policy, self.step):
            h.disabled = True
        self.keys_folder.visible = False
