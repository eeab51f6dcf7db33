"""Jump-label bookkeeping (docs/design.md "Jump labels"): zoom decision, is_zoomed, jump, Delta and G,
pending at the end."""

import math

import numpy as np
import pytest

from cpp_mujoco.ls_imagine.jump_labels import JumpLabeler, Resolved, RunningStats


def _warm(lab: JumpLabeler, n: int = 2, p: float = 0.1, s: float = 0.1):
    """n quiet steps: concentration p, score s, no reward."""
    for _ in range(n):
        res = lab.push(score=s, concentration=p)
        assert not res.zoom and not res.jump


def _jump(lab: JumpLabeler, score: float, zoom_score: float, p: float = 0.9, **kw):
    assert lab.wants_zoom(p)
    res = lab.push(score=score, concentration=p, zoom_score=zoom_score, centred=True, **kw)
    assert res.zoom and res.is_zoomed and res.jump
    return res


def test_running_stats_population_std():
    st = RunningStats()
    for x in (0.1, 0.1, 0.5):
        st.add(x)
    assert st.mean == pytest.approx(0.2333333, abs=1e-7)
    assert st.std == pytest.approx(0.1885618, abs=1e-7)  # sqrt(0.106667 / 3)


def test_zoom_decision_uses_earlier_mean_plus_std():
    lab = JumpLabeler()
    assert not lab.wants_zoom(1.0)              # no history: never
    lab.push(score=0.1, concentration=0.1)
    assert not lab.wants_zoom(0.1)              # 0.1 > 0.1 + 0 is false
    assert lab.wants_zoom(0.1000001)
    lab.push(score=0.1, concentration=0.1)
    lab.push(score=0.1, concentration=0.5, zoom_score=0.0)
    # p history [0.1, 0.1, 0.5]: mean 0.23333 + std 0.18856 = 0.42190
    assert not lab.wants_zoom(0.42)
    assert lab.wants_zoom(0.4220)


def test_missing_zoom_score_raises():
    lab = JumpLabeler()
    _warm(lab)
    with pytest.raises(ValueError):
        lab.push(score=0.1, concentration=0.9)


def test_is_zoomed_threshold_two_std_of_score():
    lab = JumpLabeler()
    lab.push(score=0.1, concentration=0.1)
    lab.push(score=0.3, concentration=0.1)      # s history mean 0.2, std 0.1
    res = lab.push(score=0.2, concentration=0.9, zoom_score=0.39, centred=True)
    assert res.zoom and not res.is_zoomed and not res.jump       # 0.39 < 0.2 + 0.2
    lab2 = JumpLabeler()
    lab2.push(score=0.1, concentration=0.1)
    lab2.push(score=0.3, concentration=0.1)
    res = lab2.push(score=0.2, concentration=0.9, zoom_score=0.41, centred=True)
    assert res.is_zoomed and res.jump
    lab3 = JumpLabeler()
    lab3.push(score=0.1, concentration=0.1)
    lab3.push(score=0.3, concentration=0.1)
    res = lab3.push(score=0.2, concentration=0.9, zoom_score=0.41, centred=False)
    assert res.is_zoomed and not res.jump                        # peak off centre: no jump


def test_delta_and_G_resolution():
    lab = JumpLabeler(gamma=0.5, max_steps=10)
    _warm(lab)                                                  # indices 0, 1
    res = _jump(lab, score=0.1, zoom_score=0.5)                 # index 2, target s' = 0.5
    assert res.index == 2 and lab.pending == [2]
    r3 = lab.push(score=0.3, concentration=0.1, reward=0.0, intrinsic=0.003)
    r4 = lab.push(score=0.5, concentration=0.1, reward=1.0, intrinsic=0.004)  # equal: not exceeded
    assert r3.resolved == [] and r4.resolved == []
    r5 = lab.push(score=0.6, concentration=0.1, reward=7.0)
    # Delta = 5 - 2 = 3; G = (0.003 + 0.5 * 1.004) / (1 + 0.5) = 0.336667; u_5 (after the jump) excluded
    assert len(r5.resolved) == 1
    got = r5.resolved[0]
    assert got.index == 2 and got.delta == 3 and not got.capped
    assert got.G == pytest.approx(0.3366667, abs=1e-7)
    assert lab.pending == []


def test_an_uncentred_zoom_is_no_jump_label_but_resolves_delta_and_G():
    """LS-Imagine computes Δ and G for every zoomed step (is_zoomed), centred or not; only the jump
    head's label asks for the centred peak."""
    lab = JumpLabeler(gamma=1.0)
    _warm(lab)
    res = lab.push(score=0.1, concentration=0.9, zoom_score=0.5, centred=False)
    assert res.is_zoomed and not res.jump and lab.pending == [res.index]
    lab.push(score=0.3, concentration=0.0, reward=0.0, intrinsic=0.2)
    done = lab.push(score=0.6, concentration=0.0).resolved
    assert done == [Resolved(res.index, 2, pytest.approx(0.2), False)]


def test_delta_one_gives_G_zero():
    lab = JumpLabeler(gamma=0.9)
    _warm(lab)
    _jump(lab, score=0.1, zoom_score=0.5)
    r = lab.push(score=0.51, concentration=0.1, reward=1.0)
    assert r.resolved == [Resolved(2, 1, 0.0, False)]


def test_cap_expires_the_label_after_max_steps():
    lab = JumpLabeler(gamma=0.5, max_steps=3)
    _warm(lab)
    _jump(lab, score=0.1, zoom_score=0.9)                       # index 2
    assert lab.push(score=0.2, concentration=0.1, reward=1.0).resolved == []   # index 3
    assert lab.push(score=0.2, concentration=0.1, reward=2.0).resolved == []   # index 4
    r = lab.push(score=0.2, concentration=0.1, reward=4.0)                     # index 5 = 2 + 3
    # capped: the target was never reached; the caller masks it (AffordanceObserver below)
    assert r.resolved == [Resolved(2, 3, pytest.approx(4 / 3), True)]
    assert lab.pending == []


# ------------------------------------------------------------------ CPP's decision (Eq. 12)
def test_decision_replaces_the_zoom_rule_and_the_centre_test_but_not_the_gate():
    lab = JumpLabeler()
    assert lab.wants_zoom(0.0, decision=True)                   # no history, no concentration: zooms
    res = lab.push(score=0.1, concentration=0.0, zoom_score=0.2, centred=False, decision=True)
    assert res.zoom and res.is_zoomed and res.jump              # s std 0: 0.2 >= 0.1; centre not asked
    lab.push(score=0.3, concentration=0.0)                      # s history [0.1, 0.3]: std 0.1
    res = lab.push(score=0.2, concentration=0.0, zoom_score=0.39, centred=True, decision=True)
    assert res.zoom and not res.is_zoomed and not res.jump      # 0.39 < 0.2 + 2 * 0.1: gated
    res = lab.push(score=0.2, concentration=0.0, zoom_score=0.41, decision=True)
    assert res.jump and lab.pending == [3]                      # index 0 resolved at index 1 (0.3 > 0.2)
    assert not lab.wants_zoom(100.0, decision=False)            # False: no zoom, whatever the concentration
    res = lab.push(score=0.2, concentration=100.0, decision=False)
    assert not res.zoom and not res.jump


def test_decision_without_gate_is_the_jump():
    lab = JumpLabeler(zoomed_std=None)
    lab.push(score=0.1, concentration=0.0)
    lab.push(score=0.3, concentration=0.0)
    res = lab.push(score=0.2, concentration=0.0, zoom_score=0.0, decision=True)   # a zoom that shows less: still a jump
    assert res.zoom and res.is_zoomed and res.jump


class _ConstantMaps:
    """Predictor stub: frame t's map is the constant scores[t] (score = that value), zoomed maps zoom[t]."""

    def __init__(self, scores, zoom):
        self.scores, self.zoom, self.t = scores, zoom, 0

    def predict(self, rgb, task):
        m = np.full((len(rgb), *rgb.shape[1:3]), self.scores[self.t], np.float32)
        self.t += 1
        return m

    def predict_zoomed(self, rgb, task, current_maps=None, windows=None):
        return np.full((len(rgb), *rgb.shape[1:3]), self.zoom[self.t - 1], np.float32)


class _Replay:
    def __init__(self, n):
        self.data = {k: np.zeros(n, np.float32) for k in ("delta", "long_return", "long_mask")}

    def set(self, key, flat, value):
        self.data[key][flat] = value


def test_observer_writes_reached_labels_and_masks_expired_ones():
    from cpp_mujoco.ls_imagine.observer import AffordanceObserver

    # Jump at t=2 (target 0.5) is reached at t=4; jump at t=5 (target 0.95) expires at t=8 unreached.
    scores = [0.1, 0.1, 0.1, 0.2, 0.6, 0.1, 0.2, 0.2, 0.2, 0.2]
    zoom = [0.0, 0.0, 0.5, 0.0, 0.0, 0.95, 0.0, 0.0, 0.0, 0.0]
    obs = AffordanceObserver("HarvestLog-v0", 1, (8, 8, 3), predictor=_ConstantMaps(scores, zoom), max_steps=3)
    replay = _Replay(len(scores))
    stored = []
    for t in range(len(scores)):
        step = {"rgb": np.full((1, 8, 8, 3), 128, np.uint8), "is_first": np.array([t == 0]),
                "reward": np.zeros(1, np.float32)}
        step.update(obs.on_step(step, {}))
        stored.append(obs.on_policy(step, None, decisions=np.array([t in (2, 5)])))
        obs.on_added(np.array([t]), step, None, replay)
    assert [int(f["jump"][0]) for f in stored] == [0, 0, 1, 0, 0, 1, 0, 0, 0, 0]
    np.testing.assert_array_equal(replay.data["long_mask"], [0, 0, 1, 0, 0, 0, 0, 0, 0, 0])
    assert replay.data["delta"][2] == 2 and replay.data["delta"][5] == 0   # expired: Δ stays unset
    m = obs.metrics()
    assert m["affordance/resolved"] == 1 and m["affordance/capped"] == 1 and m["affordance/delta_mean"] == 2


def test_overlapping_jumps_resolve_independently():
    lab = JumpLabeler(gamma=0.5, max_steps=10)
    _warm(lab)
    _jump(lab, score=0.1, zoom_score=0.5)                       # index 2
    # p history [0.1, 0.1, 0.9]: threshold 0.3667 + 0.3771 = 0.7438 < 0.9; s std 0 -> 0.35 >= 0.2
    _jump(lab, score=0.2, zoom_score=0.35, reward=0.5)          # index 3
    assert lab.pending == [2, 3]
    r4 = lab.push(score=0.4, concentration=0.1, reward=0.25)
    assert r4.resolved == [Resolved(3, 1, 0.0, False)]
    r5 = lab.push(score=0.55, concentration=0.1)
    # index 2: Delta 3, G over u_3 = 0.5, u_4 = 0.25: (0.5 + 0.5 * 0.25) / 1.5 = 0.416667
    assert len(r5.resolved) == 1 and r5.resolved[0].index == 2 and r5.resolved[0].delta == 3
    assert r5.resolved[0].G == pytest.approx(0.4166667, abs=1e-7)


def test_pending_at_episode_end_is_unresolved_and_masked():
    lab = JumpLabeler()
    _warm(lab)
    _jump(lab, score=0.1, zoom_score=0.5)                       # index 2
    lab.push(score=0.2, concentration=0.1)                      # index 3, not exceeded
    assert lab.flush_episode_end() == [2]
    assert lab.pending == []
    # next episode: the index counter and the lifetime stats carry on; the old label never resolves
    r = lab.push(score=0.9, concentration=0.1)
    assert r.index == 4 and r.resolved == []
    assert lab.p_stats.n == 5


def test_stepping_past_the_end_resolves_but_adds_nothing():
    lab = JumpLabeler(gamma=0.5, max_steps=10)
    _warm(lab)
    _jump(lab, score=0.1, zoom_score=0.5)                       # index 2
    lab.push(score=0.2, concentration=0.1, reward=1.0)          # index 3
    lab.mark_episode_end()
    n_before = lab.p_stats.n
    assert not lab.wants_zoom(100.0)
    r = lab.push(score=0.2, concentration=5.0, reward=2.0)      # index 4, past the end
    assert r.past_end and not r.jump and r.resolved == []
    r = lab.push(score=0.7, concentration=0.1)                  # index 5 resolves index 2
    assert r.past_end
    # Delta 3; G = (1 + 0.5 * 2) / 1.5
    assert r.resolved == [Resolved(2, 3, pytest.approx(4 / 3), False)]
    assert lab.p_stats.n == n_before                            # past-end steps leave the stats alone
    assert lab.flush_episode_end() == []
    assert not lab.past_end


def test_state_dict_round_trip():
    lab = JumpLabeler()
    for p in (0.1, 0.3, 0.2):
        lab.push(score=p, concentration=p, zoom_score=0.0)
    other = JumpLabeler()
    other.load_state_dict(lab.state_dict())
    assert other.index == 3 and other.p_stats.mean == pytest.approx(0.2)
    assert other.s_stats.std == pytest.approx(math.sqrt(0.02 / 3))
