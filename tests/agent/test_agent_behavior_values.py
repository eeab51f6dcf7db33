"""Hand-computed values of the actor-critic losses (DreamerV3 core and LS-Imagine's jumps) and of
the slow critic's EMA.

The networks are single linear read-outs of the features f = [actor logit 0, actor logit 1,
critic tilt k, slow-critic tilt k']: a critic with tilt k has logits k * b_i / 20 over the bins b_i,
so every probability, log-prob, entropy, value and return below is recomputed in plain Python."""

import math

import pytest
import torch
from torch.nn import functional as F

from cpp_mujoco.agent import ActorCritic, BehaviorConfig, MLPConfig, Trajectory
from cpp_mujoco.ls_imagine.mixed_imagination import (
    LSActorCritic,
    LSTrajectory,
    delta_lambda_return,
)

torch.set_num_threads(1)

A, BINS = 2, 5
BIN_VALUES = [-20.0, -10.0, 0.0, 10.0, 20.0]  # symlog_bins(5)

# Two imagined trajectories of horizon 3: per state s_0..s_3 the actor logits and critic tilts
# (the last state's actor logits and slow tilt are never read), per step a_t, r_{t+1}, and c_0..c_3.
ACTOR_LOGITS = [[[0.5, -0.5], [1.0, 0.0], [-0.3, 0.2], [0.0, 0.0]],
                [[0.0, 2.0], [0.7, 0.7], [-1.0, 0.4], [0.0, 0.0]]]
CRITIC_TILT = [[0.10, -0.05, 0.20, 0.08], [0.04, 0.15, -0.10, 0.12]]
SLOW_TILT = [[0.06, 0.02, 0.18, 0.0], [-0.03, 0.11, 0.05, 0.0]]
ACTIONS = [[0, 1, 0], [1, 0, 1]]
REWARD = [[1.0, -0.5, 2.0], [0.3, 1.5, -1.0]]
CONT = [[1.0, 0.9, 0.6, 1.0], [0.7, 1.0, 0.5, 0.0]]  # row 1 starts at c_0 = 0.7 and ends at s_3
N, H = len(REWARD), len(REWARD[0])
EMA0 = [-1.0, 4.0]  # normaliser state before the loss, so that its scale is well above 1
CORE_DISCOUNT = [[0.8 * 0.9, 0.8 * 0.6, 0.8 * 1.0], [0.8 * 1.0, 0.8 * 0.5, 0.8 * 0.0]]  # gamma c_{t+1}
NO_MASK = [[1.0] * H] * N

# A jump at t = 1 of row 0 (Δ = 3) and at t = 0 of row 1 (Δ = 2), with their mean returns G.
DELTA = [[1.0, 3.0, 1.0], [2.0, 1.0, 1.0]]
LONG_RETURN = [[0.0, 0.5, 0.0], [0.8, 0.0, 0.0]]
IS_JUMP = [[d > 1 for d in row] for row in DELTA]


def _config(**overrides) -> BehaviorConfig:
    # Distinct non-default constants, so that a swapped or hard-coded one changes the numbers.
    base = dict(actor=MLPConfig(layers=0), critic=MLPConfig(layers=0), gamma=0.8, lam=0.6, entropy=0.1,
                actor_unimix=0.1, return_low=0.15, return_high=0.9, return_rate=0.25, slow_critic_reg=0.5)
    return BehaviorConfig(**{**base, **overrides})


def _readout(cls=ActorCritic, cfg=None, **kwargs):
    """An actor-critic whose heads (0 hidden layers: one Linear each) read their slice of f."""
    ac = cls(4, A, cfg or _config(), BINS, **kwargs)
    tilt = torch.tensor(BIN_VALUES) / 20
    actor_w = torch.eye(A, 4)
    critic_w, slow_w = torch.zeros(BINS, 4), torch.zeros(BINS, 4)
    critic_w[:, 2], slow_w[:, 3] = tilt, tilt
    with torch.no_grad():
        for head, weight in ((ac.actor, actor_w), (ac.critic, critic_w), (ac.slow_critic, slow_w)):
            head.out.weight.copy_(weight)
            head.out.bias.zero_()
        ac.normalizer.ema.copy_(torch.tensor(EMA0))
    return ac


def _trajectory(cls=Trajectory, entropy_scale=None, **extra):
    feat = [[a + [k, s] for a, k, s in zip(*rows)] for rows in zip(ACTOR_LOGITS, CRITIC_TILT, SLOW_TILT)]
    return cls(feat=torch.tensor(feat), action=F.one_hot(torch.tensor(ACTIONS), A).float(),
               reward=torch.tensor(REWARD), cont=torch.tensor(CONT),
               entropy_scale=None if entropy_scale is None else torch.tensor(entropy_scale), **extra)


def _ls_trajectory(**kwargs):
    return _trajectory(LSTrajectory, delta=torch.tensor(DELTA), long_return=torch.tensor(LONG_RETURN),
                       is_jump=torch.tensor(IS_JUMP), **kwargs)


# ----------------------------------------------------------------------------- plain-Python maths

def _symlog(x):
    return math.copysign(math.log1p(abs(x)), x)


def _symexp(y):
    return math.copysign(math.expm1(abs(y)), y)


def _log_softmax(logits):
    log_z = math.log(sum(math.exp(x) for x in logits))
    return [x - log_z for x in logits]


def _critic_log_probs(tilt):
    return _log_softmax([tilt * b / 20 for b in BIN_VALUES])


def _value(tilt):
    """symexp of the expected bin."""
    return _symexp(sum(math.exp(lp) * b for lp, b in zip(_critic_log_probs(tilt), BIN_VALUES)))


def _twohot_log_prob(tilt, x):
    """Two-hot target of symlog(x) (inside the bin range): weight (b_{k+1} - y) / (b_{k+1} - b_k) on
    the bin k below y, the rest on k + 1, against the critic's log-probabilities."""
    y = _symlog(x)
    k = max(i for i in range(BINS - 1) if BIN_VALUES[i] <= y)
    above = (y - BIN_VALUES[k]) / (BIN_VALUES[k + 1] - BIN_VALUES[k])
    log_p = _critic_log_probs(tilt)
    return (1 - above) * log_p[k] + above * log_p[k + 1]


def _actor_probs(logits, unimix):
    return [(1 - unimix) * math.exp(lp) + unimix / A for lp in _log_softmax(logits)]


def _quantile(values, q):
    """Linear interpolation between order statistics (torch.quantile's default)."""
    xs = sorted(values)
    pos = q * (len(xs) - 1)
    lo = math.floor(pos)
    return xs[lo] + (pos - lo) * (xs[min(lo + 1, len(xs) - 1)] - xs[lo])


def _delta_return(reward, value, cont, delta, g, gamma, lam, end="arrival"):
    """One row of Δ-aware lambda returns: R_H = v_H and, with Ĝ_t = G_t sum_{k<Δ_t-1} gamma^k,
    arrival: R_t = gamma^(Δ-1) r_{t+1} + Ĝ_t + gamma^Δ c_{t+1} ((1 - lam) v_{t+1} + lam R_{t+1})
    start:   R_t = c_t [gamma^(Δ-1) r_{t+1} + Ĝ_t + gamma^Δ ((1 - lam) v_{t+1} + lam R_{t+1})].
    Δ = 1, G = 0 is DreamerV3's R_t = r_{t+1} + gamma c_{t+1} ((1 - lam) v_{t+1} + lam R_{t+1})."""
    out, later = [0.0] * len(reward), value[-1]
    for t in reversed(range(len(reward))):
        g_hat = g[t] * sum(gamma ** k for k in range(int(delta[t]) - 1))
        boot = gamma ** delta[t] * ((1 - lam) * value[t + 1] + lam * later)
        if end == "arrival":
            later = gamma ** (delta[t] - 1) * reward[t] + g_hat + cont[t + 1] * boot
        else:
            later = cont[t] * (gamma ** (delta[t] - 1) * reward[t] + g_hat + boot)
        out[t] = later
    return out


def _values():
    return [[_value(k) for k in row] for row in CRITIC_TILT]


def _core_returns(cfg):
    return [_delta_return(r, v, c, [1.0] * H, [0.0] * H, cfg.gamma, cfg.lam)
            for r, v, c in zip(REWARD, _values(), CONT)]


def _ls_returns(cfg, end):
    return [_delta_return(r, v, c, d, g, cfg.gamma, cfg.lam, end)
            for r, v, c, d, g in zip(REWARD, _values(), CONT, DELTA, LONG_RETURN)]


def _expected(cfg, ret, discount, mask, entropy_scale=None):
    """Normaliser state and both losses, term by term (module docstring of behavior.py)."""
    value = _values()
    # w_t = c_0 prod_{k<t} discount_k, discount_k = gamma^(Δ_k) c_{k+1}
    weight = [[CONT[i][0] * math.prod(discount[i][:t]) for t in range(H)] for i in range(N)]
    flat = [x for row in ret for x in row]
    low, high = ((1 - cfg.return_rate) * e + cfg.return_rate * _quantile(flat, q)
                 for e, q in zip(EMA0, (cfg.return_low, cfg.return_high)))
    scale = max(cfg.return_max_scale, high - low)
    actor = critic = entropy_sum = 0.0
    for i in range(N):
        eta = cfg.entropy * (1.0 if entropy_scale is None else entropy_scale[i])
        for t in range(H):
            probs = _actor_probs(ACTOR_LOGITS[i][t], cfg.actor_unimix)
            entropy = -sum(p * math.log(p) for p in probs)
            advantage = (ret[i][t] - value[i][t]) / scale
            actor -= mask[i][t] * weight[i][t] * (math.log(probs[ACTIONS[i][t]]) * advantage + eta * entropy)
            critic -= weight[i][t] * (_twohot_log_prob(CRITIC_TILT[i][t], ret[i][t])
                                      + cfg.slow_critic_reg * _twohot_log_prob(CRITIC_TILT[i][t],
                                                                               _value(SLOW_TILT[i][t])))
            entropy_sum += entropy
    return {"ema": [low, high], "scale": scale, "actor": actor / (N * H), "critic": critic / (N * H),
            "entropy": entropy_sum / (N * H)}


def _close(actual, expected):
    torch.testing.assert_close(torch.as_tensor(actual, dtype=torch.float64),
                               torch.tensor(expected, dtype=torch.float64), rtol=1e-5, atol=1e-6)


# ------------------------------------------------------------------------------ DreamerV3 core

def test_core_discount_values_and_lambda_returns_by_hand():
    cfg = _config()
    ac, traj = _readout(cfg=cfg), _trajectory()
    _close(ac.discount(traj), CORE_DISCOUNT)
    value = ac.critic_dist(ac.inputs(traj.feat, None)).mean
    _close(value, _values())
    _close(ac.returns(traj, value), _core_returns(cfg))
    _, _, metrics = ac.loss(traj)
    _close(metrics["return/mean"], sum(map(sum, _core_returns(cfg))) / (N * H))
    _close(metrics["value/mean"], sum(map(sum, _values())) / (N * (H + 1)))
    _close(metrics["imagined_reward/mean"], sum(map(sum, REWARD)) / (N * H))


@pytest.mark.parametrize("max_scale, clamped", [(1.0, False), (10.0, True)])
def test_core_normalizer_ema_and_advantage_scale_by_hand(max_scale, clamped):
    # No entropy bonus: the actor loss is -mean w_t ln pi(a_t) (R_t - v_t) / S alone.
    cfg = _config(entropy=0.0, return_max_scale=max_scale)
    ac = _readout(cfg=cfg)
    actor_loss, _, metrics = ac.loss(_trajectory())
    want = _expected(cfg, _core_returns(cfg), CORE_DISCOUNT, NO_MASK)
    # ema <- 0.75 ema + 0.25 [P15(R), P90(R)]; S = max(max_scale, high - low), from the updated ema
    # (high - low is about 4.2, so the two cases take the two branches of the max).
    _close(ac.normalizer.ema, want["ema"])
    assert (want["scale"] == max_scale) is clamped
    _close(metrics["return/scale"], want["scale"])
    _close(actor_loss, want["actor"])


@pytest.mark.parametrize("entropy_scale", [None, [1.0, 3.0]])
def test_core_actor_loss_with_entropy_bonus_by_hand(entropy_scale):
    cfg = _config()
    actor_loss, _, metrics = _readout(cfg=cfg).loss(_trajectory(entropy_scale=entropy_scale))
    want = _expected(cfg, _core_returns(cfg), CORE_DISCOUNT, NO_MASK, entropy_scale)
    _close(actor_loss, want["actor"])
    _close(metrics["actor/entropy"], want["entropy"])  # the unimixed policy's, unweighted


def test_core_entropy_bonus_is_eta_times_scale_times_weighted_entropy():
    # The loss is linear in entropy_scale: its derivative per start is -eta sum_t w_t H_t / (N H).
    cfg = _config()
    base = _readout(cfg=cfg).loss(_trajectory(entropy_scale=[0.0, 0.0]))[0].item()
    bumped = _readout(cfg=cfg).loss(_trajectory(entropy_scale=[0.0, 2.0]))[0].item()
    weight = [0.7, 0.7 * 0.8, 0.7 * 0.8 * 0.4]  # row 1: c_0, c_0 gamma c_1, c_0 gamma c_1 gamma c_2
    entropy = [-sum(p * math.log(p) for p in _actor_probs(ACTOR_LOGITS[1][t], 0.1)) for t in range(H)]
    _close(bumped - base, -0.1 * 2.0 * sum(w * e for w, e in zip(weight, entropy)) / (N * H))


@pytest.mark.parametrize("reg", [0.0, 0.5])
def test_core_critic_loss_with_slow_critic_regulariser_by_hand(reg):
    cfg = _config(slow_critic_reg=reg)
    _, critic_loss, _ = _readout(cfg=cfg).loss(_trajectory())
    want = _expected(cfg, _core_returns(cfg), CORE_DISCOUNT, NO_MASK)
    _close(critic_loss, want["critic"])


def test_slow_critic_lerps_every_k_updates():
    ac = ActorCritic(4, A, _config(slow_critic_rate=0.25, slow_critic_every=3), BINS)
    with torch.no_grad():
        for p in ac.slow_critic.parameters():
            p.fill_(-1.0)
    # The fast critic is set to j + 1 before call j; only calls 0, 3 and 6 (counter % 3 == 0) blend:
    # -1 -> 0.75 (-1) + 0.25 * 1 = -0.5 -> 0.75 (-0.5) + 0.25 * 4 = 0.625 -> 0.75 * 0.625 + 0.25 * 7.
    slow_after = [-0.5, -0.5, -0.5, 0.625, 0.625, 0.625, 2.21875]
    for j, want in enumerate(slow_after):
        with torch.no_grad():
            for p in ac.critic.parameters():
                p.fill_(j + 1.0)
        assert ac.updates.item() == j
        ac.update_slow_critic()
        assert ac.updates.item() == j + 1
        for slow, fast in zip(ac.slow_critic.parameters(), ac.critic.parameters()):
            assert torch.all(slow == want) and torch.all(fast == j + 1.0) and not slow.requires_grad


# ------------------------------------------------------------------------------- LS-Imagine

def test_delta_lambda_return_mid_jump_by_hand():
    # H = 3, jump at t = 1 with Δ = 3 and G = 0.5: Ĝ = 0.5 (1 + gamma) = 0.9, gamma = 0.8, lam = 0.6.
    reward = torch.tensor([[1.0, 2.0, -1.0]], dtype=torch.float64)
    value = torch.tensor([[0.5, 1.0, 3.0, 2.0]], dtype=torch.float64)
    cont = torch.tensor([[0.95, 0.9, 0.5, 0.8]], dtype=torch.float64)
    delta = torch.tensor([[1.0, 3.0, 1.0]], dtype=torch.float64)
    g = torch.tensor([[0.0, 0.5, 0.0]], dtype=torch.float64)
    # arrival: R_3 = 2
    #   R_2 = -1 + 0.8 * 0.8 (0.4 * 2 + 0.6 * 2)                      = 0.28
    #   R_1 = 0.64 * 2 + 0.9 + 0.512 * 0.5 (0.4 * 3 + 0.6 * 0.28)     = 2.530208
    #   R_0 = 1 + 0.8 * 0.9 (0.4 * 1 + 0.6 * 2.530208)               = 2.381049856
    arrival = delta_lambda_return(reward, value, cont, delta, g, 0.8, 0.6, end="arrival")
    torch.testing.assert_close(arrival, torch.tensor([[2.381049856, 2.530208, 0.28]], dtype=torch.float64))
    # start: R_2 = 0.5 (-1 + 0.8 * 2) = 0.3;  R_1 = 0.9 (1.28 + 0.9 + 0.512 (1.2 + 0.18)) = 2.597904
    #   R_0 = 0.95 (1 + 0.8 (0.4 + 0.6 * 2.597904))                  = 2.438644224
    start = delta_lambda_return(reward, value, cont, delta, g, 0.8, 0.6, end="start")
    torch.testing.assert_close(start, torch.tensor([[2.438644224, 2.597904, 0.3]], dtype=torch.float64))
    # The plain-Python reference used by the loss tests agrees.
    for end, got in (("arrival", arrival), ("start", start)):
        _close(got[0], _delta_return(reward[0].tolist(), value[0].tolist(), cont[0].tolist(), delta[0].tolist(),
                                     g[0].tolist(), 0.8, 0.6, end))


def test_ls_discount_is_gamma_pow_delta_times_next_continue():
    ac = _readout(LSActorCritic)
    _close(ac.discount(_ls_trajectory()), [[0.8 * 0.9, 0.8 ** 3 * 0.6, 0.8 * 1.0], [0.8 ** 2 * 1.0, 0.8 * 0.5, 0.0]])
    _close(ac.actor_mask(_ls_trajectory()), [[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])


@pytest.mark.parametrize("end", ["arrival", "start"])
def test_ls_loss_with_jumps_by_hand(end):
    cfg = _config()
    ac = _readout(LSActorCritic, cfg, return_end=end)
    traj = _ls_trajectory(entropy_scale=[1.0, 3.0])
    _close(ac.returns(traj, torch.tensor(_values())), _ls_returns(cfg, end))
    actor_loss, critic_loss, metrics = ac.loss(traj)
    discount = [[cfg.gamma ** d * c for d, c in zip(drow, crow[1:])] for drow, crow in zip(DELTA, CONT)]
    mask = [[0.0 if j else 1.0 for j in row] for row in IS_JUMP]  # no actor term at jump steps
    want = _expected(cfg, _ls_returns(cfg, end), discount, mask, [1.0, 3.0])
    _close(ac.normalizer.ema, want["ema"])
    _close(actor_loss, want["actor"])
    _close(critic_loss, want["critic"])  # the critic learns at jump steps too
    _close(metrics["imagine/jump_rate"], 2 / 6)
    _close(metrics["imagine/delta_mean"], (3 + 2) / 2)


def test_ls_without_jumps_matches_core_loss():
    core = _readout()
    core_losses = core.loss(_trajectory(entropy_scale=[1.0, 3.0]))
    ones, zeros = torch.ones(N, H), torch.zeros(N, H)
    for traj in (_trajectory(entropy_scale=[1.0, 3.0]),  # a core trajectory: Δ = 1, G = 0, no jumps
                 _trajectory(LSTrajectory, entropy_scale=[1.0, 3.0], delta=ones, long_return=zeros,
                             is_jump=zeros.bool())):
        ls = _readout(LSActorCritic)
        actor_loss, critic_loss, metrics = ls.loss(traj)
        _close(actor_loss, core_losses[0].item())
        _close(critic_loss, core_losses[1].item())
        _close(ls.normalizer.ema, core.normalizer.ema.tolist())
        assert metrics["imagine/jump_rate"] == 0 and metrics["imagine/delta_mean"] == 1
