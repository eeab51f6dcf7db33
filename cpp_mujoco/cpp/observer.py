"""The CPP cognition stack (PACC, DMIS, UMPR; `cpp_mujoco.cpp`) as a training-loop observer.

`CognitionObserver` composes the LS-Imagine `AffordanceObserver` (maps, score s_t, zoom, intrinsic
reward, jump labels; all its fields and its "affordance" policy key are kept) with one
`CognitionBatch` for the run's envs, and adds:

  policy keys   wm_cond (3,)          φ one-hot (Eq. 11)
                ac_cond (3 + C,)      [φ, c] (Eq. 14), C = context_dim(A) = 2 A + 8
  replay only   phase () float32      index of φ (0 explore, 1 approach, 2 complete)
                theta ()              θ_t of UMPR (Eqs. 23-28), the jump threshold of Eq. 12
                uncertainty ()        U_t (Eq. 24)
                entropy_scale ()      w_explore(φ)/0.5 (Eq. 2), read by the CPP agent per imagination start
                cpp_jump ()           the Eq. 12 decision used for zoom/labels at this step

Timing. The loop calls `on_step(t)` (observers) -> `agent.policy(t)` -> `on_added(t, agent_info)`.
Cognition needs the policy's embedding and prior predictions of step t (info["embed"],
info["prior_recon"], info["prior_reward"]), which exist only after the policy call, so:

  * `on_added(t)` runs `cog.observe` for step t (embedding e_t, r_t, s_t, r̂_t,
    ε_o = RMSE(o_t, ô_t) on [0, 1] pixels, M_t);
  * `on_step(t+1)` commits step t with a_t (= step t+1's stored "action"), resets envs that start
    a new episode, and hands the policy at t+1 the cognition output of step t: φ_t, c_t.
    So the policy at t acts on the phase/context computed from o_{t-1} (one step of lag; all of
    it known at t). At an episode's first step the policy gets the reset phase and c = 0.
  * The jump decision for step t is Eq. 12 on M_t with the latest θ (θ_{t-1}; at an episode's
    first step θ_base of the reset phase), the θ stored with step t. The maps and the decisions go
    to the affordance observer as arguments (`AffordanceObserver.on_step(maps=, decisions=)`), so
    the U-Net runs once; a zoom becomes a label when its gain beats the spread the affordance
    observer was built with, which must be `regulator.jump_gate_spread`'s (default: 2 std of the
    one-step score change; docs/decisions.md "CPP's jump labels on every task").
  * Prefill steps (no policy info) do not enter the cognition stack.

Evaluation (`evaluator(n)`, a `CognitionEval`): the eval envs get a CognitionBatch of their own,
started from a copy of the run's feature statistics and episodic memory (`for_evaluation`), and
the same step sequence as in training, so the policy is evaluated with φ_t and c_t as it was
trained; nothing flows back into the run's cognitive state.

Training metrics (`metrics()`, one window per log row, reset after each): the affordance
observer's, and under cpp/: jump_frac (Eq. 12 decisions per step), stored / memory_size / tau
(DMIS's episodic memory of env 0), theta_mean (the latest θ), phase_explore / _approach /
_complete (the share of steps handed each φ); where the env reports `info["phase_gt"]`, also
phase_gt_explore / _approach / _complete (the ground-truth shares) and phase_agreement (the share
of observed steps whose φ_t, computed from o_t in `on_added`, names o_t's phase_gt; prefill steps
are not observed and not counted); theta_q10 / _q50 / _q90, the quantiles of the θ_t stored with
the window's steps (Eqs. 23-28).

Checkpoints: `state_dict()` holds the affordance observer's state and the whole cognitive state
(`CognitionBatch.state_dict()`: episodic and working memories, τ, phases, regulators, feature
mean, the uncommitted step) plus the last output handed to the policy.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from cpp_mujoco.affordance.score import affordance_score
from cpp_mujoco.core.interfaces import Observer
from cpp_mujoco.cpp import CognitionBatch, CognitionConfig
from cpp_mujoco.cpp.conditioning import THETA_KEY
from cpp_mujoco.cpp.memory import context_dim, observation_rmse
from cpp_mujoco.cpp.regulator import jump_flag
from cpp_mujoco.envs.spec import PHASES
from cpp_mujoco.ls_imagine.observer import MAPS_KEY

PHASE_DIM = 3
COG_FIELDS = ("phase", THETA_KEY, "uncertainty", "entropy_scale", "cpp_jump")
# The latest cognition output handed to the policy (and checkpointed as "last").
OUTPUT_KEYS = ("phase_onehot", "context", "theta", "uncertainty", "entropy_scale")
THETA_QUANTILES = (10, 50, 90)   # the θ_t percentiles of each metrics window


def _phase_index(info: dict[str, Any], n: int) -> np.ndarray | None:
    """Per env, the index in PHASES of the vector info's phase_gt (-1 where an env reported none);
    None where the envs report no phase (dm_control tasks)."""
    if "phase_gt" not in info:
        return None
    names, reported = info["phase_gt"], info.get("_phase_gt", np.ones(n, bool))
    return np.array([PHASES.index(names[i]) if reported[i] and names[i] in PHASES else -1 for i in range(n)])


def _window_stats() -> dict[str, Any]:
    return {"steps": 0, "jumps": 0, "stored": 0, "phase_sum": np.zeros(PHASE_DIM), "observed": 0,
            "agree": 0, "gt_sum": np.zeros(PHASE_DIM), "thetas": []}


def _begin_step(cog: CognitionBatch, observed: bool, step: dict[str, np.ndarray]) -> np.ndarray | None:
    """Commit the observed step t-1 with a_{t-1} (= this step's "action"; Eq. 7) and reset the envs
    that start an episode. An episode's last step is committed with a zero action vector: the env
    reset instead of acting, and the driver's "action" on a first step is a placeholder 0.
    Returns which committed steps entered the episodic memory."""
    first = np.asarray(step["is_first"], bool)
    stored = None
    if observed:
        actions = np.eye(cog.action_dim, dtype=np.float32)[np.asarray(step["action"]).astype(np.int64)]
        actions[first] = 0.0
        stored = cog.commit(actions)
    if first.any():
        cog.reset([int(i) for i in np.flatnonzero(first)])
    return stored


def _handed(cog: CognitionBatch, last: dict[str, np.ndarray], first: np.ndarray) -> dict[str, np.ndarray]:
    """What this step gets: the latest cognition output, or for an env starting an episode the
    reset phase (explore; approach for cpp_no_pacc), c = 0 and θ = θ_base of that phase (the
    threshold of the step's jump decision and of imagination from it)."""
    onehot, context, scale = last["phase_onehot"].copy(), last["context"].copy(), last["entropy_scale"].copy()
    theta = last["theta"].copy()
    for i in np.flatnonzero(first):
        onehot[i], context[i], scale[i] = cog.phase[i].one_hot(), 0.0, cog.phase[i].entropy_scale
        theta[i] = cog.phase[i].theta_base
    return {"wm_cond": onehot, "ac_cond": np.concatenate([onehot, context], 1), "entropy_scale": scale,
            THETA_KEY: theta}


def _initial_output(cog: CognitionBatch, context_dim: int) -> dict[str, np.ndarray]:
    """The output before any step was observed: reset phases, c = 0, θ before any UMPR update."""
    f32 = np.float32
    return {"phase_onehot": np.stack([p.one_hot() for p in cog.phase]).astype(f32),
            "context": np.zeros((cog.num_envs, context_dim), f32),
            "theta": np.array([p.theta_base for p in cog.phase], f32),
            "uncertainty": np.zeros(cog.num_envs, f32),
            "entropy_scale": np.array([p.entropy_scale for p in cog.phase], f32)}


def _observe(cog: CognitionBatch, step: dict[str, np.ndarray], agent_info: dict[str, Any], maps: np.ndarray,
             score: np.ndarray, image_key: str) -> dict[str, np.ndarray]:
    """cog.observe for step t with the policy's embedding and prior predictions; returns the new
    latest output (float32 arrays)."""
    pred = agent_info["prior_recon"][image_key]
    eps_o = observation_rmse(np.asarray(step[image_key]), pred, batch=True)   # ε_o on [0, 1] pixels (Eq. 9)
    out = cog.observe(np.asarray(agent_info["embed"]), np.asarray(step["reward"]), score,
                      np.asarray(agent_info["prior_reward"]), eps_o, maps)
    return {k: getattr(out, k).astype(np.float32) for k in OUTPUT_KEYS}


class CognitionObserver(Observer):
    def __init__(self, affordance, num_envs: int, embed_dim: int, action_dim: int,
                 cfg: CognitionConfig | None = None, image_key: str = "rgb"):
        self.aff = affordance
        self.num_envs, self.image_key = int(num_envs), image_key
        self.cfg = cfg or CognitionConfig()
        self.cog = CognitionBatch(self.cfg, num_envs, embed_dim, action_dim)
        self.context_dim = context_dim(action_dim)
        if affordance.pipe.gate_spread != self.cfg.regulator.jump_gate_spread:   # the gate Eq. 12's zooms pass
            raise ValueError(f"the affordance observer gates zooms on the {affordance.pipe.gate_spread!r} spread; "
                             f"cpp.regulator.jump_gate_spread is {self.cfg.regulator.jump_gate_spread!r}")
        f32 = np.float32
        self.fields = {**self.aff.fields, "wm_cond": ((PHASE_DIM,), f32),
                       "ac_cond": ((PHASE_DIM + self.context_dim,), f32),
                       **{k: ((), f32) for k in COG_FIELDS}}
        self.policy_keys = tuple(self.aff.policy_keys) + ("wm_cond", "ac_cond")
        self._last = _initial_output(self.cog, self.context_dim)   # the latest output handed to the policy
        self._maps: np.ndarray | None = None
        self._score: np.ndarray | None = None
        self._observed = False   # an observed, uncommitted step is pending in self.cog
        self._phase_gt: np.ndarray | None = None   # this step's phase_gt indices, for the agreement rate
        self._stats = _window_stats()

    def obs_spaces(self) -> dict[str, gym.Space]:
        return self.aff.obs_spaces()   # wm_cond / ac_cond are conditioning, not observations

    # -- per step -----------------------------------------------------------------------------
    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        rgb = np.asarray(step[self.image_key])
        n = rgb.shape[0]
        first = np.asarray(step["is_first"], bool)
        stored = _begin_step(self.cog, self._observed, step)
        if stored is not None:
            self._stats["stored"] += int(stored.sum())
        self._observed = False
        handed = _handed(self.cog, self._last, first)
        # Eq. 12: j_t = [max M_t > θ] with the peak near the centre, θ from UMPR's latest update.
        maps = np.asarray(self.aff.predictor.predict(rgb, self.aff.task))
        tol = self.cfg.regulator.center_tolerance
        decision = np.array([jump_flag(maps[i], float(handed[THETA_KEY][i]), tol) for i in range(n)], bool)
        out = self.aff.on_step(step, info, maps=maps, decisions=decision)
        self._maps, self._score = maps, np.asarray(affordance_score(maps), np.float64).reshape(n)
        s = self._stats
        s["steps"] += n
        s["jumps"] += int(decision.sum())
        s["phase_sum"] += handed["wm_cond"].sum(0)
        s["thetas"].append(np.asarray(handed[THETA_KEY], np.float64).copy())
        self._phase_gt = _phase_index(info, n)
        out.update({"wm_cond": handed["wm_cond"], "ac_cond": handed["ac_cond"],
                    "phase": handed["wm_cond"].argmax(1).astype(np.float32), THETA_KEY: handed[THETA_KEY],
                    "uncertainty": self._last["uncertainty"].copy(),
                    "entropy_scale": handed["entropy_scale"].astype(np.float32),
                    "cpp_jump": decision.astype(np.float32)})
        return out

    def on_added(self, index: np.ndarray, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                 replay) -> None:
        self.aff.on_added(index, step, agent_info, replay)
        if agent_info is None or "prior_recon" not in agent_info or self._maps is None:
            return   # prefill: no embedding / prior prediction yet
        self._last = _observe(self.cog, step, agent_info, self._maps, self._score, self.image_key)
        self._observed = True
        if self._phase_gt is not None:   # φ_t from o_t against o_t's ground truth
            gt, ours = self._phase_gt, self._last["phase_onehot"].argmax(1)
            known = gt >= 0
            s = self._stats
            s["observed"] += int(known.sum())
            s["agree"] += int((ours[known] == gt[known]).sum())
            s["gt_sum"] += np.bincount(gt[known], minlength=PHASE_DIM)

    def relabel(self, replay, source) -> None:
        # wm_cond / ac_cond / cpp_jump come from the default-sigma score and the cognition stack, which a
        # warm start does not change; the affordance fields may (another intrinsic reward).
        self.aff.relabel(replay, source)

    def evaluator(self, num_envs: int) -> "CognitionEval":
        return CognitionEval(self, num_envs)

    # -- logging and checkpoints --------------------------------------------------------------
    def metrics(self) -> dict[str, float]:
        out = self.aff.metrics()
        s = self._stats
        steps = max(s["steps"], 1)
        out.update({"cpp/jump_frac": s["jumps"] / steps, "cpp/stored": float(s["stored"]),
                    "cpp/memory_size": float(self.cog.memory[0].episodic.size),
                    "cpp/tau": float(self.cog.memory[0].episodic.tau), "cpp/theta_mean": float(self._last["theta"].mean()),
                    **{f"cpp/phase_{k}": float(v) / steps for k, v in zip(PHASES, s["phase_sum"])}})
        if s["observed"]:
            out["cpp/phase_agreement"] = s["agree"] / s["observed"]
            out.update({f"cpp/phase_gt_{k}": float(v) / s["observed"] for k, v in zip(PHASES, s["gt_sum"])})
        if s["thetas"]:
            q = np.percentile(np.concatenate(s["thetas"]), THETA_QUANTILES)
            out.update({f"cpp/theta_q{p}": float(v) for p, v in zip(THETA_QUANTILES, q)})
        self._stats = _window_stats()
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"affordance": self.aff.state_dict(), "cognition": self.cog.state_dict(),
                "observed": self._observed, "last": {k: v.copy() for k, v in self._last.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.aff.load_state_dict(state.get("affordance", {}))
        if "cognition" in state:
            self.cog.load_state_dict(state["cognition"])
            self._observed = bool(state.get("observed", False))
            self._last = {k: np.asarray(state["last"][k], np.float32).copy() for k in OUTPUT_KEYS}


class CognitionEval(Observer):
    """CPP's cognition for evaluation envs: the training observer's step sequence (commit, reset,
    hand φ / c to the policy, observe after it) on a CognitionBatch of their own, which starts from
    a copy of the run's feature statistics and episodic memory. No jump labels or replay fields.
    Its maps M_t come from the step when `batch_inputs` computed them for a batch of episodes."""

    needs_prediction = True   # ε_o and r̂_t come from the policy's prior predictions

    def __init__(self, train: CognitionObserver, num_envs: int):
        self.aff = train.aff.evaluator(num_envs)
        self.cog = train.cog.for_evaluation(num_envs)
        self.image_key, self.policy_keys = train.image_key, train.policy_keys
        self._last = _initial_output(self.cog, train.context_dim)
        self._observed = False
        self._maps: np.ndarray | None = None
        self._score: np.ndarray | None = None

    def batch_inputs(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {MAPS_KEY: self.aff.maps(np.asarray(step[self.image_key]))}   # M_t, stateless

    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        _begin_step(self.cog, self._observed, step)
        self._observed = False
        self._maps = self.aff.step_maps(step)
        self._score = np.asarray(affordance_score(self._maps), np.float64).reshape(len(self._maps))
        handed = _handed(self.cog, self._last, np.asarray(step["is_first"], bool))
        return {**self.aff.channel(self._maps), "wm_cond": handed["wm_cond"], "ac_cond": handed["ac_cond"]}

    def prefetch(self, step: dict[str, np.ndarray], agent_info: dict[str, Any]) -> None:
        self.cog.prefetch(np.asarray(agent_info["embed"]))   # cosines with the run's memory, batched

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any]) -> None:
        self._last = _observe(self.cog, step, agent_info, self._maps, self._score, self.image_key)
        self._observed = True
