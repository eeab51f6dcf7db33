"""Run logging: metrics.jsonl (one JSON object per line, always with "step"), TensorBoard scalars
and images, and a tqdm progress bar (env steps/s, updates/s, episodes, recent success, ETA).

The ETA is the remaining steps at the average rate since the prefill ended (evaluations
included): prefill steps run at the env's speed, 30x faster than training ones, so tqdm's own
estimate from them was off by about that much.

On resume `Logger(..., resume_step=s)` drops metrics.jsonl lines after step s (they belong to
the lost part of the killed run) and TensorBoard purges events after s (`purge_step`).
"""

from __future__ import annotations

import collections
import json
import os
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np


def truncate_jsonl(path: Path, step: int) -> None:
    """Drop the metrics.jsonl rows after env step ``step`` (and any half-written line), atomically."""
    if not path.exists():
        return
    kept = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:  # a half-written last line of a killed run
            continue
        if row.get("step", 0) <= step:
            kept.append(line)
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(line + "\n" for line in kept))
    os.replace(tmp, path)


class Logger:
    def __init__(self, logdir: str | Path, total_steps: int, start_step: int = 0, resume_step: int | None = None,
                 progress: bool = True, tensorboard: bool = True, prefill: int = 0):
        self.logdir = Path(logdir)
        self.total_steps, self.prefill = int(total_steps), int(prefill)
        self._trained_from: tuple[float, int] | None = None   # (time, step) where training steps began
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.jsonl_path = self.logdir / "metrics.jsonl"
        if resume_step is not None:
            truncate_jsonl(self.jsonl_path, resume_step)
        elif self.jsonl_path.exists():
            self.jsonl_path.unlink()  # a fresh run in this logdir
        self.jsonl = open(self.jsonl_path, "a")
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(self.logdir / "tb"), purge_step=resume_step)
        self.bar = None
        if progress:
            from tqdm import tqdm

            self.bar = tqdm(total=total_steps, initial=start_step, unit="step", dynamic_ncols=True,
                            mininterval=1.0, bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")
        self.recent = collections.deque(maxlen=20)  # recent training episodes' success
        self.episodes = 0
        self._t0, self._step0, self._upd0 = time.time(), start_step, None
        self.rates = {"env_sps": 0.0, "updates_per_s": 0.0}

    def write(self, step: int, metrics: dict[str, Any], kind: str = "train") -> None:
        row = {"step": int(step), "time": time.time(), "kind": kind}
        for k, v in metrics.items():
            if isinstance(v, (np.floating, np.integer)):
                v = v.item()
            row[k] = v
            if self.tb is not None and isinstance(v, (int, float)) and not isinstance(v, bool):
                self.tb.add_scalar(k, v, step)
        self.jsonl.write(json.dumps(row) + "\n")
        self.jsonl.flush()

    def image(self, tag: str, image: np.ndarray, step: int) -> None:
        if self.tb is not None:
            self.tb.add_image(tag, image, step, dataformats="HWC")

    def episode(self, success: bool) -> None:
        self.episodes += 1
        self.recent.append(float(success))

    def eta(self, step: int, now: float) -> float | None:
        """Seconds to `total_steps` at the average rate since the prefill ended; None before any
        training step has been timed."""
        if step < self.prefill:
            return None
        if self._trained_from is None:
            self._trained_from = (now, step)
        t0, s0 = self._trained_from
        if step <= s0 or now <= t0:
            return None
        return (self.total_steps - step) * (now - t0) / (step - s0)

    def progress(self, step: int, updates: int) -> dict[str, float]:
        """Update the bar; returns the current rates (since the last call)."""
        now = time.time()
        dt = max(now - self._t0, 1e-9)
        if self._upd0 is None:
            self._upd0 = updates
        if dt >= 1.0:
            self.rates = {"env_sps": (step - self._step0) / dt, "updates_per_s": (updates - self._upd0) / dt}
            self._t0, self._step0, self._upd0 = now, step, updates
        if self.bar is not None:
            self.bar.n = step
            success = f"{100 * np.mean(self.recent):.0f}%" if self.recent else "-"
            eta = self.eta(step, now)
            eta = "after prefill" if eta is None else self.bar.format_interval(eta)
            self.bar.set_postfix_str(f"sps={self.rates['env_sps']:.0f} ups={self.rates['updates_per_s']:.2f} "
                                     f"eps={self.episodes} success={success} upd={updates} eta={eta}", refresh=False)
            self.bar.update(0)
        return self.rates

    def message(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text)
        else:
            print(text, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.tb is not None:
            self.tb.close()
        self.jsonl.close()


def metrics_rows(metrics: str | Path) -> Iterator[dict]:
    """The rows of a run's metrics.jsonl, in order."""
    for line in Path(metrics).read_text().splitlines():
        if line.strip():
            yield json.loads(line)


def training_throughput(metrics: str | Path, prefill: int) -> dict[str, float]:
    """A run's env steps/s and updates/s from its metrics.jsonl (rows carry wall-clock time), between
    the first training row after the prefill and the last training row: start-up, prefill and the
    final evaluation are excluded, periodic evaluations included. A resumed run is timed per
    segment (the rows between two `resume` rows), so the time it lay stopped does not count.
    `update_share`, where the rows carry `perf/update_s`: the fraction of that time spent in
    gradient steps. {} with fewer than 2 such rows in every segment."""
    segments: list[list[dict]] = [[]]
    for row in metrics_rows(metrics):
        if row.get("kind") == "resume":
            segments.append([])
        elif row.get("kind") == "train" and row["step"] > prefill and "counters/updates" in row:
            segments[-1].append(row)
    steps = updates = seconds = in_updates = 0.0
    timed = True   # every row of the window has `perf/update_s` (runs before it was logged do not)
    for rows in segments:
        if len(rows) >= 2:
            a, b = rows[0], rows[-1]
            steps += b["step"] - a["step"]
            updates += b["counters/updates"] - a["counters/updates"]
            seconds += b["time"] - a["time"]
            for prev, row in zip(rows, rows[1:]):
                n = row["counters/updates"] - prev["counters/updates"]
                timed = timed and (n == 0 or "perf/update_s" in row)
                in_updates += n * row.get("perf/update_s", 0.0)
    if not seconds:
        return {}
    out = {"env_steps_per_s": steps / seconds, "updates_per_s": updates / seconds,
           "window_env_steps": steps, "window_s": seconds}
    if timed:   # the share of the window spent in gradient steps; the rest is acting and evaluation
        out["update_share"] = in_updates / seconds
    return out


def training_successes(metrics: str | Path) -> dict[str, int]:
    """A run's training episodes and how many succeeded, from its metrics.jsonl: each train row holds
    the mean `episode/success` of the episodes it closed and the `counters/episodes` total, so a row
    adds mean x (its total - the previous row's). A resume drops the rows past its checkpoint's step
    (their episodes were undone); exact when checkpoints fall on logged steps, as with the defaults.
    Prefill episodes count. {} without episode rows."""
    rows: list[dict] = []
    for row in metrics_rows(metrics):
        if row.get("kind") == "resume":
            rows = [r for r in rows if r["step"] <= row["step"]]
        elif row.get("kind") == "train" and "counters/episodes" in row:
            rows.append(row)
    episodes = successes = 0.0
    for row in rows:
        closed = row["counters/episodes"] - episodes
        successes += row.get("episode/success", 0.0) * closed
        episodes = row["counters/episodes"]
    if not episodes:
        return {}
    return {"training_episodes": int(episodes), "training_successes": round(successes)}
