"""What an agent is to the rest of the project: one `AgentSpec`, and the `Registry` that reads them.

A spec names the agent, says which optional config sections it has (`ls_imagine`, `cpp`), where
its own YAML recipes are, which settings it fixes, its ablations (names that resolve to the agent
plus recipes: `cpp_no_dmis` is `--agent cpp --configs no_dmis`), and its builder, which turns a
resolved run config into the agent and its observers (`Built`). The training config, the CLI,
the tables and the campaign runner ask the registry; nothing else lists agent names.

A spec from outside the package joins with `cpp_mujoco.agents.register(spec)`; a name of the form
`module:agent` (`--agent my_pkg.agents:toy`) imports `module` first, as `gymnasium.make` does, so
a module that registers its spec on import trains from the CLI with no other change.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping

import gymnasium as gym

from cpp_mujoco.core.interfaces import Built

if TYPE_CHECKING:   # builders receive the resolved run config (cpp_mujoco.training.config)
    from cpp_mujoco.training.config import TrainConfig

Builder = Callable[["TrainConfig", gym.spaces.Dict, gym.Space], Built]


@dataclass(frozen=True)
class Variant:
    """A name that resolves to its agent with recipes applied (an ablation)."""

    name: str
    """The `--agent` name, e.g. "cpp_no_dmis"."""
    recipes: tuple[str, ...]
    """The agent's recipes that make it, applied after the run's own (e.g. ("no_dmis",))."""
    title: str
    """Its row in the paper's ablation table (Table 4), e.g. "w/o DMIS"."""


@dataclass(frozen=True)
class AgentSpec:
    """One agent, as the registry knows it."""

    name: str
    """The `--agent` name (`run.agent`)."""
    summary: str
    """One line for `--help` and the docs."""
    build: Builder
    """The agent and its observers for a resolved run config."""
    title: str
    """Its row in the paper's Tables 2 and 3, e.g. "CPP (Ours)"."""
    sections: tuple[str, ...] = ()
    """The optional config sections the agent always has ("ls_imagine", "cpp")."""
    switches: Mapping[str, str] = field(default_factory=dict)
    """Optional sections present only when a boolean setting is true: section -> dotted key
    (DreamerV3's `ls_imagine` section, switched on by `ls_imagine.intrinsic_head`)."""
    fixed: Mapping[str, Any] = field(default_factory=dict)
    """Settings the agent requires: a recipe or override giving another value is refused."""
    recipe_dir: Path | None = None
    """The folder of the agent's own recipes (NAME.yaml), besides the shared ones."""
    variants: tuple[Variant, ...] = ()
    """Its ablations, in the order Table 4 lists them."""
    ablation_title: str = ""
    """Its row in Table 4 when it has variants, e.g. "Full CPP"."""
    continuous: bool = False
    """Whether it trains on continuous ([-1, 1] Box) actions, i.e. the dm_control tasks."""

    def recipe_names(self) -> tuple[str, ...]:
        if self.recipe_dir is None or not self.recipe_dir.is_dir():
            return ()
        return tuple(sorted(p.stem for p in self.recipe_dir.glob("*.yaml")))


class Registry:
    """The agents by name, in registration order (the paper's: DreamerV3, LS-Imagine, CPP)."""

    def __init__(self) -> None:
        self._specs: dict[str, AgentSpec] = {}
        self._variants: dict[str, tuple[AgentSpec, Variant]] = {}

    def register(self, spec: AgentSpec) -> AgentSpec:
        """Add `spec`; a name (its own or a variant's) already taken is refused."""
        for name in (spec.name, *(v.name for v in spec.variants)):
            if name in self._specs or name in self._variants:
                raise ValueError(f"agent name {name!r} is already registered")
            if ":" in name:
                raise ValueError(f"agent name {name!r} may not contain ':' (it separates a module from a name)")
        unknown = [r for v in spec.variants for r in v.recipes if r not in spec.recipe_names()]
        if unknown:
            raise ValueError(f"agent {spec.name!r}: variant recipes {unknown} are not in {spec.recipe_dir}")
        self._specs[spec.name] = spec
        self._variants.update({v.name: (spec, v) for v in spec.variants})
        return spec

    def specs(self) -> tuple[AgentSpec, ...]:
        return tuple(self._specs.values())

    def names(self) -> tuple[str, ...]:
        """Every name `--agent` takes: each agent followed by its variants."""
        return tuple(n for s in self._specs.values() for n in (s.name, *(v.name for v in s.variants)))

    def resolve(self, name: str) -> tuple[AgentSpec, tuple[str, ...]]:
        """The spec a name builds and the recipes the name adds (a variant's). `module:name`
        imports `module` first, so that it can register its spec."""
        if ":" in name:
            module, _, name = name.partition(":")
            importlib.import_module(module)
        if name in self._specs:
            return self._specs[name], ()
        if name in self._variants:
            spec, variant = self._variants[name]
            return spec, variant.recipes
        raise ValueError(f"unknown agent {name!r}; valid agents: {', '.join(self.names())} "
                         f"(or module:name for an agent a module registers)")

    def family(self, name: str) -> tuple[str, ...]:
        """An agent's name followed by its variants' (cpp: cpp, cpp_no_pacc, cpp_no_dmis, cpp_no_umpr)."""
        spec, _ = self.resolve(name)
        return (spec.name, *(v.name for v in spec.variants))

    def label(self, agent: str, recipes: tuple[str, ...] | list[str]) -> str:
        """The name a run is reported under: its agent, or the variant its recipes make
        (`--agent cpp --configs no_dmis` is reported as cpp_no_dmis; two ablations at once as
        cpp_no_dmis+cpp_no_umpr, a row of no table)."""
        spec, _ = self.resolve(agent)
        if agent != spec.name:
            agent = agent.rpartition(":")[2]
            if agent != spec.name:
                return agent
        made = [v.name for v in spec.variants if all(r in recipes for r in v.recipes)]
        return "+".join(made) if made else spec.name

    def table_rows(self) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
        """(Table 2/3 rows, Table 4 rows) as (name, title): every agent; each agent with variants
        followed by them."""
        main = [(s.name, s.title) for s in self._specs.values()]
        ablations = [row for s in self._specs.values() if s.variants
                     for row in [(s.name, s.ablation_title or s.title), *((v.name, v.title) for v in s.variants)]]
        return main, ablations
