"""Whether two training runs learned the same thing: their metrics and evaluations, value by value.

Used to show that a refactor changed no behaviour: the same fixed-seed command run on the code
before and after gives the same numbers. Wall-clock fields (`time`, `perf/*`, an eval's `seconds`)
and the paths a run records (`run`, `checkpoint`) are left out. With `--replay`, also what entered
the replay: every field of the latest checkpoint's replay, bit for bit (a field that differs is
reported with its differing steps and, for floats, the largest difference).

    python benchmarks/compare_runs.py BEFORE_RUN AFTER_RUN [--replay] [--out benchmarks/results/NAME]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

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


def replay_differences(before: Path, after: Path) -> tuple[int, list[str]]:
    """(replay fields compared, one line per differing field) of the two runs' latest checkpoints."""
    from cpp_mujoco.training import checkpoint as ckpt

    replays = [ckpt.load(ckpt.find(run), with_replay=True)[2] for run in (before, after)]
    a, b = (r["data"] for r in replays)
    out = [f"replay: field {k} only in one run" for k in sorted(set(a) ^ set(b))]
    for key in ("pos", "count"):
        if not np.array_equal(replays[0][key], replays[1][key]):
            out.append(f"replay: {key} {replays[0][key]} vs {replays[1][key]}")
    common = sorted(set(a) & set(b))
    for k in common:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape:
            out.append(f"replay: {k} shape {x.shape} vs {y.shape}")
        elif not np.array_equal(x, y):
            steps = int(np.any((x != y).reshape(*x.shape[:2], -1), -1).sum())
            gap = f", largest difference {float(np.abs(x.astype(np.float64) - y).max()):.3g}" \
                if np.issubdtype(x.dtype, np.floating) else ""
            out.append(f"replay: {k} differs at {steps} of {x.shape[0] * x.shape[1]} steps{gap}")
    return len(common), out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    p.add_argument("--replay", action="store_true", help="also compare the latest checkpoints' replays")
    p.add_argument("--note", default="", help="how the two runs were made (goes into the report)")
    p.add_argument("--out", default=None, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    compared, diff = differences(args.before, args.after)
    report = {"command": command_line("compare_runs.py", argv), "before": str(args.before),
              "after": str(args.after), "values_compared": compared, "differences": diff, "note": args.note}
    lines = [f"{compared} values compared (metrics.jsonl rows and eval.json, wall-clock fields and "
             f"paths left out): **{len(diff)} differ**.", *(f"- {d}" for d in diff[:50])]
    if args.replay:
        fields, replay_diff = replay_differences(args.before, args.after)
        report.update(replay_fields_compared=fields, replay_differences=replay_diff)
        diff = diff + replay_diff
        lines += ["", f"{fields} replay fields compared bit for bit (the latest checkpoint's replay): "
                  f"**{len(replay_diff)} differ**.", *(f"- {d}" for d in replay_diff)]
    md = "\n".join([f"# {args.before.name} before and after", "", args.note, "",
                    f"Command: `{report['command']}`", "", *lines, ""])
    write_report(args.out, report, md)
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
