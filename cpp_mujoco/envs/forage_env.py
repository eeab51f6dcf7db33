"""The Gymnasium environment: a first-person forager in a procedural MuJoCo world
(docs/design.md "The forager", "Observations, reward and info")."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from cpp_mujoco.envs.cave import CaveScene
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.labels import LABEL_STYLES, LabelStyle, affordance_label
from cpp_mujoco.envs.render import RenderContext, Renderer
from cpp_mujoco.envs.scene import REACH, SUBSTEPS, Scene
from cpp_mujoco.envs.spec import BLOCKS, DEFAULT_LEVEL, ITEMS, SpawnRule, TaskSpec, spawn_rules
from cpp_mujoco.envs.surface import SurfaceScene

FOVY = 70.0
_ATTACK, _USE = ACTIONS.index("attack"), ACTIONS.index("use")
_NACTIONS = len(ACTIONS)
_NO_BREAK = (-1, 0)
_SCENES = {"surface": SurfaceScene, "cave": CaveScene}


def _sq3(x: float, y: float, z: float) -> float:
    """x*x + y*y + z*z summed in the order ``np.einsum("ij,ij->i")`` sums a row of three on this
    CPU (its SIMD reduction adds the first and third lane first): ``(x*x + z*z) + y*y``."""
    return (x * x + z * z) + y * y


def _dist_matches_numpy() -> bool:
    """Whether :func:`_sq3` reproduces ``np.einsum`` bit for bit here, on rows where summing left
    to right would differ (numpy's reduction order depends on the SIMD level it dispatches to)."""
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 5, 8, 17, 40) * 32:
        gap = np.maximum(rng.normal(0.0, 1.0, (n, 3)) * 10.0 ** rng.uniform(-3, 2, (n, 3)), 0.0)
        ref = np.sqrt(np.einsum("ij,ij->i", gap, gap)).tolist()
        if any(math.sqrt(_sq3(*row)) != d for row, d in zip(gap.tolist(), ref)):
            return False
    return True


_DIST_IN_PYTHON = _dist_matches_numpy()


class ForageEnv(gym.Env):
    """One task of the benchmark. Make it with ``gymnasium.make("cpp_mujoco/HarvestLog-v0")``.

    Observation: ``{"rgb": (H, W, 3) uint8, "inventory": (len(ITEMS),) float32 counts}``.
    Action: ``Discrete(12)``, the LS-Imagine set in :data:`ACTIONS` order.
    Reward: +1 when the target item enters the inventory, which also terminates the episode.
    ``info``: ``success``, ``inventory`` (item -> count), ``target_visible``, ``target_distance``
    (m from the eye to the nearest target), ``phase_gt`` (explore / approach / complete, for
    analysis only) and ``hit`` (block under the crosshair within reach, or "none").

    ``level`` picks one of the task's named levels (:data:`~cpp_mujoco.envs.spec.LEVELS`, as
    Procgen's ``distribution_mode``): ``easy`` (the nearest target 2-4.4 m away at spawn) and
    ``medium`` (4.4-10 m), both with shorter episodes than the task's, or ``hard``, the task
    itself and the default. A level sets the spawn rule and the episode limit; the numbers are in
    the task's YAML file, the level's name is ``env.unwrapped.level`` and its limit
    ``env.unwrapped.max_episode_steps`` (docs/decisions.md "Levels: easy, medium, hard").
    ``gymnasium.make(id, level=...)`` applies that limit; an explicit ``max_episode_steps=``
    replaces it.

    ``spawn_distance=(min, max)`` replaces the spawn rule (metres from the forager to the nearest
    target at spawn; the level's, when one is given): an easier or harder variant of the same task,
    for diagnostics (docs/decisions.md "`spawn_distance`"). A sequence of ranges, e.g.
    ``((2, 4.4), (2, 20))``, is a mixture: each reset draws one of them uniformly from the env's
    generator.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, spec: TaskSpec, width: int = 64, height: int = 64, render_mode: str | None = None,
                 render_size: int = 256,
                 spawn_distance: tuple[float, float] | tuple[tuple[float, float], ...] | None = None,
                 level: str = DEFAULT_LEVEL):
        spec = spec.at_level(level)
        self._spawn_rules: tuple[SpawnRule, ...] = (spec.spawn,) if spawn_distance is None else spawn_rules(spawn_distance)
        spec = dataclasses.replace(spec, spawn=self._spawn_rules[0])
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not (8 <= width <= 512 and 8 <= height <= 512):
            raise ValueError(f"width and height must be in [8, 512], got {width}x{height}")
        self.task = spec
        self.render_mode = render_mode
        self.scene: Scene = _SCENES[spec.world.generator](spec)
        # GL is created on the first reset, not here: gymnasium's AsyncVectorEnv builds a dummy
        # env in the parent before forking, and an EGL context alive across fork hangs Mesa.
        self.context: RenderContext | None = None
        self.renderer: Renderer | None = None
        self._size = (width, height)
        self._render_size = render_size
        self._video: Renderer | None = None
        self.observation_space = spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "inventory": spaces.Box(0.0, np.inf, (len(ITEMS),), np.float32),
        })
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._rule = spec.target
        self._target_slot = ITEMS.index(spec.target.item)
        self._wanted = _ATTACK if spec.target.action == "attack" else _USE
        self._tool_slot = None if spec.target.requires is None else ITEMS.index(spec.target.requires)
        self._tan_half_fov = np.tan(np.radians(FOVY / 2))
        self._aspect = width / height
        self._inventory = np.zeros(len(ITEMS), np.float32)
        self._inventory_names: dict[str, int] = {}
        self._needs_reset = True
        self._break = _NO_BREAK  # (geom being attacked, consecutive ticks)
        self._dt = SUBSTEPS * self.scene.model.opt.timestep  # what one step advances moving things by
        self._last_obs: dict[str, np.ndarray] | None = None

    @property
    def level(self) -> str:
        """The task's level this env plays (``easy``, ``medium`` or ``hard``)."""
        return self.task.level

    @property
    def max_episode_steps(self) -> int:
        """The level's episode limit, which ``gymnasium.make`` applies unless given another."""
        return self.task.max_episode_steps

    # ---- gymnasium API --------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if len(self._spawn_rules) > 1:  # a mixture: this episode's rule, drawn before the world
            rule = self._spawn_rules[int(self.np_random.integers(len(self._spawn_rules)))]
            self.task = self.scene.spec = dataclasses.replace(self.task, spawn=rule)
        self.scene.reset(self.np_random)
        if self.context is None:
            self.context = RenderContext(self.scene.model)
            self.renderer = Renderer(self.context, *self._size)
        self.context.make_current()
        self.scene.upload(self.context.mjr)
        self._inventory[:] = 0
        for item, count in self.task.inventory.items():
            self._inventory[ITEMS.index(item)] = count
        self._needs_reset = False
        self._break = _NO_BREAK
        self._name_inventory()
        obs = self._observe()
        return obs, self._info(success=False, hit=0)

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset() first")
        # A plain check: Discrete.contains costs ~20 us, a tenth of a step's non-render budget.
        if type(action) is not int or not 0 <= action < _NACTIONS:
            if not (isinstance(action, (int, np.integer)) or (isinstance(action, np.ndarray) and action.shape == ()
                                                               and np.issubdtype(action.dtype, np.integer))) \
                    or isinstance(action, bool) or not 0 <= int(action) < _NACTIONS:
                raise ValueError(f"action must be an int in [0, {_NACTIONS}) (one of {ACTIONS}), got {action!r}")
            action = int(action)
        scene = self.scene
        data, forager = scene.data, scene.forager
        forager.act(data, action)
        if scene.moves:
            scene.advance(self.np_random, self._dt)
        mujoco.mj_step(scene.model, data, SUBSTEPS)
        hit = 0
        success = False
        eye = forager.eye_xyz(data)
        if action == _ATTACK or action == _USE:
            hit, geom, dist = scene.ray(np.array(eye), forager.view_dir(), cutoff=REACH)
            success = self._interact(action, hit, geom)
        else:
            self._break = _NO_BREAK
        obs = self._observe(eye)
        if success:
            self._needs_reset = True
        return obs, float(success), success, False, self._info(success, hit, eye)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self.context is None:
            raise RuntimeError("render() needs a world: call reset() first")
        if self._video is None:
            self._video = Renderer(self.context, self._render_size, self._render_size)
        return self._view(self._video)

    def close(self):
        if self.context is not None:
            self.context.close()
            self.context = self.renderer = self._video = None

    # ---- rules ----------------------------------------------------------------------------
    def _interact(self, action: int, hit: int, geom: int) -> bool:
        """Apply the task's target rule; breaking needs ``break_ticks`` attacks on one object."""
        rule = self._rule
        if action != self._wanted or hit != self.scene.target_block or not (
                self._tool_slot is None or self._inventory[self._tool_slot] > 0):
            self._break = _NO_BREAK
            return False
        ticks = self._break[1] + 1 if self._break[0] == geom else 1
        self._break = (geom, ticks)
        if ticks < self.task.break_ticks:
            return False
        if rule.consumes is not None:
            self._inventory[ITEMS.index(rule.consumes)] -= 1
        self._inventory[self._target_slot] += 1
        self._name_inventory()
        return True

    def _name_inventory(self) -> None:
        """The ``info["inventory"]`` mapping, rebuilt only when the inventory changes."""
        self._inventory_names = {item: int(n) for item, n in zip(ITEMS, self._inventory) if n}

    # ---- observation and info --------------------------------------------------------------
    def _view(self, renderer: Renderer, eye: tuple[float, float, float] | None = None) -> np.ndarray:
        f, data = self.scene.forager, self.scene.data
        renderer.look(f.eye_xyz(data) if eye is None else eye, f.yaw, f.pitch)
        return renderer.render(data)

    def _observe(self, eye: tuple[float, float, float] | None = None) -> dict[str, np.ndarray]:
        self._last_obs = {"rgb": self._view(self.renderer, eye), "inventory": self._inventory.copy()}
        return self._last_obs

    def _target_view(self, eye: tuple[float, float, float] | None = None) -> tuple[bool, float]:
        """(visible, distance): is one of the three nearest targets in the view frustum, within
        the fog distance and unoccluded (a ray to the box point nearest the gaze, or to its centre
        when that point is out of view, hits it); and the eye's distance to the nearest target
        surface.

        Runs every step (right after a render has pushed the interpreter out of the CPU caches,
        where each numpy call costs several microseconds), so it is plain float arithmetic over
        the handful of boxes, and rays only for candidates inside the frustum. The numbers are the
        ones the vectorised form (:func:`~cpp_mujoco.envs.geometry.box_distance`, ``np.argsort``)
        gives: see :func:`_dist_matches_numpy`.
        """
        scene = self.scene
        f = scene.forager
        if eye is None:
            eye = f.eye_xyz(scene.data)
        if not _DIST_IN_PYTHON:
            return self._target_view_numpy(eye)
        boxes = scene.target_box_list()
        n = len(boxes)
        if n == 0:
            return False, float("inf")
        ex, ey, ez = eye
        dist = []
        for cx, cy, cz, hx, hy, hz in boxes:
            gx, gy, gz = abs(ex - cx) - hx, abs(ey - cy) - hy, abs(ez - cz) - hz
            gx, gy, gz = (gx if gx > 0.0 else 0.0), (gy if gy > 0.0 else 0.0), (gz if gz > 0.0 else 0.0)
            dist.append(math.sqrt((gx * gx + gz * gz) + gy * gy))  # _sq3, inlined
        nearest = min(dist)
        view = scene.params.view_distance
        if nearest > view:
            return False, nearest
        if n <= 3:  # all three nearest: the order only decides which ray goes first
            near = [i for i in range(n) if dist[i] <= view]
        else:
            order = sorted(range(n), key=dist.__getitem__)
            if dist[order[2]] == dist[order[3]]:  # a tie at the cut: let numpy's sort choose, as before
                order = np.argsort(np.array(dist)).tolist()
            near = [i for i in order[:3] if dist[i] <= view]
        return self._frustum_rays(eye, [boxes[i] for i in near]), nearest

    def _frustum_rays(self, eye: tuple[float, float, float], boxes: list[tuple[float, ...]]) -> bool:
        """Whether a ray from ``eye`` to one of ``boxes`` (nearest first) that lies in view hits
        a target: per box, the point nearest the gaze line, else its centre, else none."""
        (fx, fy, fz), (rx, ry, rz), (ux, uy, uz) = self.scene.forager.camera_axes()
        ex, ey, ez = eye
        tan, aspect = self._tan_half_fov, self._aspect
        points = []
        for cx, cy, cz, hx, hy, hz in boxes:
            along = max(fx * (cx - ex) + fy * (cy - ey) + fz * (cz - ez), 0.0)
            gaze = (min(max(ex + along * fx, cx - hx), cx + hx), min(max(ey + along * fy, cy - hy), cy + hy),
                    min(max(ez + along * fz, cz - hz), cz + hz))
            for px, py, pz in (gaze, (cx, cy, cz)):  # one ray per target: the first point in view
                vx, vy, vz = px - ex, py - ey, pz - ez
                depth = fx * vx + fy * vy + fz * vz
                reach = tan * depth
                if (depth > 0.05 and abs(ux * vx + uy * vy + uz * vz) <= reach
                        and abs(rx * vx + ry * vy + rz * vz) <= reach * aspect):
                    points.append((vx, vy, vz))
                    break
        if not points:
            return False
        origin = np.array(eye)
        for point in points:  # nearest targets first: the first unoccluded one settles it
            if self.scene.ray(origin, np.array(point))[0] == self.scene.target_block:
                return True
        return False

    def _target_view_numpy(self, eye: tuple[float, float, float]) -> tuple[bool, float]:
        """The vectorised form of :meth:`_target_view`, used where :func:`_dist_matches_numpy`
        finds that this machine's numpy sums the squares in another order."""
        centers, halfs = self.scene.target_boxes()
        if len(centers) == 0:
            return False, float("inf")
        gap = np.maximum(np.abs(np.array(eye) - centers) - halfs, 0.0)
        dist = np.sqrt(np.einsum("ij,ij->i", gap, gap))  # box_distance for one point, inlined
        order = np.argsort(dist)[:3]
        nearest = float(dist[order[0]])
        view = self.scene.params.view_distance
        if nearest > view:
            return False, nearest
        near = [i for i, d in zip(order.tolist(), dist[order].tolist()) if d <= view]
        boxes = [(*c, *h) for c, h in zip(centers[near].tolist(), halfs[near].tolist())]
        return self._frustum_rays(eye, boxes), nearest

    def _info(self, success: bool, hit: int, eye: tuple[float, float, float] | None = None) -> dict[str, Any]:
        visible, distance = self._target_view(eye)
        phase = "complete" if distance <= REACH else "approach" if visible else "explore"
        return {
            "success": bool(success),
            "inventory": dict(self._inventory_names),
            "target_visible": visible,
            "target_distance": distance,
            "phase_gt": phase,
            "hit": BLOCKS[hit],
        }

    # ---- privileged -------------------------------------------------------------------------
    def affordance_label(self, style: LabelStyle = LABEL_STYLES["reach"]) -> np.ndarray:
        """Simulator affordance label for the current frame: (H, W) float32 in [0, 1].

        Pixels showing a target object, weighted by closeness (1 within reach, decaying beyond),
        Gaussian-blurred (docs/design.md "Affordance map"); ``style`` picks the per-pixel form (``reach``) or
        virtual zoom-in windows (``zoom``), see :mod:`cpp_mujoco.envs.labels`.
        For training the affordance model only; never an agent input.
        """
        if self._last_obs is None:
            raise RuntimeError("affordance_label() needs a frame: call reset() first")
        f = self.scene.forager
        self.renderer.look(f.eye(self.scene.data), f.yaw, f.pitch)
        geom, depth = self.renderer.segment_depth(self.scene.data)
        is_target = (geom >= 0) & (self.scene.geom_block[np.maximum(geom, 0)] == self.scene.target_block)
        return affordance_label(is_target, depth, REACH, style)
