"""How much `cpp-mujoco train --view` slows training against plain `train`.

    MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/train_view_overhead.py --steps 1500 --repeats 3 \\
        --out benchmarks/results/train_view_overhead

Each run is a fresh process (the same debug-preset run, eval/checkpoints/videos off, 1 torch
thread), run in turn plain, view, plain, view, ... so load changes on a shared machine hit both.
With view, a bare websocket client (its own process) stays connected for the whole run and reads
everything the page sends, as an open browser tab would. Measured per run: the trainer's own wall time
(`Trainer.run`, the viewer's start-up excluded: it happens once) and the whole process's.
Prints the table; --out OUT writes OUT.{json,md} (the committed ones: benchmarks/results/train_view_overhead).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
from report import write_report  # noqa: E402


def run_args(steps: int, logdir: str) -> list[str]:
    return ["train", "--preset", "debug", "--steps", str(steps), "--threads", "1", "--eval-every", "0",
            "--eval-episodes", "0", "--video-every", "0", "--checkpoint-every", str(10 * steps), "--no-progress",
            "--logdir", logdir]


def _client(port: int, seconds: float) -> None:
    """A bare viser client (its own process, as a browser tab is) reading all it is sent."""
    import msgspec
    import viser
    from websockets.sync.client import connect

    ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                 open_timeout=10)
    ws.send(msgspec.msgpack.encode({
        "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, -20.0, 15.0),
        "fov": 1.0, "near": 0.01, "far": 1000.0, "image_height": 800, "image_width": 1280,
        "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)}))
    received, end = 0, time.time() + seconds
    while time.time() < end:
        try:
            received += len(ws.recv(timeout=0.2))
        except TimeoutError:
            pass
        except Exception:
            break
    print(f"CLIENT {received}", flush=True)


def one(view: bool, steps: int, logdir: str, speed: float) -> dict:
    """One run in this process (called in a fresh subprocess by main)."""
    from cpp_mujoco.cli import build_parser, train_config_from_args
    from cpp_mujoco.training.loop import Trainer

    cfg = train_config_from_args(build_parser().parse_args(run_args(steps, logdir)))
    live, client = None, None
    if view:
        from cpp_mujoco.viewer.live import LiveView

        cfg.run.view = True
        live = LiveView(cfg.env.task, port=0, speed=speed)
        client = subprocess.Popen([sys.executable, __file__, "--client", str(live.viewer.port)],
                                  stdout=subprocess.PIPE, text=True)
        deadline = time.time() + 20
        while not live.viewer.clients and time.time() < deadline:  # connected before training starts
            time.sleep(0.1)
    t0 = time.perf_counter()
    report = Trainer(cfg, hook=live).run()
    seconds = time.perf_counter() - t0
    out = {"view": view, "train_seconds": seconds, "env_steps": report["env_steps"], "updates": report["updates"]}
    if live is not None:
        out.update(frames_in=live.feed.frames_in, frames_shown=live.viewer.frames_shown,
                   hook_ms_per_step=1e3 * live.feed.hook_seconds / max(1, live.feed.frames_in),
                   update_ms=1e3 * live.viewer.update_total / max(1, live.viewer.frames_shown),
                   clients=len(live.viewer.clients))
        live.close()
        client.kill()
        client.wait()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--one", choices=["plain", "view"], help=argparse.SUPPRESS)
    ap.add_argument("--client", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--logdir", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--view-speed", type=float, default=3.0, help="frames/s the page takes (train --view's default: 3)")
    ap.add_argument("--out", default=None,
                    help="write OUT.json and OUT.md (the committed ones: benchmarks/results/train_view_overhead); "
                         "default: print the table, write nothing")
    args = ap.parse_args()
    if args.client:
        _client(args.client, 3600.0)
        return
    if args.one:
        print("RESULT " + json.dumps(one(args.one == "view", args.steps, args.logdir, args.view_speed)), flush=True)
        return
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1")
    rows = []
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"train_view_overhead_{os.getpid()}"
    for r in range(args.repeats):
        for mode in ("plain", "view"):
            logdir = tmp / f"{mode}{r}"
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, __file__, "--one", mode, "--steps", str(args.steps),
                                   "--view-speed", str(args.view_speed), "--logdir", str(logdir)], cwd=REPO, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")]
            if proc.returncode or not line:
                sys.exit(f"{mode} run failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
            row = json.loads(line[0][7:])
            row.update(repeat=r, process_seconds=wall)
            rows.append(row)
            print(json.dumps(row), flush=True)
    plain = [x for x in rows if not x["view"]]
    view = [x for x in rows if x["view"]]
    pairs = [v["train_seconds"] / p["train_seconds"] for p, v in zip(plain, view)]
    med = lambda xs: statistics.median(xs)  # noqa: E731
    summary = {
        "steps": args.steps, "repeats": args.repeats, "view_speed": args.view_speed,
        "plain_train_seconds_median": med([x["train_seconds"] for x in plain]),
        "view_train_seconds_median": med([x["train_seconds"] for x in view]),
        "paired_ratio_median": med(pairs), "paired_ratios": pairs,
        "overhead_percent": 100.0 * (med(pairs) - 1.0),
        "plain_process_seconds_median": med([x["process_seconds"] for x in plain]),
        "view_process_seconds_median": med([x["process_seconds"] for x in view]),
        "hook_ms_per_step_median": med([x["hook_ms_per_step"] for x in view]),
        "frames_shown_median": med([x["frames_shown"] for x in view]),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs (shared)",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    command = (f"MUJOCO_GL=egl OMP_NUM_THREADS=1 python benchmarks/train_view_overhead.py --steps {args.steps} "
               f"--repeats {args.repeats}" + (f" --view-speed {args.view_speed:g}" if args.view_speed != 3.0 else "")
               + (f" --out {args.out}" if args.out else ""))
    lines = [f"# train --view overhead", "", f"`{command}`", "",
             f"Debug preset, {args.steps} env steps, eval/checkpoints/videos off, 1 torch thread, "
             f"{summary['machine']}; runs interleaved plain, view, plain, view, ... With view a websocket client "
             f"(own process) is connected the whole run and reads every message. Time = `Trainer.run` wall seconds "
             f"(the viewer's one-off start-up excluded; process = the whole process).", "",
             "| repeat | plain train s | view train s | ratio | plain process s | view process s | frames shown | page ms/frame | hook ms/step |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r, (p, v) in enumerate(zip(plain, view)):
        lines.append(f"| {r} | {p['train_seconds']:.1f} | {v['train_seconds']:.1f} | {pairs[r]:.3f} | "
                     f"{p['process_seconds']:.1f} | {v['process_seconds']:.1f} | {v['frames_shown']} | {v['update_ms']:.1f} | "
                     f"{v['hook_ms_per_step']:.3f} |")
    lines += ["", f"**Overhead (median of paired ratios): {summary['overhead_percent']:+.1f}%** "
              f"(plain median {summary['plain_train_seconds_median']:.1f} s, view median "
              f"{summary['view_train_seconds_median']:.1f} s). Date {summary['date']}.", ""]
    write_report(args.out, {"command": command, "summary": summary, "runs": rows}, "\n".join(lines), indent=2)


if __name__ == "__main__":
    main()
