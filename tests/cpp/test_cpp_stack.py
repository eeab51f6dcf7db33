import copy
import pickle

import numpy as np
import pytest

from cpp_mujoco.core.config import from_dict, to_dict
from cognition_configs import cognition

from cpp_mujoco.cpp import (
    APPROACH,
    EXPLORE,
    CognitionBatch,
    CognitionConfig,
    MemoryConfig,
    cognitive_reward,
    context_dim,
    context_layout,
)

N, D, A = 3, 16, 12


def run(batch, rng, steps, reset_every=25):
    outs = []
    for t in range(steps):
        emb = rng.normal(size=(N, D)) + 2.0
        r = (rng.random(N) < 0.05).astype(float)
        score = rng.random(N) * 0.4
        r_hat = rng.random(N) * 0.1
        eps_o = rng.random(N) * 0.3
        M = rng.random((N, 8, 8))
        outs.append(batch.observe(emb, r, score, r_hat, eps_o, M))
        batch.commit(rng.integers(0, A, N))
        if t % reset_every == reset_every - 1:
            batch.reset([t % N])
    return outs


def same(o1, o2):
    for k in vars(o1):
        np.testing.assert_array_equal(getattr(o1, k), getattr(o2, k), err_msg=k)


def test_ablation_recipes_switch_their_module_off():
    assert cognition("cpp") == CognitionConfig()
    assert cognition("cpp_no_pacc").phase.fixed_phase == "approach"
    c = cognition("cpp_no_dmis")
    assert not c.memory.enabled and not c.phase.use_memory_term
    assert not cognition("cpp_no_umpr").regulator.modulate
    c2 = from_dict(CognitionConfig, to_dict(cognition("cpp_no_dmis")))
    assert c2 == c


def test_observe_output_shapes_and_call_order():
    b = CognitionBatch(CognitionConfig(), N, D, A)
    out = run(b, np.random.default_rng(0), 1)[0]
    assert out.context.shape == (N, context_dim(A)) == (N, 2 * A + 8)
    assert out.phase_onehot.shape == (N, 3) and out.context.dtype == np.float32
    assert (out.phase == EXPLORE).all()
    np.testing.assert_allclose(out.entropy_scale, 1.6)
    b.observe(np.zeros((N, D)), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N))
    with pytest.raises(RuntimeError, match="commit"):
        b.observe(np.zeros((N, D)), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N))
    assert b.commit(None).shape == (N,)                   # terminal step: zero action vectors
    with pytest.raises(RuntimeError):
        b.commit(None)


def test_surprise_and_cognitive_reward_wiring():
    b = CognitionBatch(CognitionConfig(), 1, 4, A)
    out = b.observe(np.ones((1, 4)), [1.0], [0.25], [0.5], [0.125])
    assert out.surprise[0] == pytest.approx(0.5 + 0.125)  # no phase change at the first step
    assert out.progress[0] == pytest.approx(1.25 / 20)    # r^c = r + s = 1.25
    # r^c = 1.25 > 0.05 -> c_t = 0; r_bar = .0625 -> T = 0; U / U_bar = 1 -> theta = theta_base(explore)
    assert out.theta[0] == pytest.approx(0.5)
    assert b.commit([3])[0]                               # 0.625 > tau_0 = 0.3
    np.testing.assert_array_equal(b.memory[0].episodic.actions[0], np.eye(A)[3])
    assert b.memory[0].episodic.rewards[0] == 1.25


def test_cognitive_reward_score_range_rescales_the_score_only():
    r, s = np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.05, 0.1, 0.3, 0.2])
    np.testing.assert_allclose(cognitive_reward(r, s), r + s)                    # paper: raw score
    # (s - 0.1) / (0.3 - 0.1), clipped to [0, 1]; the extrinsic reward is added unscaled
    np.testing.assert_allclose(cognitive_reward(r, s, (0.1, 0.3)), [0.0, 0.0, 1.0, 1.5])


def test_score_range_reaches_r_c_and_round_trips():
    cfg = CognitionConfig(score_range=[0.1, 0.3])
    assert cfg.score_range == (0.1, 0.3)
    assert from_dict(CognitionConfig, to_dict(cfg)) == cfg
    b = CognitionBatch(cfg, 1, 4, A)
    out = b.observe(np.ones((1, 4)), [0.0], [0.2], [0.5], [0.0])
    assert out.progress[0] == pytest.approx(0.5 / 20)     # r^c = (0.2 - 0.1) / 0.2
    assert b.commit([0])[0]                               # surprise 0.5 > tau_0
    assert b.memory[0].episodic.rewards[0] == pytest.approx(0.5)   # memories store the rescaled r^c
    with pytest.raises(ValueError, match="floor < target"):
        CognitionConfig(score_range=(0.3, 0.3))


@pytest.mark.parametrize("shared", [True, False])
def test_checkpoint_round_trip_restores_exactly(shared):
    rng = np.random.default_rng(1)
    b = CognitionBatch(CognitionConfig(shared_episodic=shared), N, D, A)
    run(b, rng, 120)
    assert (len({id(m.episodic) for m in b.memory}) == 1) == shared
    st = pickle.loads(pickle.dumps(b.state_dict()))        # plain python / numpy only
    b2 = CognitionBatch(CognitionConfig(shared_episodic=shared), N, D, A)
    b2.load_state_dict(st)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    for o1, o2 in zip(run(b, r1, 60), run(b2, r2, 60)):
        same(o1, o2)
    assert b.memory[0].episodic.size > 0
    np.testing.assert_array_equal(b.memory[1].episodic.features, b2.memory[1].episodic.features)


def test_checkpoint_with_pending_step_and_mismatch():
    rng = np.random.default_rng(2)
    b = CognitionBatch(CognitionConfig(), N, D, A)
    run(b, rng, 10)
    b.observe(np.ones((N, D)), np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N))
    b2 = CognitionBatch(CognitionConfig(), N, D, A)
    b2.load_state_dict(copy.deepcopy(b.state_dict()))
    np.testing.assert_array_equal(b.commit([1] * N), b2.commit([1] * N))
    with pytest.raises(ValueError, match="feature_dim"):
        CognitionBatch(CognitionConfig(), N, D + 1, A).load_state_dict(b.state_dict())
    with pytest.raises(ValueError, match="num_envs"):
        CognitionBatch(CognitionConfig(), N + 1, D, A).load_state_dict(b.state_dict())
    with pytest.raises(ValueError, match="shared_episodic"):
        CognitionBatch(CognitionConfig(shared_episodic=False), N, D, A).load_state_dict(b.state_dict())


def test_shared_episodic_memory():
    cfg = CognitionConfig(shared_episodic=True)
    b = CognitionBatch(cfg, N, D, A)
    outs = run(b, np.random.default_rng(3), 40)
    assert len({id(m.episodic) for m in b.memory}) == 1
    assert len(set(outs[-1].memory_size.tolist())) == 1 and outs[-1].memory_size[0] > 0
    b2 = CognitionBatch(cfg, N, D, A)
    b2.load_state_dict(b.state_dict())
    assert b2.memory[2].episodic is b2.memory[0].episodic
    for o1, o2 in zip(run(b, np.random.default_rng(4), 30), run(b2, np.random.default_rng(4), 30)):
        same(o1, o2)


def test_ablation_no_dmis_context_zero():
    b = CognitionBatch(cognition("cpp_no_dmis"), N, D, A)
    outs = run(b, np.random.default_rng(6), 60)
    assert all((o.context == 0).all() for o in outs)
    assert all(m.episodic.size == 0 for m in b.memory)
    full = CognitionBatch(CognitionConfig(), N, D, A)
    outs_full = run(full, np.random.default_rng(6), 60)
    L = context_layout(A)
    assert np.abs(outs_full[-1].context[:, L["wm_action"]]).sum() > 0


def test_ablation_no_pacc_and_no_umpr():
    b = CognitionBatch(cognition("cpp_no_pacc"), N, D, A)
    outs = run(b, np.random.default_rng(7), 80)
    assert all((o.phase == APPROACH).all() for o in outs)
    assert all(np.allclose(o.entropy_scale, 1.0) for o in outs)
    b = CognitionBatch(cognition("cpp_no_umpr"), N, D, A)
    for o in run(b, np.random.default_rng(8), 80):
        np.testing.assert_allclose(o.theta, np.array([0.5, 0.6, 0.7])[o.phase])


@pytest.mark.parametrize("shared", [True, False])
def test_for_evaluation_copies_the_run_memory_and_never_writes_back(shared):
    rng = np.random.default_rng(0)
    run_batch = CognitionBatch(CognitionConfig(shared_episodic=shared), N, D, A)
    run(run_batch, rng, 60)
    before = pickle.dumps(run_batch.state_dict())
    ev = run_batch.for_evaluation(2)
    assert ev.num_envs == 2
    for i, mem in enumerate(ev.memory):
        assert mem.episodic is not run_batch.memory[i % N].episodic
        assert mem.episodic.size == run_batch.memory[i % N].episodic.size > 0
        assert mem.owner == N + i   # its own writer ids: the recency exclusion keeps every run memory
        assert mem.cosines(np.ones(D, np.float32))[0].size == mem.episodic.size
    assert (ev.memory[0].episodic is ev.memory[1].episodic) == shared
    for _ in range(40):   # evaluation steps write into the copies only
        ev.observe(rng.normal(size=(2, D)) + 2.0, np.zeros(2), rng.random(2), np.zeros(2), rng.random(2) * 0.3)
        ev.commit(rng.integers(0, A, 2))
    assert pickle.dumps(run_batch.state_dict()) == before
    assert ev.features is not run_batch.features


def test_evaluation_episodes_with_prefetch_play_as_deep_copies_of_the_run_memory():
    """Three evaluation batches (one episode each, as training.episodes.PerEpisode makes them) play
    side by side with their cosines prefetched together, against batches holding deep copies of the
    run's memory (the old for_evaluation): every output of every step is equal to the bit."""
    D_big, steps = 2048, 40   # the run's memory spans several FeatureRows blocks
    rng = np.random.default_rng(3)
    cfg = CognitionConfig(memory=MemoryConfig(episodic_capacity=300))
    run_batch = CognitionBatch(cfg, N, D_big, A)
    mem = run_batch.memory[0].episodic
    for i in range(300):   # full: the episodes' writes evict
        mem.insert(rng.normal(size=D_big).astype(np.float32), np.eye(A, dtype=np.float32)[i % A], float(rng.random()),
                   0.2 + float(rng.random()), i % 3, owner=0, episode=1, step=i)
    forks = [run_batch.for_evaluation(1) for _ in range(3)]
    copies = []
    for _ in range(3):
        ref = CognitionBatch(cfg, 1, D_big, A)
        ref.features = copy.deepcopy(run_batch.features)
        ref.memory[0].episodic, ref.memory[0].owner = copy.deepcopy(mem), N
        copies.append(ref)
    for t in range(steps):
        embs = [rng.normal(size=(1, D_big)) + 2.0 for _ in forks]
        inputs = [(rng.random(1) < 0.1).astype(float), rng.random(1), rng.random(1) * 0.1, rng.random(1) * 0.3]
        actions = rng.integers(0, A, 1)
        for ev, emb in zip(forks, embs):   # all episodes announce their step before any observes it
            ev.prefetch(emb)
        for ev, ref, emb in zip(forks, copies, embs):
            same(ev.observe(emb, *inputs), ref.observe(emb, *inputs))
            np.testing.assert_array_equal(ev.commit(actions), ref.commit(actions))
    for ev, ref in zip(forks, copies):
        assert ev.memory[0].episodic.writes > mem.writes   # the episodes evicted memories for their own
        np.testing.assert_array_equal(ev.memory[0].episodic.features, ref.memory[0].episodic.features)
