"""The replay on disk: compressed chunk files that checkpoints share, so a checkpoint writes only
the steps that changed since the previous one instead of the whole replay.

Each env stream of the replay ring is cut into slots of `CHUNK_STEPS` positions. A slot is stored
as one `np.savez_compressed` file holding every field's rows of that slot. Files are named by
their content (stream, slot, sha256 prefix), written once, fsync'ed and never modified, so
several checkpoints can reference the same file. A checkpoint writes the slots the replay marked
dirty since the last write (`Replay.dirty`: steps added there, or labels set there later), and an
index (`replay.json` in the checkpoint) of all slots' files with their sizes and checksums, which
the manifest covers. Files no kept checkpoint references are deleted after a checkpoint lands.

At 1,024 steps per slot a checkpoint rewrites at most one partly filled slot per stream beside the
new ones; the rendered 64x64 frames compress several-fold (benchmarks/results/checkpoint_bytes.md).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from cpp_mujoco.training.replay import CHUNK_STEPS, Replay

FOLDER = "replay"   # beside the checkpoint directories, under <logdir>/checkpoints/


def _write_file(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".tmp-{path.name}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class ReplayFiles:
    """The chunk files of one run's replay under `root` (<logdir>/checkpoints/replay), and which
    file holds each (stream, slot) of the replay as it was last written."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.slots: dict[tuple[int, int], dict[str, Any]] = {}   # (env, slot) -> {"file", "size", "sha256"}

    def adopt(self, index: dict[str, Any]) -> None:
        """Take over a loaded checkpoint's files: the replay holds exactly their contents now, so
        the next write adds only what changes after."""
        self.slots = {(int(c["env"]), int(c["slot"])): {k: c[k] for k in ("file", "size", "sha256")}
                      for c in index["chunks"]}

    def write(self, replay: Replay) -> dict[str, Any]:
        """Write the dirty slots' files, clear `replay.dirty`, and return the index of the whole
        replay (JSON-able): its counters, RNG state and one entry per filled slot."""
        self.root.mkdir(parents=True, exist_ok=True)
        filled = int(replay.count.max())
        for env in range(replay.num_envs):
            for slot in range(-(-filled // CHUNK_STEPS)):
                if replay.dirty[env, slot] or (env, slot) not in self.slots:
                    self.slots[(env, slot)] = self._write_slot(replay, env, slot, filled)
        replay.dirty[:] = False
        chunks = [{"env": e, "slot": s, **meta} for (e, s), meta in sorted(self.slots.items())
                  if s * CHUNK_STEPS < filled]
        return {"chunk_steps": CHUNK_STEPS, "filled": filled, "chunks": chunks, "pos": replay.pos.tolist(),
                "count": replay.count.tolist(), "total": int(replay.total), "cap": int(replay.cap),
                "rng": replay.rng.bit_generator.state}

    def _write_slot(self, replay: Replay, env: int, slot: int, filled: int) -> dict[str, Any]:
        rows = slice(slot * CHUNK_STEPS, min((slot + 1) * CHUNK_STEPS, filled))
        buf = io.BytesIO()
        np.savez_compressed(buf, **{k: arr[env, rows] for k, arr in replay.data.items()})
        data = buf.getvalue()
        sha = hashlib.sha256(data).hexdigest()
        name = f"e{env:03d}-s{slot:05d}-{sha[:16]}.npz"
        if not (self.root / name).exists():
            _write_file(self.root / name, data)
        return {"file": name, "size": len(data), "sha256": sha}


def referenced(index: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """file name -> {"size", "sha256"} of every chunk an index references."""
    return {c["file"]: {"size": c["size"], "sha256": c["sha256"]} for c in index["chunks"]}


def read(root: str | Path, index: dict[str, Any]) -> dict[str, Any]:
    """The replay state (`Replay.state_dict()`'s layout) an index describes, from its files under
    `root`; the index itself under "files" (for `ReplayFiles.adopt`)."""
    root = Path(root)
    streams = len(index["count"])
    data: dict[str, np.ndarray] = {}
    for c in index["chunks"]:
        with np.load(root / c["file"]) as z:
            for k in z.files:
                part = z[k]
                if k not in data:
                    data[k] = np.zeros((streams, index["filled"], *part.shape[1:]), part.dtype)
                start = int(c["slot"]) * index["chunk_steps"]
                data[k][int(c["env"]), start:start + len(part)] = part
    return {"data": data, "pos": np.asarray(index["pos"], np.int64), "count": np.asarray(index["count"], np.int64),
            "total": index["total"], "cap": index["cap"], "rng": index["rng"], "files": index}


def load_index(checkpoint: str | Path) -> dict[str, Any] | None:
    path = Path(checkpoint) / "replay.json"
    return json.loads(path.read_text()) if path.exists() else None


__all__ = ["FOLDER", "ReplayFiles", "referenced", "read", "load_index"]
