"""Hand-computed values of UMPR, DMIS, r^c and the CognitionBatch wiring that the other cognition
tests leave open (each test pins one number or decision that a plausible slip would change)."""

import math

import numpy as np
import pytest

from cpp_mujoco.cpp import (
    APPROACH,
    EXPLORE,
    CognitionBatch,
    CognitionConfig,
    DualMemory,
    EpisodicMemory,
    MemoryConfig,
    Regulator,
    RegulatorConfig,
    cognitive_reward,
    context_layout,
    jump_flag,
    peak_near_center,
)

A = 12
E1 = np.array([1.0, 0.0, 0.0], dtype=np.float32)


def unit_with_cos(c):
    """3-d unit vector whose cosine with e1 is c."""
    return np.array([c, math.sqrt(max(0.0, 1 - c * c)), 0.0], dtype=np.float32)


# ------------------------------------------------------------------ UMPR
def test_ratio_uncertainty_norm_is_u_over_u_bar_minus_one():
    reg = Regulator(RegulatorConfig(uncertainty_norm="ratio"))
    reg.update(0.0, 0.2, 0.5, 0.6)        # U = .1 + .15 + .2 * .05 = .26 = U_bar: z = 0
    assert reg.u_term == 0.0
    theta = reg.update(0.0, 0.6, 0.5, 0.6)  # U = .3 + .15 + .01 = .46, U_bar = (.26 + .46) / 2 = .36
    z = 0.46 / 0.36 - 1.0                 # 0.27778
    assert reg.u_term == pytest.approx(0.1 * z, abs=1e-12)
    assert theta == pytest.approx(0.6 - 0.1 - 0.02 - 0.1 * z, abs=1e-12)


def test_reset_empties_the_reward_window():
    reg = Regulator(RegulatorConfig(lambda_u=0.0))
    for _ in range(20):
        reg.update(1.0, 0.0, 0.0, 0.6)    # r_bar = 1: T = +0.1
    assert reg.theta == pytest.approx(0.7)
    reg.reset()
    theta = reg.update(0.0, 0.0, 0.0, 0.6)
    assert reg.r_bar == 0.0               # 0 / 20, not (19 + 0) / 20 from the old episode
    assert theta == pytest.approx(0.6 - 0.1 - 0.01)


def test_regulator_jump_compares_with_theta_including_the_u_term():
    reg = Regulator()                     # lambda_U = 0.1
    reg.update(0.0, 0.2, 0.5, 0.6)        # U = .26
    theta = reg.update(0.0, 0.6, 0.5, 0.6)  # U = .46, z = 1: theta = .6 - .1 - .02 - .1 = .38
    assert reg.u_term == pytest.approx(0.1) and theta == pytest.approx(0.38)
    M = np.zeros((8, 8)); M[4, 4] = 0.45  # .38 < .45 < .48 (theta without the U term)
    assert reg.jump(M)


def test_peak_near_center_boundaries():
    # 6 x 6, tolerance .25: centre (2.5, 2.5), reach 1.5 on each axis; |1 - 2.5| = 1.5 is inside (<=)
    M = np.zeros((6, 6)); M[1, 4] = 1.0
    assert peak_near_center(M, 0.25)
    M = np.zeros((6, 6)); M[0, 2] = 1.0   # |0 - 2.5| = 2.5 > 1.5
    assert not peak_near_center(M, 0.25)
    # 6 x 10: rows reach .25 * 6 = 1.5 around 2.5, columns .25 * 10 = 2.5 around 4.5
    M = np.zeros((6, 10)); M[2, 2] = 1.0  # |2 - 4.5| = 2.5 <= 2.5
    assert peak_near_center(M, 0.25)
    M = np.zeros((10, 6)); M[2, 2] = 1.0  # rows: |2 - 4.5| = 2.5 <= 2.5; columns |2 - 2.5| = .5
    assert peak_near_center(M, 0.25)
    M = np.zeros((10, 6)); M[4, 0] = 1.0  # columns: |0 - 2.5| = 2.5 > 1.5
    assert not peak_near_center(M, 0.25)
    # 8 x 8: the centre is 3.5, not 4: row 6 is 2.5 away, beyond the reach 2
    M = np.zeros((8, 8)); M[6, 3] = 0.9
    assert not peak_near_center(M, 0.25) and not jump_flag(M, 0.5, 0.25)
    M = np.zeros((8, 8)); M[1, 1] = 0.9   # 2.5 on both axes
    assert not peak_near_center(M, 0.25)


# ------------------------------------------------------------------ DMIS
def test_attention_temperature_divides_the_cosines():
    mem = DualMemory(MemoryConfig(working_capacity=2, tau_0=100.0, attention_temperature=0.5), 2, 2)
    mem.write(np.array([1.0, 0.0], np.float32), 0, 1.0, 0.0, EXPLORE)
    mem.write(np.array([0.0, 1.0], np.float32), 1, 0.0, 0.0, EXPLORE)
    c = mem.context(np.array([1.0, 0.0], np.float32), EXPLORE)
    # cos = (1, 0); alpha = softmax(cos / .5) = (e^2, 1) / (e^2 + 1)
    a0 = math.exp(2.0) / (math.exp(2.0) + 1.0)   # 0.880797
    L = context_layout(2)
    np.testing.assert_allclose(c[L["wm_action"]], [a0, 1 - a0], atol=1e-6)
    np.testing.assert_allclose(c[L["wm_reward"]], [a0], atol=1e-6)
    np.testing.assert_allclose(c[L["wm_similarity"]], [a0], atol=1e-6)


def test_threshold_uses_the_median_not_the_mean():
    em = EpisodicMemory(MemoryConfig(), 3, 2)
    a = np.zeros(2, np.float32)
    em.offer(E1, a, 0.0, 0.0, 0)          # no history: tau = .3
    em.offer(E1, a, 0.0, 0.0, 0)          # median(0) = 0: tau = .27
    assert em.offer(E1, a, 0.0, 3.0, 0)   # median(0, 0) = 0: tau = .243
    assert em.offer(E1, a, 0.0, 0.25, 0)  # median(0, 0, 3) = 0 (the mean would be 1): tau = .2187
    assert em.tau == pytest.approx(0.3 * 0.9 ** 3, abs=1e-12)
    assert not em.offer(E1, a, 0.0, 0.0, 0)
    assert em.tau == pytest.approx(0.9 * 0.2187 + 0.1 * 0.125, abs=1e-12)   # median(0, 0, 3, .25)


def test_retrieved_similarity_with_excluded_slots():
    """With the recency exclusion the eligible cosines are not indexed by slot: out[4] is the mean
    cosine of the retrieved slots themselves."""
    mem = DualMemory(MemoryConfig(retrieve_k=1, recency_exclusion=1), 3, 2)   # owner 0, episode 0, t 0
    em = mem.episodic
    em.insert(unit_with_cos(0.9), np.zeros(2), 0.1, 1.0, EXPLORE, owner=0, episode=0, step=0)  # own, recent
    em.insert(unit_with_cos(0.8), np.array([0.0, 1.0]), 0.7, 1.0, EXPLORE, owner=7)
    em.insert(unit_with_cos(0.5), np.array([1.0, 0.0]), 0.3, 1.0, EXPLORE, owner=7)
    c = mem.context(E1, EXPLORE)
    L = context_layout(2)
    assert mem.last_retrieved.tolist() == [1]                 # slot 0 excluded; .7 * .8 + .3 beats .7 * .5 + .3
    assert c[L["retrieved_similarity"]][0] == pytest.approx(0.8, abs=1e-6)
    assert c[L["retrieved_reward"]][0] == pytest.approx(0.7)
    np.testing.assert_allclose(c[L["retrieved_action_mix"]], [0.0, 1.0])


# ------------------------------------------------------------------ r^c
def test_cognitive_reward_clips_the_rescaled_score_at_one():
    r = np.array([0.0, 1.0, 0.0])
    s = np.array([0.5, 0.9, 0.2])
    # (s - .1) / .2 = 2, 4, .5 -> clipped to 1, 1, .5; the extrinsic reward is not clipped
    np.testing.assert_allclose(cognitive_reward(r, s, (0.1, 0.3)), [1.0, 2.0, 0.5])


# ------------------------------------------------------------------ CognitionBatch wiring
def test_each_module_gets_its_own_r_c():
    """PACC and memory get r + s; UMPR gets r + clip(s / 0.1, 0, 1) (its own score_range)."""
    cfg = CognitionConfig(regulator=RegulatorConfig(score_range=(0.0, 0.1)))
    b = CognitionBatch(cfg, 1, 4, A)
    out = b.observe(np.ones((1, 4)), [0.0], [0.05], [0.0], [0.0])
    assert out.progress[0] == pytest.approx(0.05 / 20)           # PACC: r^c = .05
    assert b.regulator[0]._rewards[-1] == pytest.approx(0.5)     # UMPR: .05 / .1
    # UMPR: r_bar = .5 / 20 = .025 < .05 -> T = -.1; .5 > .05 -> c = 0; one U value: no U term
    assert out.theta[0] == pytest.approx(0.5 - 0.1)
    b.commit([4])
    assert b.memory[0].working.rewards[0] == pytest.approx(0.05)  # memory: PACC's r^c


def test_uncertainty_wiring_obs_error_and_reward_error():
    b = CognitionBatch(CognitionConfig(), 1, 4, A)
    out = b.observe(np.ones((1, 4)), [1.0], [0.25], [0.5], [0.125])
    # U = .5 eps_o + .3 |r - r_hat| + .2 |r_bar - .05|, r = 1 (extrinsic), r_bar = 1.25 / 20
    want = 0.5 * 0.125 + 0.3 * 0.5 + 0.2 * abs(1.25 / 20 - 0.05)   # .0625 + .15 + .0025 = .215
    assert out.uncertainty[0] == pytest.approx(want, abs=1e-12)


def test_surprise_counts_this_steps_phase_change():
    b = CognitionBatch(CognitionConfig(), 1, 4, A)
    # r^c = 9: Progress = 9 / 20 = .45 > .4 -> explore -> approach at this step
    out = b.observe(np.ones((1, 4)), [0.0], [9.0], [0.0], [0.25])
    assert out.phase[0] == APPROACH
    assert out.surprise[0] == pytest.approx(0.0 + 0.25 + 1.0)    # |r - r_hat| + eps_o + I[phase changed]
    assert b.commit([2])[0]                                        # 1.25 > tau_0
    em = b.memory[0].episodic
    assert em.phases[0] == APPROACH and em.surprises[0] == pytest.approx(1.25)   # phi_t, not phi_{t-1}
    # next step: Progress .45 (own memory excluded by recency), no change: no indicator
    out = b.observe(np.ones((1, 4)), [0.0], [0.0], [0.0], [0.25])
    assert out.phase[0] == APPROACH
    assert out.surprise[0] == pytest.approx(0.25)


def test_context_retrieves_with_this_steps_phase():
    b = CognitionBatch(CognitionConfig(memory=MemoryConfig(retrieve_k=1)), 1, 4, A)
    em = b.memory[0].episodic
    f = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
    em.insert(f, np.zeros(A), 0.2, 1.0, EXPLORE, owner=5)
    em.insert(f, np.zeros(A), 0.8, 1.0, APPROACH, owner=5)
    # first feature = e / ||e|| = f: both cosines 1; Progress = 0 + 1 > .4 -> approach
    out = b.observe(f[None], [0.0], [0.0], [0.0], [0.0])
    assert out.phase[0] == APPROACH and out.progress[0] == pytest.approx(1.0)
    L = context_layout(A)
    # sim: explore memory .7, approach memory .7 + .3 = 1 -> the approach memory
    assert out.context[0][L["retrieved_reward"]][0] == pytest.approx(0.8)
    np.testing.assert_allclose(out.context[0][L["retrieved_phase_mix"]], [0.0, 1.0, 0.0])


def test_commit_gives_each_env_its_own_action():
    b = CognitionBatch(CognitionConfig(), 2, 4, A)
    b.observe(np.ones((2, 4)), [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    b.commit(np.array([3, 5]))
    assert b.memory[0].working.actions[0].argmax() == 3
    assert b.memory[1].working.actions[0].argmax() == 5
    np.testing.assert_array_equal(b.memory[1].working.actions[0], np.eye(A)[5])


def test_similarities_use_the_centred_features():
    cfg = CognitionConfig(memory=MemoryConfig(recency_exclusion=0))
    b = CognitionBatch(cfg, 1, 2, A)
    b.observe(np.array([[2.0, 0.0]]), [0.0], [0.0], [0.0], [1.0])   # f = (1, 0); surprise 1 > .3
    assert b.commit([0])[0]
    # mean is now (2, 0): e = (2, 2) -> centred (0, 2) -> f = (0, 1), cos 0 with the stored (1, 0)
    # (the raw embedding's cosine would be .707)
    out = b.observe(np.array([[2.0, 2.0]]), [0.0], [0.0], [0.0], [0.0])
    assert out.progress[0] == pytest.approx(0.0, abs=1e-7)
    assert out.context[0][context_layout(A)["retrieved_similarity"]][0] == pytest.approx(0.0, abs=1e-7)
