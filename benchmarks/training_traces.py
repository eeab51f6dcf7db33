"""Training metrics of several runs side by side, from their metrics.jsonl (no training, no env).

    python benchmarks/training_traces.py \
        --run paper/seed0=runs/HarvestLog-v0-cpp-0 --run calibrated/seed0=runs/calibrated-cpp-0 \
        --out traces

(The PACC comparison of docs/results.md read the run folders that commit 084f025 holds under
benchmarks/results/learning_zoom_s1_36k/runs and benchmarks/results/learning_pacc/runs.)

One panel per metric (the `kind: train` rows, logged every `log_every` env steps), one line per
run, and the eval success rate as a last panel. Writes ``<out>.png`` and ``<out>.json`` (the
plotted series).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import command_line, write_report  # noqa: E402

METRICS = ("train/actor/entropy", "cpp/phase_explore", "cpp/phase_approach", "cpp/phase_complete",
           "train/imagined_reward/mean", "affordance/intrinsic_mean")


def read_series(run: Path, metrics: tuple[str, ...]) -> dict[str, list[tuple[int, float]]]:
    """{metric: [(step, value)]} of a run directory's metrics.jsonl, plus "eval/success_rate"."""
    path = run / "metrics.jsonl"
    if not path.exists():
        raise SystemExit(f"{run} has no metrics.jsonl")
    out: dict[str, dict[int, float]] = {m: {} for m in (*metrics, "eval/success_rate")}
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:                      # a line cut by a killed run
            continue
        kind = row.get("kind")
        for m in out:
            if m in row and (kind == "eval") == m.startswith("eval/"):
                out[m][int(row["step"])] = float(row[m])   # a resumed run's repeated step: the newest
    return {m: sorted(v.items()) for m, v in out.items()}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", action="append", required=True, metavar="LABEL=RUN_DIR")
    p.add_argument("--metric", action="append", help=f"train metrics to plot (default: {', '.join(METRICS)})")
    p.add_argument("--out", required=True, help="output path without suffix")
    args = p.parse_args(argv)
    metrics = tuple(args.metric or METRICS)
    runs = {}
    for item in args.run:
        label, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"--run expects LABEL=RUN_DIR, got {item!r}")
        runs[label] = read_series(Path(path), metrics)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (*metrics, "eval/success_rate")
    cols = 3
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.3 * cols, 2.9 * rows), squeeze=False)
    for ax, m in zip(axes.flat, panels):
        for label, series in runs.items():
            if series[m]:
                x, y = zip(*series[m])
                ax.plot(x, y, label=label, lw=1.2, marker="o" if m.startswith("eval/") else None, ms=3)
        ax.set_title(m, fontsize=9)
        ax.set_xlabel("env steps", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    out = write_report(args.out, {"command": command_line("training_traces.py", argv, env=""), "runs": runs})
    fig.savefig(out.with_suffix(".png"), dpi=90)
    plt.close(fig)
    print(out.with_suffix(".png"))


if __name__ == "__main__":
    main()
