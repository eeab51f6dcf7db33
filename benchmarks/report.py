"""What the benchmark scripts share: the command line they record, and writing a report.

Every benchmark commits ``<out>.json`` (the numbers, with the command that made them) and, for a
table, ``<out>.md``; the scripts import this module from their own folder. The committed files
change only when asked: without ``--out`` a script prints what it measured and writes nothing.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def command_line(script: str, argv: list[str] | None, env: str = "MUJOCO_GL=egl ") -> str:
    """The command that reproduces this run: ``python benchmarks/<script> <args>``."""
    return f"{env}python " + " ".join([f"benchmarks/{script}"] + (argv if argv is not None else sys.argv[1:]))


def write_report(out: str | Path | None, report: dict[str, Any], markdown: str | None = None,
                 indent: int = 1) -> Path | None:
    """Print the table (``markdown``, when given) and write ``<out>.json`` (and ``<out>.md``),
    creating the folder; returns the path without suffix.

    With ``out`` None (the scripts' ``--out`` not given) nothing is written: the table is printed,
    or the JSON where there is no table, and None is returned."""
    if markdown is not None:
        print(markdown)
    if out is None:
        if markdown is None:
            print(json.dumps(report, indent=indent))
        print("(nothing written: --out writes the files)", file=sys.stderr)
        return None
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(report, indent=indent))
    if markdown is not None:
        out.with_suffix(".md").write_text(markdown)
    return out
