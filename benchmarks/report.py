"""What the benchmark scripts share: the command line they record, and writing a report.

Every benchmark commits ``<out>.json`` (the numbers, with the command that made them) and, for a
table, ``<out>.md``; the scripts import this module from their own folder.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def command_line(script: str, argv: list[str] | None, env: str = "MUJOCO_GL=egl ") -> str:
    """The command that reproduces this run: ``python benchmarks/<script> <args>``."""
    return f"{env}python " + " ".join([f"benchmarks/{script}"] + (argv if argv is not None else sys.argv[1:]))


def write_report(out: str | Path, report: dict[str, Any], markdown: str | None = None) -> Path:
    """Write ``<out>.json`` (and ``<out>.md`` when given), creating the folder; returns the path
    without suffix."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(report, indent=1))
    if markdown is not None:
        out.with_suffix(".md").write_text(markdown)
    return out
