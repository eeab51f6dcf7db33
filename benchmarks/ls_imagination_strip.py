"""PNG strip of LS-Imagine's mixed imagination, jump steps marked, from a short CPU run.

Collects oracle rollouts on HarvestLog-v0 (32x32 frames) with the simulator's affordance label as
the affordance channel, zooms with `cpp_mujoco.affordance.score.zoom_observation` (fallback: a
centre crop upsampled) and labels jumps with `cpp_mujoco.ls_imagine.jump_labels.JumpLabeler`
(fallback: zoomed score beats the score by 0.1 with a centred peak; Δ = steps until the real score
beats the zoomed one). Trains the ls_imagine agent (debug preset, raised learning rates) for a few
minutes, then imagines open-loop (actor mode, learned jump rule) from posterior states of the
episode with the most jump labels (starting at labelled jump steps first) and draws a PNG strip
(``--out PATH`` writes it; the committed one: benchmarks/results/ls_imagination_strip.png; without
``--out`` the script prints what it measured and writes nothing):

  per sequence: row 1 real frames o_t..., row 2 decoded imagined frames (rgb | affordance channel),
  red border + "J" = a jump step (the frame after the long-term transition and one ordinary step),
  row 3 the decoded landing state s'_t of each jump (grey where no jump).

    python benchmarks/ls_imagination_strip.py [--updates 150] [--episodes 8] [--threshold 0.5] \\
        --out benchmarks/results/ls_imagination_strip.png
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from PIL import Image, ImageDraw

import cpp_mujoco  # noqa: F401  (registers the envs)
from cpp_mujoco.agent import OptimConfig
from cpp_mujoco.ls_imagine.parts import ls_imagine_agent
from cpp_mujoco.ls_imagine.long_term import LSImagineConfig, affordance_channel
from cpp_mujoco.training.config import agent_config

SIZE = 32
COMMITTED = "benchmarks/results/ls_imagination_strip.png"

try:  # the real zoom window (another module of the project) if present
    from cpp_mujoco.affordance.score import (
        IntrinsicReward,
        affordance_score,
        concentration,
        crop_resize,
        peak_near_centre,
        zoom_observation,
    )
    HAVE_SCORE = True
except ImportError:  # pragma: no cover - fallback while the module does not exist
    HAVE_SCORE = False

try:
    from cpp_mujoco.ls_imagine.jump_labels import JumpLabeler
except ImportError:  # pragma: no cover
    JumpLabeler = None


def naive_zoom(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    crop = img[h // 4: h - h // 4, w // 4: w - w // 4]
    return crop.repeat(2, 0).repeat(2, 1)


def score_of(m: np.ndarray) -> float:
    if HAVE_SCORE:
        return float(affordance_score(m))
    yy, xx = np.mgrid[:m.shape[0], :m.shape[1]]
    g = np.exp(-((yy - (m.shape[0] - 1) / 2) ** 2 + (xx - (m.shape[1] - 1) / 2) ** 2) / (2 * (0.5 * m.shape[0]) ** 2))
    return float((m * g).sum() / g.sum())


def zoom(rgb: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if HAVE_SCORE:
        z_rgb, win = zoom_observation(rgb, m)
        return z_rgb, crop_resize(m.astype(np.float32), win)
    return naive_zoom(rgb), naive_zoom(m)


def collect(episodes: int, max_steps: int, seed: int, gamma: float) -> dict[str, np.ndarray]:
    """Oracle rollouts with affordance, zoom and resolved jump labels; one row per episode."""
    from cpp_mujoco.envs.oracles import OraclePolicy

    env = gym.make("cpp_mujoco/HarvestLog-v0", width=SIZE, height=SIZE)
    rows = []
    # One labeler for the run: its zoom / score statistics are lifetime, across episodes.
    labeler = JumpLabeler(gamma=gamma, max_steps=max_steps) if JumpLabeler and HAVE_SCORE else None
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        oracle = OraclePolicy(env, seed=seed + ep)
        intrinsic = IntrinsicReward() if HAVE_SCORE else None
        base = labeler.index if labeler is not None else 0
        keys = ("rgb", "affordance", "zoom_rgb", "zoom_affordance", "inventory", "action", "reward", "is_first",
                "is_terminal", "jump", "zoom_mask", "delta", "long_return", "long_mask", "intrinsic",
                "zoom_intrinsic", "score", "zoom_score")
        ep_rows = {k: [] for k in keys}
        action, reward, best, done, terminated, t = 0, 0.0, 0.0, False, False, 0
        while t < max_steps:
            m = env.unwrapped.affordance_label()
            s = score_of(m)
            z_rgb, z_m = zoom(obs["rgb"], m)
            s_z = score_of(z_m)
            if intrinsic is not None:
                previous = intrinsic.best.copy()
                r_int = float(intrinsic.step(s))
            else:
                r_int = 0.01 * s if s > best else 0.0
                best = max(best, s)
            step = dict(rgb=obs["rgb"], affordance=affordance_channel(m),
                        zoom_rgb=z_rgb, zoom_affordance=affordance_channel(z_m), inventory=obs["inventory"],
                        action=action, reward=float(reward), is_first=t == 0, is_terminal=terminated,
                        jump=0.0, zoom_mask=0.0, delta=1.0, long_return=0.0, long_mask=0.0, intrinsic=r_int,
                        zoom_intrinsic=0.0, score=s, zoom_score=s_z)
            for k in keys:
                ep_rows[k].append(step[k])
            if labeler is not None:
                p = float(concentration(m))
                res = labeler.push(score=s, concentration=p, reward=step["reward"], intrinsic=r_int,
                                   zoom_score=s_z if labeler.wants_zoom(p) else None, centred=peak_near_centre(m))
                ep_rows["jump"][t], ep_rows["zoom_mask"][t] = float(res.jump), float(res.is_zoomed)
                if intrinsic is not None:
                    ep_rows["zoom_intrinsic"][t] = float(intrinsic.zoomed(previous, s, s_z, res.is_zoomed)[0])
                for r in res.resolved:
                    i = r.index - base
                    ep_rows["delta"][i], ep_rows["long_return"][i], ep_rows["long_mask"][i] = float(r.delta), r.G, 1.0
            t += 1
            if done:
                break
            action = oracle(obs, info)
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        if labeler is not None:
            labeler.flush_episode_end()  # still pending: Δ and G stay masked (long_mask 0)
        else:  # fallback labels: zoomed beats real by 0.1 with a centred peak
            sc, zs = np.array(ep_rows["score"]), np.array(ep_rows["zoom_score"])
            for i in range(len(sc)):
                if zs[i] > sc[i] + 0.1:
                    later = np.nonzero(sc[i + 1:] > zs[i])[0]
                    if len(later):
                        ep_rows["jump"][i], ep_rows["delta"][i], ep_rows["long_mask"][i] = 1.0, later[0] + 1.0, 1.0
                        ep_rows["zoom_mask"][i] = 1.0
        rows.append({k: np.asarray(v) for k, v in ep_rows.items()})
    env.close()
    return rows


def windows(rows: list[dict[str, np.ndarray]], length: int) -> dict[str, np.ndarray]:
    out = []
    for r in rows:
        n = len(r["rgb"])
        for start in range(0, n - length + 1, length // 2):
            w = {k: v[start:start + length] for k, v in r.items()}
            w["is_first"] = w["is_first"].copy()
            w["is_first"][0] = True
            out.append(w)
    return {k: np.stack([w[k] for w in out]) for k in out[0]}


def to_img(x: np.ndarray) -> np.ndarray:
    """(H, W, C) in [0, 1] (C = 3 or 1) -> uint8 RGB."""
    x = np.clip(x, 0, 1)
    if x.shape[-1] == 1:
        x = np.concatenate([x * 0.2, x, x * 0.2], -1)  # affordance in green
    return (x * 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--max-steps", type=int, default=160)
    ap.add_argument("--updates", type=int, default=150)
    ap.add_argument("--seconds", type=float, default=360.0, help="stop training after this long")
    ap.add_argument("--threshold", type=float, default=0.5, help="jump threshold used for the strip")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None,
                    help=f"write the strip to the PNG file OUT (the committed one: {COMMITTED}); "
                         "default: print the summary, write nothing")
    args = ap.parse_args()
    torch.set_num_threads(2)

    core = dataclasses.replace(agent_config("debug"), device="cpu", seed=args.seed,
                               wm_opt=OptimConfig(lr=2e-3, eps=1e-8, clip=1000.0),
                               actor_opt=OptimConfig(lr=1e-3, eps=1e-5, clip=100.0),
                               critic_opt=OptimConfig(lr=1e-3, eps=1e-5, clip=100.0))
    core = dataclasses.replace(core, behavior=dataclasses.replace(core.behavior, horizon=15))
    t0 = time.time()
    rows = collect(args.episodes, args.max_steps, args.seed, core.behavior.gamma)
    data = windows(rows, 16)
    collect_s = time.time() - t0
    env_space = gym.make("cpp_mujoco/HarvestLog-v0", width=SIZE, height=SIZE).observation_space
    agent = ls_imagine_agent(env_space, gym.spaces.Discrete(12), core, LSImagineConfig(jump_threshold=args.threshold))
    rng = np.random.default_rng(args.seed)
    t1, metrics, done_updates = time.time(), {}, 0
    for u in range(args.updates):
        idx = rng.choice(len(data["rgb"]), size=min(8, len(data["rgb"])), replace=False)
        metrics = agent.train({k: v[idx] for k, v in data.items() if k not in ("score", "zoom_score")})
        done_updates = u + 1
        if time.time() - t1 > args.seconds:
            break
    train_s = time.time() - t1

    # Imagine from posterior states of the episode with the most jump labels (a training episode:
    # this shows what the briefly trained model imagines, it is not an evaluation), starting at
    # labelled jump steps first.
    ep = max(rows, key=lambda r: r["jump"].sum())
    n_ctx = len(ep["rgb"])
    seq = {k: torch.as_tensor(v[None]) for k, v in ep.items() if k in agent.obs_space.spaces or k in
           ("action", "is_first")}
    horizon = 10
    with torch.no_grad():
        d = agent.wm.preprocess(seq)
        post, _ = agent.wm.rssm.observe(agent.wm.encode(d), agent.wm.action_input(d["action"]), d["is_first"])
    labelled = [int(i) for i in np.nonzero(ep["jump"][:n_ctx - horizon])[0]]
    spaced = list(range(0, n_ctx - horizon, max(1, (n_ctx - horizon) // 4)))
    starts = sorted((labelled[:2] + [i for i in spaced if i not in labelled])[:4])
    start = post.map(lambda x: x[0, starts])
    torch.manual_seed(args.seed)
    out = agent.imagine(start, horizon, mode="mode")
    frames = agent.decode(out["latent"])  # (N, H + 1, ...)
    landing = agent.decode(out["long_latent"])  # (N, H, ...)
    is_jump = out["is_jump"].numpy()
    with torch.no_grad():
        feat0 = start.feat()
        p_jump = agent.wm.jump_prob(feat0).numpy()
        p_end = 1 - agent.wm.continue_prob(feat0).numpy()

    cell, pad = SIZE * 2, 4
    cols = horizon + 1
    strip_h = 3 * (cell + pad) + 14
    canvas = Image.new("RGB", (cols * (2 * cell + pad) + 80 + 40, len(starts) * strip_h + 24), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    draw.text((4, 4), f"ls_imagine, {done_updates} updates on HarvestLog oracle data; red J = jump step "
                      f"(threshold {args.threshold}); rows: real | imagined | jump landing s'_t", fill=(0, 0, 0))

    def paste(img: np.ndarray, x: int, y: int, border: tuple[int, int, int] | None = None) -> None:
        im = Image.fromarray(img).resize((cell, cell), Image.NEAREST)
        canvas.paste(im, (x, y))
        if border:
            draw.rectangle([x - 2, y - 2, x + cell + 1, y + cell + 1], outline=border, width=2)

    for i, s0 in enumerate(starts):
        y0 = 24 + i * strip_h
        draw.text((4, y0 + cell // 2), f"t0={s0}" + (" (jump label)" if ep["jump"][s0] else ""), fill=(0, 0, 0))
        draw.text((4, y0 + cell // 2 + 14), f"P_jump {p_jump[i]:.2f}", fill=(0, 0, 0))
        draw.text((4, y0 + cell // 2 + 28), f"P_end {p_end[i]:.2f}", fill=(0, 0, 0))
        for k in range(cols):
            x = 120 + k * (2 * cell + pad)
            t = s0 + k
            if t < n_ctx:
                paste(ep["rgb"][t], x, y0)
                paste(to_img(ep["affordance"][t] / 255.0), x + cell, y0)
            jumped = k > 0 and is_jump[i, k - 1]
            border = (255, 0, 0) if jumped else None
            paste(to_img(frames["rgb"][i, k]), x, y0 + cell + pad, border)
            paste(to_img(frames["affordance"][i, k]), x + cell, y0 + cell + pad, border)
            if jumped:
                draw.text((x + 2, y0 + cell + pad + 2), f"J {out['delta'][i, k - 1]:.0f}", fill=(255, 0, 0))
            if k < horizon and is_jump[i, k]:
                paste(to_img(landing["rgb"][i, k]), x + cell + pad // 2, y0 + 2 * (cell + pad), (255, 0, 0))
            elif k < horizon:
                draw.rectangle([x + cell + pad // 2, y0 + 2 * (cell + pad), x + 2 * cell, y0 + 3 * cell + 2 * pad],
                               fill=(230, 230, 230))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        canvas.save(args.out)
    summary = {"updates": done_updates, "collect_s": round(collect_s, 1), "train_s": round(train_s, 1),
               "train_windows": int(len(data["rgb"])), "jump_label_rate": float(data["jump"].mean()),
               "long_mask_rate": float(data["long_mask"].mean()), "imagined_jump_rate": float(is_jump.mean()),
               "strip_starts": starts, "strip_p_jump": [round(float(p), 3) for p in p_jump],
               "have_score_module": HAVE_SCORE, "have_jump_labeler": JumpLabeler is not None,
               "final": {k: round(v, 4) for k, v in metrics.items() if k.startswith(("loss/", "imagine/", "long/"))}}
    print(json.dumps(summary, indent=1))
    if args.out is None:   # the committed strip changes only when asked
        print(f"(nothing written: --out PATH writes the strip, the committed one is {COMMITTED})", file=sys.stderr)


if __name__ == "__main__":
    main()
