"""Task specifications: one YAML file per task in ``cpp_mujoco/tasks``.

A spec names the world to generate (``world``), what the forager starts with (``inventory``), the
interaction that yields the target item (``target``), where the forager may spawn (``spawn``) and the
task's easier levels (``levels``: see :data:`LEVELS`). Adding a task whose parts the generators
already support is adding a YAML file.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Literal

import yaml

ITEMS: tuple[str, ...] = (
    "log",
    "sand",
    "wool",
    "water_bucket",
    "iron_ore",
    "bucket",
    "shears",
    "stone_pickaxe",
)
"""Inventory slots, fixed across tasks so every task has the same observation space."""

BLOCKS: tuple[str, ...] = (
    "none",
    "terrain",
    "log",
    "leaves",
    "stone",
    "bush",
    "flower",
    "sand",
    "dirt",
    "water",
    "sheep",
    "iron_ore",
    "coal_ore",
    "wall",
)
"""What a geom is, for the centre ray: ``attack``/``use`` act on the block kind they hit."""

PHASES: tuple[str, ...] = ("explore", "approach", "complete")
"""The task phases (the paper's Eq. 1): the env's ground-truth ``info["phase_gt"]`` and CPP's
phase controller use the same names."""


@dataclass(frozen=True)
class SurfaceParams:
    """Open terrain: heightfield hills with scattered scenery, ponds, a beach and sheep."""

    generator: Literal["surface"] = "surface"
    half_size: float = 75.0  # metres from the centre to the boundary wall
    grid: int = 61  # heightfield resolution per side
    hill_height: float = 4.0  # peak-to-valley scale of the hills (m)
    hill_scale: float = 30.0  # horizontal wavelength of the hills (m)
    trees: tuple[int, int] = (0, 0)  # (min, max) count
    rocks: tuple[int, int] = (10, 20)
    bushes: tuple[int, int] = (15, 30)
    flowers: tuple[int, int] = (20, 40)
    ponds: tuple[int, int] = (0, 0)
    dirt_paths: tuple[int, int] = (3, 6)
    sand_patches: tuple[int, int] = (0, 0)
    beach: bool = False  # a sea along one edge with a sand shore
    sheep: tuple[int, int] = (0, 0)
    sheep_radius: float = 15.0  # sheep spawn within this distance of the forager
    view_distance: float = 40.0  # fog end: the Minecraft render distance


@dataclass(frozen=True)
class CaveParams:
    """Underground labmaze caves: stone walls and ceiling, dim light, ores in the walls."""

    generator: Literal["cave"] = "cave"
    maze_size: int = 17  # labmaze cells per side (odd)
    cell: float = 2.0  # metres per maze cell
    height: float = 3.0  # wall height (m)
    max_rooms: int = 5
    room_size: tuple[int, int] = (3, 5)
    iron_ore: tuple[int, int] = (5, 8)
    coal_ore: tuple[int, int] = (8, 14)
    view_distance: float = 24.0


@dataclass(frozen=True)
class TargetRule:
    """The interaction that puts the target item into the inventory."""

    item: str
    action: Literal["attack", "use"]
    block: str
    requires: str | None = None  # tool that must be in the inventory
    consumes: str | None = None  # item turned into the target (bucket -> water_bucket)


@dataclass(frozen=True)
class SpawnRule:
    """Where the forager may spawn: the nearest target between the two distances (docs/design.md
    "The five tasks" says how each generator measures them)."""

    min_target_distance: float = 20.0  # no target closer than this at spawn (m)
    max_target_distance: float = 60.0  # some target closer than this at spawn (m)

    @classmethod
    def from_range(cls, spawn_distance) -> "SpawnRule":
        """A validated rule from ``(min, max)`` metres, 0 <= min < max (``spawn_distance`` overrides)."""
        try:
            lo, hi = (float(v) for v in spawn_distance)
        except (TypeError, ValueError):
            raise ValueError(f"spawn_distance must be two numbers (min, max) in metres, got {spawn_distance!r}") from None
        if not 0.0 <= lo < hi:
            raise ValueError(f"spawn_distance must satisfy 0 <= min < max, got ({lo}, {hi})")
        return cls(min_target_distance=lo, max_target_distance=hi)


def spawn_rules(spawn_distance) -> tuple[SpawnRule, ...]:
    """The validated rules of a ``spawn_distance`` override: one ``(min, max)`` range, or a sequence
    of ranges, a mixture from which each episode draws one uniformly (docs/decisions.md
    "`spawn_distance` mixtures")."""
    nested = isinstance(spawn_distance, (list, tuple)) and len(spawn_distance) > 0 and all(
        isinstance(r, (list, tuple)) for r in spawn_distance)
    return tuple(SpawnRule.from_range(r) for r in (spawn_distance if nested else [spawn_distance]))


LEVELS: tuple[str, ...] = ("easy", "medium", "hard")
"""Every task's named levels, easiest first (docs/decisions.md "Levels: easy, medium, hard"). ``hard``
is the task as its YAML file's top level states it, the default; ``easy`` and ``medium`` are given in
the file's ``levels`` section, each a spawn rule and an episode limit."""

DEFAULT_LEVEL = "hard"


@dataclass(frozen=True)
class Level:
    """What a level sets: where the forager spawns and how many steps an episode may last."""

    spawn: SpawnRule
    max_episode_steps: int


@dataclass(frozen=True)
class TaskSpec:
    id: str
    minedojo_task: str
    prompt: str
    max_episode_steps: int
    world: SurfaceParams | CaveParams
    target: TargetRule
    inventory: dict[str, int] = field(default_factory=dict)
    spawn: SpawnRule = SpawnRule()
    break_ticks: int = 1
    # every level of the task by name, ``hard`` included (parse_spec builds it from the YAML)
    levels: dict[str, Level] = field(default_factory=dict)
    level: str = DEFAULT_LEVEL  # the level whose spawn rule and episode limit this spec holds

    @property
    def name(self) -> str:
        """The id without the namespace, e.g. ``HarvestLog-v0``."""
        return self.id.split("/", 1)[-1]

    def at_level(self, level: str) -> "TaskSpec":
        """This task at ``level`` (one of :data:`LEVELS`): its spawn rule and episode limit replaced
        by the level's. An unknown level is refused with the task's valid ones listed."""
        if level == self.level:
            return self
        if not isinstance(level, str) or level not in self.levels:
            valid = ", ".join(n for n in LEVELS if n in self.levels) or self.level
            raise ValueError(f"unknown level {level!r} for {self.id}; valid levels: {valid}")
        chosen = self.levels[level]
        return dataclasses.replace(self, spawn=chosen.spawn, max_episode_steps=chosen.max_episode_steps, level=level)


def _build(cls: type, raw: dict[str, Any], where: str) -> Any:
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(names))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; expected some of {sorted(names)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    return cls(**values)


def parse_spec(raw: dict[str, Any], where: str = "spec") -> TaskSpec:
    """Build a :class:`TaskSpec` from a YAML mapping, naming any bad field."""
    raw = dict(raw)
    world_raw = dict(raw.pop("world"))
    generators = {"surface": SurfaceParams, "cave": CaveParams}
    gen = world_raw.get("generator", "surface")
    if gen not in generators:
        raise ValueError(f"{where}: world.generator {gen!r} is not one of {sorted(generators)}")
    world = _build(generators[gen], world_raw, f"{where}: world")
    target = _build(TargetRule, raw.pop("target"), f"{where}: target")
    spawn = _build(SpawnRule, raw.pop("spawn", {}), f"{where}: spawn")
    if "level" in raw:
        raise ValueError(f"{where}: 'level' is chosen when an env is made, not in a task file; "
                         f"give easy and medium under 'levels' (hard is the task's top level)")
    levels = _parse_levels(raw.pop("levels", {}), f"{where}: levels")
    spec = _build(TaskSpec, {**raw, "world": world, "target": target, "spawn": spawn}, where)
    spec = dataclasses.replace(spec, levels={**levels, DEFAULT_LEVEL: Level(spec.spawn, spec.max_episode_steps)})
    for item in [target.item, target.requires, target.consumes, *spec.inventory]:
        if item is not None and item not in ITEMS:
            raise ValueError(f"{where}: unknown item {item!r}; items are {ITEMS}")
    if target.block not in BLOCKS:
        raise ValueError(f"{where}: unknown block {target.block!r}; blocks are {BLOCKS}")
    return spec


def _parse_levels(raw: dict[str, Any], where: str) -> dict[str, Level]:
    """The easier levels of a task file, validated, in :data:`LEVELS` order."""
    easier = [n for n in LEVELS if n != DEFAULT_LEVEL]
    unknown = sorted(set(raw) - set(easier))
    if unknown:
        raise ValueError(f"{where}: unknown level(s) {unknown}; a task file gives {easier} "
                         f"({DEFAULT_LEVEL!r} is the task's own spawn and max_episode_steps)")
    levels = {}
    for name in (n for n in easier if n in raw):
        entry = dict(raw[name])
        missing = sorted({"spawn", "max_episode_steps"} - set(entry))
        if missing:
            raise ValueError(f"{where}.{name}: missing {missing}")
        spawn = _build(SpawnRule, entry.pop("spawn"), f"{where}.{name}.spawn")
        if not 0.0 <= spawn.min_target_distance < spawn.max_target_distance:
            raise ValueError(f"{where}.{name}.spawn: needs 0 <= min_target_distance < max_target_distance, got "
                             f"({spawn.min_target_distance}, {spawn.max_target_distance})")
        level = _build(Level, {**entry, "spawn": spawn}, f"{where}.{name}")
        if not isinstance(level.max_episode_steps, int) or level.max_episode_steps < 1:
            raise ValueError(f"{where}.{name}: max_episode_steps must be an int >= 1, got {level.max_episode_steps!r}")
        levels[name] = level
    return levels


def load_specs() -> dict[str, TaskSpec]:
    """All task specs shipped in the package, keyed by id (``cpp_mujoco/HarvestLog-v0``)."""
    specs = {}
    for entry in sorted(resources.files("cpp_mujoco").joinpath("tasks").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".yaml"):
            spec = parse_spec(yaml.safe_load(entry.read_text()), where=entry.name)
            specs[spec.id] = spec
    return specs
