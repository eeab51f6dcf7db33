"""Collect (frame, affordance label) pairs for training the affordance U-Net (docs/design.md "Affordance map").

Frames come from two kinds of rollouts, so that the data holds both near-target frames and
exploration frames (mostly empty labels):

- **oracle** episodes: the scripted oracle, with a random action injected with probability
  ``epsilon`` per step (``epsilon`` drawn per episode from ``oracle_epsilons``); these walk up to
  targets and look at them from many distances and angles;
- **random** episodes: the uniform random policy, for exploration frames.

Which kind an episode is, its epsilon and the policies' seeds are drawn from one
``numpy.random.default_rng(seed)``; env seeds are ``seed_base + episode``. The same arguments give
the same arrays, bit for bit (the env is deterministic under ``reset(seed=...)``).

A frame is kept every ``stride`` steps, and every ``visible_stride`` steps while a target is
visible (near-target frames are rarer and matter most).

Saved arrays (:func:`save`, one compressed ``.npz``): ``frames`` (N, H, W, 3) uint8, ``labels``
(N, H, W) float16, ``task`` (N,) int16 index into :data:`cpp_mujoco.affordance.TASKS`,
``visible`` (N,) bool (``info["target_visible"]``), ``episode`` and ``step`` (N,) int32, ``oracle``
(N,) bool (frame from an oracle episode) and ``meta`` (a JSON string of the arguments).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from cpp_mujoco.affordance import TASKS, task_index


def collect(task: str, episodes: int = 40, *, seed: int = 0, seed_base: int | None = None,
            oracle_fraction: float = 0.7, oracle_epsilons: tuple[float, ...] = (0.1, 0.25, 0.4),
            stride: int = 4, visible_stride: int = 1, max_episode_steps: int = 400,
            max_frames: int | None = None, label_style: str = "reach",
            verbose: bool = False) -> dict[str, np.ndarray]:
    """Roll out ``episodes`` episodes of ``task`` and return the dataset arrays (module docstring).

    ``seed_base`` defaults to ``1000 * seed``: env seeds ``seed_base .. seed_base + episodes - 1``.
    Held-out evaluation uses a disjoint ``seed_base``. ``max_episode_steps`` caps each episode
    (below the task's own limit) so the budget spreads over more worlds. ``max_frames`` stops early.
    ``label_style``: a name in :data:`cpp_mujoco.envs.labels.LABEL_STYLES`.
    """
    import gymnasium as gym

    import cpp_mujoco  # noqa: F401  (registers the envs)
    from cpp_mujoco.envs.labels import label_style as style_named
    from cpp_mujoco.envs.oracles import POLICIES

    style = style_named(label_style)
    short = TASKS[task_index(task)]
    tid = TASKS.index(short)
    seed_base = 1000 * seed if seed_base is None else seed_base
    rng = np.random.default_rng(seed)
    env = gym.make(f"cpp_mujoco/{short}")
    cols: dict[str, list] = {k: [] for k in ("frames", "labels", "visible", "episode", "step", "oracle")}
    t0 = time.time()
    for ep in range(episodes):
        is_oracle = bool(rng.random() < oracle_fraction)
        eps = float(rng.choice(oracle_epsilons)) if is_oracle else 1.0
        pseed = int(rng.integers(2**31))
        obs, info = env.reset(seed=seed_base + ep)
        oracle = POLICIES["oracle"](env, seed=pseed)
        rand = POLICIES["random"](env, seed=pseed + 1)
        for t in range(max_episode_steps):
            visible = bool(info.get("target_visible", False))
            if t % stride == 0 or (visible and t % visible_stride == 0):
                cols["frames"].append(obs["rgb"])
                cols["labels"].append(env.unwrapped.affordance_label(style).astype(np.float16))
                cols["visible"].append(visible)
                cols["episode"].append(ep)
                cols["step"].append(t)
                cols["oracle"].append(is_oracle)
            # the oracle is stepped every time so its plan follows the body; its action is
            # replaced by a random one with probability eps
            a = oracle(obs, info) if is_oracle else None
            if not is_oracle or rng.random() < eps:
                a = rand(obs, info)
            obs, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                break
        if verbose:
            n = len(cols["frames"])
            print(f"[{short}] episode {ep + 1}/{episodes} ({'oracle' if is_oracle else 'random'}, "
                  f"eps {eps:.2f}): {n} frames, {sum(cols['visible'])} visible, "
                  f"{time.time() - t0:.0f}s", flush=True)
        if max_frames is not None and len(cols["frames"]) >= max_frames:
            break
    env.close()
    n = len(cols["frames"]) if max_frames is None else min(max_frames, len(cols["frames"]))
    h, w = env.observation_space["rgb"].shape[:2]
    out = {
        "frames": np.asarray(cols["frames"][:n], dtype=np.uint8).reshape(n, h, w, 3),
        "labels": np.asarray(cols["labels"][:n], dtype=np.float16).reshape(n, h, w),
        "task": np.full(n, tid, dtype=np.int16),
        "visible": np.asarray(cols["visible"][:n], dtype=bool),
        "episode": np.asarray(cols["episode"][:n], dtype=np.int32),
        "step": np.asarray(cols["step"][:n], dtype=np.int32),
        "oracle": np.asarray(cols["oracle"][:n], dtype=bool),
    }
    out["meta"] = np.array(json.dumps({
        "task": short, "episodes": episodes, "seed": seed, "seed_base": seed_base,
        "oracle_fraction": oracle_fraction, "oracle_epsilons": list(oracle_epsilons),
        "stride": stride, "visible_stride": visible_stride, "max_episode_steps": max_episode_steps,
        "max_frames": max_frames, "label_style": label_style}))
    return out


def save(data: dict[str, np.ndarray], path: str | Path) -> Path:
    """Write ``data`` as one compressed ``.npz`` (parents created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return path


def load(paths) -> dict[str, np.ndarray]:
    """Load one or several ``.npz`` files written by :func:`save`, concatenated (``meta`` dropped)."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    parts = [dict(np.load(p)) for p in paths]
    keys = [k for k in parts[0] if k != "meta"]
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def summary(data: dict[str, np.ndarray]) -> str:
    """One line per task: frames, visible fraction, frames with a label peak above 0.1."""
    lines = []
    for tid in np.unique(data["task"]):
        m = data["task"] == tid
        peak = data["labels"][m].reshape(m.sum(), -1).max(1)
        lines.append(f"{TASKS[tid]:16s} {int(m.sum()):6d} frames, visible {data['visible'][m].mean():.2f}, "
                     f"label peak>0.1 {(peak > 0.1).mean():.2f}")
    return "\n".join(lines)
