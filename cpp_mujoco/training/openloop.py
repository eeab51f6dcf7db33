"""Open-loop prediction images: the world model filters `context` real frames, then predicts the
rest of the sequence from the prior with the replayed actions, without seeing the frames.

Image layout (one PNG): for each of N sequences three rows, truth / model / |error|; columns are
time steps, a red bar marks where the context ends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch


@torch.no_grad()
def open_loop(agent, batch: dict[str, np.ndarray], context: int = 5, key: str = "rgb") -> tuple[np.ndarray, np.ndarray]:
    """(truth, prediction) images (N, T, H, W, C) in [0, 1]; the first `context` prediction
    frames are posterior reconstructions, the rest open-loop prior predictions."""
    wm = agent.wm
    data = wm.preprocess(agent.to_torch(batch))
    action = wm.action_input(data["action"])
    cond = data.get("wm_cond")
    embed = wm.encode({k: v[:, :context] for k, v in data.items()})
    post, _ = wm.rssm.observe(embed, action[:, :context], data["is_first"][:, :context],
                              None if cond is None else cond[:, :context])
    recon = agent.decode(post, None if cond is None else cond[:, :context])[key]
    state = post.map(lambda x: x[:, -1])
    states = []
    for t in range(context, action.shape[1]):
        state = wm.rssm.img_step(state, action[:, t], None if cond is None else cond[:, t])
        states.append(state)
    if states:
        from cpp_mujoco.agent.rssm import Latent

        imagined = Latent.stack(states)
        pred = agent.decode(imagined, None if cond is None else cond[:, context:])[key]
        recon = np.concatenate([recon, pred], 1)
    truth = batch[key].astype(np.float32) / 255.0
    return truth, np.clip(recon, 0, 1)


def grid(truth: np.ndarray, pred: np.ndarray, context: int) -> np.ndarray:
    """uint8 (rows*H, T*W, 3) image, see the module docstring."""
    n, t, h, w, c = truth.shape
    rows = []
    for i in range(n):
        for img in (truth[i], pred[i], np.abs(truth[i] - pred[i])):
            rows.append(np.concatenate(list(img[..., :3]), 1))
    out = (np.concatenate(rows, 0) * 255).astype(np.uint8)
    out[:, context * w - 1: context * w + 1] = (255, 0, 0)
    return out


def save_png(image: np.ndarray, path: str | Path) -> None:
    from PIL import Image

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
