"""CPP's side of data collection: the LS-Imagine `AffordanceObserver` (maps, score s_t, zoom,
intrinsic reward, jump labels; all its fields and its "affordance" policy key are kept) with the
zooms and jump labels following the decisions of CPP's acting step, and the cognition metrics.

The cognition itself runs in the agent's acting step (`cpp_mujoco.cpp.acting.Cognition`, the CPP
agent's conditioner), which records φ, c, θ, U, the entropy scale and Eq. 12's decision j_t with
every step (`Agent.fields`). Per step t the loop calls

    on_step(t)          the affordance observer's U-Net maps M_t, which the policy's cognition reads
    agent.policy(t)     cognition: commit t-1, hand φ_{t-1}, c_{t-1}, decide j_t; networks; observe t
    on_policy(t)        zoom and labels for step t from step["cpp_jump"] (`AffordanceObserver.on_policy`):
                        a zoom becomes a label when its gain beats the spread the affordance observer
                        was built with, which must be `regulator.jump_gate_spread`'s (default: 2 std of
                        the one-step score change; docs/decisions.md "CPP's jump labels on every task")
    on_added(t)         pending labels written back

Training metrics (`metrics()`, one window per log row, reset after each): the affordance
observer's, and under cpp/: jump_frac (Eq. 12 decisions per step), stored / memory_size / tau
(DMIS's episodic memory of env 0), theta_mean (the latest θ), phase_explore / _approach /
_complete (the share of steps handed each φ); where the env reports `info["phase_gt"]`, also
phase_gt_explore / _approach / _complete (the ground-truth shares) and phase_agreement (the share
of observed steps whose φ_t, computed from o_t after the policy, names o_t's phase_gt; prefill steps
are not observed and not counted); theta_q10 / _q50 / _q90, the quantiles of the θ stored with
the window's steps (Eqs. 23-28). The memory figures are read from the agent's cognition (`cognition`,
for logging only).

Checkpoints: `state_dict()` holds the affordance observer's state; the cognitive state is the
agent's (`Agent.state_dict()["conditioner"]`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from cpp_mujoco.core.interfaces import Observer
from cpp_mujoco.cpp.acting import JUMP_KEY, PHASE_DIM, THETA_KEY, Cognition
from cpp_mujoco.envs.spec import PHASES
from cpp_mujoco.ls_imagine.observer import AffordanceObserver

THETA_QUANTILES = (10, 50, 90)   # the θ_t percentiles of each metrics window


def _phase_index(info: dict[str, Any], n: int) -> np.ndarray | None:
    """Per env, the index in PHASES of the vector info's phase_gt (-1 where an env reported none);
    None where the envs report no phase (dm_control tasks)."""
    if "phase_gt" not in info:
        return None
    names, reported = info["phase_gt"], info.get("_phase_gt", np.ones(n, bool))
    return np.array([PHASES.index(names[i]) if reported[i] and names[i] in PHASES else -1 for i in range(n)])


def _window_stats(stored: int) -> dict[str, Any]:
    return {"steps": 0, "jumps": 0, "stored_before": stored, "phase_sum": np.zeros(PHASE_DIM), "observed": 0,
            "agree": 0, "gt_sum": np.zeros(PHASE_DIM), "thetas": []}


class CognitionObserver(Observer):
    def __init__(self, affordance: AffordanceObserver, cognition: Cognition):
        self.aff, self.cognition = affordance, cognition
        spread = cognition.cfg.regulator.jump_gate_spread
        if affordance.pipe.gate_spread != spread:   # the gate Eq. 12's zooms pass
            raise ValueError(f"the affordance observer gates zooms on the {affordance.pipe.gate_spread!r} spread; "
                             f"cpp.regulator.jump_gate_spread is {spread!r}")
        self.fields, self.policy_keys = affordance.fields, affordance.policy_keys
        self._phase_gt: np.ndarray | None = None   # this step's phase_gt indices, for the agreement rate
        self._stats = _window_stats(cognition.stored)

    def obs_spaces(self) -> dict[str, gym.Space]:
        return self.aff.obs_spaces()

    # -- per step -----------------------------------------------------------------------------
    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        self._phase_gt = _phase_index(info, len(step["is_first"]))
        return self.aff.on_step(step, info)

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None) -> dict[str, np.ndarray]:
        decision = np.asarray(step[JUMP_KEY]) > 0
        s = self._stats
        s["steps"] += len(decision)
        s["jumps"] += int(decision.sum())
        s["phase_sum"] += np.asarray(step["wm_cond"]).sum(0)
        s["thetas"].append(np.asarray(step[THETA_KEY], np.float64).copy())
        if agent_info is not None and "phase" in agent_info and self._phase_gt is not None:
            gt, ours = self._phase_gt, np.asarray(agent_info["phase"])   # φ_t from o_t against o_t's ground truth
            known = gt >= 0
            s["observed"] += int(known.sum())
            s["agree"] += int((ours[known] == gt[known]).sum())
            s["gt_sum"] += np.bincount(gt[known], minlength=PHASE_DIM)
        return self.aff.on_policy(step, agent_info, decisions=decision)

    def on_added(self, index: np.ndarray, step: dict[str, np.ndarray], agent_info: dict[str, Any] | None,
                 replay) -> None:
        self.aff.on_added(index, step, agent_info, replay)

    def relabel(self, replay, source) -> None:
        # The acting step's fields come from the default-sigma score and the cognition stack, which a
        # warm start does not change; the affordance fields may (another intrinsic reward).
        self.aff.relabel(replay, source)

    def evaluator(self, num_envs: int) -> Observer:
        return self.aff.evaluator(num_envs)   # the cognition of evaluation is the agent's fork

    # -- logging and checkpoints --------------------------------------------------------------
    def metrics(self) -> dict[str, float]:
        out = self.aff.metrics()
        s, cognition = self._stats, self.cognition
        steps = max(s["steps"], 1)
        episodic = cognition.cog.memory[0].episodic
        out.update({"cpp/jump_frac": s["jumps"] / steps, "cpp/stored": float(cognition.stored - s["stored_before"]),
                    "cpp/memory_size": float(episodic.size), "cpp/tau": float(episodic.tau),
                    "cpp/theta_mean": float(cognition.last["theta"].mean()),
                    **{f"cpp/phase_{k}": float(v) / steps for k, v in zip(PHASES, s["phase_sum"])}})
        if s["observed"]:
            out["cpp/phase_agreement"] = s["agree"] / s["observed"]
            out.update({f"cpp/phase_gt_{k}": float(v) / s["observed"] for k, v in zip(PHASES, s["gt_sum"])})
        if s["thetas"]:
            q = np.percentile(np.concatenate(s["thetas"]), THETA_QUANTILES)
            out.update({f"cpp/theta_q{p}": float(v) for p, v in zip(THETA_QUANTILES, q)})
        self._stats = _window_stats(cognition.stored)
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"affordance": self.aff.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.aff.load_state_dict(state.get("affordance", {}))
