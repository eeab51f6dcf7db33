"""Hand-computed jump-label and cognition values that the other tests leave open: the
zoomed-score gate at equality, past-the-end pushes with a CPP decision, which θ the acting step's
Eq. 12 decision reads (and that the labels follow it), and what the policy is handed (and
committed) at an episode boundary."""

import types

import numpy as np
import pytest

from cpp_mujoco.cpp.acting import THETA_KEY, Cognition
from cpp_mujoco.cpp.observer import CognitionObserver
from cpp_mujoco.ls_imagine.jump_labels import JumpLabeler
from cpp_mujoco.ls_imagine.observer import AffordanceObserver
from cognition_configs import cognition, collect_step

SIZE = 8


# ------------------------------------------------------------------ JumpLabeler
def test_zoomed_gate_is_inclusive():
    lab = JumpLabeler()
    lab.push(score=0.0, concentration=0.0)
    lab.push(score=1.0, concentration=0.0)        # s history (0, 1): mean .5, population std .5
    res = lab.push(score=0.25, concentration=0.0, zoom_score=1.25, decision=True)   # 1.25 >= .25 + 2 * .5
    assert res.is_zoomed and res.jump
    # s history (0, 1, .25): mean 5/12, std sqrt(((5/12)^2 + (7/12)^2 + (1/6)^2) / 3) = .42492
    std = np.sqrt(((5 / 12) ** 2 + (7 / 12) ** 2 + (1 / 6) ** 2) / 3)
    res = lab.push(score=0.25, concentration=0.0, zoom_score=0.25 + 2 * std - 1e-6, decision=True)
    assert res.zoom and not res.is_zoomed and not res.jump


def test_step_gate_measures_the_gain_in_one_step_score_changes():
    lab = JumpLabeler(gate_spread="step")
    for s in (0.0, 0.1, 0.3):                     # changes 0.1, 0.2: population std 0.05
        lab.push(score=s, concentration=0.0)
    res = lab.push(score=0.3, concentration=0.0, zoom_score=0.4, decision=True)       # 0.4 >= 0.3 + 2 * 0.05
    assert res.is_zoomed and res.jump
    # changes 0.1, 0.2, 0.0: std sqrt(2/300); LS-Imagine's std(s) of (0, .1, .3, .3) would be 0.13
    std = np.sqrt(((0.1 - 0.1) ** 2 + (0.2 - 0.1) ** 2 + (0.0 - 0.1) ** 2) / 3)
    res = lab.push(score=0.3, concentration=0.0, zoom_score=0.3 + 2 * std - 1e-6, decision=True)
    assert res.zoom and not res.is_zoomed
    # an episode boundary is not a score change: the next episode's first push adds none
    lab.flush_episode_end()
    n = lab.ds_stats.n
    lab.push(score=0.9, concentration=0.0)
    assert lab.ds_stats.n == n
    lab.push(score=0.8, concentration=0.0)
    assert lab.ds_stats.n == n + 1
    state = lab.state_dict()
    again = JumpLabeler(gate_spread="step")
    again.load_state_dict(state)
    assert again.state_dict() == state
    with pytest.raises(ValueError, match="valid: score, step"):
        JumpLabeler(gate_spread="range")


def test_the_observer_refuses_an_affordance_observer_with_another_gate():
    assert _observer([np.zeros((SIZE, SIZE))]).aff.pipe.labelers[0].gate_spread == "step"
    cfg = cognition("cpp")
    cfg.regulator.jump_gate_spread = "score"
    assert _observer([np.zeros((SIZE, SIZE))], cfg).aff.pipe.labelers[0].gate_spread == "score"
    aff = AffordanceObserver("HarvestLog-v0", 1, (SIZE, SIZE, 3), predictor=_Maps([]))   # LS-Imagine's gate
    with pytest.raises(ValueError, match="jump_gate_spread is 'step'"):
        CognitionObserver(aff, Cognition(cognition("cpp"), 1, 4, 12))


def test_decision_makes_no_zoom_past_the_end():
    lab = JumpLabeler()
    lab.push(score=0.1, concentration=0.1)
    lab.mark_episode_end()
    assert not lab.wants_zoom(0.0, decision=True)
    res = lab.push(score=0.1, concentration=0.0, decision=True)  # no zoom_score needed: no zoom past the end
    assert res.past_end and not res.zoom and not res.jump and lab.pending == []


# ------------------------------------------------------------------ Cognition + CognitionObserver
class _Maps:
    """Predictor stub: frame t's map is maps[t]; every zoomed map is all ones (zoomed score 1)."""

    def __init__(self, maps):
        self.maps, self.t = maps, 0

    def predict(self, rgb, task, **kwargs):
        m = np.repeat(self.maps[self.t][None], len(rgb), 0).astype(np.float32)
        self.t += 1
        return m

    def predict_zoomed(self, rgb, task, current_maps=None, windows=None):
        return np.ones((len(rgb), *rgb.shape[1:3]), np.float32)


def _map(background, peak, where):
    m = np.full((SIZE, SIZE), background, np.float32)
    m[where] = peak
    return m


def _observer(maps, cfg=None):
    cfg = cfg or cognition("cpp")
    aff = AffordanceObserver("HarvestLog-v0", 1, (SIZE, SIZE, 3), predictor=_Maps(maps),
                             gate_spread=cfg.regulator.jump_gate_spread)
    return CognitionObserver(aff, Cognition(cfg, 1, 4, 12))


def _run(obs, firsts, rewards, actions, rng):
    """Each step's record and observer fields, one env through the loop's order."""
    replay = types.SimpleNamespace(set=lambda *args: None)
    outs = []
    for t, (first, r, a) in enumerate(zip(firsts, rewards, actions)):
        step = {"rgb": np.zeros((1, SIZE, SIZE, 3), np.uint8), "is_first": np.array([first]),
                "action": np.array([a]), "reward": np.array([r], np.float32)}
        info = {"embed": rng.normal(size=(1, 4)), "prior_reward": np.zeros(1),
                "prior_recon": {"rgb": np.zeros((1, SIZE, SIZE, 3))}}
        outs.append(collect_step(obs, obs.cognition, step, info, t, replay))
    return outs


def test_jump_decision_reads_the_latest_theta_and_reaches_the_labels():
    centred = _map(0.2, 0.45, (4, 4))              # max .45, peak 0.5 from the centre 3.5; score in (.2, .45)
    maps = [centred, centred, centred,
            _map(0.0, 0.9, (6, 6)),                 # off centre: |6 - 3.5| = 2.5 > .25 * 8
            _map(0.0, 0.25, (4, 4))]                # a new episode starts here
    obs = _observer(maps)
    outs = _run(obs, [True, False, False, False, True], [0.0] * 5, [0, 1, 2, 3, 0], np.random.default_rng(0))
    theta = [float(o[THETA_KEY][0]) for o in outs]
    decision = [bool(o["cpp_jump"][0]) for o in outs]
    jump = [bool(o["jump"][0]) for o in outs]
    # t0: theta before any update = theta_base(explore) = .5 > .45: no jump
    # t1: theta_0 = .5 - .1 (r_bar = s / 20 < .05) - 0 (s > .05) - 0 (one U value) = .4 < .45: jump
    # t2: theta_1 = .5 - .1 - 0 + .1 (U fell: z = -1) = .5 > .45: no jump
    assert theta[:3] == pytest.approx([0.5, 0.4, 0.5], abs=1e-6)
    assert decision[:3] == [False, True, False]
    # the decision replaces the labeler's zoom rule at the same step (zoomed score 1 passes the gate)
    assert jump[:3] == [False, True, False]
    # t3: .9 is above any theta, but the peak is off centre (center_tolerance .25)
    assert not decision[3] and not jump[3]
    # t4, an episode's first step: theta_base of the reset phase (explore, .5), as the policy gets
    # the reset phase; not the last episode's theta, nor the freshly reset regulator's 0
    assert theta[4] == pytest.approx(0.5) and not decision[4]


def test_episode_boundary_commits_the_last_step_and_hands_the_reset_phase():
    cfg = cognition("cpp")
    cfg.memory.tau_0, cfg.memory.tau_beta = -1.0, 1.0    # every committed step enters the episodic memory
    zero = np.zeros((SIZE, SIZE), np.float32)              # score 0: r^c = r
    obs = _observer([zero] * 4, cfg)
    # r^c = 9 at t1: Progress 9 / 20 = .45 > .4 -> approach (w_explore .5: entropy scale 1)
    outs = _run(obs, [True, False, False, True], [0.0, 9.0, 0.0, 0.0], [0, 4, 6, 0], np.random.default_rng(1))
    mid = outs[2]                                          # handed the output of t1
    np.testing.assert_array_equal(mid["wm_cond"][0], [0, 1, 0])
    assert mid["entropy_scale"][0] == pytest.approx(1.0)
    assert np.abs(mid["ac_cond"][0, 3:]).sum() > 0         # working-memory read-out of t0
    first = outs[3]                                        # a new episode: reset phase, c = 0
    np.testing.assert_array_equal(first["wm_cond"][0], [1, 0, 0])
    np.testing.assert_array_equal(first["ac_cond"][0], [1, 0, 0] + [0] * (2 * 12 + 8))
    assert first["entropy_scale"][0] == pytest.approx(0.8 / 0.5)
    # t0, t1 and the episode's last step t2 were committed (t2 at the reset step, before the reset)
    em = obs.cognition.cog.memory[0].episodic
    assert em.size == 3
    np.testing.assert_allclose(em.rewards[:3], [0.0, 9.0, 0.0])
    np.testing.assert_array_equal(em.actions[:2].argmax(1), [4, 6])
    assert not em.actions[2].any()                         # the last step: the env reset, no action taken
    assert first["theta"][0] == pytest.approx(0.5)         # θ_base(explore), not the last episode's θ
    assert em.episodes[:3].tolist() == [1, 1, 1] and em.steps[:3].tolist() == [0, 1, 2]
