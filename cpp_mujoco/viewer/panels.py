"""Pure image helpers for the viewer's panels, the :class:`AgentProbe` protocol and :func:`read_probe`.

Everything here is numpy in, numpy out (no viser), so panels are cheap to test and to reuse in
evaluation plots. The viser panels that draw these images are `frame`, `history` and `agent_panel`.
"""

from __future__ import annotations

import logging
from typing import Any, Mapping, Protocol, runtime_checkable

import numpy as np

from cpp_mujoco.envs.spec import PHASES

log = logging.getLogger(__name__)

PHASE_COLORS = {
    "explore": (70, 110, 200),  # blue
    "approach": (235, 170, 40),  # amber
    "complete": (60, 180, 80),  # green
    None: (40, 40, 40),
}
_BOUNDARY = (255, 255, 255)


@runtime_checkable
class AgentProbe(Protocol):
    """What an agent exposes to the viewer. The viewer calls :meth:`probe` once per env step
    (after the step) and draws whatever keys are present; every key is optional and a missing or
    ``None`` value hides its panel. Keys:

    - ``"reconstruction"``: (H, W, 3) world-model reconstruction of the current frame
      (uint8, or float in [0, 1]).
    - ``"affordance"``: (H, W) predicted affordance map in [0, 1]; replaces the simulator label in
      the affordance panel.
    - ``"imagination"``: (T, H, W, 3) open-loop imagined frames; ``"imagination_jumps"``: (T,) bool,
      True where that imagined step was a long-term jump (drawn with a red border).
    - ``"phase"``: the cognitive phase, a name in ``PHASES`` or its index.
    - ``"U"``, ``"theta"``: floats (uncertainty U_t and jump threshold theta_t); ``"jump"``: bool j_t.
    - ``"memories"``: (K, h, w, 3) thumbnails of the retrieved episodic memories;
      ``"memory_scores"``: (K,) retrieval scores (shown as captions).
    - ``"text"``: a short Markdown string shown under the agent panels.
    """

    def probe(self) -> Mapping[str, Any]: ...


def read_probe(probe: AgentProbe | None) -> dict[str, Any]:
    """The probe's keys whose value is not None ({} without a probe). A failing probe is logged and
    reads as {}: the page keeps running without the agent panels' new values."""
    if probe is None:
        return {}
    try:
        data = probe.probe() or {}
    except Exception:
        log.exception("agent probe failed")
        data = {}
    return {k: v for k, v in dict(data).items() if v is not None}


def to_uint8(image: np.ndarray) -> np.ndarray:
    """uint8 RGB from uint8 or float [0, 1] arrays, (H, W), (H, W, 1), (H, W, 3) or (H, W, 4)."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        a = (np.clip(a.astype(np.float32), 0.0, 1.0) * 255.0).round().astype(np.uint8)
    if a.ndim == 2:
        a = a[..., None]
    if a.shape[-1] == 1:
        a = np.repeat(a, 3, -1)
    return np.ascontiguousarray(a[..., :3])


def upscale(image: np.ndarray, size: int = 256) -> np.ndarray:
    """Nearest-neighbour upscale so the longer side is about ``size`` pixels (keeps pixel-art crisp)."""
    a = to_uint8(image)
    k = max(1, size // max(a.shape[:2]))
    return np.repeat(np.repeat(a, k, 0), k, 1) if k > 1 else a


def heat(values: np.ndarray) -> np.ndarray:
    """A [0, 1] map as a black -> red -> yellow -> white colour ramp, uint8 RGB."""
    v = np.clip(np.asarray(values, np.float32), 0.0, 1.0)
    rgb = np.stack([np.clip(3 * v, 0, 1), np.clip(3 * v - 1, 0, 1), np.clip(3 * v - 2, 0, 1)], -1)
    return (rgb * 255).astype(np.uint8)


def overlay(rgb: np.ndarray, amap: np.ndarray, alpha: float = 0.65) -> np.ndarray:
    """The frame with the affordance map blended on top, weighted by the map itself."""
    base = to_uint8(rgb).astype(np.float32)
    m = np.clip(np.asarray(amap, np.float32), 0.0, 1.0)
    if m.shape != base.shape[:2]:  # nearest resize of the map to the frame
        ys = (np.arange(base.shape[0]) * m.shape[0] // base.shape[0])
        xs = (np.arange(base.shape[1]) * m.shape[1] // base.shape[1])
        m = m[ys][:, xs]
    w = (alpha * m)[..., None]
    out = (1 - w) * base + w * heat(m).astype(np.float32)
    return out.round().astype(np.uint8)


def phase_name(phase: Any) -> str | None:
    """A phase name for display (a name or an index in; None for anything else)."""
    if phase is None:
        return None
    if isinstance(phase, (int, np.integer)):
        return PHASES[int(phase)] if 0 <= int(phase) < len(PHASES) else None
    return str(phase) if str(phase) in PHASES else None


def timeline(rows: list[list[Any]], width: int = 256, row_height: int = 12, gap: int = 2) -> np.ndarray:
    """Phase timelines as an image: one row per sequence, one column per step (the last ``width``
    steps), coloured by phase; an entry ``"|"`` marks an episode boundary (a white column)."""
    h = len(rows) * row_height + (len(rows) - 1) * gap
    img = np.full((max(h, 1), width, 3), 20, np.uint8)
    for r, seq in enumerate(rows):
        seq = list(seq)[-width:]
        y0 = r * (row_height + gap)
        for x, p in enumerate(seq):
            color = _BOUNDARY if p == "|" else PHASE_COLORS.get(phase_name(p), PHASE_COLORS[None])
            img[y0 : y0 + row_height, x] = color
    return img


def strip(frames: np.ndarray, marks: np.ndarray | None = None, size: int = 64, border: int = 3,
          max_frames: int = 16) -> np.ndarray:
    """Frames side by side at ``size`` px each; frames with ``marks`` True get a red border."""
    frames = [to_uint8(f) for f in list(frames)[:max_frames]]
    if not frames:
        return np.zeros((size, size, 3), np.uint8)
    tiles = []
    for i, f in enumerate(frames):
        ys = np.arange(size) * f.shape[0] // size
        xs = np.arange(size) * f.shape[1] // size
        t = f[ys][:, xs].copy()
        if marks is not None and i < len(marks) and bool(marks[i]):
            for sl in (np.s_[:border], np.s_[-border:], np.s_[:, :border], np.s_[:, -border:]):
                t[sl] = (230, 30, 30)
        tiles.append(t)
        tiles.append(np.full((size, 2, 3), 255, np.uint8))
    return np.concatenate(tiles[:-1], 1)
