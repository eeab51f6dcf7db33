"""Benchmarks write committed results only when asked (`--out`): without it a script prints what it
measured and writes nothing, with it the files appear where `--out` says.

The scripts run from a copy of benchmarks/ (with an empty results/ beside them, where the old
defaults wrote), so a script that still writes by default shows up as a new file in the copy and
the committed benchmarks/results are never touched."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from training_helpers import REPO, load_benchmark


@pytest.fixture
def checkout(tmp_path) -> Path:
    """A stand-in repository: benchmarks/*.py and an empty benchmarks/results."""
    root = tmp_path / "repo"
    (root / "benchmarks" / "results").mkdir(parents=True)
    for script in (REPO / "benchmarks").glob("*.py"):
        shutil.copy2(script, root / "benchmarks" / script.name)
    return root


def files(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under `root`: its size and modification time (a rewrite with the same content counts)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*") if p.is_file()}


def run(root: Path, script: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))
    result = subprocess.run([sys.executable, f"benchmarks/{script}", *args], cwd=root, env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result


POLICIES = ["--episodes", "1", "--tasks", "cpp_mujoco/HarvestLog-v0", "--policies", "oracle"]


def test_policies_prints_without_out_and_writes_with_it(checkout, tmp_path):
    before = files(checkout)
    result = run(checkout, "policies.py", *POLICIES)
    assert files(checkout) == before                       # nothing written, results/ included
    assert "| cpp_mujoco/HarvestLog-v0 | oracle | 1 | 100% |" in result.stdout
    assert f"Command: `MUJOCO_GL=egl python benchmarks/policies.py {' '.join(POLICIES)}`" in result.stdout

    out = tmp_path / "elsewhere" / "policies"
    run(checkout, "policies.py", *POLICIES, "--out", str(out))
    assert files(checkout) == before
    rows = json.loads(out.with_suffix(".json").read_text())
    assert [(r["task"], r["policy"], r["success_rate"]) for r in rows] == [("cpp_mujoco/HarvestLog-v0", "oracle", 1.0)]
    # the committed file says how it was made, --out included
    assert (f"Command: `MUJOCO_GL=egl python benchmarks/policies.py {' '.join(POLICIES)} --out {out}`"
            in out.with_suffix(".md").read_text())


def test_agent_params_prints_without_out_and_writes_into_the_out_folder(checkout, tmp_path):
    before = files(checkout)
    result = run(checkout, "agent_params.py")
    assert files(checkout) == before
    assert "| total |" in result.stdout and "nothing written" in result.stderr

    out = tmp_path / "x"
    run(checkout, "agent_params.py", "--out", str(out))
    assert files(checkout) == before
    assert sorted(p.name for p in out.iterdir()) == ["agent_params.json", "agent_params.md"]
    assert "total" in json.loads((out / "agent_params.json").read_text())["cpu"]
    assert f"Command: `python benchmarks/agent_params.py --out {out}`" in (out / "agent_params.md").read_text()


def test_write_report_without_out_prints_and_writes_nothing(tmp_path, monkeypatch, capsys):
    report = load_benchmark("report")
    monkeypatch.chdir(tmp_path)
    assert report.write_report(None, {"a": 1}, "| table |\n") is None
    assert report.write_report(None, {"a": 1}) is None     # no table: the JSON is printed
    assert list(tmp_path.iterdir()) == []
    printed = capsys.readouterr().out
    assert "| table |" in printed and '"a": 1' in printed

    stem = report.write_report(tmp_path / "sub" / "r", {"a": 1}, "| table |\n")
    assert stem == tmp_path / "sub" / "r"
    assert json.loads(stem.with_suffix(".json").read_text()) == {"a": 1}
    assert stem.with_suffix(".md").read_text() == "| table |\n"
