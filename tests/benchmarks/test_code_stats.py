"""benchmarks/code_stats.py: every count it reports, exactly, on a tiny synthetic checkout."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("benchmark_code_stats", REPO / "benchmarks" / "code_stats.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module          # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


code_stats = _load()

CORE = '''"""cpp"""
from dataclasses import dataclass, field
import dataclasses
from typing import ClassVar

AGENTS = ("dreamerv3", "cpp")
ROWS: list = [("cpp_no_dmis", "w/o DMIS")]
BUILDERS = {"ls_imagine": 1}
FROZEN = frozenset({"cpp_no_umpr"})
NOT_A_REGISTRY = len("cpp")
OTHER = ("cpp-ish", "CPP")


@dataclass(frozen=True)
class AConfig:
    """cpp"""

    documented: int = 1
    """dreamerv3"""
    trailing: int = 2  # a comment after the code
    # a comment above
    above: int = 3
    bare: str = "#"
    multi: tuple = field(
        default=(1, 2))  # on the field's last line
    limit: ClassVar[int] = 5
    quoted: "ClassVar[int]" = 6


@dataclasses.dataclass
class BConfig:
    one: int = 0


class NotDataclassConfig:
    two: int = 0


@dataclass
class Settings:
    three: int = 0
'''

AGENT = '''import functools


class Outer:
    class Inner:
        def method(self):
            return "cpp"

    @functools.cache
    def decorated(self):
        x = 1
        y = 2
        return x + y


def make():
    local = ("ls_imagine",)
    return local
'''

SIX_LINES = "def f(x):\n    y = x + 1\n    z = y * 2\n    w = z - 3\n    v = w / 4\n    u = v ** 5\n    return u\n"


def _git(root: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                   check=True, capture_output=True)


@pytest.fixture
def checkout(tmp_path) -> Path:
    """A git checkout with cpp_mujoco/{__init__,cli}.py, core/ and agent/, and benchmarks/results."""
    root = tmp_path / "repo"
    files = {
        "cpp_mujoco/__init__.py": "",
        "cpp_mujoco/cli.py": "def main():\n    return 'dreamerv3'\n",
        "cpp_mujoco/core/config.py": CORE,
        "cpp_mujoco/agent/agent.py": AGENT,
        "cpp_mujoco/agent/scratch.py": "x = 'cpp'\n",        # untracked, not ignored: counts
        "cpp_mujoco/agent/ignored.py": "x = 'cpp'\n",        # ignored: does not count
        "cpp_mujoco/agent/notes.txt": "cpp\n",
        ".gitignore": "ignored.py\n",
        "benchmarks/results/a.json": "{}",
        "benchmarks/results/run1/b.md": "b",
        "benchmarks/results/run1/c.md": "c",
        "benchmarks/results/untracked.md": "u",
    }
    for path, text in files.items():
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(text)
    _git(root, "init", "-q")
    _git(root, "add", *(p for p in files if p not in ("cpp_mujoco/agent/scratch.py", "cpp_mujoco/agent/ignored.py",
                                                       "benchmarks/results/untracked.md")))
    _git(root, "commit", "-qm", "synthetic")
    return root


def test_files_and_lines_per_package(checkout):
    mods = code_stats.modules(checkout)
    assert [m.path for m in mods] == ["cpp_mujoco/__init__.py", "cpp_mujoco/agent/agent.py",
                                      "cpp_mujoco/agent/scratch.py", "cpp_mujoco/cli.py",
                                      "cpp_mujoco/core/config.py"]
    assert code_stats.package_sizes(mods) == {
        "agent": {"files": 2, "lines": 18 + 1}, "core": {"files": 1, "lines": 41},
        "__init__.py": {"files": 1, "lines": 0}, "cli.py": {"files": 1, "lines": 2}}


def test_largest_class_and_function(checkout):
    top = code_stats.largest(code_stats.modules(checkout))
    # spans with their decorators (AConfig: lines 14-27, Outer.decorated: 9-13), nested ones
    # qualified; a tie goes by name; the JSON keeps the five largest
    agent, core = "cpp_mujoco/agent/agent.py", "cpp_mujoco/core/config.py"
    assert top["classes"] == [{"name": f"{core}:AConfig", "lines": 14, "methods": 0},
                              {"name": f"{agent}:Outer", "lines": 10, "methods": 1},
                              {"name": f"{agent}:Outer.Inner", "lines": 3, "methods": 1},
                              {"name": f"{core}:BConfig", "lines": 3, "methods": 0},
                              {"name": f"{core}:Settings", "lines": 3, "methods": 0}]
    assert top["functions"] == [{"name": f"{agent}:Outer.decorated", "lines": 5},
                                {"name": f"{agent}:make", "lines": 3},
                                {"name": f"{agent}:Outer.Inner.method", "lines": 2},
                                {"name": "cpp_mujoco/cli.py:main", "lines": 2}]


def test_agent_names_skip_docstrings_and_find_registries(checkout):
    found = code_stats.agent_mentions(code_stats.modules(checkout))
    # core: AGENTS 2, ROWS 1, BUILDERS 1, FROZEN 1, len("cpp") 1; the module, class and field
    # docstrings do not count, nor "cpp-ish" or "CPP"
    assert found["files"] == {"cpp_mujoco/agent/agent.py": 2, "cpp_mujoco/agent/scratch.py": 1,
                              "cpp_mujoco/cli.py": 1, "cpp_mujoco/core/config.py": 6}
    assert found["places"] == 10
    assert found["by_name"] == {"dreamerv3": 2, "ls_imagine": 2, "cpp": 4, "cpp_no_pacc": 0, "cpp_no_dmis": 1,
                                "cpp_no_umpr": 1}
    # module-level containers only: not the call len("cpp"), not make()'s local tuple
    assert found["registries"] == ["cpp_mujoco/core/config.py:AGENTS", "cpp_mujoco/core/config.py:ROWS",
                                   "cpp_mujoco/core/config.py:BUILDERS", "cpp_mujoco/core/config.py:FROZEN"]


def test_config_dataclasses_and_how_fields_are_documented(checkout):
    config = code_stats.config_dataclasses(code_stats.modules(checkout))
    # AConfig: 5 fields (the ClassVars are not fields); BConfig: 1. NotDataclassConfig and Settings
    # are not counted. The "#" in a string is no comment.
    assert config["each"] == [
        {"name": "cpp_mujoco/core/config.py:AConfig", "fields": 5, "docstring": 1, "comment on the line": 2,
         "comment above": 1, "nothing": 1},
        {"name": "cpp_mujoco/core/config.py:BConfig", "fields": 1, "docstring": 0, "comment on the line": 0,
         "comment above": 0, "nothing": 1}]
    assert (config["classes"], config["fields"], config["files"]) == (2, 6, 1)
    assert config["styles"] == {"docstring": 1, "comment on the line": 2, "comment above": 1, "nothing": 2}


def test_results_count_what_git_tracks(checkout):
    assert code_stats.results_files(checkout) == {"files": 3, "top_level": 2, "mb": 0.0}


@pytest.mark.skipif(shutil.which("duplicates") is None, reason="no duplicates tool on PATH")
def test_duplicates_reads_the_checkout_not_the_current_folder(checkout):
    for name in ("a", "b"):
        (checkout / "cpp_mujoco" / f"{name}.py").write_text(SIX_LINES)
    lines = code_stats.duplicates(checkout, seconds=20)
    assert lines[0].startswith("1 pair of places")
    assert lines[1].startswith("D1 cpp_mujoco/a.py:1-7 ~ cpp_mujoco/b.py:1-7")


def test_main_writes_one_report_with_a_column_per_label(checkout, tmp_path):
    out = tmp_path / "out" / "code_stats"
    argv = ["--repo", str(checkout), "--label", "before", "--repo", str(checkout), "--label", "after",
            "--out", str(out)]
    assert code_stats.main(argv) == 0
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["command"] == "python benchmarks/code_stats.py " + " ".join(argv)
    assert list(report["checkouts"]) == ["before", "after"]
    assert report["checkouts"]["after"]["uncommitted_changes"] is True      # the untracked files
    md = out.with_suffix(".md").read_text()
    assert "| measure | before | after |" in md
    assert "| cpp_mujoco/agent: files / lines | 2 / 19 | 2 / 19 |" in md
    assert "| config dataclasses / fields / files | 2 / 6 / 1 | 2 / 6 / 1 |" in md
    with pytest.raises(SystemExit):
        code_stats.main(["--repo", str(checkout), "--repo", str(checkout), "--label", "only_one"])
