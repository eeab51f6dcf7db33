"""Whether two training runs learned the same thing: their metrics and evaluations, value by value.

Used to show that a refactor changed no behaviour: the same fixed-seed command run on the code
before and after gives the same numbers. Wall-clock fields (`time`, `perf/*`, an eval's `seconds`)
and the paths a run records (`run`, `checkpoint`) are left out.

    python benchmarks/compare_runs.py BEFORE_RUN AFTER_RUN [--out benchmarks/results/NAME]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

TIMING = ("time", "seconds")
PATHS = ("run", "checkpoint")


def _kept(key: str) -> bool:
    return key not in TIMING and key not in PATHS and not key.startswith("perf/")


def differences(before: Path, after: Path) -> tuple[int, list[str]]:
    """(values compared, one line per difference) over metrics.jsonl rows and eval.json."""
    rows_a = [json.loads(line) for line in (before / "metrics.jsonl").read_text().splitlines()]
    rows_b = [json.loads(line) for line in (after / "metrics.jsonl").read_text().splitlines()]
    out = [] if len(rows_a) == len(rows_b) else [f"metrics.jsonl: {len(rows_a)} rows vs {len(rows_b)}"]
    compared = 0
    pairs = [(f"metrics.jsonl step {a.get('step')} {a.get('kind')}", a, b) for a, b in zip(rows_a, rows_b)]
    pairs.append(("eval.json", json.loads((before / "eval.json").read_text()),
                  json.loads((after / "eval.json").read_text())))
    for where, a, b in pairs:
        for key in sorted({k for k in (*a, *b) if _kept(k)}):
            compared += 1
            if a.get(key, "<missing>") != b.get(key, "<missing>"):
                out.append(f"{where}: {key} {a.get(key, '<missing>')!r} vs {b.get(key, '<missing>')!r}")
    return compared, out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--note", default="", help="how the two runs were made (goes into the report)")
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    compared, diff = differences(args.before, args.after)
    report = {"command": command_line("compare_runs.py", argv), "before": str(args.before),
              "after": str(args.after), "values_compared": compared, "differences": diff, "note": args.note}
    md = "\n".join([f"# {args.before.name} before and after", "", args.note, "",
                    f"Command: `{report['command']}`", "",
                    f"{compared} values compared (metrics.jsonl rows and eval.json, wall-clock fields and "
                    f"paths left out): **{len(diff)} differ**.", *(f"- {d}" for d in diff[:50]), ""])
    write_report(args.out, report, md)
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
