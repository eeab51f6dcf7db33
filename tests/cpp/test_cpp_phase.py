import numpy as np
import pytest

from cpp_mujoco.cpp import APPROACH, COMPLETE, EXPLORE, PhaseConfig, PhaseController


def feed(pc, rewards, sim=None):
    for r in rewards:
        pc.update(r, sim)
    return pc.phase


def test_progress_eq15_fixed_window_and_memory_term():
    pc = PhaseController()
    pc.update(0.5)
    assert pc.progress == pytest.approx(0.5 / 20)          # sum / k, k = 20
    pc.update(0.5, memory_similarity=0.3)
    assert pc.progress == pytest.approx(1.0 / 20 + 0.3)
    pc.update(0.5, memory_similarity=None)                 # empty memory -> term 0
    assert pc.progress == pytest.approx(1.5 / 20)
    feed(pc, [1.0] * 30)                                   # window keeps the last 20 only
    assert pc.progress == pytest.approx(1.0)


def test_progress_available_window_mode():
    pc = PhaseController(PhaseConfig(window_mode="available"))
    assert pc.update(0.5) == APPROACH                      # 0.5 / 1 > 0.4
    assert pc.progress == pytest.approx(0.5)


def test_explore_to_approach_strictly_above_0_4():
    pc = PhaseController()
    assert feed(pc, [0.5] * 16) == EXPLORE                 # 8 / 20 == 0.4: not > 0.4
    assert pc.progress == 0.4 and not pc.changed
    assert pc.update(0.5) == APPROACH                      # 8.5 / 20 = 0.425
    assert pc.changed and pc.prev_phase == EXPLORE


def test_approach_to_complete_strictly_above_0_7():
    pc = PhaseController()
    feed(pc, [0.5] * 20)
    assert pc.phase == APPROACH and pc.progress == 0.5
    assert pc.update(0.5, memory_similarity=0.19) == APPROACH   # 0.69
    assert pc.update(0.5, memory_similarity=0.2) == APPROACH    # 0.7: not > 0.7
    assert pc.progress == 0.7
    assert pc.update(0.5, memory_similarity=0.21) == COMPLETE   # 0.71
    assert pc.changed


def test_one_transition_per_step_and_no_downward_transition():
    pc = PhaseController()
    assert pc.update(0.5, memory_similarity=0.9) == APPROACH    # 0.925 > 0.7 but explore only goes to approach
    assert pc.update(0.5, memory_similarity=0.9) == COMPLETE
    assert pc.update(0.5, memory_similarity=0.9) == COMPLETE    # no state above complete
    # progress collapses but rewards stay >= epsilon (no stagnation): Eq. 16 keeps phi_{t-1}
    assert feed(pc, [0.06] * 60, sim=-0.5) == COMPLETE
    assert pc.progress < 0.4


def test_stagnation_at_exactly_lambda_m():
    pc = PhaseController()
    feed(pc, [1.0] * 10)                                   # approach after 9 steps (0.45 > 0.4)
    assert pc.phase == APPROACH
    feed(pc, [0.0] * 40)                                   # window: 10 ones + 40 lows; 40 > 0.8*50 is False
    assert pc.phase == APPROACH and not pc.stagnant
    assert pc.update(0.0) == EXPLORE                        # 41 lows in the last 50 -> Eq. 18
    assert pc.stagnant and pc.changed


def test_stagnation_threshold_uses_strict_epsilon_and_overrides_eq16():
    pc = PhaseController()
    feed(pc, [0.05] * 50)                                  # r == epsilon is productive (I[r < eps] = 0)
    assert not pc.stagnant
    pc2 = PhaseController()
    feed(pc2, [0.04] * 41)
    assert pc2.stagnant
    # high memory similarity would move explore -> approach (Eq. 16) but stagnation keeps explore
    assert pc2.update(0.04, memory_similarity=0.95) == EXPLORE
    assert pc2.progress > 0.4


def test_eta_per_phase():
    pc = PhaseController()
    got = []
    for phase in (EXPLORE, APPROACH, COMPLETE):
        pc.phase = phase
        got.append((pc.w_explore, pc.entropy_scale, pc.theta_base, tuple(pc.one_hot())))
    assert got == [(0.8, pytest.approx(1.6), 0.5, (1.0, 0.0, 0.0)),
                   (0.5, pytest.approx(1.0), 0.6, (0.0, 1.0, 0.0)),
                   (0.2, pytest.approx(0.4), 0.7, (0.0, 0.0, 1.0))]
    assert pc.one_hot().dtype == np.float32


def test_reset_returns_to_explore_and_clears_windows():
    pc = PhaseController()
    feed(pc, [1.0] * 30, sim=0.5)
    assert pc.phase == COMPLETE
    pc.reset()
    assert pc.phase == EXPLORE and pc.progress == 0.0
    assert pc.update(0.0) == EXPLORE and pc.progress == 0.0


def test_fixed_phase_ablation_no_pacc():
    pc = PhaseController(PhaseConfig(fixed_phase="approach"))
    assert pc.phase == APPROACH
    feed(pc, [1.0] * 30, sim=0.9)                          # would reach complete
    assert pc.phase == APPROACH and not pc.changed
    feed(pc, [0.0] * 60)                                   # would be stagnant -> explore
    assert pc.stagnant and pc.phase == APPROACH
    pc.reset()
    assert pc.phase == APPROACH
    assert (pc.w_explore, pc.entropy_scale, pc.theta_base) == (0.5, 1.0, 0.6)


def test_memory_term_switch_no_dmis():
    pc = PhaseController(PhaseConfig(use_memory_term=False))
    pc.update(0.2, memory_similarity=0.9)
    assert pc.progress == pytest.approx(0.01)
    assert pc.phase == EXPLORE


def test_state_dict_round_trip_and_mismatch():
    pc = PhaseController()
    feed(pc, [0.5, 0.0, 1.0, 0.02] * 9, sim=0.1)
    st = pc.state_dict()
    pc2 = PhaseController()
    pc2.load_state_dict(st)
    assert pc2.state_dict().keys() == st.keys()
    for r in [0.0] * 45 + [0.9] * 5:
        assert pc.update(r, 0.3) == pc2.update(r, 0.3)
        assert pc.progress == pc2.progress and pc.stagnant == pc2.stagnant
    with pytest.raises(ValueError, match="stagnation_window"):
        PhaseController(PhaseConfig(stagnation_window=30)).load_state_dict(st)
