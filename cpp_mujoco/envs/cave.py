"""Underground caves from labmaze: stone walls and ceiling, dim torch light, ores in the walls.

The maze changes every episode but the model does not: wall, ore and coal slots are sized for
the largest possible maze, and each reset lays out the wall cells that border open floor.
"""

from __future__ import annotations

import labmaze
import numpy as np

from cpp_mujoco.envs.entities import BoxScenery
from cpp_mujoco.envs.forager import Pose
from cpp_mujoco.envs.scene import Scene
from cpp_mujoco.envs.spec import CaveParams, TaskSpec

_NEIGHBOURS4 = ((-1, 0), (1, 0), (0, -1), (0, 1))


class CaveScene(Scene):
    params: CaveParams
    sky = (0.02, 0.02, 0.03)
    ambient = 0.12
    diffuse = 0.75  # the headlight is the forager's torch

    def __init__(self, spec: TaskSpec):
        p: CaveParams = spec.world
        n = p.maze_size
        # One visual block per wall cell; colliders are horizontal runs of wall cells (at most
        # ceil(n / 2) per row), which halves the static geoms MuJoCo moves through each substep.
        self.walls = BoxScenery("wall", "wall", "stone", n * n, collide=True, collider_capacity=n * ((n + 1) // 2))
        self.iron = BoxScenery("iron", "iron_ore", "iron_ore", p.iron_ore[1], collide=True)
        self.coal = BoxScenery("coal", "coal_ore", "coal_ore", p.coal_ore[1], collide=True)
        self.floor = BoxScenery("floor", "terrain", "stone", 1, collide=True)
        self.ceiling = BoxScenery("ceiling", "stone", "stone", 1, collide=True)
        self.grid = np.zeros((n, n), bool)  # True where the maze is open floor
        super().__init__(spec)

    def _add_entities(self) -> None:
        for e in self.entities():
            e.add_to(self.root)

    def entities(self) -> list:
        return [self.walls, self.iron, self.coal, self.floor, self.ceiling]

    def cell_center(self, i, j) -> np.ndarray:
        """World (x, y) of maze cell (row i, column j); row 0 is the +y edge."""
        n, c = self.params.maze_size, self.params.cell
        return np.stack([(np.asarray(j) - (n - 1) / 2) * c, ((n - 1) / 2 - np.asarray(i)) * c], -1)

    def world_to_cell(self, xy: np.ndarray) -> tuple[int, int]:
        n, c = self.params.maze_size, self.params.cell
        return int(round((n - 1) / 2 - xy[1] / c)), int(round(xy[0] / c + (n - 1) / 2))

    def _wall_runs(self, solid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Collider boxes covering ``solid`` cells: one per maximal run of cells along a row."""
        c, h = self.params.cell, self.params.height
        centers, halfs = [], []
        for i, row in enumerate(solid):
            padded = np.concatenate([[False], row, [False]]).astype(int)
            starts = np.flatnonzero(np.diff(padded) == 1)
            ends = np.flatnonzero(np.diff(padded) == -1)  # exclusive
            for j0, j1 in zip(starts, ends):
                x0, y = self.cell_center(i, j0)
                x1, _ = self.cell_center(i, j1 - 1)
                centers.append(((x0 + x1) / 2, y, h / 2))
                halfs.append(((x1 - x0) / 2 + c / 2, c / 2, h / 2))
        return np.array(centers).reshape(-1, 3), np.array(halfs).reshape(-1, 3)

    def _layout(self, rng: np.random.Generator) -> Pose:
        p = self.params
        n, c, h = p.maze_size, p.cell, p.height
        maze = labmaze.RandomMaze(height=n, width=n, max_rooms=p.max_rooms, room_min_size=p.room_size[0],
                                  room_max_size=p.room_size[1], spawns_per_room=1, objects_per_room=0,
                                  random_seed=int(rng.integers(2**31 - 1)))
        layer = np.array(maze.entity_layer)
        self.grid = layer != "*"
        spawns = np.argwhere(layer == "P")
        # Wall cells that border open floor are the only ones anyone can see or touch.
        open_pad = np.pad(self.grid, 1)
        near4 = np.zeros_like(self.grid)
        near8 = np.zeros_like(self.grid)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                shifted = open_pad[1 + di : 1 + di + n, 1 + dj : 1 + dj + n]
                near8 |= shifted
                if (di, dj) in _NEIGHBOURS4:
                    near4 |= shifted
        wall = ~self.grid
        faces = np.argwhere(wall & near4)  # cells with a face one can stand in front of
        # The spawn rule between cell centres: no ore nearer than min, one within max. Spawn cells
        # with no face in range are skipped (the tasks' own wide rules skip none).
        rule = self.spec.spawn
        face_xy = self.cell_center(faces[:, 0], faces[:, 1])
        dist = np.linalg.norm(face_xy[None] - self.cell_center(spawns[:, :1], spawns[:, 1:]), axis=-1)  # (spawn, face)
        in_range = (dist >= rule.min_target_distance) & (dist <= rule.max_target_distance)
        fits = np.flatnonzero(in_range.any(axis=1)) if in_range.any() else np.arange(len(spawns))
        k = fits[rng.integers(len(fits))]
        si, sj = spawns[k]
        spawn_xy = self.cell_center(si, sj)
        far = dist[k] >= rule.min_target_distance
        order = rng.permutation(len(faces))
        rank = np.where(far[order], 1, 2)
        rank[np.flatnonzero(in_range[k][order])[:1]] = 0  # the first ore on an in-range face
        far_first = order[np.argsort(rank, kind="stable")]
        n_iron = min(rng.integers(p.iron_ore[0], p.iron_ore[1] + 1), int(far.sum()))
        iron_cells = faces[far_first[:n_iron]]
        rest = faces[far_first[n_iron:]]
        coal_cells = rest[rng.permutation(len(rest))[: rng.integers(p.coal_ore[0], p.coal_ore[1] + 1)]]
        taken = np.zeros_like(self.grid)
        taken[tuple(iron_cells.T)] = taken[tuple(coal_cells.T)] = True
        stone_cells = np.argwhere(wall & near8 & ~taken)
        half = np.array([c / 2, c / 2, h / 2])
        for scenery, cells in ((self.walls, stone_cells), (self.iron, iron_cells), (self.coal, coal_cells)):
            xy = self.cell_center(cells[:, 0], cells[:, 1]).reshape(-1, 2)
            centers = np.column_stack([xy, np.full(len(xy), h / 2)])
            runs = self._wall_runs(wall & ~taken) if scenery is self.walls else None
            scenery.place(self.model, centers, np.tile(half, (len(xy), 1)), colliders=runs)
        extent = n * c / 2
        self.floor.place(self.model, [[0, 0, -0.25]], [[extent, extent, 0.25]])
        self.ceiling.place(self.model, [[0, 0, h + 0.25]], [[extent, extent, 0.25]])
        return Pose(float(spawn_xy[0]), float(spawn_xy[1]), 0.05, float(rng.choice([0, 0.5, 1, -0.5]) * np.pi), 0.0)
