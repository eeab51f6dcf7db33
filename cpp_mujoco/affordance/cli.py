"""``cpp-mujoco affordance collect | train | eval``.

The main CLI adds this group with one line: ``affordance.cli.register(subparsers)``.

    cpp-mujoco affordance collect --task all --episodes 50 --out /tmp/affordance_data/train
    cpp-mujoco affordance train --data /tmp/affordance_data/train_*.npz --out unet.pt
    cpp-mujoco affordance eval --data /tmp/affordance_data/heldout_*.npz [--weights unet.pt]
"""

from __future__ import annotations

import json
from pathlib import Path

from cpp_mujoco.affordance import TASKS
from cpp_mujoco.envs.labels import LABEL_STYLES


def _tasks(arg: str) -> list[str]:
    return list(TASKS) if arg == "all" else [t.strip() for t in arg.split(",")]


def _collect(args) -> None:
    from cpp_mujoco.affordance import dataset

    for task in _tasks(args.task):
        short = task.split("/")[-1]
        steps = args.max_episode_steps or (600 if short.startswith("MineIronOre") else 300)
        data = dataset.collect(short, args.episodes, seed=args.seed, seed_base=args.seed_base,
                               oracle_fraction=args.oracle_fraction, stride=args.stride,
                               visible_stride=args.visible_stride, max_episode_steps=steps,
                               max_frames=args.max_frames, label_style=args.label_style,
                               verbose=args.verbose)
        path = dataset.save(data, f"{args.out}_{short}.npz")
        print(dataset.summary(data), "->", path, flush=True)


def _train(args) -> None:
    import numpy as np

    from cpp_mujoco.affordance import dataset
    from cpp_mujoco.affordance.train import load_checkpoint, save_checkpoint, train
    from cpp_mujoco.affordance.unet import UNetConfig

    parts = []
    for spec in args.data:
        # PATH or PATH:N (every N-th frame of that file)
        path, _, sub = spec.partition(":")
        d = dataset.load(path)
        step = int(sub or args.subsample)
        parts.append({k: v[::step] for k, v in d.items()})
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    print(dataset.summary(data), flush=True)
    init, prev = (None, None)
    if args.init:
        init, ckpt = load_checkpoint(args.init)
        if args.full_res:
            from cpp_mujoco.affordance.unet import grow_full_res

            init = grow_full_res(init)   # the refinement head starts as the identity
        init.train()
        prev = ckpt.get("train")
    model, info = train(data, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                        seed=args.seed, threads=args.threads, init=init, pos_weight=args.pos_weight,
                        peak_weight=args.peak_weight,
                        config=UNetConfig(n_tasks=len(TASKS), full_res=args.full_res))
    info["data"] = [str(Path(p).name) for p in args.data]
    if prev is not None:
        info["init"] = {"path": str(Path(args.init).name), "train": prev}
    path = save_checkpoint(model, args.out, info)
    print(f"saved {path} ({path.stat().st_size / 1024:.0f} KiB, {info['params']} params, "
          f"final loss {info['loss'][-1]:.5f}, {info['seconds']:.0f}s)")


def _eval(args) -> None:
    from cpp_mujoco.affordance import dataset
    from cpp_mujoco.affordance.metrics import evaluate
    from cpp_mujoco.affordance.predictor import AffordancePredictor

    pred = AffordancePredictor.load(args.weights)
    data = dataset.load(args.data)
    res = evaluate(pred, data, threshold=args.threshold)
    print(json.dumps(res, indent=2))


def register(subparsers) -> None:
    """Add the ``affordance`` command group to an ``argparse`` subparsers object."""
    p = subparsers.add_parser("affordance", help="affordance U-Net: collect data, train, evaluate")
    sub = p.add_subparsers(dest="affordance_command", required=True)

    c = sub.add_parser("collect", help="roll out random + oracle episodes, save frames and labels (.npz)")
    c.add_argument("--task", default="all", help="'all' or comma-separated task names")
    c.add_argument("--episodes", type=int, default=50)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--seed-base", type=int, default=None, help="first env seed (default 1000*seed)")
    c.add_argument("--oracle-fraction", type=float, default=0.7)
    c.add_argument("--stride", type=int, default=6, help="keep a frame every N steps")
    c.add_argument("--visible-stride", type=int, default=3, help="... every N steps while a target is visible")
    c.add_argument("--max-episode-steps", type=int, default=None, help="default 300 (600 for MineIronOre)")
    c.add_argument("--max-frames", type=int, default=3500, help="per task")
    c.add_argument("--label-style", default="reach", choices=sorted(LABEL_STYLES),
                   help="reach: per-pixel closeness (shipped unet.pt); zoom: virtual zoom-in windows")
    c.add_argument("--out", default="/tmp/affordance_data/train", help="path prefix; writes PREFIX_<task>.npz")
    c.add_argument("--verbose", action="store_true")
    c.set_defaults(fn=_collect)

    t = sub.add_parser("train", help="train the task-conditioned U-Net on collected .npz files")
    t.add_argument("--data", nargs="+", required=True)
    t.add_argument("--out", default="unet.pt")
    t.add_argument("--epochs", type=int, default=6)
    t.add_argument("--batch-size", type=int, default=64)
    t.add_argument("--lr", type=float, default=3e-3)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=1)
    t.add_argument("--subsample", type=int, default=1,
                   help="use every N-th frame (per file: write PATH:N in --data)")
    t.add_argument("--init", default=None, help="fine-tune from this checkpoint")
    t.add_argument("--full-res", action="store_true", help="full-resolution refinement head (with --init: grow it onto that model)")
    t.add_argument("--pos-weight", type=float, default=4.0, help="BCE weight of target pixels (label > 0.1)")
    t.add_argument("--peak-weight", type=float, default=0.0,
                   help="weight of the peak term (softmax over pixels vs the normalised label); 0: off")
    t.set_defaults(fn=_train)

    e = sub.add_parser("eval", help="MSE vs a mean-map baseline and peak-on-target rate per task")
    e.add_argument("--data", nargs="+", required=True)
    e.add_argument("--weights", default=None, help="checkpoint (default: the shipped weights)")
    e.add_argument("--threshold", type=float, default=0.1, help="label value that makes a target pixel")
    e.set_defaults(fn=_eval)


def main(argv=None) -> None:
    """Standalone entry: ``python -m cpp_mujoco.affordance.cli collect ...``."""
    import argparse

    parser = argparse.ArgumentParser(prog="cpp-mujoco")
    subs = parser.add_subparsers(dest="command", required=True)
    register(subs)
    args = parser.parse_args(["affordance", *(argv if argv is not None else __import__("sys").argv[1:])])
    args.fn(args)


if __name__ == "__main__":
    main()
