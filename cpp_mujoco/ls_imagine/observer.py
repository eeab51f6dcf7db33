"""The affordance side of LS-Imagine as a training-loop observer (docs/design.md "LS-Imagine layer").

`AffordanceObserver` wraps one `AffordancePipeline` (U-Net maps, score, gated intrinsic reward,
zoom, one `JumpLabeler` per env) and turns its output into replay fields:

  affordance        uint8 (H, W, 1)  round(255 M_t), also a policy key (the agent's 4th channel)
  zoom_rgb          uint8 (H, W, 3)  o'_t, zeros where no zoom was taken
  zoom_affordance   uint8 (H, W, 1)  round(255 M'_t), zeros where no zoom
  intrinsic         float32          intrinsic reward on arriving at o_t (0 on an episode's first step)
  zoom_intrinsic    float32          the zoomed frame's intrinsic reward (LS-Imagine's
                                     intrinsic_on_zoomed; 0 where not zoom_mask and on a first step)
  jump              float32          jump label j_t (known when the step is stored)
  jump_mask         float32          1: every stored step's jump label is valid
  zoom_mask         float32          1 where the zoom passed the gate (LS-Imagine's is_zoomed): the
                                     long-term branch trains on these rows
  delta             float32          Δ_t, 0 until resolved
  long_return       float32          G_t, 0 until resolved
  long_mask         float32          1 only at zoomed steps whose (Δ, G) resolved by reaching the
                                     zoomed score (LS-Imagine's is_calculated); stays 0 for labels
                                     that expired unreached after max_steps (capped), labels still
                                     pending when their episode ended, and unzoomed steps

Resolution: a zoomed step's (Δ, G) resolve at a later push of the same env; the observer remembers
the flat replay index of every pending label (from `on_added`) and writes the labels back with
`replay.set` at the next `on_added`. At an episode boundary (the next step is_first) the env's
pending labels are flushed (their long_mask stays 0) and its intrinsic best is reset.

With `labels=False` (the dreamerv3 variant with the intrinsic reward) only "intrinsic" is stored
and no observation key is added; the pipeline still runs (the intrinsic reward needs the maps).

Evaluation uses `evaluator(n)`, an `AffordanceEval`: only the policy's affordance channel is
computed, statelessly; the training pipeline's state is not touched.

Caveat: a label whose step was overwritten in the replay ring before it resolved (capacity less
than ~max_steps steps per env) would be written onto the newer step; the run's replay capacity is
far above the 64-step cap.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from cpp_mujoco.affordance.score import INTRINSIC_SCALE, SIGMA_FRAC, IntrinsicReward
from cpp_mujoco.core.interfaces import Observer
from cpp_mujoco.ls_imagine.jump_labels import discounted_mean

# A step's U-Net maps M_t (B, H, W) float32 in [0, 1], computed once per step before the policy (by
# `on_step`; in evaluation once for a batch of per-episode evaluators, `AffordanceEval.batch_inputs`).
# Not a replay field: the replay keeps round(255 M_t), "affordance".
MAPS_KEY = "affordance_maps"
LABEL_FIELDS = ("intrinsic", "zoom_intrinsic", "jump", "jump_mask", "zoom_mask", "delta", "long_return",
                "long_mask")


def to_channel(maps: np.ndarray) -> np.ndarray:
    """(B, H, W) float in [0, 1] -> (B, H, W, 1) uint8, round(255 M)."""
    return np.round(np.clip(maps, 0.0, 1.0) * 255.0).astype(np.uint8)[..., None]


class AffordanceObserver(Observer):
    def __init__(self, task: str, num_envs: int, image_shape: tuple[int, int, int], predictor=None,
                 gamma: float = 0.997, max_steps: int = 64, labels: bool = True, image_key: str = "rgb",
                 intrinsic_scale: float = INTRINSIC_SCALE, intrinsic_reward: str = "gated",
                 intrinsic_sigma: float = SIGMA_FRAC, zoomed_std: float | None = 2.0, gate_spread: str = "score"):
        from cpp_mujoco.affordance import task_index
        from cpp_mujoco.affordance.predictor import AffordancePredictor
        from cpp_mujoco.ls_imagine.pipeline import AffordancePipeline

        self.task = task.split("/")[-1]
        task_index(self.task)  # validate
        self.num_envs = num_envs
        self.labels = labels
        self.image_key = image_key
        self.predictor = predictor if predictor is not None else AffordancePredictor.load()
        self.pipe = AffordancePipeline(self.predictor, self.task, num_envs=num_envs, gamma=gamma,
                                       max_steps=max_steps, intrinsic_scale=intrinsic_scale,
                                       intrinsic_reward=intrinsic_reward, intrinsic_sigma=intrinsic_sigma,
                                       zoomed_std=zoomed_std, gate_spread=gate_spread)
        h, w = image_shape[:2]
        self.channel_shape = (h, w, 1)
        f32 = np.float32
        if labels:
            self.fields = {"affordance": ((h, w, 1), np.uint8), "zoom_rgb": ((h, w, 3), np.uint8),
                           "zoom_affordance": ((h, w, 1), np.uint8),
                           **{k: ((), f32) for k in LABEL_FIELDS}}
            self.policy_keys = ("affordance",)
        else:
            self.fields = {"intrinsic": ((), f32)}
            self.policy_keys = ()
        # Per env: labeler index -> flat replay index of pending labels; resolved labels to write.
        self._where: list[dict[int, int]] = [{} for _ in range(num_envs)]
        self._current = np.zeros(num_envs, np.int64)   # labeler index of the step being stored
        self._zoomed = np.zeros(num_envs, bool)
        self._writes: list[tuple[int, int, int, float, bool]] = []  # (env, labeler index, delta, G, capped)
        self._stats = {"steps": 0, "jumps": 0, "zooms": 0, "zoomed": 0, "resolved": 0, "capped": 0, "unresolved": 0,
                       "delta_sum": 0.0, "intrinsic_sum": 0.0}

    def obs_spaces(self) -> dict[str, gym.Space]:
        if not self.labels:
            return {}
        return {"affordance": gym.spaces.Box(0, 255, self.channel_shape, np.uint8)}

    # -- per step -----------------------------------------------------------------------------
    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        """Before the policy: the U-Net maps M_t (MAPS_KEY, for the step's other consumers: CPP's
        cognition, this observer's `on_policy`) and, with labels, the policy's affordance channel."""
        maps = np.asarray(self.predictor.predict(np.asarray(step[self.image_key]), self.task))
        out = {MAPS_KEY: maps}
        if self.labels:
            out["affordance"] = to_channel(maps)
        return out

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                  decisions: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """After the policy: the rest of the step's fields from its maps; `decisions` (N,) bool: an
        outside jump decision per env as `AffordancePipeline.step` takes it (CPP's Eq. 12,
        which its acting step records)."""
        rgb = np.asarray(step[self.image_key])
        first = np.asarray(step["is_first"], bool)
        for i in np.flatnonzero(first):
            self._end_episode(int(i))
        out = self.pipe.step(rgb, np.asarray(step["reward"], np.float64), maps=np.asarray(step[MAPS_KEY]),
                             decisions=decisions)
        intrinsic = np.where(first, 0.0, out.intrinsic).astype(np.float32)
        self._current = out.index.copy()
        n = self.num_envs
        s = self._stats
        s["steps"] += n
        s["jumps"] += int(out.jump.sum())
        s["zooms"] += int(out.zoom.sum())
        s["zoomed"] += int(out.is_zoomed.sum())
        s["intrinsic_sum"] += float(intrinsic.sum())
        for i, resolved in enumerate(out.resolved):
            for r in resolved:
                self._writes.append((i, int(r.index), int(r.delta), float(r.G), bool(r.capped)))
                if r.capped:
                    s["capped"] += 1
                else:
                    s["resolved"] += 1
                    s["delta_sum"] += r.delta
        if not self.labels:
            return {"intrinsic": intrinsic}
        self._zoomed = out.is_zoomed.copy()
        return {"zoom_rgb": out.zoomed_rgb.astype(np.uint8),
                "zoom_affordance": np.where(out.zoom[:, None, None, None], to_channel(out.zoomed_maps), 0
                                            ).astype(np.uint8),
                "intrinsic": intrinsic, "zoom_intrinsic": np.where(first, 0.0, out.zoom_intrinsic).astype(np.float32),
                "jump": out.jump.astype(np.float32), "jump_mask": np.ones(n, np.float32),
                "zoom_mask": out.is_zoomed.astype(np.float32), "delta": np.zeros(n, np.float32),
                "long_return": np.zeros(n, np.float32), "long_mask": np.zeros(n, np.float32)}

    def evaluator(self, num_envs: int) -> "AffordanceEval":
        return AffordanceEval(self)

    def _end_episode(self, i: int) -> None:
        leftover = self.pipe.end_episode(i)
        self._stats["unresolved"] += len(leftover)
        self._where[i].clear()   # their long_mask stays 0 in replay

    def on_added(self, index: np.ndarray, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                 replay) -> None:
        if not self.labels:
            return
        for i in np.flatnonzero(self._zoomed):
            self._where[i][int(self._current[i])] = int(index[i])
        for env, j, delta, g, capped in self._writes:
            flat = self._where[env].pop(j, None)
            if flat is None or capped:   # an expired label keeps long_mask 0
                continue
            replay.set("delta", flat, np.float32(delta))
            replay.set("long_return", flat, np.float32(g))
            replay.set("long_mask", flat, np.float32(1.0))
        self._writes = []

    # -- a warm start's replay ------------------------------------------------------------------
    def relabel(self, replay, source) -> None:
        """Rewrite the loaded replay's intrinsic rewards (of the frames and of the zoomed frames), and
        the long-term returns G built on them,
        with this run's intrinsic reward when the run the replay came from (config ``source``)
        (its TrainConfig) computed it differently; from the stored affordance maps (rounded to 1/255, as the policy
        reads them). Jump decisions and Delta do not depend on it and are kept. A stream whose
        oldest step is mid-episode (a wrapped ring) is relabelled as if that episode began there."""
        p = self.pipe
        mine = {"intrinsic_reward": p.intrinsic.kind, "intrinsic_scale": p.intrinsic.scale,
                "intrinsic_sigma": p.intrinsic_sigma}
        theirs = source.ls_imagine
        if theirs is None:
            raise ValueError("the replay comes from a run without LS-Imagine's intrinsic reward")
        changed = {k: (getattr(theirs, k), v) for k, v in mine.items() if getattr(theirs, k) != v}
        if not changed:
            return
        if not self.labels:
            raise ValueError(f"the replay's intrinsic reward differs from this run's ({changed}, saved vs now) "
                             f"and it holds no affordance maps to recompute it from")
        gamma, chunk = p.intrinsic.gamma, 2048
        for env in range(replay.num_envs):
            pos = replay.stream(env)
            first = replay.data["is_first"][env, pos].copy()
            first[:1] = True   # a wrapped ring's oldest step may be mid-episode: start one there
            zoomed = replay.data["zoom_mask"][env, pos] > 0
            score, zoom_score = np.zeros(len(pos)), np.zeros(len(pos))
            for key, out, rows in (("affordance", score, slice(None)), ("zoom_affordance", zoom_score, zoomed)):
                stored = replay.data[key][env, pos[rows], ..., 0]
                values = np.zeros(len(stored))
                for i in range(0, len(stored), chunk):   # in chunks: a float64 copy of 50k maps is 1.6 GB
                    values[i:i + chunk] = p.intrinsic_score(stored[i:i + chunk] / 255.0)
                out[rows] = values
            live = IntrinsicReward(1, scale=p.intrinsic.scale, kind=p.intrinsic.kind, gamma=gamma)
            rewards, zoom_rewards = live.stream(score[None], first[None], zoom_score[None], zoomed[None])
            intrinsic = np.where(first, 0.0, rewards[0]).astype(np.float32)
            replay.data["intrinsic"][env, pos] = intrinsic
            replay.data["zoom_intrinsic"][env, pos] = np.where(first, 0.0, zoom_rewards[0]).astype(np.float32)
            u = replay.data["reward"][env, pos].astype(np.float64) + intrinsic
            delta = replay.data["delta"][env, pos]
            for j in np.flatnonzero(replay.data["long_mask"][env, pos] > 0):
                replay.data["long_return"][env, pos[j]] = discounted_mean(u[j + 1:j + int(delta[j])], gamma)

    # -- logging and checkpoints --------------------------------------------------------------
    def metrics(self) -> dict[str, float]:
        s = self._stats
        steps = max(s["steps"], 1)
        out = {"affordance/intrinsic_mean": s["intrinsic_sum"] / steps}
        if self.labels:
            out.update({"affordance/jump_frac": s["jumps"] / steps, "affordance/zoom_frac": s["zooms"] / steps,
                        "affordance/zoomed_frac": s["zoomed"] / steps,
                        "affordance/resolved": float(s["resolved"]), "affordance/capped": float(s["capped"]),
                        "affordance/unresolved": float(s["unresolved"]),
                        "affordance/delta_mean": s["delta_sum"] / max(s["resolved"], 1)})
        for k in s:
            s[k] = 0 if isinstance(s[k], int) else 0.0
        return out

    def state_dict(self) -> dict[str, Any]:
        # Pending labels are not kept: a resumed run restarts every env's episode (is_first).
        return {"labelers": [lab.state_dict() for lab in self.pipe.labelers],
                "intrinsic": self.pipe.intrinsic.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for lab, s in zip(self.pipe.labelers, state.get("labelers", [])):
            lab.load_state_dict(s)
        if "intrinsic" in state:
            self.pipe.intrinsic.load_state_dict(state["intrinsic"])


class AffordanceEval(Observer):
    """AffordanceObserver's evaluation side: the affordance channel the policy reads (with labels,
    i.e. for ls_imagine / cpp), computed by the run's predictor; no labels, no training state.
    Batched per-episode evaluators (`training.episodes.PerEpisode`) run the U-Net once per step on
    all rows (`batch_inputs`) and read their row's maps from the step (MAPS_KEY); an evaluator
    called on its own predicts its step's maps itself (`step_maps`)."""

    def __init__(self, train: AffordanceObserver):
        self.predictor, self.task, self.image_key = train.predictor, train.task, train.image_key
        self.policy_keys = train.policy_keys   # ("affordance",) with labels, () for dreamerv3

    def maps(self, rgb: np.ndarray) -> np.ndarray:
        return np.asarray(self.predictor.predict(rgb, self.task))

    def step_maps(self, step: dict[str, np.ndarray]) -> np.ndarray:
        """The maps of the step's frames: those `batch_inputs` computed for the batch, else the
        U-Net on the step's own frames."""
        if MAPS_KEY in step:
            return np.asarray(step[MAPS_KEY])
        return self.maps(np.asarray(step[self.image_key]))

    def channel(self, maps: np.ndarray) -> dict[str, np.ndarray]:
        return {k: to_channel(maps) for k in self.policy_keys}

    def batch_inputs(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        # dreamerv3's evaluation needs no map (the intrinsic reward is not used when acting)
        return {MAPS_KEY: self.maps(np.asarray(step[self.image_key]))} if self.policy_keys else {}

    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        if not self.policy_keys:
            return {}
        maps = self.step_maps(step)
        return {MAPS_KEY: maps, **self.channel(maps)}   # the maps too: CPP's acting step reads them
