"""Where the episodes of an evaluation end: success by spawn distance, and how close failures came.

    python benchmarks/episode_outcomes.py runs/A/eval-task.json runs/B/eval-task-sample.json \
        --out benchmarks/results/rehearse_mid_seeds/outcomes

Reads `cpp-mujoco eval` reports (their ``per_episode`` records) and, per report and pooled per
task and policy (``protocol.mode``), tells apart the ways an episode can fail on a foraging task:

- success rate by the distance from the eye to the nearest target at reset (the task's spawn
  rule): does the policy fail more often the farther the tree;
- the failures binned by their closest approach to any target (``closest_distance``): within
  ``REACH`` (a target could be hit and was not), within view of one, or never near;
- what the failures that came within reach did there (``in_reach_actions``): how many steps they
  spent in reach and which actions they took, the task's own (``attack`` / ``use``) among them;
  and which actions the policy takes over all steps (``actions``).

Reports written before the evaluation recorded ``start_distance`` / ``closest_distance`` get the
start distance back from a reset of the task with the episode's seed (its spawn does not depend on
the policy); their closest approach is unknown and counted apart, and their actions are left out.
Writes ``<out>.json`` and ``<out>.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.registration import get_spec
from cpp_mujoco.envs.scene import REACH

START_BINS = (0.0, 25.0, 30.0, 35.0, 40.0, np.inf)           # m; the task spawns 20-45 m away
CLOSEST_BINS = (0.0, REACH, 10.0, 20.0, np.inf)               # m; REACH: a target was in reach


def start_distances(report: dict) -> dict[int, float]:
    """The eye's distance to the nearest target at reset, per episode seed: recorded by newer
    evaluations, else from a reset of the report's env (task, spawn rule) with that seed."""
    episodes = report["per_episode"]
    if all("start_distance" in e for e in episodes):
        return {e["seed"]: e["start_distance"] for e in episodes}
    spawn = report["protocol"]["spawn_distance"]
    env = gym.make(report["task"], **({} if spawn is None else {"spawn_distance": tuple(spawn)}))
    try:
        return {e["seed"]: float(env.reset(seed=e["seed"])[1]["target_distance"]) for e in episodes}
    finally:
        env.close()


def shares(counts: np.ndarray) -> dict[str, float]:
    """Each action's share of the summed (episodes, actions) counts."""
    total = counts.sum(0)
    return {a: float(c / total.sum()) for a, c in zip(ACTIONS, total)}


def top(action_shares: dict[str, float], k: int = 4) -> str:
    return ", ".join(f"{a} {100 * v:.0f} %" for a, v in sorted(action_shares.items(), key=lambda kv: -kv[1])[:k])


def in_bin(edges: tuple[float, ...], i: int, d: float) -> bool:
    """Bins are (lo, hi], the first [0, hi]: a target at exactly REACH is in reach, as for `attack`."""
    return (edges[i] < d or i == 0) and d <= edges[i + 1]


def bin_label(edges: tuple[float, ...], i: int) -> str:
    lo, hi = edges[i], edges[i + 1]
    return f"> {lo:g} m" if hi == np.inf else f"{lo:g}-{hi:g} m"


def outcomes(episodes: list[dict], target_action: str) -> dict:
    """Success by start distance, failures by closest approach, and what the failures that came
    within reach did there, for episodes that carry their ``start_distance``."""
    by_start = []
    for i in range(len(START_BINS) - 1):
        rows = [e for e in episodes if in_bin(START_BINS, i, e["start_distance"])]
        wins = [e["steps"] for e in rows if e["success"]]
        by_start.append({"bin": bin_label(START_BINS, i), "episodes": len(rows),
                         "success_rate": 100.0 * len(wins) / len(rows) if rows else None,
                         "median_steps_to_success": float(np.median(wins)) if wins else None})
    failures = [e for e in episodes if not e["success"]]
    known = [e["closest_distance"] for e in failures if "closest_distance" in e]
    by_closest = [{"bin": bin_label(CLOSEST_BINS, i),
                   "failures": int(sum(in_bin(CLOSEST_BINS, i, d) for d in known))}
                  for i in range(len(CLOSEST_BINS) - 1)]
    reached = np.array([e["in_reach_actions"] for e in failures if sum(e.get("in_reach_actions", ())) > 0])
    in_reach = None
    if len(reached):
        reach_shares = shares(reached)
        in_reach = {"failures": len(reached), "median_steps": float(np.median(reached.sum(1))),
                    "target_action": target_action, "action_shares": reach_shares,
                    "target_action_share": reach_shares[target_action],
                    "failures_never_target_action": int((reached[:, ACTIONS.index(target_action)] == 0).sum())}
    taken = np.array([e["actions"] for e in episodes if "actions" in e])
    return {"episodes": len(episodes), "success_rate": 100.0 * (len(episodes) - len(failures)) / len(episodes),
            "by_start_distance": by_start, "failures": len(failures),
            "failures_closest_unknown": len(failures) - len(known), "failures_by_closest": by_closest,
            "median_closest_of_failures": float(np.median(known)) if known else None,
            "failures_in_reach": in_reach, "action_shares": shares(taken) if len(taken) else None,
            "episodes_with_actions": len(taken)}


def markdown(results: list[dict], pooled: list[dict], command: str) -> str:
    def pct(x):
        return "-" if x is None else f"{x:.0f}"

    md = ["# Episode outcomes", "", f"Command: `{command}`", "",
          "Success (%) by the distance from the eye to the nearest target at reset (episodes in brackets):", "",
          "| report | policy | all | " + " | ".join(b["bin"] for b in results[0]["outcomes"]["by_start_distance"]) + " |",
          "|---|---|---|" + "---|" * (len(START_BINS) - 1)]
    rows = [(r["report"], r["mode"], r["outcomes"]) for r in results] + \
           [(f"**{p['task']}, pooled ({len(p['reports'])} report{'s' * (len(p['reports']) != 1)})**", p["mode"], p)
            for p in pooled]
    for name, mode, o in rows:
        cells = " | ".join(f"{pct(b['success_rate'])} ({b['episodes']})" for b in o["by_start_distance"])
        md.append(f"| {name} | {mode} | {o['success_rate']:.0f} ({o['episodes']}) | {cells} |")
    md += ["", f"Failed episodes by their closest approach to a target (within {REACH:g} m: a target was in "
           "reach of `attack`):", "",
           "| report | policy | failures | " + " | ".join(b["bin"] for b in results[0]["outcomes"]["failures_by_closest"])
           + " | not recorded | median closest (m) |",
           "|---|---|---|" + "---|" * (len(CLOSEST_BINS) - 1) + "---|---|"]
    for name, mode, o in rows:
        cells = " | ".join(str(b["failures"]) for b in o["failures_by_closest"])
        median = "-" if o["median_closest_of_failures"] is None else f"{o['median_closest_of_failures']:.1f}"
        md.append(f"| {name} | {mode} | {o['failures']} | {cells} | {o['failures_closest_unknown']} | {median} |")
    md += ["", "What the failed episodes with steps in reach of a target did there (shares of those steps; "
           "reports without `in_reach_actions` are left out):", "",
           "| report | policy | failures in reach | median steps in reach | task action: share / failures never using it | "
           "most taken actions |", "|---|---|---|---|---|---|"]
    for name, mode, o in rows:
        r = o["failures_in_reach"]
        if r is None:
            continue
        md.append(f"| {name} | {mode} | {r['failures']} | {r['median_steps']:.0f} | {r['target_action']}: "
                  f"{100 * r['target_action_share']:.0f} % / {r['failures_never_target_action']} | "
                  f"{top(r['action_shares'])} |")
    md += ["", "The actions over all steps of all episodes (reports without `actions` are left out):", "",
           "| report | policy | episodes | most taken actions |", "|---|---|---|---|"]
    md += [f"| {name} | {mode} | {o['episodes_with_actions']} | {top(o['action_shares'])} |"
           for name, mode, o in rows if o["action_shares"]]
    return "\n".join(md) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("reports", nargs="+", help="eval JSONs written by `cpp-mujoco eval`")
    p.add_argument("--out", required=True, help="output path without extension (.json and .md are written)")
    args = p.parse_args(argv)

    results, episodes_by_policy = [], {}
    for path in args.reports:
        report = json.loads(Path(path).read_text())
        if not report.get("per_episode"):
            raise SystemExit(f"{path} has no per_episode records: not a `cpp-mujoco eval` report")
        starts = start_distances(report)
        episodes = [{**e, "start_distance": starts[e["seed"]]} for e in report["per_episode"]]
        mode, task = report["protocol"]["mode"], report["task"]
        results.append({"report": path, "task": task, "mode": mode,
                        "outcomes": outcomes(episodes, get_spec(task).target.action)})
        episodes_by_policy.setdefault((task, mode), []).extend(episodes)
    # pooled per task and policy (the protocol's mode, or samples)
    pooled = [{"task": task, "mode": mode, "reports": [r["report"] for r in results if (r["task"], r["mode"]) == (task, mode)],
               **outcomes(eps, get_spec(task).target.action)} for (task, mode), eps in episodes_by_policy.items()]
    command = "python benchmarks/episode_outcomes.py " + " ".join(sys.argv[1:] if argv is None else argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"command": command, "reports": results, "pooled": pooled}, indent=2))
    out.with_suffix(".md").write_text(markdown(results, pooled, command))
    print(out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
