"""The package's layers (docs/design.md "Layout"): every import points down the stack and no
modules import each other in a circle. Checked on the source, lazy imports inside functions
included, so a shortcut upwards cannot hide in a function body."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "cpp_mujoco"

# Bottom to top. A module may import its own package and any package listed before it.
LAYERS = ("core", "envs", "assets", "affordance", "agent", "ls_imagine", "cpp", "agents", "training", "evaluation",
          "viewer", "cli")
# The package root only registers the tasks (`import cpp_mujoco` makes gym.make work); it counts as
# part of envs.
ROOT_LAYER = "envs"


def module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _runtime_nodes(tree: ast.AST):
    """Every node but those under `if TYPE_CHECKING:` (annotations only; they never run)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", None) == "TYPE_CHECKING":
                stack.extend(child.orelse)
            else:
                stack.append(child)


def imports(path: Path, package_dir: Path = PACKAGE) -> set[str]:
    """Every cpp_mujoco module a file imports (`from x import y` also names x.y, in case y is a module)."""
    name = module_name(path, package_dir)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m == "cpp_mujoco" or m.startswith("cpp_mujoco.")}


def layer(module: str) -> str:
    parts = module.split(".")
    return ROOT_LAYER if len(parts) == 1 else parts[1]


def graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    # A module's enclosing packages run before it whatever it imports, so naming one (`from
    # cpp_mujoco.training import checkpoint`) is not an edge.
    return {m: {t for t in imports(p) if t in files and t != m and not m.startswith(t + ".")}
            for m, p in files.items()}


def test_every_module_is_in_a_layer():
    unknown = sorted({layer(m) for m in graph()} - set(LAYERS))
    assert not unknown, f"packages not in LAYERS: {unknown}; place them in the stack (docs/design.md)"


def test_imports_point_down():
    rank = {name: i for i, name in enumerate(LAYERS)}
    upward = sorted(f"{m} -> {t}" for m, targets in graph().items() for t in targets
                    if rank[layer(t)] > rank[layer(m)])
    assert not upward, "imports pointing up the stack:\n" + "\n".join(upward)


def test_no_import_cycles():
    edges = graph()
    state: dict[str, int] = {}   # 1: on the current path, 2: done
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycles.append(" -> ".join(path[path.index(t):] + [t]))
            elif t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])
    assert not cycles, "modules importing each other in a circle:\n" + "\n".join(cycles)


def test_lazy_relative_and_annotation_only_imports_are_read_right(tmp_path):
    package = tmp_path / "cpp_mujoco"
    (package / "agent").mkdir(parents=True)
    source = package / "agent" / "agent.py"
    source.write_text("from typing import TYPE_CHECKING\nfrom .rssm import Latent\n"
                      "if TYPE_CHECKING:\n    from cpp_mujoco.training.config import TrainConfig\n"
                      "def f():\n    from cpp_mujoco.viewer import live\n")
    assert imports(source, package) == {"cpp_mujoco.agent.rssm", "cpp_mujoco.agent.rssm.Latent",
                               "cpp_mujoco.viewer", "cpp_mujoco.viewer.live"}
