import numpy as np
import pytest

from cpp_mujoco.cpp import Regulator, RegulatorConfig, jump_flag, peak_near_center


def literal():
    return Regulator(RegulatorConfig(lambda_u=0.0))


def feed(reg, rewards, theta_base=0.6, obs_error=0.0, reward_error=0.0):
    for r in rewards:
        reg.update(r, obs_error, reward_error, theta_base)
    return reg.theta


# ------------------------------------------------------------------ Eqs. 23-24
def test_uncertainty_eq24():
    reg = Regulator()
    reg.update(0.0, 0.2, 0.5, 0.6)
    assert reg.eps_trend == pytest.approx(0.05)             # |0/20 - 0.05|
    assert reg.uncertainty == pytest.approx(0.5 * 0.2 + 0.3 * 0.5 + 0.2 * 0.05)   # 0.26
    reg.update(1.0, 0.2, 0.5, 0.6)                          # r_bar = 1/20 = 0.05 -> eps_trend 0
    assert reg.eps_trend == pytest.approx(0.0)
    assert reg.uncertainty == pytest.approx(0.25)
    reg = Regulator()
    feed(reg, [0.45] * 25, obs_error=0.1)                   # window holds the last N_r = 20
    assert reg.r_bar == pytest.approx(0.45)
    assert reg.uncertainty == pytest.approx(0.05 + 0.2 * 0.4)


# ------------------------------------------------------------------ Eqs. 25-28 with lambda_U = 0
def test_theta_trend_cases_eq26():
    assert feed(literal(), [0.0]) == pytest.approx(0.6 - 0.1 - 0.01)     # r_bar < 0.05, c = 1
    assert feed(literal(), [0.5] * 20) == pytest.approx(0.7)             # r_bar > 0.2
    assert feed(literal(), [0.1] * 20) == pytest.approx(0.6)             # in between
    assert feed(literal(), [1.0]) == pytest.approx(0.6)                  # r_bar == 0.05: not < 0.05
    assert feed(literal(), [1.0] * 4) == pytest.approx(0.6)              # r_bar == 0.2: not > 0.2
    assert feed(literal(), [1.0] * 5) == pytest.approx(0.7)              # r_bar == 0.25
    assert feed(literal(), [1.0] * 20, theta_base=0.5) == pytest.approx(0.6)


def test_theta_stagnation_counter_eqs27_28():
    reg = literal()
    feed(reg, [1.0] * 20)
    feed(reg, [0.05] * 5)                                   # r == 0.05 is not > 0.05: counts
    assert reg.counter == 5 and reg.stagnation == pytest.approx(0.05)
    assert reg.theta == pytest.approx(0.6 + 0.1 - 0.05)     # r_bar = (15 + 0.25)/20 > 0.2
    feed(reg, [0.05] * 10)
    assert reg.counter == 15 and reg.theta == pytest.approx(0.6 + 0.1 - 0.15)
    feed(reg, [0.05])
    assert reg.counter == 16 and reg.stagnation == pytest.approx(0.15)   # capped
    feed(reg, [0.06])                                       # > 0.05: c_t = 0
    assert reg.counter == 0 and reg.stagnation == 0.0
    assert reg.r_bar == pytest.approx((3 + 16 * 0.05 + 0.06) / 20)   # 0.193: T = 0
    assert reg.theta == pytest.approx(0.6)


def test_reset_clears_counter_and_window_keeps_u_bar():
    reg = Regulator()
    feed(reg, [0.0] * 10, obs_error=0.3)
    u_bar, n = reg.u_bar, reg.u_count
    reg.reset()
    assert reg.counter == 0 and reg.u_bar == u_bar and reg.u_count == n
    assert feed(reg, [0.0], obs_error=0.3) + reg.u_term == pytest.approx(0.6 - 0.1 - 0.01)
    assert reg.counter == 1


# ------------------------------------------------------------------ the U term
STEPS = [(0.2, 0.5), (0.6, 0.5), (0.0, 0.0), (10.0, 0.0)]   # (eps_o, eps_r), r^c = 0 throughout


def test_theta_uncertainty_term_is_standardised_and_clipped():
    reg = Regulator()                                        # lambda_U = 0.1
    got = [reg.update(0.0, eo, er, 0.6) for eo, er in STEPS]
    # U = .26, .46, .01, 5.01 (0.5 eps_o + 0.3 eps_r + 0.2 |0 - 0.05|). Running mean and variance
    # including U_t: (.26, 0), (.36, .01), (.24333, .033889), (1.435, 4.285625).
    want = [0.6 - 0.1 - 0.01 - 0.0,                          # one value: no spread, no U term
            0.6 - 0.1 - 0.02 - 0.1 * 1.0,                    # (.46 - .36) / .1 = 1
            0.6 - 0.1 - 0.03 + 0.1 * 1.0,                    # (.01 - .24333) / .18409 = -1.27 -> -1
            0.6 - 0.1 - 0.04 - 0.1 * 1.0]                    # (5.01 - 1.435) / 2.0702 = 1.73 -> 1
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose([reg.u_bar, reg.u_var], [1.435, 4.285625], atol=1e-9)


def test_theta_uncertainty_term_inside_the_clip():
    reg = Regulator()
    reg.update(0.0, 0.2, 0.5, 0.6)                           # U = .26
    reg.update(0.0, 0.6, 0.5, 0.6)                           # U = .46: mean .36, variance .01
    theta = reg.update(0.0, 0.8, 0.0, 0.6)                   # U = .41
    mean = 0.36 + (0.41 - 0.36) / 3
    var = (2 / 3) * (0.01 + (1 / 3) * 0.05 ** 2)
    z = (0.41 - mean) / var ** 0.5                           # 0.392
    assert reg.u_term == pytest.approx(0.1 * z, abs=1e-12)
    assert theta == pytest.approx(0.6 - 0.1 - 0.03 - 0.1 * z, abs=1e-12)


def test_u_statistics_turn_exponential_after_the_warm_up():
    reg = Regulator(RegulatorConfig(u_bar_decay=0.5))        # exact for 2 values, then EMA weight .5
    for u in (1.0, 3.0, 7.0):
        reg.update(1.0, 2.0 * u, 0.0, 0.6)                   # r_bar = 0.05, .1, .15: eps_trend varies
    us = [0.5 * 2.0 * u + 0.2 * abs(k / 20 - 0.05) for k, u in zip((1, 2, 3), (1.0, 3.0, 7.0))]
    mean, var = 0.0, 0.0
    for n, u in enumerate(us, 1):
        w = max(1 / n, 0.5)
        d = u - mean
        mean += w * d
        var = (1 - w) * (var + w * d * d)
    assert reg.u_bar == pytest.approx(mean) and reg.u_var == pytest.approx(var)


def test_lambda_u_zero_is_literal_eq25():
    reg = literal()
    got = [reg.update(0.0, eo, er, 0.6) for eo, er in STEPS]
    np.testing.assert_allclose(got, [0.49, 0.48, 0.47, 0.46], atol=1e-12)


def test_constant_uncertainty_has_no_u_term():
    reg = Regulator()
    for _ in range(5):
        reg.update(0.0, 0.3, 0.0, 0.6)                      # U constant: sd(U) = 0
    assert reg.u_term == 0.0 and np.isfinite(reg.theta)
    reg2 = Regulator()
    reg2.update(1.0, 0.0, 0.0, 0.6)                         # U = 0 on the first step: no U term
    assert reg2.u_term == 0.0 and reg2.theta == pytest.approx(0.6)


def test_no_umpr_ablation_theta_is_base():
    reg = Regulator(RegulatorConfig(modulate=False))
    for (eo, er), base in zip(STEPS, (0.5, 0.6, 0.7, 0.6)):
        assert reg.update(0.0, eo, er, base) == base
    assert reg.uncertainty == pytest.approx(5.01)           # still computed for logging


# ------------------------------------------------------------------ Eq. 12
def test_peak_near_center_and_jump_flag():
    M = np.zeros((8, 8))
    M[4, 4] = 0.9                                           # centre (3.5, 3.5), tolerance 0.25 * 8 = 2
    assert peak_near_center(M, 0.25)
    assert jump_flag(M, 0.8, 0.25)
    assert not jump_flag(M, 0.9, 0.25)                      # max must be > theta
    M2 = np.zeros((8, 8)); M2[1, 3] = 0.9                  # |1 - 3.5| = 2.5 > 2
    assert not peak_near_center(M2, 0.25) and not jump_flag(M2, 0.5, 0.25)
    assert jump_flag(M2, 0.5, 0.5)                          # tolerance 4
    M3 = np.zeros((8, 8)); M3[2, 5] = 0.9                  # 1.5 and 1.5
    assert jump_flag(M3, 0.5, 0.25)
    M4 = np.zeros((6, 10)); M4[2, 0] = 0.9                 # non-square: |0 - 4.5| > 2.5
    assert not peak_near_center(M4, 0.25)
    with pytest.raises(ValueError):
        peak_near_center(np.zeros((2, 2, 1)), 0.25)


def test_regulator_jump_uses_current_theta():
    reg = literal()
    M = np.zeros((8, 8)); M[3, 4] = 0.55
    reg.update(0.0, 0.0, 0.0, 0.6)                          # theta = .49
    assert reg.jump(M)
    feed(reg, [1.0] * 20)                                   # theta = .7
    assert not reg.jump(M)


def test_state_dict_round_trip_and_mismatch():
    reg = Regulator()
    rng = np.random.default_rng(0)
    for _ in range(33):
        reg.update(float(rng.random() * 0.3), float(rng.random()), float(rng.random()), 0.6)
    st = reg.state_dict()
    reg2 = Regulator()
    reg2.load_state_dict(st)
    for _ in range(30):
        args = (float(rng.random() * 0.3), float(rng.random()), float(rng.random()), 0.5)
        assert reg.update(*args) == reg2.update(*args)
        assert reg.uncertainty == reg2.uncertainty and reg.counter == reg2.counter
    with pytest.raises(ValueError, match="reward_window"):
        Regulator(RegulatorConfig(reward_window=10)).load_state_dict(st)
