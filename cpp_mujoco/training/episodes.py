"""Playing a policy for whole episodes: a batch of envs through one policy call per step, one
held-out seed per episode, with the run's observers' evaluators (`Observer.evaluator`); the
summary and the eval report. Used by the training loop's periodic evaluation and by
`cpp_mujoco.evaluation` (`cpp-mujoco eval`).

An episode's actions depend only on the agent and its seed, not on how many envs are batched or
which episodes share the batch (docs/design.md "Training and evaluation"): every draw of the
policy comes from a torch.Generator of the episode's own, seeded with its seed, and the
evaluators and the agent's conditioner run per episode, each starting from the run's state
(`PerEpisode`, `PerEpisodeConditioner`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import torch

from cpp_mujoco.core.actions import ActionSpec
from cpp_mujoco.core.interfaces import Observer


def evaluation_step(agent, evaluators: list, step: dict[str, np.ndarray], obs_keys: list[str], state,
                    mode: str = "mode", predict: bool = False, generator: list[torch.Generator] | None = None
                    ) -> tuple[np.ndarray, Any, dict[str, Any]]:
    """One policy step of evaluation envs (`Observer.evaluator`'s protocol): the evaluators add
    their fields to `step` (obs keys, is_first, action, reward), the agent acts on the env obs keys
    plus their policy keys and its own inputs (its draws from `generator`, one per env, if given),
    then the evaluators see its info. `state`: the policy state, whose conditioner must be a fork
    of the run's (`evaluation_state`). Returns (action, state, agent_info)."""
    for e in evaluators:
        step.update(e.on_step(step, {}))
    keys = list(obs_keys) + ["is_first"] + [k for e in evaluators for k in e.policy_keys]
    keys += [k for k in agent.inputs if k not in keys]
    action, state, agent_info = agent.policy({k: step[k] for k in keys}, state, mode=mode, predict=predict,
                                             generator=generator)
    for e in evaluators:
        e.on_policy(step, agent_info)
    return action, state, agent_info


def evaluation_state(agent, num_envs: int):
    """The policy state of `num_envs` envs outside the run: with a fork of the run's conditioner
    (None for an agent without one: the policy starts its state itself)."""
    return None if agent.conditioner is None else agent.start(num_envs, agent.conditioner.fork(num_envs))


def _row(value: Any, i: int) -> Any:
    """Row i (kept as a batch of one) of a batched array, or of every array in a (nested) dict."""
    if isinstance(value, dict):
        return {k: _row(v, i) for k, v in value.items()}
    return value[i:i + 1] if isinstance(value, np.ndarray) else value


class _Slots:
    """Per-slot objects of a batch of eval slots, one per slot and episode: `restart(i)` gives slot
    i a fresh one when it starts an episode, so each episode starts from the run's state and
    shares nothing with the episodes batched beside it or played before it."""

    def __init__(self, fresh: Callable[[], Any], num_envs: int):
        self._fresh = fresh
        self.slots = [fresh() for _ in range(num_envs)]
        self._unused = set(range(num_envs))   # slots that have seen no step yet

    def restart(self, i: int) -> None:
        if i in self._unused:   # still fresh: no need to build (and copy the run's state into) another
            self._unused.discard(i)
        else:
            self.slots[i] = self._fresh()

    def used(self) -> None:
        self._unused.clear()


class PerEpisode(Observer):
    """The evaluators of a batch of eval slots, one set per slot and episode (`_Slots`:
    `Observer.evaluator(1)` of each run observer). Acts as one evaluator of the whole batch: what
    depends only on the step's frames (the U-Net's maps, `Observer.batch_inputs`) is computed once
    for all rows by slot 0's evaluators, each slot's evaluators get their row of it in their step,
    and their fields are stacked."""

    def __init__(self, observers: list[Observer], num_envs: int):
        self.episodes = _Slots(lambda: [o.evaluator(1) for o in observers], num_envs)
        self.policy_keys = tuple(k for e in self.episodes.slots[0] for k in e.policy_keys)
        self._rows: list[dict[str, np.ndarray]] = []

    def restart(self, i: int) -> None:
        self.episodes.restart(i)

    def on_step(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        self.episodes.used()
        slots = self.episodes.slots
        shared: dict[str, np.ndarray] = {}
        for e in slots[0]:   # stateless (batch_inputs' contract): any slot's evaluators will do
            shared.update(e.batch_inputs(step))
        self._rows, keys = [], []
        for i, evaluators in enumerate(slots):
            row = {**_row(step, i), **_row(shared, i)}
            for e in evaluators:
                produced = e.on_step(row, info)
                row.update(produced)
                keys += [k for k in produced if k not in keys]
            self._rows.append(row)
        return {k: np.concatenate([row[k] for row in self._rows]) for k in keys}

    def on_policy(self, step: dict[str, np.ndarray], agent_info: dict[str, Any]) -> dict[str, np.ndarray]:
        for i, (evaluators, row) in enumerate(zip(self.episodes.slots, self._rows)):
            for e in evaluators:
                e.on_policy(row, _row(agent_info, i))
        return {}


class PerEpisodeConditioner:
    """The agent's conditioner for a batch of eval slots, one fork of the run's per slot and
    episode (`_Slots`): CPP's cognition of each episode starts from the run's memories and is never
    shared with the episodes beside it. Every slot's fork sees its row in `prefetch` before any is
    ended (their cosines with the run's episodic memory in one pass)."""

    def __init__(self, run, num_envs: int):
        self.num_envs, self.inputs, self.fields = num_envs, run.inputs, run.fields
        self.episodes = _Slots(lambda: run.fork(1), num_envs)

    def restart(self, i: int) -> None:
        self.episodes.restart(i)

    def settle(self, step: dict[str, np.ndarray]) -> None:
        self.episodes.used()
        for i, c in enumerate(self.episodes.slots):
            c.settle(_row(step, i))

    def begin(self, step: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self.episodes.used()
        rows = [c.begin(_row(step, i)) for i, c in enumerate(self.episodes.slots)]
        return {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}

    def end(self, step: dict[str, np.ndarray], info: dict[str, Any]) -> dict[str, np.ndarray]:
        rows = [(_row(step, i), _row(info, i)) for i in range(self.num_envs)]
        for c, (row, row_info) in zip(self.episodes.slots, rows):
            c.prefetch(row, row_info)
        out = [c.end(row, row_info) for c, (row, row_info) in zip(self.episodes.slots, rows)]
        return {k: np.concatenate([o[k] for o in out]) for k in out[0]}


def run_episodes(agent, env_fn: Callable[[], gym.Env], seeds: list[int], parallel: int = 8,
                 mode: str = "mode", observers: list | None = None, envs: list[gym.Env] | None = None,
                 progress: bool = False) -> list[dict[str, Any]]:
    """Play one episode per seed with `agent.policy(..., mode=mode)`, `parallel` envs batched
    through the policy. Returns per-episode dicts (seed, success, steps, steps_to_success, return;
    for envs that report ``info["target_distance"]``, also start_distance and closest_distance: m
    from the eye to the nearest target at reset and at the episode's closest, and actions /
    in_reach_actions: how often each action was taken in all and with a target in reach
    (``phase_gt == "complete"``); they tell a failure that never came near a target from one that
    reached it and did not act on it).
    Pass `envs` to reuse already-built envs (their count sets the parallelism). `observers` are
    the run's; each episode uses evaluators of its own (`PerEpisode`), which leave them untouched.
    Every draw of an episode's policy comes from a torch.Generator seeded with its seed, so its
    actions do not depend on `parallel` or on the other episodes.
    Evaluators see `step["active"]` (1,): False for a slot whose seeds ran out (it repeats a
    placeholder observation until the last episode ends). `progress`: a progress bar on stderr
    (episodes done, their success rate, env steps/s)."""
    from cpp_mujoco.training.envs import max_steps

    own = envs is None
    envs = envs if envs is not None else [env_fn() for _ in range(max(1, min(parallel, len(seeds))))]
    limit = max_steps(envs[0])
    n = len(envs)
    queue = list(seeds)
    slot_seed: list[int | None] = [None] * n
    ret = np.zeros(n)
    length = np.zeros(n, np.int64)
    results = []
    obs_list: list[dict[str, np.ndarray] | None] = [None] * n
    is_first = np.zeros(n, bool)
    actions = ActionSpec.of(envs[0].action_space)
    last_action, last_reward = actions.noop(n), np.zeros(n, np.float32)  # as the training driver records
    start_distance, closest = np.full(n, np.nan), np.full(n, np.nan)
    reach_now = np.zeros(n, bool)                                    # a target in reach where the slot acts next
    # Actions taken in the episode, counted per Discrete action (a forager's outcome diagnostics).
    taken = np.zeros((n, 0 if actions.continuous else actions.size), np.int64)
    in_reach = np.zeros_like(taken)                                  # ... of them with a target in reach
    evaluators = PerEpisode(observers or [], n)
    conditioner = None if agent.conditioner is None else PerEpisodeConditioner(agent.conditioner, n)
    # The agent's device: its generators must live where its tensors do (CPU for agents without one).
    generators = [torch.Generator(getattr(agent, "device", "cpu")) for _ in range(n)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(seeds), unit="episode", desc="eval", leave=False, dynamic_ncols=True, mininterval=1.0)
    t0, steps_played = time.time(), 0

    def start(i: int) -> None:
        if queue:
            slot_seed[i] = queue.pop(0)
            generators[i].manual_seed(slot_seed[i])
            evaluators.restart(i)
            if conditioner is not None:
                conditioner.restart(i)
            obs_list[i], info = envs[i].reset(seed=slot_seed[i])
            start_distance[i] = closest[i] = info.get("target_distance", np.nan)
            taken[i], in_reach[i] = 0, 0
            reach_now[i] = info.get("phase_gt") == "complete"
            ret[i], length[i], is_first[i] = 0.0, 0, True
            last_action[i], last_reward[i] = 0, 0.0   # zeros: the noop of either action kind
        else:
            slot_seed[i] = None

    for i in range(n):
        start(i)
    state = None if conditioner is None else agent.start(n, conditioner)
    template = {k: v for k, v in obs_list[0].items()}
    while any(s is not None for s in slot_seed):
        batch = {k: np.stack([(o if o is not None else template)[k] for o in obs_list]) for k in template}
        step = dict(batch)
        step.update(is_first=is_first.copy(), action=last_action.copy(), reward=last_reward.copy(),
                    is_terminal=np.zeros(n, bool), active=np.array([s is not None for s in slot_seed]))
        action, state, _ = evaluation_step(agent, [evaluators], step, list(template), state, mode,
                                           generator=generators)
        is_first[:] = False
        for i in range(n):
            if slot_seed[i] is None:
                continue
            act = action[i] if actions.continuous else int(action[i])
            obs_list[i], r, term, trunc, info = envs[i].step(act)
            last_action[i], last_reward[i] = act, r
            ret[i] += r
            length[i] += 1
            closest[i] = min(closest[i], info.get("target_distance", np.nan))
            if not actions.continuous:
                taken[i, act] += 1
                in_reach[i, act] += reach_now[i]        # chosen in the state before this step
            reach_now[i] = info.get("phase_gt") == "complete"
            if term or trunc:
                success = bool(info.get("success", False))
                results.append({"seed": int(slot_seed[i]), "success": success, "steps": int(length[i]),
                                "steps_to_success": int(length[i]) if success else limit,
                                "return": float(ret[i])})
                if not np.isnan(start_distance[i]):
                    results[-1].update(start_distance=float(start_distance[i]), closest_distance=float(closest[i]),
                                       actions=taken[i].tolist(), in_reach_actions=in_reach[i].tolist())
                if bar is not None:
                    bar.update(1)
                start(i)
            steps_played += 1
        if bar is not None:   # episodes take minutes: the steps/s shows it is moving before one ends
            wins = sum(e["success"] for e in results)
            rate = f"{100 * wins / len(results):.0f}%" if results else "-"
            bar.set_postfix_str(f"success={rate} steps={steps_played} "
                                f"sps={steps_played / max(time.time() - t0, 1e-9):.0f}", refresh=False)
            bar.update(0)
    if bar is not None:
        bar.refresh()   # the final figures, even when the whole evaluation took less than mininterval
        bar.close()
    if own:
        for env in envs:
            env.close()
    return sorted(results, key=lambda r: r["seed"])


def summarize(results: list[dict[str, Any]], limit: int | None = None) -> dict[str, float]:
    return {"success_rate": 100.0 * float(np.mean([r["success"] for r in results])),
            "steps_to_success": float(np.mean([r["steps_to_success"] for r in results])),
            "return": float(np.mean([r["return"] for r in results])),
            "length": float(np.mean([r["steps"] for r in results])),
            "episodes": len(results)}


def write_report(out: Path, cfg, checkpoint, env_steps: int, episodes: int, mode: str, limit: int,
                 summary: dict[str, Any], per_episode: list[dict[str, Any]], seconds: float,
                 split: str = "test") -> dict[str, Any]:
    """The eval JSON of a run (atomically written). It records torch's thread count, which sets the
    order of float reductions and so can change which action is the mode: a rerun reproduces a
    report's episodes under the same count."""
    from cpp_mujoco.training.envs import eval_seeds

    report = {"run": str(cfg.run.logdir), "task": cfg.env.task, "agent": cfg.run.agent, "seed": cfg.run.seed,
              "recipes": cfg.recipes, "checkpoint": str(checkpoint), "env_steps": int(env_steps),
              "protocol": {"episodes": episodes, "mode": mode, "split": split,
                           "seeds": f"{eval_seeds(1, split)[0]}+k (held out)", "torch_threads": torch.get_num_threads(),
                           "max_steps": limit, "level": cfg.env.level, "spawn_distance": cfg.env.spawn_distance},
              **summary, "seconds": seconds, "per_episode": per_episode}
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(report, indent=2))
    tmp.replace(out)
    return report
