"""The first-person body: a frictionless capsule driven like a Minecraft player.

Three slide joints (x, y, z) and no rotation: the view direction (yaw, pitch) lives in Python and
only turns the camera and the centre ray. Horizontal motion is a stiff velocity servo, so the body
walks at a set speed, stops when idle, and is stopped by trees, rocks, walls and sheep; vertical
motion is gravity plus a jump impulse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from cpp_mujoco.envs.entities import GROUP_COLLIDER, GROUP_FORAGER

ACTIONS: tuple[str, ...] = (
    "noop", "attack", "pitch_down", "pitch_up", "yaw_left", "yaw_right",
    "forward", "back", "strafe_left", "strafe_right", "jump_forward", "use",
)
"""The LS-Imagine action set, in its order (docs/design.md "The forager")."""

EYE_HEIGHT = 1.62  # m above the feet, as in Minecraft
RADIUS = 0.3
WALK_SPEED = 4.3  # m/s
JUMP_SPEED = 4.5  # m/s upward: apex v^2 / 2g ~ 1.03 m
TURN_STEP = math.radians(10.0)
PITCH_LIMIT = math.radians(70.0)

# (forward, left) walking direction per action; jump_forward walks forward while jumping.
_MOVES = {
    ACTIONS.index("forward"): (1.0, 0.0),
    ACTIONS.index("back"): (-1.0, 0.0),
    ACTIONS.index("strafe_left"): (0.0, 1.0),
    ACTIONS.index("strafe_right"): (0.0, -1.0),
    ACTIONS.index("jump_forward"): (1.0, 0.0),
}
_TURNS = {
    ACTIONS.index("yaw_left"): (TURN_STEP, 0.0),
    ACTIONS.index("yaw_right"): (-TURN_STEP, 0.0),
    ACTIONS.index("pitch_up"): (0.0, TURN_STEP),
    ACTIONS.index("pitch_down"): (0.0, -TURN_STEP),
}
_STILL = (0.0, 0.0)
JUMP = ACTIONS.index("jump_forward")
_EYE_OFFSET = np.array([0.0, 0.0, EYE_HEIGHT])
_EYE_X, _EYE_Y, _EYE_Z = _EYE_OFFSET.tolist()


@dataclass
class Pose:
    """Where the forager is and looks. Yaw 0 looks along +x; positive pitch looks up."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0
    pitch: float = 0.0


class Forager:
    def __init__(self):
        self.qpos_adr = np.zeros(3, int)
        self.qvel_adr = np.zeros(3, int)
        self.body_id = -1
        self.geom_id = -1
        self.yaw = 0.0
        self.pitch = 0.0
        # Views into the MjData the forager was last placed in (see _bind_data): the step path
        # reads and writes three qpos and two ctrl entries, and each ``data.qpos`` access builds
        # a fresh numpy wrapper.
        self._data: mujoco.MjData | None = None
        self._qview = np.zeros(3)
        self._ctrl = np.zeros(2)

    def add_to(self, root) -> None:
        body = root.worldbody.add("body", name="forager", pos=[0, 0, 0])
        for axis, name in zip(np.eye(3), ("fx", "fy", "fz")):
            body.add("joint", name=name, type="slide", axis=axis, damping=0)
        body.add("geom", name="forager", type="capsule", fromto=[0, 0, RADIUS, 0, 0, 1.8 - RADIUS],
                 size=[RADIUS], mass=70, group=GROUP_COLLIDER, condim=1)
        # A visible marker for overviews and the viewer only (the egocentric camera hides group 2).
        body.add("geom", name="forager_marker", type="box", size=[0.3, 0.3, 0.9], pos=[0, 0, 0.9],
                 rgba=[0.9, 0.2, 0.2, 1], group=GROUP_FORAGER, contype=0, conaffinity=0, mass=0)
        body.add("geom", name="forager_nose", type="box", size=[0.3, 0.1, 0.1], pos=[0.45, 0, EYE_HEIGHT],
                 rgba=[1, 1, 0.2, 1], group=GROUP_FORAGER, contype=0, conaffinity=0, mass=0)
        for name in ("fx", "fy"):
            root.actuator.add("velocity", name=f"{name}_vel", joint=name, kv=20000, ctrlrange=[-10, 10],
                              ctrllimited=True)

    def bind(self, model: mujoco.MjModel) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ("fx", "fy", "fz")]
        self.qpos_adr = model.jnt_qposadr[ids]
        self.qvel_adr = model.jnt_dofadr[ids]
        assert np.all(np.diff(self.qpos_adr) == 1), "x, y, z slides are adjacent in qpos"
        self._qpos = slice(int(self.qpos_adr[0]), int(self.qpos_adr[0]) + 3)
        self.body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "forager")
        self.geom_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "forager")

    def _bind_data(self, data: mujoco.MjData) -> None:
        self._data = data
        self._qview = data.qpos[self._qpos]
        self._ctrl = data.ctrl[:2]

    def place(self, data: mujoco.MjData, pose: Pose) -> None:
        self._bind_data(data)
        data.qpos[self.qpos_adr] = (pose.x, pose.y, pose.z)
        data.qvel[self.qvel_adr] = 0.0
        data.ctrl[:2] = 0.0
        self.yaw, self.pitch = pose.yaw, pose.pitch

    def position(self, data: mujoco.MjData) -> np.ndarray:
        return data.qpos[self.qpos_adr]

    def eye(self, data: mujoco.MjData) -> np.ndarray:
        """World position of the camera (a new array)."""
        return data.qpos[self._qpos] + _EYE_OFFSET

    def eye_xyz(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """:meth:`eye` as three floats (the same IEEE sums, without building arrays)."""
        if data is not self._data:
            self._bind_data(data)
        x, y, z = self._qview.tolist()
        return x + _EYE_X, y + _EYE_Y, z + _EYE_Z

    def view_dir(self) -> np.ndarray:
        cp = np.cos(self.pitch)
        return np.array([cp * np.cos(self.yaw), cp * np.sin(self.yaw), np.sin(self.pitch)])

    def camera_axes(self) -> tuple[tuple[float, float, float], ...]:
        """The view direction, the camera's right and its up (world frame), as float triples."""
        cy, sy, cp, sp = math.cos(self.yaw), math.sin(self.yaw), math.cos(self.pitch), math.sin(self.pitch)
        return (cp * cy, cp * sy, sp), (sy, -cy, 0.0), (-sp * cy, -sp * sy, cp)

    def pose(self, data: mujoco.MjData) -> Pose:
        x, y, z = data.qpos[self.qpos_adr]
        return Pose(float(x), float(y), float(z), self.yaw, self.pitch)

    def grounded(self, data: mujoco.MjData) -> bool:
        """Standing on something: a contact of the capsule whose normal is mostly vertical."""
        n = data.ncon
        if n == 0:
            return False
        # A handful of contacts: a loop over three lists costs a seventh of the array expression.
        c, me = data.contact, self.geom_id
        for g1, g2, nz in zip(c.geom1[:n].tolist(), c.geom2[:n].tolist(), c.frame[:n, 2].tolist()):
            if (g1 == me or g2 == me) and abs(nz) > 0.6:
                return True
        return False

    def act(self, data: mujoco.MjData, action: int) -> None:
        """Apply one of the 12 actions: turn the view, set the walking velocity, maybe jump."""
        turn = _TURNS.get(action)
        if turn is not None:
            self.yaw = (self.yaw + turn[0] + math.pi) % (2 * math.pi) - math.pi
            self.pitch = min(max(self.pitch + turn[1], -PITCH_LIMIT), PITCH_LIMIT)
        fwd, left = _MOVES.get(action, _STILL)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        if data is not self._data:
            self._bind_data(data)
        ctrl = self._ctrl
        ctrl[0] = WALK_SPEED * (fwd * c - left * s)
        ctrl[1] = WALK_SPEED * (fwd * s + left * c)
        if action == JUMP and self.grounded(data):
            data.qvel[self.qvel_adr[2]] = JUMP_SPEED
