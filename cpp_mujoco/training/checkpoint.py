"""Atomic, verified checkpoints of a training run.

Layout under `<logdir>/checkpoints/`:
    ckpt-000010000/      one checkpoint (env step in the name)
        state.pt         agent (networks, optimisers), observers, loop counters, RNG states, env seeds
        replay.json      the replay's index: counters, RNG, and the chunk file of every slot
        manifest.json    step, config, and size + sha256 of every file and chunk; written last
    replay/              the replay's compressed chunk files, shared by the checkpoints
                         (training.replay_files; written before the checkpoint that first needs them)
    latest               name of the newest complete checkpoint
Checkpoints made before the chunk files hold the whole replay as `replay.npz`; they still load.
Checkpoints made while CPP's cognition ran in its observer hold it there; loading moves it to the
agent's conditioner, where it is now (`_cognition_into_agent`).

Writing goes to a hidden temp directory, every file fsync'ed, the manifest last, then the
directory is renamed into place (os.replace) and `latest` is replaced atomically. A crash at any
point leaves the previous checkpoint and `latest` untouched. Older checkpoints beyond `keep`
(default 2: the newest and the previous good one) are deleted only after the new one is in place.

Loading verifies the manifest (sizes and checksums) before reading anything; a corrupt or
incomplete checkpoint raises CheckpointError naming the bad file and the intact previous one,
and nothing is loaded.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cpp_mujoco.training import replay_files

FORMAT = 2   # 1: the replay as one replay.npz per checkpoint; 2: chunk files under replay/


class CheckpointError(ValueError):
    pass


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 22), b""):
            h.update(chunk)
    return h.hexdigest()


def _write(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def rng_state() -> dict[str, Any]:
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "torch_cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["torch_cuda"])


def save(root: str | Path, step: int, state: dict[str, Any], replay: dict[str, Any] | None,
         config: dict[str, Any], keep: int = 2) -> Path:
    """Write checkpoint `step` atomically; returns its directory. `replay`: the index
    `ReplayFiles(root / "replay").write(replay)` returned (its chunk files are already on disk)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    name = f"ckpt-{step:09d}"
    tmp = root / f".tmp-{name}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    buf = io.BytesIO()
    torch.save(state, buf)
    _write(tmp / "state.pt", buf.getvalue())
    files = ["state.pt"]
    chunks: dict[str, dict[str, Any]] = {}
    if replay is not None:
        _write(tmp / "replay.json", json.dumps(replay).encode())
        files.append("replay.json")
        chunks = replay_files.referenced(replay)
        missing = [n for n in chunks if not (root / replay_files.FOLDER / n).exists()]
        if missing:
            raise FileNotFoundError(f"the replay index names chunk files not on disk: {missing[:3]}")
    manifest = {"format": FORMAT, "step": step, "time": time.time(), "config": config,
                "files": {n: {"size": (tmp / n).stat().st_size, "sha256": _sha256(tmp / n)} for n in files},
                "chunks": chunks}
    _write(tmp / "manifest.json", json.dumps(manifest, indent=1).encode())
    _fsync_dir(tmp)
    final = root / name
    if final.exists():  # re-saving the same step: move the old one out of the way first
        old = root / f".old-{name}-{os.getpid()}"
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)
    _write(root / ".latest.tmp", name.encode())
    os.replace(root / ".latest.tmp", root / "latest")
    _fsync_dir(root)
    _prune(root, keep, name)
    return final


def _prune(root: Path, keep: int, newest: str) -> None:
    ckpts = sorted(p.name for p in root.glob("ckpt-*") if p.is_dir())
    for name in ckpts[:-max(keep, 2)]:
        if name != newest:
            shutil.rmtree(root / name, ignore_errors=True)
    for stale in root.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    # Chunk files no kept checkpoint references: replaced slots, or a crash's leftovers.
    used: set[str] = set()
    for ckpt in list_checkpoints(root):
        try:
            used |= set(json.loads((ckpt / "manifest.json").read_text()).get("chunks", {}))
        except (OSError, ValueError):
            return   # an unreadable manifest: keep every file rather than guess
    for f in (root / replay_files.FOLDER).glob("*"):
        if f.name not in used:
            f.unlink(missing_ok=True)


def verify(path: str | Path) -> dict[str, Any]:
    """The manifest of an intact checkpoint directory; CheckpointError otherwise."""
    path = Path(path)
    mpath = path / "manifest.json"
    if not mpath.exists():
        raise CheckpointError(f"checkpoint {path} is incomplete: no manifest.json")
    try:
        manifest = json.loads(mpath.read_text())
        files = manifest["files"]
    except (ValueError, KeyError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt: unreadable manifest.json ({e})") from None
    listed = [(path / name, name, meta) for name, meta in files.items()]
    listed += [(path.parent / replay_files.FOLDER / name, f"{replay_files.FOLDER}/{name}", meta)
               for name, meta in manifest.get("chunks", {}).items()]
    for f, name, meta in listed:
        if not f.exists():
            raise CheckpointError(f"checkpoint {path} is corrupt: {name} is missing")
        if f.stat().st_size != meta["size"]:
            raise CheckpointError(f"checkpoint {path} is corrupt: {name} has {f.stat().st_size} bytes, "
                                  f"the manifest says {meta['size']}")
        if _sha256(f) != meta["sha256"]:
            raise CheckpointError(f"checkpoint {path} is corrupt: {name} fails its sha256 checksum")
    return manifest


def list_checkpoints(root: str | Path) -> list[Path]:
    root = Path(root)
    return sorted((p for p in root.glob("ckpt-*") if p.is_dir()), key=lambda p: p.name)


def find(path: str | Path) -> Path:
    """The checkpoint `path` names: a checkpoint folder itself, or a run directory's newest.
    Raises ValueError (bad input) when it names neither or the run has no checkpoint yet."""
    path = Path(path)
    if (path / "manifest.json").exists():
        return path
    if (path / "config.json").exists() or (path / "checkpoints").is_dir():
        found = latest(path / "checkpoints")
        if found is None:
            raise ValueError(f"{path} has no checkpoint yet")
        return found
    raise ValueError(f"{path} is neither a run directory (config.json) nor a checkpoint (manifest.json)")


def latest(root: str | Path) -> Path | None:
    """The directory `latest` points to (or the newest ckpt-* when the pointer is missing)."""
    root = Path(root)
    pointer = root / "latest"
    if pointer.exists():
        name = pointer.read_text().strip()
        if (root / name).is_dir():
            return root / name
    ckpts = list_checkpoints(root)
    return ckpts[-1] if ckpts else None


CONDITIONER_KEYS = ("cognition", "observed", "last")   # CPP's cognition state, as its observer kept it


def _cognition_into_agent(state: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint whose CPP cognition state sits in an observer's state (before the cognition
    moved into the agent's acting step) with that state moved to the agent's "conditioner"."""
    for observer in state.get("observers", []):
        if "conditioner" not in state.get("agent", {}) and all(k in observer for k in CONDITIONER_KEYS):
            state["agent"]["conditioner"] = {k: observer.pop(k) for k in CONDITIONER_KEYS}
    return state


def load(path: str | Path, with_replay: bool = True) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any] | None]:
    """(manifest, state, replay state) of a verified checkpoint. Refuses a corrupt one, naming
    the previous intact checkpoint if there is one."""
    path = Path(path)
    try:
        manifest = verify(path)
    except CheckpointError as e:
        others = [p for p in list_checkpoints(path.parent) if p.name < path.name]
        good = None
        for p in reversed(others):
            try:
                verify(p)
                good = p
                break
            except CheckpointError:
                continue
        hint = (f" The previous checkpoint {good} is intact and was kept; resume from it with "
                f"--checkpoint {good} (or delete {path})." if good else " No intact earlier checkpoint exists.")
        raise CheckpointError(f"{e}. Refusing to load it; nothing was loaded.{hint}") from None
    state = _cognition_into_agent(torch.load(path / "state.pt", map_location="cpu", weights_only=False))
    replay = None
    if with_replay and "replay.json" in manifest["files"]:
        replay = replay_files.read(path.parent / replay_files.FOLDER, replay_files.load_index(path))
    elif with_replay and "replay.npz" in manifest["files"]:   # a FORMAT 1 checkpoint
        with np.load(path / "replay.npz") as z:
            meta = json.loads(bytes(z["meta"]).decode())
            replay = {"data": {k[5:]: z[k] for k in z.files if k.startswith("data/")},
                      "pos": z["pos"], "count": z["count"], **meta}
    return manifest, state, replay
