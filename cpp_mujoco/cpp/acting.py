"""CPP's cognition step as part of the agent's acting step: `Cognition`, the CPP agent's
conditioner (`cpp_mujoco.agent.conditioner`), one per batch of envs over one `CognitionBatch`.

`Agent.policy` at step t, for all envs of the batch:

  settle(step)      as step t arrives (the training loop calls it before it evaluates, logs or
                    checkpoints; `begin` calls it if nothing did):
                    * commits step t-1 with a_{t-1} (= step t's "action"; Eq. 7). An episode's last
                      step is committed with a zero action vector: the env reset instead of acting;
                    * resets the envs whose episode starts;
  begin(step)       before the networks:
                    * hands the networks the latest output, φ_{t-1} and c_{t-1}: wm_cond = φ
                      (Eq. 11), ac_cond = [φ, c] (Eq. 14); at an episode's first step the reset
                      phase (explore; approach for cpp_no_pacc) and c = 0. So the policy at t acts on
                      the phase and context computed from o_{t-1}, all of it known at t;
                    * Eq. 12's decision j_t = [max M_t > θ] with the peak near the centre, on the
                      step's U-Net maps M_t (step[MAPS_KEY]) with the latest θ (θ_{t-1}; at an
                      episode's first step θ_base of the reset phase).
                    Returns the step's record (`fields`):
                      wm_cond (3,)  ac_cond (3 + C,)   C = context_dim(A) = 2 A + 8
                      phase ()      index of φ (0 explore, 1 approach, 2 complete)
                      theta ()      the θ of the step's jump decision and of imagination from it
                      uncertainty () U_{t-1} (Eq. 24)
                      entropy_scale () w_explore(φ)/0.5 (Eq. 2), read per imagination start
                      cpp_jump ()   j_t, which the affordance observer's zoom and labels follow
  end(step, info)   after the networks: observes step t (`CognitionBatch.observe`) with the
                    policy's embedding e_t, r_t, s_t, r̂_t, ε_o = RMSE(o_t, ô_t) on [0, 1] pixels and
                    M_t. Returns φ_t, U_t, θ_t (computed from o_t) and j_t for inspection (the
                    viewer's probe keys "phase", "U", "theta", "jump").

Prefill steps (`Agent.random_step`) begin but are not observed: they enter no memory.

The training run's `Cognition` is the agent's (`Agent.conditioner`) and is checkpointed with it
(the whole cognitive state: memories, τ, phases, regulators, feature mean, the uncommitted step,
and the latest output). Evaluation acts with `fork(n)`s: a CognitionBatch of their own started
from the run's feature statistics and episodic memory (`CognitionBatch.for_evaluation`), the
same step sequence, nothing flowing back.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.cpp.memory import context_dim, observation_rmse
from cpp_mujoco.cpp.regulator import jump_flag
from cpp_mujoco.cpp.stack import CognitionBatch, CognitionConfig
from cpp_mujoco.ls_imagine.observer import MAPS_KEY

PHASE_DIM = 3  # explore / approach / complete (Eq. 16)
THETA_KEY = "theta"  # the record's θ (viewer, diagnostics)
JUMP_KEY = "cpp_jump"  # the record's Eq. 12 decision
# The latest cognition output handed to the policy (and checkpointed as "last").
OUTPUT_KEYS = ("phase_onehot", "context", "theta", "uncertainty", "entropy_scale")


class Cognition:
    """The cognition stack of a batch of `num_envs` envs as the CPP policy's conditioner."""

    def __init__(self, cfg: CognitionConfig | None, num_envs: int, feature_dim: int, action_dim: int,
                 image_key: str = "rgb", batch: CognitionBatch | None = None):
        self.cfg = cfg or CognitionConfig()
        self.num_envs, self.action_dim, self.image_key = int(num_envs), int(action_dim), image_key
        self.cog = batch if batch is not None else CognitionBatch(self.cfg, num_envs, feature_dim, action_dim)
        self.context_dim = context_dim(action_dim)
        self.inputs = ("action", "reward", image_key, MAPS_KEY)
        f32 = np.float32
        self.fields = {"wm_cond": ((PHASE_DIM,), f32), "ac_cond": ((PHASE_DIM + self.context_dim,), f32),
                       **{k: ((), f32) for k in ("phase", THETA_KEY, "uncertainty", "entropy_scale", JUMP_KEY)}}
        self.last = self._initial_output()   # the latest output: what the next step is handed
        self.observed = False   # an observed, uncommitted step is pending in self.cog
        self.settled = False    # the current step's commit and resets are done (`settle`)
        self.stored = 0         # steps that entered the episodic memory so far (a counter for logging)
        self._score: np.ndarray | None = None
        self._maps: np.ndarray | None = None

    def _initial_output(self) -> dict[str, np.ndarray]:
        """The output before any step was observed: reset phases, c = 0, θ before any UMPR update."""
        f32, phases = np.float32, self.cog.phase
        return {"phase_onehot": np.stack([p.one_hot() for p in phases]).astype(f32),
                "context": np.zeros((self.num_envs, self.context_dim), f32),
                "theta": np.array([p.theta_base for p in phases], f32),
                "uncertainty": np.zeros(self.num_envs, f32),
                "entropy_scale": np.array([p.entropy_scale for p in phases], f32)}

    # -- the acting step ----------------------------------------------------------------------
    def settle(self, step: dict[str, np.ndarray]) -> None:
        if self.settled:
            return
        first = np.asarray(step["is_first"], bool)
        if self.observed:   # Eq. 7: step t-1 with a_{t-1}
            actions = np.eye(self.action_dim, dtype=np.float32)[np.asarray(step["action"]).astype(np.int64)]
            actions[first] = 0.0
            self.stored += int(self.cog.commit(actions).sum())
            self.observed = False
        if first.any():
            self.cog.reset([int(i) for i in np.flatnonzero(first)])
        self.settled = True

    def begin(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self.settle(step)
        self.settled = False   # the next step settles anew
        first = np.asarray(step["is_first"], bool)
        last = self.last
        onehot, context = last["phase_onehot"].copy(), last["context"].copy()
        theta, scale = last["theta"].copy(), last["entropy_scale"].copy()
        for i in np.flatnonzero(first):
            phase = self.cog.phase[i]
            onehot[i], context[i], scale[i], theta[i] = phase.one_hot(), 0.0, phase.entropy_scale, phase.theta_base
        self._maps = np.asarray(step[MAPS_KEY])
        self._score = np.asarray(affordance_score(self._maps), np.float64).reshape(self.num_envs)
        tol = self.cfg.regulator.center_tolerance
        jump = np.array([jump_flag(self._maps[i], float(theta[i]), tol) for i in range(self.num_envs)], bool)
        return {"wm_cond": onehot, "ac_cond": np.concatenate([onehot, context], 1),
                "phase": onehot.argmax(1).astype(np.float32), THETA_KEY: theta,
                "uncertainty": last["uncertainty"].copy(), "entropy_scale": scale.astype(np.float32),
                JUMP_KEY: jump.astype(np.float32)}

    def prefetch(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.cog.prefetch(np.asarray(info["embed"]))   # cosines with the run's memory, batched

    def end(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        pred = info["prior_recon"][self.image_key]
        eps_o = observation_rmse(np.asarray(step[self.image_key]), pred, batch=True)   # ε_o on [0, 1] pixels (Eq. 9)
        out = self.cog.observe(np.asarray(info["embed"]), np.asarray(step["reward"]), self._score,
                               np.asarray(info["prior_reward"]), eps_o, self._maps)
        self.last = {k: getattr(out, k).astype(np.float32) for k in OUTPUT_KEYS}
        self.observed = True
        return {"phase": out.phase.copy(), "U": self.last["uncertainty"].copy(), "theta": self.last["theta"].copy(),
                "jump": info["record"][JUMP_KEY] > 0}

    # -- evaluation and checkpoints -----------------------------------------------------------
    def fork(self, num_envs: int) -> "Cognition":
        return Cognition(self.cfg, num_envs, self.cog.feature_dim, self.action_dim, self.image_key,
                         batch=self.cog.for_evaluation(num_envs))

    def state_dict(self) -> dict[str, Any]:
        # `settled` is not kept: a resumed run starts every env's episode, which its first step settles.
        return {"cognition": self.cog.state_dict(), "observed": self.observed,
                "last": {k: v.copy() for k, v in self.last.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        last = {k: np.asarray(state["last"][k], np.float32).copy() for k in OUTPUT_KEYS}
        self.cog.load_state_dict(state["cognition"])
        self.observed, self.last = bool(state["observed"]), last
