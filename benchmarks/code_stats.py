"""The shape of the code in one or more checkouts of this repository, side by side (issue 38's
before and after).

For each checkout: .py files and lines per package of cpp_mujoco/, the largest class and the
largest function, the places that name an agent, the config dataclasses and how their fields are
documented, how many files benchmarks/results holds, and what the `duplicates` tool reports. Code
structure is read with `ast` (and comments with `tokenize`), never with regular expressions.

    python benchmarks/code_stats.py --repo /work/before --label before --repo . --label after \
        [--out benchmarks/results/code_stats]

The sources measured are the checkout's working tree as git sees it (tracked files and untracked
ones git does not ignore, as `duplicates` reads it); the results count is what git tracks.
"""

from __future__ import annotations

import argparse
import ast
import io
import shutil
import subprocess
import sys
import tokenize
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

PACKAGE = "cpp_mujoco"
AGENT_NAMES = ("dreamerv3", "ls_imagine", "cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr")
RESULTS = "benchmarks/results"
TOP = 5                     # how many of the largest classes and functions the JSON lists
CONTAINER_CALLS = ("tuple", "list", "set", "frozenset", "dict")   # calls that build a literal registry
DOC_STYLES = ("docstring", "comment on the line", "comment above", "nothing")   # how a config field is documented


@dataclass(frozen=True)
class Module:
    """One parsed source file."""

    path: str               # relative to the checkout, with forward slashes
    text: str
    tree: ast.Module


def _git(repo: Path, *args: str) -> list[str]:
    result = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"code_stats: {repo} is not a git checkout this script can read "
                         f"(git {' '.join(args)}: {result.stderr.strip()})")
    return result.stdout.splitlines()


def modules(repo: Path) -> list[Module]:
    """The .py files under cpp_mujoco/ in the working tree (tracked, or untracked and not ignored)."""
    listed = _git(repo, "ls-files", "--cached", "--others", "--exclude-standard", "--", PACKAGE)
    paths = sorted({p for p in listed if p.endswith(".py") and (repo / p).is_file()})
    out = []
    for path in paths:
        text = (repo / path).read_text()
        out.append(Module(path, text, ast.parse(text, filename=path)))
    return out


def package_of(path: str) -> str:
    """`core` for cpp_mujoco/core/..., the file name (`cli.py`) for a module at the top level."""
    return path.split("/")[1]


def package_sizes(mods: list[Module]) -> dict[str, dict[str, int]]:
    """{package: {"files", "lines"}}: packages first, then the top-level modules, each by name."""
    sizes: dict[str, dict[str, int]] = {}
    for m in mods:
        row = sizes.setdefault(package_of(m.path), {"files": 0, "lines": 0})
        row["files"] += 1
        row["lines"] += len(m.text.splitlines())
    return dict(sorted(sizes.items(), key=lambda kv: (kv[0].endswith(".py"), kv[0])))


def _span(node: ast.AST) -> int:
    """Lines a class or function takes, its decorators included."""
    first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
    return node.end_lineno - first + 1


def _definitions(body: list[ast.stmt], prefix: str) -> Iterator[tuple[str, ast.AST]]:
    """(qualified name, node) for every class and function below `body`, nested ones included."""
    for node in body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            name = f"{prefix}{node.name}"
            yield name, node
            yield from _definitions(node.body, f"{name}.")
        elif isinstance(node, (ast.If, ast.Try, ast.With)):     # definitions under `if TYPE_CHECKING:` etc.
            for block in ("body", "orelse", "finalbody", "handlers"):
                yield from _definitions(getattr(node, block, []), prefix)
        elif isinstance(node, ast.ExceptHandler):
            yield from _definitions(node.body, prefix)


def _by_size(row: dict[str, Any]) -> tuple[int, str]:
    """Largest first; a tie by name, so that the order does not depend on the file order."""
    return -row["lines"], row["name"]


def largest(mods: list[Module]) -> dict[str, list[dict[str, Any]]]:
    """The TOP largest classes and functions (methods included), largest first:
    {"classes": [{"name": "path:Qual.Name", "lines", "methods"}], "functions": [{"name", "lines"}]}."""
    classes, functions = [], []
    for m in mods:
        for name, node in _definitions(m.tree.body, ""):
            row = {"name": f"{m.path}:{name}", "lines": _span(node)}
            if isinstance(node, ast.ClassDef):
                row["methods"] = sum(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) for n in node.body)
                classes.append(row)
            else:
                functions.append(row)
    return {"classes": sorted(classes, key=_by_size)[:TOP], "functions": sorted(functions, key=_by_size)[:TOP]}


def _is_doc(node: ast.stmt) -> bool:
    """A string standing alone as a statement: a docstring (module, class, function or field)."""
    return isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)


def _registry_value(value: ast.expr | None) -> bool:
    """Whether a module-level value is a literal container (or tuple(...)/dict(...) of one)."""
    if isinstance(value, ast.Call):
        return isinstance(value.func, ast.Name) and value.func.id in CONTAINER_CALLS
    return isinstance(value, (ast.Tuple, ast.List, ast.Set, ast.Dict))


def agent_mentions(mods: list[Module], names: tuple[str, ...] = AGENT_NAMES) -> dict[str, Any]:
    """The string literals equal to an agent name (docstrings skipped) and the module-level
    containers holding one: {"places", "files": {path: count}, "by_name": {name: count},
    "registries": ["path:NAME"]}."""
    per_file: Counter[str] = Counter()
    by_name: Counter[str] = Counter()
    registries = []
    for m in mods:
        docs = {id(n.value) for n in ast.walk(m.tree) if isinstance(n, ast.stmt) and _is_doc(n)}
        for node in ast.walk(m.tree):
            if isinstance(node, ast.Constant) and node.value in names and id(node) not in docs:
                per_file[m.path] += 1
                by_name[node.value] += 1
        for stmt in m.tree.body:
            if not (isinstance(stmt, (ast.Assign, ast.AnnAssign)) and _registry_value(stmt.value)):
                continue
            if any(isinstance(n, ast.Constant) and n.value in names for n in ast.walk(stmt.value)):
                targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
                registries += [f"{m.path}:{t.id}" for t in targets if isinstance(t, ast.Name)]
    return {"places": sum(per_file.values()), "files": dict(sorted(per_file.items())),
            "by_name": {n: by_name[n] for n in names}, "registries": registries}


def _is_dataclass(decorator: ast.expr) -> bool:
    """`@dataclass`, `@dataclasses.dataclass`, either called with arguments."""
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    return (isinstance(target, ast.Name) and target.id == "dataclass") or \
        (isinstance(target, ast.Attribute) and target.attr == "dataclass")


def _is_classvar(annotation: ast.expr) -> bool:
    """A `ClassVar[...]` annotation, which dataclasses do not make a field."""
    if isinstance(annotation, ast.Constant) and isinstance(annotation.value, str):
        return annotation.value.split("[")[0].split(".")[-1] == "ClassVar"
    target = annotation.value if isinstance(annotation, ast.Subscript) else annotation
    return (isinstance(target, ast.Name) and target.id == "ClassVar") or \
        (isinstance(target, ast.Attribute) and target.attr == "ClassVar")


def _comment_lines(text: str) -> tuple[set[int], set[int]]:
    """(lines with a comment after code, lines holding only a comment), 1-based."""
    trailing, alone = set(), set()
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.COMMENT:
            (alone if not tok.line[:tok.start[1]].strip() else trailing).add(tok.start[0])
    return trailing, alone


def _field_doc(body: list[ast.stmt], i: int, trailing: set[int], alone: set[int]) -> str:
    """How field `body[i]` is documented, the first of DOC_STYLES that applies: a string statement
    right after it, a comment after code on one of its lines, a comment line right above it."""
    field = body[i]
    if i + 1 < len(body) and _is_doc(body[i + 1]):
        return "docstring"
    if any(line in trailing for line in range(field.lineno, field.end_lineno + 1)):
        return "comment on the line"
    return "comment above" if field.lineno - 1 in alone else "nothing"


def config_dataclasses(mods: list[Module]) -> dict[str, Any]:
    """The dataclasses named `*Config` and their fields by how they are documented:
    {"classes", "fields", "files", "styles": {style: fields}, "each": [{"name", "fields", style: n}]}."""
    each = []
    for m in mods:
        trailing, alone = _comment_lines(m.text)
        for name, node in _definitions(m.tree.body, ""):
            if not (isinstance(node, ast.ClassDef) and node.name.endswith("Config")
                    and any(map(_is_dataclass, node.decorator_list))):
                continue
            styles = Counter(_field_doc(node.body, i, trailing, alone) for i, stmt in enumerate(node.body)
                             if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                             and not _is_classvar(stmt.annotation))
            each.append({"name": f"{m.path}:{name}", "fields": sum(styles.values()),
                         **{s: styles[s] for s in DOC_STYLES}})
    return {"classes": len(each), "fields": sum(c["fields"] for c in each),
            "files": len({c["name"].split(":")[0] for c in each}),
            "styles": {s: sum(c[s] for c in each) for s in DOC_STYLES}, "each": each}


def results_files(repo: Path) -> dict[str, Any]:
    """What git tracks under benchmarks/results: files, top-level entries, megabytes on disk."""
    files = _git(repo, "ls-files", "--", RESULTS)
    top = {f[len(RESULTS) + 1:].split("/")[0] for f in files}
    size = sum((repo / f).stat().st_size for f in files if (repo / f).is_file())
    return {"files": len(files), "top_level": len(top), "mb": round(size / 1e6, 1)}


def duplicates(repo: Path, seconds: int) -> list[str]:
    """The `duplicates` tool's report on the whole checkout, line by line."""
    tool = shutil.which("duplicates")
    if tool is None:
        return ["(not run: no `duplicates` on PATH)"]
    result = subprocess.run([tool, "--repo", str(repo), "--seconds", str(seconds)],
                            capture_output=True, text=True, timeout=seconds + 60)
    return result.stdout.splitlines() + result.stderr.splitlines()


def measure(repo: Path, duplicates_seconds: int = 120) -> dict[str, Any]:
    """Every number this script reports, for one checkout."""
    repo = repo.resolve()
    mods = modules(repo)
    if not mods:
        raise SystemExit(f"code_stats: no {PACKAGE}/*.py in {repo}")
    return {"repo": str(repo), "commit": _git(repo, "rev-parse", "--short", "HEAD")[0],
            "uncommitted_changes": bool(_git(repo, "status", "--porcelain")),
            "packages": package_sizes(mods), "largest": largest(mods), "agent_names": agent_mentions(mods),
            "config": config_dataclasses(mods), "results": results_files(repo),
            "duplicates": duplicates(repo, duplicates_seconds)}


def markdown(stats: dict[str, dict[str, Any]], command: str) -> str:
    """One table, a column per checkout, then the agent-name registries and duplicates' reports."""
    labels = list(stats)
    packages = sorted({p for s in stats.values() for p in s["packages"]}, key=lambda p: (p.endswith(".py"), p))

    def cell(s: dict[str, Any], package: str) -> str:
        row = s["packages"].get(package)
        return f"{row['files']} / {row['lines']}" if row else "-"

    def biggest(rows: list[dict[str, Any]]) -> str:
        top = rows[0]
        return f"{top['lines']}: `{top['name']}`" + (f" ({top['methods']} methods)" if "methods" in top else "")

    def version(s: dict[str, Any]) -> str:
        return s["commit"] + (" + uncommitted changes" if s["uncommitted_changes"] else "")

    rows = [("code version", version)]
    rows += [(f"{PACKAGE}/{p}: files / lines", lambda s, p=p: cell(s, p)) for p in packages]
    rows += [
        ("all: files / lines", lambda s: f"{sum(r['files'] for r in s['packages'].values())} / "
                                         f"{sum(r['lines'] for r in s['packages'].values())}"),
        ("largest class: lines", lambda s: biggest(s["largest"]["classes"])),
        ("largest function: lines", lambda s: biggest(s["largest"]["functions"])),
        ("string literals naming an agent (in files)",
         lambda s: f"{s['agent_names']['places']} (in {len(s['agent_names']['files'])})"),
        ("module-level registries of agent names", lambda s: str(len(s["agent_names"]["registries"]))),
        ("config dataclasses / fields / files",
         lambda s: f"{s['config']['classes']} / {s['config']['fields']} / {s['config']['files']}"),
        *((f"config fields documented by: {style}", lambda s, style=style: str(s["config"]["styles"][style]))
          for style in DOC_STYLES),
        (f"{RESULTS}: files / top-level entries / MB",
         lambda s: f"{s['results']['files']} / {s['results']['top_level']} / {s['results']['mb']}"),
        ("duplicates", lambda s: s["duplicates"][0] if s["duplicates"] else "(no output)"),
    ]
    lines = [f"# Code shape: {' vs '.join(labels)}", "", f"Command: `{command}`", "",
             "| measure | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(fn(stats[label]) for label in labels) + " |" for name, fn in rows]
    for label, s in stats.items():
        lines += ["", f"## {label}", "", "Registries of agent names: "
                  + (", ".join(f"`{r}`" for r in s["agent_names"]["registries"]) or "none"), "",
                  "`duplicates`:", "", "```", *s["duplicates"], "```"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repo", type=Path, action="append", required=True,
                   help="a checkout of this repository; repeat for a before/after report")
    p.add_argument("--label", action="append", default=None,
                   help="the column name of each --repo, in order (default: the folder's name)")
    p.add_argument("--duplicates-seconds", type=int, default=120, help="duplicates' --seconds")
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    labels = args.label or [r.resolve().name for r in args.repo]
    if len(labels) != len(args.repo) or len(set(labels)) != len(labels):
        p.error(f"give one distinct --label per --repo ({len(args.repo)} repos, labels {labels})")
    command = command_line("code_stats.py", argv, env="")
    stats = {label: measure(repo, args.duplicates_seconds) for label, repo in zip(labels, args.repo)}
    write_report(args.out, {"command": command, "agent_names": list(AGENT_NAMES), "checkouts": stats},
                 markdown(stats, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
