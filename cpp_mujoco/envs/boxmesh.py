"""Many axis-aligned boxes drawn as one mesh: the trick that keeps CPU rendering fast.

Mesa's llvmpipe is bound by draw calls, so hundreds of trunks drawn as separate geoms cost ~3x as
much as the same boxes merged into one mesh (docs/design.md "Rendering and speed"). A :class:`BoxMesh`
owns a fixed number of box *slots*; each episode writes new corner positions into ``model.mesh_vert`` and the renderer
re-uploads the mesh. Unused slots collapse to a point, which rasterises nothing.
"""

from __future__ import annotations

import mujoco
import numpy as np

# Face corners (indices into the 8 box corners) and the tangent axes that carry (u, v).
_CORNERS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]],
    np.float64,
)
_FACES = np.array([(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)])
_FACE_UV_AXES = np.array([(0, 1), (0, 1), (0, 2), (1, 2), (0, 2), (1, 2)])
_QUAD_UV = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], np.float64)
VERTS_PER_BOX = 24  # 4 per face so that each face carries its own texture coordinates


def box_vertices(centers: np.ndarray, halfs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World-frame vertices (n*24, 3) and texture coordinates (n*24, 2) of n boxes.

    Texture coordinates are in metres, so a 16x16 texture tiles once per 1 m block face.
    """
    corners = centers[:, None, :] + _CORNERS[None] * halfs[:, None, :]  # (n, 8, 3)
    verts = corners[:, _FACES.reshape(-1)]  # (n, 24, 3)
    size = 2.0 * halfs[:, _FACE_UV_AXES]  # (n, 6, 2): face extent along its u and v axes
    uv = _QUAD_UV[None, None] * size[:, :, None, :]  # (n, 6, 4, 2)
    return verts.reshape(-1, 3), uv.reshape(-1, 2)


def box_faces(n: int) -> np.ndarray:
    quads = np.arange(n * 24).reshape(n * 6, 4)
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=1).reshape(-1, 3)


class BoxMesh:
    """A visual-only mesh geom made of up to ``capacity`` boxes, re-laid out every episode."""

    def __init__(self, name: str, material: str, capacity: int, group: int = 1):
        self.name = name
        self.material = material
        self.capacity = capacity
        self.group = group
        self.mesh_id = -1
        self.geom_id = -1

    def add_to(self, root) -> None:
        """Add the mesh asset and its geom to an ``mjcf.RootElement``, with a placeholder layout.

        The placeholder boxes are distinct so the compiled mesh keeps one vertex per slot corner.
        """
        centers = np.stack([np.arange(self.capacity) * 3.0, np.zeros(self.capacity), np.zeros(self.capacity)], 1)
        verts, uv = box_vertices(centers, np.full((self.capacity, 3), 0.5))
        root.asset.add(
            "mesh",
            name=self.name,
            vertex=verts.ravel(),
            texcoord=uv.ravel(),
            face=box_faces(self.capacity).ravel(),
        )
        root.worldbody.add(
            "geom", name=self.name, type="mesh", mesh=self.name, material=self.material,
            contype=0, conaffinity=0, group=self.group, mass=0,
        )

    def bind(self, model: mujoco.MjModel) -> None:
        """Find the compiled mesh; MuJoCo moved its vertices into the mesh's own frame."""
        self.mesh_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MESH, self.name)
        self.geom_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, self.name)
        n = self.capacity * VERTS_PER_BOX
        if model.mesh_vertnum[self.mesh_id] != n or model.mesh_texcoordnum[self.mesh_id] != n:
            raise RuntimeError(f"mesh {self.name}: compiler merged vertices; expected {n}")
        adr = model.mesh_vertadr[self.mesh_id]
        tadr = model.mesh_texcoordadr[self.mesh_id]
        self._verts = model.mesh_vert[adr : adr + n]
        self._uv = model.mesh_texcoord[tadr : tadr + n]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[self.geom_id])
        self._rot = rot.reshape(3, 3)
        self._pos = model.geom_pos[self.geom_id].copy()

    def set_boxes(self, centers: np.ndarray, halfs: np.ndarray) -> None:
        """Lay out ``len(centers)`` boxes (world frame); the remaining slots are hidden."""
        n = len(centers)
        if n > self.capacity:
            raise ValueError(f"{self.name}: {n} boxes exceed capacity {self.capacity}")
        verts = np.zeros((self.capacity * VERTS_PER_BOX, 3))
        uv = np.zeros((self.capacity * VERTS_PER_BOX, 2))
        if n:
            verts[: n * 24], uv[: n * 24] = box_vertices(np.asarray(centers, float), np.asarray(halfs, float))
        verts[n * 24 :] = verts[0] if n else 0.0  # collapsed slots: zero-area triangles
        # world = pos + R @ local  =>  local = R^T (world - pos), written row-wise.
        self._verts[:] = (verts - self._pos) @ self._rot
        self._uv[:] = uv

    def upload(self, model: mujoco.MjModel, context: mujoco.MjrContext) -> None:
        mujoco.mjr_uploadMesh(model, context, self.mesh_id)
