"""The affordance map M_t the agent sees: the shipped U-Net, or the simulator labels (ablation).

    from cpp_mujoco.affordance.predictor import AffordancePredictor
    pred = AffordancePredictor.load()                  # shipped weights, all five tasks
                                                       # (MineIronOre frames go to its own model)
    maps = pred.predict(obs["rgb"][None], "HarvestLog-v0")   # (1, 64, 64) float32 in [0, 1]

    oracle = AffordancePredictor.oracle()              # the ``oracle`` mode, docs/design.md "Affordance map"
    maps = oracle.predict(obs["rgb"][None], 0, envs=[env])  # env.unwrapped.affordance_label()

``task_ids`` may be one task for the whole batch or one per frame, each an index into
:data:`cpp_mujoco.affordance.TASKS`, a task id / short name, or a prompt ("Cut a tree").

For zoomed observations o'_t (virtual frames, no simulator state behind them) the oracle mode
cannot render a label; :meth:`predict_zoomed` then crops and resizes the current frame's label
with the same window (see docs/affordance.md), and the U-Net mode runs the net on o'_t.

Shipped weights: ``weights/unet.pt`` (one prompt-conditioned net for all five tasks) plus, per
task in :data:`TASK_WEIGHTS`, a specialist checkpoint of the same architecture that replaces it for
that task's frames (``weights/mine_iron_ore.pt``: MineIronOre-v0, fine-tuned from ``unet.pt`` on
cave data only, so the other tasks' maps are unchanged). Per frame, exactly one net runs.

Threads: the predictor never changes torch's thread count. In an env loop on a small CPU set
``torch.set_num_threads(1)``: with other processes on the cores, OpenMP spinning makes 2 threads
many times slower than 1 (benchmarks/results/affordance_cost.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import torch

from cpp_mujoco.affordance import TASKS, task_index
from cpp_mujoco.affordance.score import ZoomWindow, crop_resize
from cpp_mujoco.envs.labels import label_style

WEIGHTS = "weights/unet.pt"
# task name -> shipped specialist checkpoint used instead of WEIGHTS for that task's frames
TASK_WEIGHTS = {"MineIronOre-v0": "weights/mine_iron_ore.pt"}
# label style (a name in labels.LABEL_STYLES) -> {task: shipped checkpoint trained on that style's
# labels}; a style not listed ("reach", the default) is WEIGHTS + TASK_WEIGHTS. docs/affordance.md.
STYLE_WEIGHTS = {"zoom": {"HarvestLog-v0": "weights/zoom_harvest_log.pt"}}
# label style -> {task: (floor, target)} of the shipped nets' affordance score on that task: the mean
# U-Net score over the oracle's steps with phase_gt explore (no target in view) and complete (a target
# within reach). One range does not serve every task: the target runs from 0.046 (a sheep) to 0.319
# (a beach filling the view). CPP rescales s_t in r^c by it (docs/decisions.md "PACC calibration").
# Measured by `MUJOCO_GL=egl python benchmarks/pacc_calibration.py ranges --episodes 10 --max-steps 600
# --out benchmarks/results/pacc_calibration/score_range` (seeds 0-9).
SCORE_RANGE = {
    "reach": {"HarvestLog-v0": (0.003, 0.102), "HarvestWater-v0": (0.002, 0.228),
              "HarvestSand-v0": (0.011, 0.319), "ShearSheep-v0": (0.003, 0.046),
              "MineIronOre-v0": (0.003, 0.080)},
    "zoom": {"HarvestLog-v0": (0.117, 0.236)},
}


def style_weights(labels: str) -> dict[str, str]:
    """The shipped ``{task: checkpoint}`` of label style ``labels``; an unknown style lists the valid ones."""
    label_style(labels)   # validates the name
    return STYLE_WEIGHTS.get(labels, {})


def check_style(labels: str, task: str) -> None:
    """Refuse a label style with no shipped net for ``task``, naming the tasks that have one."""
    have = style_weights(labels)
    short = TASKS[task_index(task)]
    if have and short not in have:
        raise ValueError(f"no shipped {labels!r}-label affordance net for {short}; "
                         f"it exists for: {', '.join(have)}")


def _task_array(task_ids, batch: int) -> np.ndarray:
    if isinstance(task_ids, (str, int, np.integer)):
        task_ids = [task_ids] * batch
    ids = np.array([task_index(t) if isinstance(t, str) else int(t) for t in task_ids], dtype=np.int64)
    if len(ids) != batch:
        raise ValueError(f"{len(ids)} task ids for a batch of {batch}")
    if (ids < 0).any() or (ids >= len(TASKS)).any():
        raise ValueError(f"task index out of range 0..{len(TASKS) - 1}: {ids}")
    return ids


class AffordancePredictor:
    """``mode="unet"`` (a trained :class:`AffordanceUNet`) or ``mode="oracle"`` (simulator labels)."""

    def __init__(self, model=None, mode: str = "unet", device: str | torch.device = "cpu",
                 checkpoint: dict | None = None, task_models: dict | None = None,
                 task_checkpoints: dict | None = None):
        if mode not in ("unet", "oracle"):
            raise ValueError(f"mode must be 'unet' or 'oracle', not {mode!r}")
        if mode == "unet" and model is None:
            raise ValueError("mode 'unet' needs a model; use AffordancePredictor.load()")
        self.mode = mode
        self.device = torch.device(device)
        self.model = model.to(self.device).eval() if model is not None else None
        self.checkpoint = checkpoint or {}
        # task index -> model used for that task's frames instead of ``model``
        self.task_models = {task_index(t) if isinstance(t, str) else int(t): m.to(self.device).eval()
                            for t, m in (task_models or {}).items()}
        self.task_checkpoints = dict(task_checkpoints or {})

    @classmethod
    def load(cls, path: str | Path | None = None, device: str | torch.device = "cpu",
             task_weights: dict | None = None, labels: str = "reach") -> "AffordancePredictor":
        """Load a checkpoint from ``path``, or the weights shipped in the package when ``None``
        (``unet.pt`` and the specialists of :data:`TASK_WEIGHTS`).

        ``task_weights``: ``{task: checkpoint path}``, specialists for those tasks' frames (they
        replace the shipped ones; a path of ``None`` drops a shipped specialist). With ``path``
        given, no shipped specialist is loaded unless named here. ``labels``: ``"zoom"`` adds the
        shipped nets trained on virtual zoom-in labels (:data:`STYLE_WEIGHTS`) as specialists.
        """
        from cpp_mujoco.affordance.train import load_checkpoint

        styled = style_weights(labels)

        def strip(ckpt):
            return {k: v for k, v in ckpt.items() if k != "state_dict"}

        if path is None:
            ref = resources.files("cpp_mujoco.affordance").joinpath(WEIGHTS)
            with ref.open("rb") as f:
                model, ckpt = load_checkpoint(f)
            pkg = resources.files("cpp_mujoco.affordance")
            # a specialist missing from the install falls back to unet.pt for its task
            specs = {t: ("package", w) for t, w in TASK_WEIGHTS.items() if pkg.joinpath(w).is_file()}
            specs.update({t: ("package", w) for t, w in styled.items()})
        else:
            if styled:
                raise ValueError("labels selects shipped nets; with a path, pass task_weights instead")
            model, ckpt = load_checkpoint(Path(path))
            specs = {}
        for t, w in (task_weights or {}).items():
            specs[TASKS[task_index(t) if isinstance(t, str) else int(t)]] = None if w is None else ("path", w)
        task_models, task_ckpts = {}, {}
        for t, spec in specs.items():
            if spec is None:
                continue
            kind, w = spec
            if kind == "package":
                with resources.files("cpp_mujoco.affordance").joinpath(w).open("rb") as f:
                    task_models[t], c = load_checkpoint(f)
            else:
                task_models[t], c = load_checkpoint(Path(w))
            task_ckpts[t] = {"weights": w if kind == "path" else f"package: cpp_mujoco/affordance/{w}",
                             **strip(c)}
        return cls(model, "unet", device, strip(ckpt), task_models, task_ckpts)

    @classmethod
    def oracle(cls) -> "AffordancePredictor":
        return cls(None, "oracle")

    @torch.inference_mode()
    def predict(self, rgb_batch: np.ndarray, task_ids, envs=None) -> np.ndarray:
        """Maps ``(B, H, W)`` float32 in [0, 1] for frames ``(B, H, W, 3)`` uint8 (or one ``(H, W, 3)``,
        treated as a batch of 1). Oracle mode needs ``envs`` (one env per frame, or a vector env's
        sub-envs) whose *current* frames these are, and ignores ``rgb_batch``'s pixels."""
        rgb = np.asarray(rgb_batch)
        if rgb.ndim == 3:
            rgb = rgb[None]
        b = rgb.shape[0]
        _task_array(task_ids, b)  # validate in both modes
        if self.mode == "oracle":
            if envs is None:
                raise ValueError("oracle mode needs the envs: predict(rgb, task_ids, envs=[env, ...])")
            envs = list(envs) if isinstance(envs, (list, tuple)) else [envs]
            if len(envs) != b:
                raise ValueError(f"{len(envs)} envs for a batch of {b}")
            return np.stack([e.unwrapped.affordance_label() for e in envs]).astype(np.float32)
        tids = _task_array(task_ids, b)
        ids = torch.from_numpy(tids).to(self.device)
        x = torch.from_numpy(np.ascontiguousarray(rgb)).to(self.device)
        x = x.permute(0, 3, 1, 2).float().div_(255.0)
        special = [t for t in np.unique(tids) if int(t) in self.task_models]
        if not special:
            return self.model(x, ids).float().cpu().numpy()
        out = np.empty((b, *rgb.shape[1:3]), np.float32)
        rest = ~np.isin(tids, special)
        if rest.any():
            sel = torch.from_numpy(np.flatnonzero(rest)).to(self.device)
            out[rest] = self.model(x[sel], ids[sel]).float().cpu().numpy()
        for t in special:
            m = tids == t
            sel = torch.from_numpy(np.flatnonzero(m)).to(self.device)
            out[m] = self.task_models[int(t)](x[sel], ids[sel]).float().cpu().numpy()
        return out

    __call__ = predict

    def predict_zoomed(self, zoomed_rgb: np.ndarray, task_ids, current_maps: np.ndarray | None = None,
                       windows: list[ZoomWindow] | None = None) -> np.ndarray:
        """M'_t for zoomed frames. U-Net mode: the net on ``zoomed_rgb`` (B, H, W, 3). Oracle mode:
        ``current_maps`` (B, H, W) (the oracle maps of the unzoomed frames) cropped to ``windows`` and
        resized bilinearly, since a virtual zoom has no simulator state to render a label from."""
        if self.mode == "unet":
            return self.predict(zoomed_rgb, task_ids)
        if current_maps is None or windows is None:
            raise ValueError("oracle mode needs current_maps and windows for zoomed frames")
        return np.stack([crop_resize(np.asarray(m, np.float32), w) for m, w in zip(current_maps, windows)])
