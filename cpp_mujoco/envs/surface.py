"""Open-world surface scenes: hills, trees, rocks, bushes, flowers, ponds, a beach, dirt paths, sheep.

Each episode draws a new layout from the task's :class:`SurfaceParams`; what can appear is fixed
at construction (slot capacities are the spec's maxima), so no reset recompiles.
"""

from __future__ import annotations

import math

import numpy as np

from cpp_mujoco.envs.entities import BoxScenery, Flock, Patches
from cpp_mujoco.envs.forager import Pose
from cpp_mujoco.envs.geometry import box_distance, inside_any
from cpp_mujoco.envs.scene import Scene
from cpp_mujoco.envs.spec import SurfaceParams, TaskSpec
from cpp_mujoco.envs.terrain import Terrain

SEA_WIDTH = 25.0
PATCH_THICKNESS = 0.05  # half-height of ground patches
_GRID_CELL = 4.0  # m: cell of the per-layout footprint grid behind blocked_points


class SurfaceScene(Scene):
    params: SurfaceParams

    def __init__(self, spec: TaskSpec):
        p: SurfaceParams = spec.world
        self.terrain = Terrain(p.half_size, p.grid, p.hill_height + 1.0)
        beach_sand = 3 if p.beach else 0
        self.pieces: dict[str, BoxScenery | Patches] = {}
        for name, block, material, count, collide, ray in [
            ("trunk", "log", "bark", p.trees[1], True, True),
            ("canopy", "leaves", "leaves", p.trees[1], False, True),
            ("rock", "stone", "stone", p.rocks[1], True, True),
            ("bush", "bush", "bush", p.bushes[1], True, True),
            ("flower", "flower", "flower", p.flowers[1], False, False),
        ]:
            if count > 0:
                self.pieces[name] = BoxScenery(name, block, material, count, collide, ray)
        for name, count in [("water", p.ponds[1] + int(p.beach)), ("sand", p.sand_patches[1] + beach_sand),
                            ("dirt", p.dirt_paths[1])]:
            if count > 0:
                self.pieces[name] = Patches(name, name, name, count)
        self.flock = Flock(p.sheep[1]) if p.sheep[1] > 0 else None
        self.moves = self.flock is not None
        self._footprints: tuple[np.ndarray, np.ndarray] | None = None
        self._grid_of: tuple[np.ndarray, np.ndarray] | None = None  # the footprints _grid indexes
        super().__init__(spec)

    def _add_entities(self) -> None:
        self.terrain.add_to(self.root, "grass")
        for piece in self.pieces.values():
            piece.add_to(self.root)
        if self.flock is not None:
            self.flock.add_to(self.root)
        h = self.params.half_size
        for i, (x, y, sx, sy) in enumerate([(h, 0, 0.5, h), (-h, 0, 0.5, h), (0, h, h, 0.5), (0, -h, h, 0.5)]):
            self.root.worldbody.add("geom", name=f"boundary_{i}", type="box", size=[sx, sy, 20], pos=[x, y, 10],
                                    group=3, condim=1)

    def entities(self) -> list:
        extra = [self.flock] if self.flock is not None else []
        return [self.terrain, *self.pieces.values(), *extra]

    # ---- layout ---------------------------------------------------------------------------
    def _layout(self, rng: np.random.Generator) -> Pose:
        self._footprints = None
        p, t = self.params, self.terrain
        t.generate(rng, p.hill_height, p.hill_scale)
        rects: dict[str, list[tuple[float, float, float, float, float]]] = {"water": [], "sand": [], "dirt": []}
        if p.beach:
            self._beach(rng, rects)
        for _ in range(rng.integers(p.ponds[0], p.ponds[1] + 1)):
            self._ground_rect(rng, rects, "water", size=(5, 12), depth=0.5)
        for _ in range(rng.integers(p.sand_patches[0], p.sand_patches[1] + 1)):
            self._ground_rect(rng, rects, "sand", size=(4, 8), depth=0.0)
        for _ in range(rng.integers(p.dirt_paths[0], p.dirt_paths[1] + 1)):
            long, wide = rng.uniform(10, 25), rng.uniform(2, 3)
            self._ground_rect(rng, rects, "dirt", size=(long, wide) if rng.random() < 0.5 else (wide, long), depth=0.0)
        t.write(self.model)
        for name, rs in rects.items():
            if name in self.pieces:
                arr = np.array(rs).reshape(-1, 5)
                centers = np.stack([(arr[:, 0] + arr[:, 2]) / 2, (arr[:, 1] + arr[:, 3]) / 2,
                                    arr[:, 4] - PATCH_THICKNESS], 1)
                halfs = np.stack([(arr[:, 2] - arr[:, 0]) / 2, (arr[:, 3] - arr[:, 1]) / 2,
                                  np.full(len(arr), PATCH_THICKNESS)], 1)
                self.pieces[name].place(self.model, centers, halfs)
        self._scatter(rng)
        return self._spawn(rng)

    def _beach(self, rng, rects) -> None:
        """A sea along one edge, a sand shore in two to three stretches, grass behind."""
        h, t = self.params.half_size, self.terrain
        axis, sign = rng.integers(2), rng.choice([-1.0, 1.0])
        shore = rng.uniform(6, 10)

        def rect(u0, u1, v0, v1):  # (u along the chosen axis, v across it) -> x0, y0, x1, y1
            lo, hi = sorted((sign * u0, sign * u1))
            return (lo, v0, hi, v1) if axis == 0 else (v0, lo, v1, hi)

        sea = rect(h - SEA_WIDTH, h, -h, h)
        land = rect(h - SEA_WIDTH - shore, h, -h, h)
        t.flatten(*land, level=0.4, margin=10.0)
        t.flatten(*sea, level=0.0, margin=0.5)
        rects["water"].append((*sea, 0.3))
        cuts = np.sort(rng.uniform(-h, h, rng.integers(1, 3)))
        edges = [-h, *cuts, h]
        for v0, v1 in zip(edges[:-1], edges[1:]):
            gap = rng.uniform(0, 6)
            rects["sand"].append((*rect(h - SEA_WIDTH - shore, h - SEA_WIDTH, v0 + gap, v1), 0.45))

    def _ground_rect(self, rng, rects, kind: str, size: tuple[float, float], depth: float) -> None:
        """A flat rectangle on free ground; ``depth`` > 0 digs a basin (a pond) below its rim."""
        h, t = self.params.half_size, self.terrain
        taken = [r for rs in rects.values() for r in rs]
        for _ in range(50):
            sx, sy = (size[0], size[1]) if kind == "dirt" else (rng.uniform(*size), rng.uniform(*size))
            x0, y0 = rng.uniform(-h + 5, h - 5 - sx), rng.uniform(-h + 5, h - 5 - sy)
            x1, y1 = np.round(x0 + sx), np.round(y0 + sy)
            x0, y0 = np.round(x0), np.round(y0)
            if all(x1 + 2 < r[0] or r[2] + 2 < x0 or y1 + 2 < r[1] or r[3] + 2 < y0 for r in taken):
                break
        else:
            return
        gx, gy = np.meshgrid(np.linspace(x0, x1, 5), np.linspace(y0, y1, 5))
        ground = t.height_at(gx, gy)
        level = ground.min() - depth if depth > 0 else ground.mean()
        t.flatten(x0, y0, x1, y1, level=level, margin=3.0)
        rects[kind].append((x0, y0, x1, y1, level + (depth - 0.1 if depth > 0 else 0.05)))

    def _scatter(self, rng) -> None:
        """Trees, rocks, bushes and flowers on free ground, snapped to the 1 m block grid."""
        p, t = self.params, self.terrain
        ground = self._ground_patches()
        occupied = np.zeros((0, 3))  # x, y, radius
        counts = {"trunk": p.trees, "rock": p.rocks, "bush": p.bushes, "flower": p.flowers}
        placed: dict[str, np.ndarray] = {}
        for name, (lo, hi) in counts.items():
            if name not in self.pieces:
                continue
            n = rng.integers(lo, hi + 1)
            radius = {"trunk": 3.0, "rock": 1.5, "bush": 1.0, "flower": 0.4}[name]
            xy = []
            for _ in range(n * 20):
                if len(xy) == n:
                    break
                q = np.floor(rng.uniform(-p.half_size + 3, p.half_size - 3, 2)) + 0.5
                if inside_any(q[None], *ground, margin=radius)[0]:
                    continue
                if len(occupied) and np.any(np.hypot(*(occupied[:, :2] - q).T) < occupied[:, 2] + radius):
                    continue
                xy.append(q)
                occupied = np.vstack([occupied, [*q, radius]])
            placed[name] = np.array(xy).reshape(-1, 2)
        for name, xy in placed.items():
            g = t.height_at(xy[:, 0], xy[:, 1]) if len(xy) else np.zeros(0)
            n = len(xy)
            if name == "trunk":
                height = rng.integers(4, 7, n).astype(float)
                halfs = np.stack([np.full(n, 0.5), np.full(n, 0.5), height / 2], 1)
                self.pieces["trunk"].place(self.model, np.stack([*xy.T, g + height / 2 - 0.5], 1), halfs)
                crown = rng.choice([1.5, 2.0, 2.5], n)
                self.pieces["canopy"].place(
                    self.model, np.stack([*xy.T, g + height - 0.25], 1), np.stack([crown, crown, np.full(n, 1.25)], 1)
                )
            else:
                a = {"rock": rng.uniform(0.5, 1.0, n), "bush": rng.uniform(0.45, 0.7, n),
                     "flower": np.full(n, 0.12)}[name]
                hz = a if name != "flower" else np.full(n, 0.2)
                sink = {"rock": 0.3, "bush": 0.2, "flower": 0.0}[name]
                self.pieces[name].place(self.model, np.stack([*xy.T, g + hz - sink], 1), np.stack([a, a, hz], 1))

    def _ground_patches(self) -> tuple[np.ndarray, np.ndarray]:
        centers = [self.pieces[k].centers for k in ("water", "sand", "dirt") if k in self.pieces]
        halfs = [self.pieces[k].halfs for k in ("water", "sand", "dirt") if k in self.pieces]
        return np.concatenate([np.zeros((0, 3)), *centers]), np.concatenate([np.zeros((0, 3)), *halfs])

    def _water(self) -> tuple[np.ndarray, np.ndarray]:
        w = self.pieces.get("water")
        return (w.centers, w.halfs) if w is not None else (np.zeros((0, 3)), np.zeros((0, 3)))

    def blocked(self, xy: np.ndarray) -> np.ndarray:
        """Points a sheep (or a spawn) must not occupy: water (+0.5 m) and solid scenery (+0.8 m).

        The footprints are gathered once per layout; sheep ask every step."""
        if self._footprints is None:
            water, obstacles = self._water(), self.obstacle_boxes()
            centers = np.concatenate([water[0], obstacles[0]])[:, :2]
            margin = np.concatenate([np.full(len(water[0]), 0.5), np.full(len(obstacles[0]), 0.8)])[:, None]
            halfs = np.concatenate([water[1], obstacles[1]])[:, :2] + margin
            self._footprints = (centers - halfs, centers + halfs)
        lo, hi = self._footprints
        xy = np.asarray(xy)[:, None, :]
        return ((xy >= lo) & (xy <= hi)).all(-1).any(-1)

    def blocked_points(self, points: list[tuple[float, float]]) -> list[bool]:
        """:meth:`blocked` for a few points given as floats (the sheep, every tick): the same
        comparisons, against only the footprints that overlap the point's cell of a per-layout
        grid (a footprint containing a point always overlaps the point's cell)."""
        if self._footprints is None:
            self.blocked(np.zeros((0, 2)))  # gathers the footprints once per layout
        if self._grid_of is not self._footprints:
            self._build_footprint_grid()
        grid, n, origin = self._grid, self._grid_n, self._grid_origin
        out = []
        for x, y in points:
            i, j = math.floor((y + origin) / _GRID_CELL), math.floor((x + origin) / _GRID_CELL)
            if 0 <= i < n and 0 <= j < n:
                out.append(any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in grid[i * n + j]))
            else:
                out.append(bool(self.blocked(np.array([[x, y]]))[0]))
        return out

    def _build_footprint_grid(self) -> None:
        lo, hi = self._footprints
        origin = self.params.half_size + 5.0
        n = math.ceil(2 * origin / _GRID_CELL)
        grid: list[list[tuple[float, float, float, float]]] = [[] for _ in range(n * n)]
        clamp = lambda v: min(max(math.floor((v + origin) / _GRID_CELL), 0), n - 1)
        for x0, y0, x1, y1 in np.concatenate([lo, hi], axis=1).tolist():
            for i in range(clamp(y0), clamp(y1) + 1):
                for j in range(clamp(x0), clamp(x1) + 1):
                    grid[i * n + j].append((x0, y0, x1, y1))
        self._grid, self._grid_n, self._grid_origin, self._grid_of = grid, n, origin, self._footprints

    def _spawn(self, rng) -> Pose:
        p, t, rule = self.params, self.terrain, self.spec.spawn
        herd = self.flock is not None and self.spec.target.block == "sheep"
        for attempt in range(500):
            xy = rng.uniform(-p.half_size + 8, p.half_size - 8, 2)
            if self.blocked(xy[None])[0]:
                continue
            if not herd:
                centers, halfs = self.target_boxes()
                d = box_distance([[*xy, t.height_at(*xy) + 1.0]], centers, halfs)
                if len(centers) == 0 or not (rule.min_target_distance <= d.min() <= rule.max_target_distance):
                    continue
            break
        if self.flock is not None:
            self._herd(rng, xy)
        return Pose(float(xy[0]), float(xy[1]), float(t.height_at(*xy)) + 0.05, float(rng.uniform(-np.pi, np.pi)), 0.0)

    def _herd(self, rng, center: np.ndarray) -> None:
        p = self.params
        n = rng.integers(p.sheep[0], p.sheep[1] + 1)
        lo = max(self.spec.spawn.min_target_distance, 3.0)
        hi = min(p.sheep_radius, self.spec.spawn.max_target_distance)  # a spawn rule's max narrows the herd
        pts = []
        for _ in range(n * 50):
            if len(pts) == n:
                break
            r, a = rng.uniform(lo, max(hi, lo + 1)), rng.uniform(0, 2 * np.pi)
            q = center + r * np.array([np.cos(a), np.sin(a)])
            if np.all(np.abs(q) < p.half_size - 2) and not self.blocked(q[None])[0]:
                pts.append(q)
        colours = rng.integers(0, 4, len(pts))
        self.flock.place(self.model, self.data, rng, np.array(pts).reshape(-1, 2), colours, self.terrain)

    def advance(self, rng: np.random.Generator, dt: float) -> None:
        if self.flock is not None:
            self.flock.step(self.data, rng, dt, self.terrain, self.params.half_size - 2, self.blocked_points)
