"""Fork a run: a new run directory that holds another run cut at one of its checkpoints.

The fork is what the source run was at that checkpoint: its config (with the new logdir), its
metrics up to the checkpoint's step, and the checkpoint itself. Training in the fork resumes
from there (e.g. with a larger ``--steps``) and evaluating it plays that checkpoint, while the
source run stays as it was. The checkpoint's files are hard-linked where the filesystem allows
(a checkpoint is never modified once written; pruning unlinks whole directories), else copied.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from cpp_mujoco.training import checkpoint as ckpt
from cpp_mujoco.training import replay_files
from cpp_mujoco.training.logging import truncate_jsonl


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:        # another filesystem, or links not supported
        shutil.copy2(src, dst)


def fork_run(run: str | Path, dest: str | Path, checkpoint: str | Path | None = None) -> Path:
    """Make ``dest`` a run directory holding ``run`` cut at ``checkpoint`` (default: its latest).

    Refuses, before writing anything, a ``dest`` that exists and is not empty, a source that is not
    a run directory, a checkpoint of another run, and a corrupt checkpoint (verified against its
    manifest). Returns the forked checkpoint's path.
    """
    run, dest = Path(run), Path(dest)
    if not (run / "config.json").exists():
        raise ValueError(f"{run} is not a run directory (no config.json)")
    found = ckpt.find(checkpoint if checkpoint is not None else run)
    if found.parent.resolve() != (run / "checkpoints").resolve():
        raise ValueError(f"checkpoint {found} is not one of {run}'s ({run / 'checkpoints'})")
    if dest.exists() and any(dest.iterdir()):
        raise ValueError(f"{dest} exists and is not empty; a fork needs a new directory")
    step = ckpt.verify(found)["step"]      # raises CheckpointError (a ValueError) when corrupt

    dest.mkdir(parents=True, exist_ok=True)
    config = json.loads((run / "config.json").read_text())
    config["run"]["logdir"] = str(dest)
    (dest / "config.json").write_text(json.dumps(config, indent=2))
    if (run / "metrics.jsonl").exists():
        shutil.copy2(run / "metrics.jsonl", dest / "metrics.jsonl")
        truncate_jsonl(dest / "metrics.jsonl", step)     # the cut a resume at that step makes
    root = dest / "checkpoints"
    root.mkdir()
    shutil.copytree(found, root / found.name, copy_function=_link_or_copy)
    chunks = json.loads((found / "manifest.json").read_text()).get("chunks", {})
    if chunks:   # the replay's chunk files it references (training.replay_files)
        (root / replay_files.FOLDER).mkdir()
        for name in chunks:
            _link_or_copy(str(found.parent / replay_files.FOLDER / name), str(root / replay_files.FOLDER / name))
    (root / "latest").write_text(found.name)
    return root / found.name


__all__ = ["fork_run"]
