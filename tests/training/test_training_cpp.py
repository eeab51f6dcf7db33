"""`cpp-mujoco train --agent cpp|cpp_no_pacc|cpp_no_dmis|cpp_no_umpr` end to end: trains on a real
task (debug preset), writes a checkpoint and eval.json, stores the cognition fields in replay;
and a checkpoint round-trip restores the cognitive state exactly (memory, τ, phase)."""

import json

import numpy as np
import pytest

from cognition_configs import cognition
from training_helpers import assert_nested_equal

from cpp_mujoco.training import checkpoint as ckpt

STEPS, PREFILL, EPISODE = 200, 80, 60


@pytest.mark.filterwarnings("ignore:precision='bfloat16' on a CPU without native:UserWarning")
@pytest.mark.parametrize("agent,flags", [("cpp", []), ("cpp_no_pacc", []), ("cpp_no_dmis", []), ("cpp_no_umpr", []),
                                         ("cpp", ["--set", "cpp.pacc=calibrated", "--set", "ls_imagine.intrinsic_reward=potential",
                                                  "--set", "agent.precision=bfloat16", "--set", "replay.rewarded_fraction=0.25"])],
                         ids=["cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr", "cpp-calibrated-potential-bfloat16"])
def test_cpp_run(tmp_path, agent, flags):
    from training_helpers import cli, train_args

    logdir = tmp_path / agent
    extra = ["--agent", agent, "--prefill", str(PREFILL), "--max-episode-steps", str(EPISODE),
             "--train-ratio", "2", "--eval-every", "0", "--eval-episodes", "1", "--video-every", "0",
             "--checkpoint-every", "0", "--log-every", "100", *flags]
    result = cli(train_args(logdir, steps=STEPS, extra=extra), timeout=200)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == STEPS and summary["updates"] > 0
    ev = json.loads((logdir / "eval.json").read_text())
    assert ev["agent"] == agent and ev["episodes"] == 1
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r["kind"] == "train"]
    assert "train/loss/world_model" in train[-1] and "cpp/memory_size" in train[-1]

    manifest, state, replay = ckpt.load(ckpt.latest(logdir / "checkpoints"))
    d = {k: v[0] for k, v in replay["data"].items()}
    n = int(replay["count"][0])
    wm_cond, ac_cond = d["wm_cond"][:n], d["ac_cond"][:n]
    assert wm_cond.shape == (n, 3) and (wm_cond.sum(1) == 1).all()
    assert np.array_equal(ac_cond[:, :3], wm_cond)
    for k in ("phase", "theta", "entropy_scale", "cpp_jump", "uncertainty"):
        assert np.isfinite(d[k][:n]).all(), k
    assert np.array_equal(d["phase"][:n], wm_cond.argmax(1))
    assert "cognition" not in state["observers"][0]   # the agent's, not an observer's
    # The loop settles each step as it arrives: a checkpoint leaves no observed step uncommitted.
    assert not state["agent"]["conditioner"]["observed"]
    cog = state["agent"]["conditioner"]["cognition"]
    if agent == "cpp_no_pacc":
        assert (wm_cond.argmax(1) == 1).all()           # fixed approach phase
    if agent == "cpp_no_dmis":
        assert cog["episodic"]["size"] == 0 and (ac_cond[:, 3:] == 0).all()
    else:
        assert cog["episodic"]["size"] > 0             # memories were written during training
    if agent == "cpp_no_umpr":
        theta = d["theta"][:n].astype(np.float64)
        assert np.isclose(theta[:, None], [0.5, 0.6, 0.7], atol=1e-6).any(1).all()   # θ_base(φ), not modulated
    if flags:
        saved = json.loads((logdir / "config.json").read_text())
        assert saved["cpp"]["pacc"] == "calibrated" and saved["ls_imagine"]["intrinsic_reward"] == "potential"
        assert state["observers"][0]["affordance"]["intrinsic"]["kind"] == "potential"
    elif agent == "cpp":
        _round_trip(state, logdir)
        # Resumed, the run goes on from the checkpoint's memories (new episodes for every env).
        more = cli(train_args(logdir, steps=STEPS + 40, extra=extra), timeout=200)
        assert more.returncode == 0, more.stdout + more.stderr
        _, resumed, _ = ckpt.load(ckpt.latest(logdir / "checkpoints"))
        assert resumed["counters"]["env_steps"] == STEPS + 40
        assert resumed["agent"]["conditioner"]["cognition"]["episodic"]["size"] >= cog["episodic"]["size"]


def _round_trip(state, logdir):
    """A fresh cognition loading the checkpoint's agent conditioner state has exactly the same
    cognitive state (episodic memory contents, τ, phases, regulators)."""
    from cpp_mujoco.cpp.acting import Cognition

    saved = state["agent"]["conditioner"]
    cog = saved["cognition"]
    mine = Cognition(cognition("cpp"), cog["num_envs"], cog["feature_dim"], cog["action_dim"])
    with pytest.raises(AssertionError):
        assert_nested_equal(saved["cognition"], mine.state_dict()["cognition"])   # the trained state differs from a new one
    mine.load_state_dict(saved)
    assert_nested_equal(saved["cognition"], mine.state_dict()["cognition"])
    assert_nested_equal(saved["last"], mine.state_dict()["last"])
    assert mine.cog.memory[0].episodic.size == cog["episodic"]["size"] > 0
    assert mine.cog.memory[0].episodic.tau == cog["episodic"]["tau"]
    assert [p.phase for p in mine.cog.phase] == [int(e["phase"]["phase"]) if "phase" in e["phase"] else p.phase
                                                 for e, p in zip(cog["envs"], mine.cog.phase)]


def test_evaluation_runs_its_own_cognition_stack():
    """Eval episodes get φ_t / c_t from a cognition stack of their own (a fork of the run's, started
    from its memory), as in training; the run's cognitive state is left exactly as it was."""
    import pickle

    from cpp_mujoco.cpp.acting import Cognition
    from cpp_mujoco.ls_imagine.observer import MAPS_KEY

    rng = np.random.default_rng(0)
    n, dim, size = 2, 32, 64

    def step(envs: int, first: bool) -> dict:
        return {"rgb": rng.integers(0, 256, (envs, size, size, 3), dtype=np.uint8), "is_first": np.array([first] * envs),
                "action": rng.integers(0, 12, envs), "reward": np.zeros(envs, np.float32),
                MAPS_KEY: rng.random((envs, size, size)).astype(np.float32)}

    def act(cog: Cognition, obs: dict) -> dict:
        record = cog.begin(obs)
        envs = len(obs["is_first"])
        cog.end(obs, {"embed": rng.normal(size=(envs, dim)) + 1.0, "prior_reward": np.zeros(envs),
                      "prior_recon": {"rgb": rng.random((envs, size, size, 3))}, "record": record})
        return record

    run = Cognition(cognition("cpp"), 1, dim, 12)
    for i in range(40):   # fill the run's episodic memory through the acting step (1 env)
        act(run, step(1, i == 0))
    assert run.cog.memory[0].episodic.size > 0
    before = pickle.dumps(run.state_dict())

    ev = run.fork(n)
    conds = []
    for t in range(30):
        record = act(ev, step(n, t == 0))
        assert record["wm_cond"].shape == (n, 3) and np.array_equal(record["ac_cond"][:, :3], record["wm_cond"])
        conds.append(record["ac_cond"])
    assert (conds[0][:, 3:] == 0).all()              # an episode's first step: c = 0
    assert np.abs(conds[-1][:, 3:]).sum() > 0         # then the memory context of the eval stack
    assert pickle.dumps(run.state_dict()) == before   # the run's cognitive state is untouched


class _ConstantMaps:
    """Predictor stub: the map of the t-th predicted frame is the constant scores[t] (its score)."""

    def __init__(self, scores):
        self.scores, self.t = scores, 0

    def predict(self, rgb, task, **kwargs):
        m = np.full((len(rgb), *rgb.shape[1:3]), self.scores[self.t], np.float32)
        self.t += 1
        return m

    def predict_zoomed(self, rgb, task, current_maps=None, windows=None):
        return np.zeros((len(rgb), *rgb.shape[1:3]), np.float32)


def test_each_step_is_written_with_its_own_action_and_cognitive_reward():
    """Eq. 7 through the training path: step t is committed at step t+1 with a_t (the action stored
    with step t+1, which led there) and r^c_t = r_t + s_t of step t; UMPR's rescaled reward is its own."""
    import types

    from cognition_configs import collect_step
    from cpp_mujoco.cpp.acting import Cognition
    from cpp_mujoco.cpp.observer import CognitionObserver
    from cpp_mujoco.ls_imagine.observer import AffordanceObserver

    scores = [0.02, 0.05, 0.01, 0.08, 0.03]
    rewards = [0.0, 0.0, 1.0, 0.0, 0.0]       # the reward that arrived with o_t
    taken = [3, 7, 1, 10]                     # a_0..a_3
    cfg = cognition("cpp")
    cfg.memory.tau_0, cfg.memory.tau_beta = -1.0, 1.0        # store every step in the episodic memory
    cfg.regulator.score_range = (0.0, 0.1)
    aff = AffordanceObserver("HarvestLog-v0", 1, (8, 8, 3), predictor=_ConstantMaps(scores), gate_spread="step")
    obs = CognitionObserver(aff, Cognition(cfg, 1, 4, 12))
    rng = np.random.default_rng(0)
    for t in range(len(scores)):
        step = {"rgb": np.zeros((1, 8, 8, 3), np.uint8), "is_first": np.array([t == 0]),
                "action": np.array([0 if t == 0 else taken[t - 1]]), "reward": np.array([rewards[t]], np.float32)}
        info = {"embed": rng.normal(size=(1, 4)), "prior_reward": np.zeros(1), "prior_recon": {"rgb": np.zeros((1, 8, 8, 3))}}
        collect_step(obs, obs.cognition, step, info, t, types.SimpleNamespace(set=lambda *args: None))
        if t == 2:   # UMPR saw its own r^c: r + clip(s / 0.1, 0, 1) = 1 + 0.1
            assert obs.cognition.cog.regulator[0]._rewards[-1] == pytest.approx(1.1)
    mem = obs.cognition.cog.memory[0]
    n = len(taken)                            # step 4 is observed, its a_4 not yet known
    want_rc = np.array(rewards[:n]) + np.array(scores[:n])
    np.testing.assert_array_equal(mem.working.actions[:n].argmax(1), taken)
    np.testing.assert_allclose(mem.working.rewards[:n], want_rc, atol=1e-7)
    em = mem.episodic
    assert em.size == n
    np.testing.assert_array_equal(em.actions[:n].argmax(1), taken)
    np.testing.assert_allclose(em.rewards[:n], want_rc, atol=1e-7)
