"""Random LS-Imagine training batches (the batch contract of cpp_mujoco/ls_imagine/long_term.py) for
the agent tests: importable from every test folder (pytest puts tests/ on the path)."""

from __future__ import annotations

import numpy as np

from cpp_mujoco.ls_imagine.long_term import affordance_channel


def ls_batch(b: int, t: int, size: int, actions: int, seed: int = 0, jump_rate: float = 0.5, wm_cond: int = 0,
             ac_cond: int = 0, inventory: int = 4) -> dict[str, np.ndarray]:
    """(b, t) steps of random frames and labels: jump labels at `jump_rate`, the zoomed rows every
    jump plus some uncentred zooms, Δ and G resolved on about half of them; one-hot `wm_cond` phases
    and random `ac_cond` when their sizes are given; an `inventory` vector of that size (0: none)."""
    rng = np.random.default_rng(seed)
    img = lambda c: rng.integers(0, 256, (b, t, size, size, c), dtype=np.uint8)  # noqa: E731
    jump = (rng.random((b, t)) < jump_rate).astype(np.float32)
    zoom = np.maximum(jump, (rng.random((b, t)) < jump_rate / 2).astype(np.float32))
    resolved = zoom * (rng.random((b, t)) < 0.5)
    batch = {"rgb": img(3), "affordance": affordance_channel(rng.random((b, t, size, size))),
             "zoom_rgb": img(3), "zoom_affordance": img(1),
             "action": rng.integers(0, actions, (b, t)), "reward": rng.random((b, t)).astype(np.float32),
             "is_first": np.zeros((b, t), bool), "is_terminal": np.zeros((b, t), bool),
             "jump": jump, "jump_mask": np.ones((b, t), np.float32), "zoom_mask": zoom,
             "long_mask": resolved.astype(np.float32),
             "delta": rng.integers(1, 20, (b, t)).astype(np.float32),
             "long_return": rng.random((b, t)).astype(np.float32),
             "intrinsic": 0.01 * rng.random((b, t)).astype(np.float32),
             "zoom_intrinsic": 0.01 * zoom * rng.random((b, t)).astype(np.float32)}
    if inventory:
        batch["inventory"] = rng.random((b, t, inventory)).astype(np.float32)
    batch["is_first"][:, 0] = True
    if wm_cond:
        batch["wm_cond"] = np.eye(wm_cond, dtype=np.float32)[rng.integers(0, wm_cond, (b, t))]
    if ac_cond:
        batch["ac_cond"] = rng.random((b, t, ac_cond)).astype(np.float32)
    return batch
