import copy
import math

import numpy as np
import pytest

from cpp_mujoco.cpp import (
    APPROACH,
    COMPLETE,
    EXPLORE,
    DualMemory,
    EpisodicMemory,
    MemoryConfig,
    context_dim,
    context_layout,
    observation_rmse,
    surprise,
    working_memory_attention,
)


def unit_with_cos(c):
    """3-d unit vector whose cosine with e1 is c."""
    return np.array([c, math.sqrt(max(0.0, 1 - c * c)), 0.0], dtype=np.float32)


E1 = np.array([1.0, 0.0, 0.0], dtype=np.float32)


# ------------------------------------------------------------------ Eq. 19 and epsilon_o
def test_surprise_eq19():
    assert surprise(1.0, 0.25, 0.125, True) == 1.875
    assert surprise(0.0, 0.5, 0.25, False) == 0.75
    assert surprise(0.3, 0.3, 0.0, False) == 0.0


def test_observation_rmse():
    o = np.zeros((2, 2, 3))
    p = np.zeros((2, 2, 3))
    p[0, 0, :] = 1.0                                          # 3 of 12 pixels off by 1 -> sqrt(3/12)
    assert observation_rmse(o, p) == pytest.approx(0.5)
    assert observation_rmse(o.astype(np.uint8), (p * 255).astype(np.uint8)) == pytest.approx(0.5)
    both = observation_rmse(np.stack([o, o]), np.stack([p, o]), batch=True)
    np.testing.assert_allclose(both, [0.5, 0.0])
    with pytest.raises(ValueError):
        observation_rmse(o, p[:1])


# ------------------------------------------------------------------ Eq. 20 and Eq. 7
def test_threshold_update_and_write_rule_eq20():
    em = EpisodicMemory(MemoryConfig(), 3, 2)
    a = np.zeros(2, np.float32)
    assert em.offer(E1, a, 0.0, 1.0, 0) and em.tau == pytest.approx(0.3)   # no history: tau_1 = tau_0
    assert not em.offer(E1, a, 0.0, 0.2, 0)
    assert em.tau == pytest.approx(0.9 * 0.3 + 0.1 * 1.0)                 # 0.37
    assert em.offer(E1, a, 0.0, 0.5, 0)
    assert em.tau == pytest.approx(0.9 * 0.37 + 0.1 * 0.6)                # median(1.0, 0.2) = 0.6 -> 0.393
    assert em.size == 2


def test_write_is_strictly_above_tau():
    em = EpisodicMemory(MemoryConfig(), 3, 2)
    assert not em.offer(E1, np.zeros(2), 0.0, 0.3, 0)                       # s == tau_0
    assert em.size == 0


def test_median_uses_last_ks_surprises_only():
    em = EpisodicMemory(MemoryConfig(surprise_window=50), 3, 2)
    for s in [0.0] * 60 + [5.0] * 50:
        em.offer(E1, np.zeros(2), 0.0, s, 0)
    tau_prev = em.tau
    em.offer(E1, np.zeros(2), 0.0, 0.0, 0)
    assert em.tau == pytest.approx(0.9 * tau_prev + 0.1 * 5.0)            # whole-history median would be 0


# ------------------------------------------------------------------ eviction
def test_eviction_of_lowest_surprise_at_capacity():
    em = EpisodicMemory(MemoryConfig(episodic_capacity=3), 3, 2)
    a = np.zeros(2, np.float32)
    for s in (0.5, 0.2, 0.9):
        assert em.insert(E1 * s, a, s, s, 0)
    assert em.insert(E1, a, 0.4, 0.4, 0)                                  # evicts 0.2 (slot 1)
    np.testing.assert_allclose(em.surprises, [0.5, 0.4, 0.9])
    np.testing.assert_allclose(em.rewards, [0.5, 0.4, 0.9])
    assert not em.insert(E1, a, 0.1, 0.1, 0)                              # the newcomer is the lowest
    np.testing.assert_allclose(em.surprises, [0.5, 0.4, 0.9])


def test_eviction_tie_takes_the_oldest():
    em = EpisodicMemory(MemoryConfig(episodic_capacity=3), 3, 2)
    a = np.zeros(2, np.float32)
    for s in (0.9, 0.5, 0.5):
        em.insert(E1, a, 0.0, s, 0)
    em.surprises[0] = 0.5                                                 # slots 0,1,2 tie; 0 is oldest
    em.insert(E1, a, 0.0, 0.6, 0)
    np.testing.assert_allclose(em.surprises, [0.6, 0.5, 0.5])
    em.insert(E1, a, 0.0, 0.7, 0)                                         # now slot 1 is the oldest 0.5
    np.testing.assert_allclose(em.surprises, [0.6, 0.7, 0.5])


# ------------------------------------------------------------------ Eqs. 21-22
def filled_memory(gamma, k=5):
    mem = DualMemory(MemoryConfig(gamma=gamma, retrieve_k=k, recency_exclusion=0), 3, 2)
    table = [(1.0, EXPLORE), (0.8, APPROACH), (0.5, APPROACH), (0.0, APPROACH), (-1.0, APPROACH), (0.9, COMPLETE)]
    for i, (c, ph) in enumerate(table):
        mem.episodic.insert(unit_with_cos(c), np.zeros(2), float(i), 1.0, ph, owner=7)
    return mem


def test_retrieval_order_eq21_gamma_0_7():
    mem = filled_memory(0.7)
    idx, score = mem.retrieve(E1, APPROACH)
    # B .56+.3=.86, A .7, C .35+.3=.65, F .63, D .3 ; E -.7+.3 = -.4 left out (K_r = 5)
    assert idx.tolist() == [1, 0, 2, 5, 3]
    np.testing.assert_allclose(score, [0.86, 0.7, 0.65, 0.63, 0.3], atol=1e-6)


def test_retrieval_order_gamma_extremes_and_ties():
    idx, _ = filled_memory(1.0).retrieve(E1, APPROACH)
    assert idx.tolist() == [0, 5, 1, 2, 3]                                 # pure cosine
    idx, _ = filled_memory(0.0).retrieve(E1, APPROACH)
    assert idx.tolist() == [1, 2, 3, 4, 0]                                 # phase only; ties -> lower slot
    idx, _ = filled_memory(0.7).retrieve(E1, COMPLETE)
    assert idx.tolist() == [5, 0, 1, 2, 3]                                 # F .93, A .7, B .56, C .35, D 0


def test_retrieval_partition_path_matches_full_sort():
    rng = np.random.default_rng(1)
    mem = DualMemory(MemoryConfig(recency_exclusion=0), 8, 2)
    feats = rng.normal(size=(40, 8)).astype(np.float32)
    phases = rng.integers(0, 3, 40)
    for f, p in zip(feats, phases):
        mem.episodic.insert(f, np.zeros(2), 0.0, 1.0, int(p), owner=3)
    q = rng.normal(size=8).astype(np.float32)
    cos = feats @ q / np.linalg.norm(feats, axis=1) / np.linalg.norm(q)
    want = np.argsort(-(0.7 * cos + 0.3 * (phases == 1)))[:5]
    idx, _ = mem.retrieve(q, 1)
    assert idx.tolist() == want.tolist()


def test_recency_exclusion_and_progress_term():
    mem = DualMemory(MemoryConfig(recency_exclusion=2, tau_0=-1.0), 3, 2)  # tau < 0: every step is stored
    for c in (0.1, 0.2, 0.3):
        mem.write(unit_with_cos(c), 0, 0.0, 1.0, EXPLORE)
    # written at steps 0,1,2; at step 3 the last 2 (steps 1, 2) are excluded
    idx, cos = mem.cosines(E1)
    assert idx.tolist() == [0]
    assert mem.max_similarity((idx, cos)) == pytest.approx(0.1)
    mem.reset()                                                            # new episode: all eligible
    assert mem.max_similarity(mem.cosines(E1)) == pytest.approx(0.3)
    assert DualMemory(MemoryConfig(), 3, 2).max_similarity(DualMemory(MemoryConfig(), 3, 2).cosines(E1)) is None


def test_reward_weighted_progress_term():
    mem = DualMemory(MemoryConfig(recency_exclusion=0, tau_0=-1.0, progress_similarity="reward_weighted"), 3, 2)
    for c, r in ((0.9, 0.0), (0.6, 0.5), (0.3, 2.0)):   # r^c above 1 counts as 1
        mem.write(unit_with_cos(c), 0, r, 1.0, EXPLORE)
    # max(0.9 * 0, 0.6 * 0.5, 0.3 * 1) = 0.3; the literal term would be 0.9
    assert mem.max_similarity(mem.cosines(E1)) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="valid: max_cos, reward_weighted"):
        MemoryConfig(progress_similarity="mean")


# ------------------------------------------------------------------ Eq. 6
def test_working_memory_attention_eq6_hand_computation():
    e = math.e
    z = e + 1 + 1 / e
    alpha = working_memory_attention(np.array([1.0, 0.0, -1.0]))
    np.testing.assert_allclose(alpha, [e / z, 1 / z, (1 / e) / z])
    np.testing.assert_allclose(alpha, [0.66524096, 0.24472847, 0.09003057], atol=1e-8)

    mem = DualMemory(MemoryConfig(working_capacity=3, tau_0=100.0), 2, 3)   # tau huge: nothing episodic
    for f, a, r in (([1, 0], 0, 1.0), ([0, 1], 1, 0.0), ([-1, 0], 2, 2.0)):
        mem.write(np.array(f, np.float32), a, r, 0.0, EXPLORE)
    assert mem.episodic.size == 0
    c = mem.context(np.array([1.0, 0.0], np.float32), EXPLORE)
    L = context_layout(3)
    assert c.shape == (context_dim(3),) == (14,)
    np.testing.assert_allclose(c[L["wm_action"]], [0.66524096, 0.24472847, 0.09003057], atol=1e-6)
    np.testing.assert_allclose(c[L["wm_reward"]], [0.66524096 + 2 * 0.09003057], atol=1e-6)
    np.testing.assert_allclose(c[L["wm_similarity"]], [0.66524096 - 0.09003057], atol=1e-6)  # sum alpha cos
    np.testing.assert_array_equal(c[:L["wm_action"].start], 0.0)           # no episodic memories


def test_working_memory_keeps_last_k_and_clears_per_episode():
    mem = DualMemory(MemoryConfig(working_capacity=2, tau_0=100.0), 2, 2)
    for r in (5.0, 1.0, 3.0):
        mem.write(np.array([1.0, 0.0], np.float32), 0, r, 0.0, EXPLORE)
    c = mem.context(np.array([1.0, 0.0], np.float32), EXPLORE)
    assert c[context_layout(2)["wm_reward"]][0] == pytest.approx(2.0)     # mean of the last 2: equal weights
    mem.reset()
    np.testing.assert_array_equal(mem.context(np.array([1.0, 0.0], np.float32), EXPLORE), 0.0)


def test_context_retrieved_blocks():
    mem = filled_memory(0.7, k=2)
    mem.episodic.actions[:6] = [[1, 0], [1, 0], [0, 1], [0, 1], [0, 1], [0, 1]]
    c = mem.context(E1, APPROACH)
    L = context_layout(2)
    assert c.shape == (context_dim(2),) == (12,)
    # top 2: slot 1 (cos .8, approach, r=1) and slot 0 (cos 1, explore, r=0), both took action 0
    assert mem.last_retrieved.tolist() == [1, 0]
    assert c[L["retrieved_reward"]][0] == pytest.approx(0.5)
    np.testing.assert_allclose(c[L["retrieved_phase_mix"]], [0.5, 0.5, 0.0])
    assert c[L["retrieved_similarity"]][0] == pytest.approx(0.9)           # mean cos of the two, not of all
    np.testing.assert_allclose(c[L["retrieved_action_mix"]], [1.0, 0.0])
    assert c[L["retrieved_fill"]][0] == 1.0                               # 2 of K_r = 2
    assert filled_memory(0.7, k=10).context(E1, APPROACH)[L["retrieved_fill"]][0] == pytest.approx(0.6)


# ------------------------------------------------------------------ ablation, checkpoints
def test_disabled_memory_no_dmis():
    mem = DualMemory(MemoryConfig(enabled=False, tau_0=-1.0), 3, 2)
    assert not mem.write(E1, 0, 1.0, 5.0, EXPLORE)
    assert mem.episodic.size == 0 and mem.working.size == 0
    np.testing.assert_array_equal(mem.context(E1, EXPLORE), np.zeros(context_dim(2)))
    assert mem.max_similarity(mem.cosines(E1)) is None


def test_state_dict_round_trip_exact_and_mismatch():
    rng = np.random.default_rng(2)
    cfg = MemoryConfig(episodic_capacity=16, recency_exclusion=3)
    mem = DualMemory(cfg, 6, 4)
    for t in range(40):
        if t == 20:
            mem.reset()
        mem.write(rng.normal(size=6).astype(np.float32), int(rng.integers(4)), float(rng.random()),
                  float(rng.random() * 2), int(rng.integers(3)))
    st = mem.state_dict()
    frozen = copy.deepcopy(st)
    mem2 = DualMemory(cfg, 6, 4)
    mem2.load_state_dict(st)
    assert mem2.episodic.tau == mem.episodic.tau and mem2.episodic.size == mem.episodic.size
    for _ in range(30):
        f = rng.normal(size=6).astype(np.float32)
        ph, s = int(rng.integers(3)), float(rng.random() * 2)
        np.testing.assert_array_equal(mem.context(f, ph), mem2.context(f, ph))
        assert mem.write(f, 1, 0.5, s, ph) == mem2.write(f, 1, 0.5, s, ph)
    # saved arrays are copies, not views of the live buffers
    for part in ("working", "episodic"):
        for key, val in frozen[part].items():
            np.testing.assert_array_equal(st[part][key], val)
    with pytest.raises(ValueError, match="shape"):
        DualMemory(MemoryConfig(episodic_capacity=32), 6, 4).load_state_dict(st)
    with pytest.raises(ValueError, match="feature/action dim"):
        DualMemory(cfg, 5, 4).load_state_dict(st)
    bad = mem.state_dict()
    bad["working"]["features"] = np.zeros((20, 7))
    with pytest.raises(ValueError, match="'features' has shape"):
        DualMemory(cfg, 6, 4).load_state_dict(bad)


def test_newcomer_tying_the_lowest_replaces_the_older_entry():
    em = EpisodicMemory(MemoryConfig(episodic_capacity=2), 3, 2)
    em.insert(E1, np.zeros(2), 1.0, 0.5, 0)
    em.insert(E1, np.zeros(2), 2.0, 0.9, 0)
    assert em.insert(E1, np.zeros(2), 3.0, 0.5, 0)            # tie with slot 0: the older one goes
    np.testing.assert_allclose(em.rewards, [3.0, 2.0])
    assert em.orders.tolist() == [2, 1]


# ------------------------------------------------------------------ f(o) rows: forks and queued queries
BIG_D = 2048   # 32 rows per FeatureRows block: a memory of a few hundred slots spans several blocks


def full_memory(rng, capacity=200, D=BIG_D, A=4):
    em = EpisodicMemory(MemoryConfig(episodic_capacity=capacity), D, A)
    for i in range(capacity):
        em.insert(rng.normal(size=D).astype(np.float32), np.eye(A, dtype=np.float32)[i % A], float(rng.random()),
                  1.0 + float(rng.random()), i % 3, owner=0, episode=1, step=i)
    assert em.rows.num_blocks > 4
    return em


def test_fork_stores_and_computes_what_a_deep_copy_does_bit_for_bit():
    """A fork (an evaluation episode's memory) and a deep copy of the run's memory take the same
    writes (Eq. 7 offers, evictions at capacity, plus an empty-slot append on a half-full memory):
    every cosine and every stored array stays equal to the bit, and the run's memory is untouched."""
    rng = np.random.default_rng(0)
    for capacity, fill in ((200, 200), (200, 90)):
        run = full_memory(rng, capacity)
        if fill < capacity:
            run = EpisodicMemory(run.cfg, BIG_D, 4)
            for i in range(fill):
                run.insert(rng.normal(size=BIG_D).astype(np.float32), np.zeros(4), 0.0, 1.0 + i, 0)
        before = copy.deepcopy(run.state_dict())
        fork, ref = run.fork(), copy.deepcopy(run)
        mem_f, mem_r = DualMemory(run.cfg, BIG_D, 4, episodic=fork, owner=1), DualMemory(run.cfg, BIG_D, 4, episodic=ref, owner=1)
        for t in range(60):
            f = rng.normal(size=BIG_D).astype(np.float32)
            np.testing.assert_array_equal(mem_f.cosines(f)[1], mem_r.cosines(f)[1])
            np.testing.assert_array_equal(mem_f.context(f, t % 3), mem_r.context(f, t % 3))
            s = float(rng.random() * 3)
            assert mem_f.write(f, t % 4, 0.5, s, t % 3) == mem_r.write(f, t % 4, 0.5, s, t % 3)
        assert fork.writes > run.writes and (fork.size > fill or fill == capacity)   # appended or evicted
        for key, val in ref.state_dict().items():
            np.testing.assert_array_equal(fork.state_dict()[key], val, err_msg=key)
        for key, val in before.items():
            np.testing.assert_array_equal(run.state_dict()[key], val, err_msg=key)


def test_forks_copy_the_blocks_they_write_while_they_share_a_pass():
    """Four forks whose cosines come from one pass over the snapshot copy only the blocks they write,
    until their own blocks would cost more than their share of that pass (over 3/4 of the blocks):
    then they hold all rows. A fork alone holds all rows from its first write (a deep copy's cost,
    paid only by an episode that writes). The values are a deep copy's throughout."""
    rng = np.random.default_rng(4)
    run = full_memory(rng)
    forks = [run.fork() for _ in range(4)]
    snapshot, R, nb = forks[0].rows._parent._blocks, forks[0].rows.rows_per_block, forks[0].rows.num_blocks
    ref = copy.deepcopy(run)
    queries = rng.normal(size=(4, BIG_D)).astype(np.float32)
    for fork, q in zip(forks, queries):
        fork.rows.queue(q)
    for fork, q in zip(forks, queries):
        fork.cosines_all(q)
    fork = forks[0]
    for b in range(nb):
        f = rng.normal(size=BIG_D).astype(np.float32)
        for m in (fork, ref):
            m.rows[b * R], m.norms[b * R] = f, float(np.linalg.norm(f))
        np.testing.assert_array_equal(fork.cosines_all(queries[0]), ref.cosines_all(queries[0]))
        shared = [np.shares_memory(fork.rows.row(c * R), snapshot) for c in range(nb)]
        assert shared == ([c > b for c in range(nb)] if b + 1 <= 0.75 * nb else [False] * nb), b
    alone = run.fork()
    alone.cosines_all(rng.normal(size=BIG_D).astype(np.float32))   # a query of its own: a pass for one
    assert all(np.shares_memory(alone.rows.row(c * R), snapshot) for c in range(nb))
    alone.insert(queries[1], np.zeros(4), 0.0, 9.0, 0)
    assert not any(np.shares_memory(alone.rows.row(c * R), snapshot) for c in range(nb))


def test_forks_share_one_snapshot_until_the_run_memory_changes():
    rng = np.random.default_rng(1)
    run = full_memory(rng)
    a, b = run.fork(), run.fork()
    assert a.rows._parent is b.rows._parent
    f = rng.normal(size=BIG_D).astype(np.float32)
    run.insert(f, np.zeros(4), 0.0, 9.0, 0)                     # evicts a slot of the run's memory
    c = run.fork()
    assert c.rows._parent is not a.rows._parent
    i = int(np.flatnonzero(run.surprises == 9.0)[0])
    np.testing.assert_array_equal(c.features[i], f)
    assert not np.array_equal(a.features[i], f)                  # the earlier forks keep what they forked
    with pytest.raises(ValueError, match="frozen"):
        run.rows.fork()


def test_queued_queries_give_the_bits_of_one_query_at_a_time():
    """Queries queued on one memory, or on forks of one snapshot, are computed in one pass over the
    blocks: each gets exactly the cosines it gets alone, whatever the others; a write between queue
    and read is seen."""
    rng = np.random.default_rng(2)
    run = full_memory(rng)
    queries = rng.normal(size=(5, BIG_D)).astype(np.float32)
    alone = [copy.deepcopy(run).cosines_all(q) for q in queries]
    for q in queries:
        run.rows.queue(q)
    for q, ref in zip(queries[::-1], alone[::-1]):
        np.testing.assert_array_equal(run.cosines_all(q), ref)
    forks = [run.fork() for _ in queries]
    forks[1].insert(queries[0], np.zeros(4), 0.0, 5.0, 0)       # one fork has written: rows of its own
    own = copy.deepcopy(forks[1]).cosines_all(queries[1])
    for fork, q in zip(forks, queries):
        fork.rows.queue(q)
    for i, (fork, q) in enumerate(zip(forks, queries)):
        np.testing.assert_array_equal(fork.cosines_all(q), own if i == 1 else alone[i])
    run.rows.queue(queries[2])
    run.insert(queries[3], np.zeros(4), 0.0, 6.0, 0)
    np.testing.assert_array_equal(run.cosines_all(queries[2]), copy.deepcopy(run).cosines_all(queries[2]))
