"""Offscreen rendering with one persistent GL context per env (docs/design.md "Rendering and speed").

``dm_control``'s ``Physics.render`` allocates a scene per call; here the context, scene and camera
live as long as the env. The first-person view is a free camera placed at the forager's eye, so the
view direction is two floats and no model field changes per step.
"""

from __future__ import annotations

import math
import threading

import mujoco
import numpy as np

from cpp_mujoco.envs.entities import GROUP_FORAGER, GROUP_MESH, GROUP_VISIBLE


class _Current(threading.local):
    context: "RenderContext | None" = None


_CURRENT = _Current()  # the RenderContext current on each thread
_OFF = ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_HAZE")


class RenderContext:
    """One GL context and its MuJoCo resources (meshes, heightfields, textures) per env.

    Every view of the env renders through it, so a reset uploads changed geometry once. (Creating
    GL contexts of several sizes in one process made later EGL contexts render black on Mesa.)
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        g = model.vis.global_
        self._gl = mujoco.GLContext(g.offwidth, g.offheight)
        self._gl.make_current()
        self.mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.mjr)

    def make_current(self) -> None:
        # eglMakeCurrent through ctypes costs ~25 us; skip it when this context already is current
        # on this thread (the common case: one env per process or per worker).
        if _CURRENT.context is not self:
            self._gl.make_current()
            _CURRENT.context = self

    def close(self) -> None:
        """Free GPU resources with this context current: an ``MjrContext`` collected while another
        env's context is current would delete *that* context's textures and framebuffers."""
        if getattr(self, "_gl", None) is not None:
            self._gl.make_current()
            _CURRENT.context = None  # freeing releases it
            self.mjr.free()
            self._gl.free()
            self._gl = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown: EGL may already be gone
            pass


class Renderer:
    """Renders RGB (and, for labels, segmentation + depth) at a fixed size from a free camera."""

    def __init__(self, context: RenderContext, width: int, height: int, show_forager: bool = False,
                 fog: bool = True):
        model = context.model
        g = model.vis.global_
        if width > g.offwidth or height > g.offheight:
            raise ValueError(f"{width}x{height} exceeds the offscreen buffer {g.offwidth}x{g.offheight}")
        self.model, self.width, self.height = model, width, height
        self._ctx = context
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        for flag in _OFF:
            self._scene.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
        self._fog = int(fog)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_FOG] = self._fog
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        self._option.geomgroup[GROUP_VISIBLE] = self._option.geomgroup[GROUP_MESH] = 1
        self._option.geomgroup[GROUP_FORAGER] = int(show_forager)
        self._perturb = mujoco.MjvPerturb()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), np.uint8)
        self._depth = np.zeros((height, width), np.float32)

    def look(self, eye: np.ndarray, yaw: float, pitch: float, distance: float = 1e-3) -> None:
        """Point the camera from ``eye`` along (yaw, pitch) in radians; yaw 0 looks along +x.

        A free camera orbits ``lookat`` at ``distance``; with a tiny distance it *is* the eye.
        """
        cam = self.camera
        cam.distance = distance
        cam.azimuth = math.degrees(yaw)
        cam.elevation = math.degrees(pitch)
        cp = math.cos(pitch)
        x, y, z = eye.tolist() if isinstance(eye, np.ndarray) else eye
        cam.lookat[:] = (x + distance * cp * math.cos(yaw), y + distance * cp * math.sin(yaw),
                         z + distance * math.sin(pitch))

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The current view as a new (H, W, 3) uint8 array, top row first."""
        self._ctx.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, self._perturb, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._ctx.mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._ctx.mjr)
        return self._rgb[::-1].copy()

    def segment_depth(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel model geom id (-1 for background) and metric depth along the view axis."""
        self._ctx.make_current()
        scn = self._scene
        mujoco.mjv_updateScene(self.model, data, self._option, self._perturb, self.camera,
                               mujoco.mjtCatBit.mjCAT_ALL, scn)
        scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        scn.flags[mujoco.mjtRndFlag.mjRND_FOG] = 0
        try:
            mujoco.mjr_render(self._rect, scn, self._ctx.mjr)
            mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._ctx.mjr)
        finally:
            scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
            scn.flags[mujoco.mjtRndFlag.mjRND_FOG] = self._fog
        rgb = self._rgb[::-1].astype(np.int64)
        seg = rgb[..., 0] + rgb[..., 1] * 256 + rgb[..., 2] * 65536 - 1  # scene geom index
        objid = np.array([scn.geoms[i].objid for i in range(scn.ngeom)] + [-1], int)
        objtype = np.array([scn.geoms[i].objtype for i in range(scn.ngeom)] + [-1], int)
        seg = np.where((seg >= 0) & (seg < scn.ngeom), seg, scn.ngeom)
        geom = np.where(objtype[seg] == int(mujoco.mjtObj.mjOBJ_GEOM), objid[seg], -1)
        extent = self.model.stat.extent
        near, far = self.model.vis.map.znear * extent, self.model.vis.map.zfar * extent
        depth = near / (1.0 - self._depth[::-1] * (1.0 - near / far))
        return geom, depth