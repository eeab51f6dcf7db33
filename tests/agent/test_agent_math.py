"""Equation-level tests of the DreamerV3 maths."""

import dataclasses
import json

import pytest
import torch

from cpp_mujoco.agent import (
    AgentConfig,
    MLPConfig,
    ReturnNormalizer,
    from_dict,
    lambda_return,
    parameter_counts,
    to_dict,
)
from cpp_mujoco.agent.distributions import (
    OneHotCategorical,
    TwoHot,
    symexp,
    symlog,
    symlog_bins,
    twohot_encode,
)
from cpp_mujoco.agent.rssm import Latent, kl_loss
from cpp_mujoco.training.config import SIZE_RECIPES, agent_config


def test_symlog_symexp_inverse():
    x = torch.tensor([-1e6, -300.0, -1.0, -1e-3, 0.0, 1e-3, 0.5, 1.0, 7.0, 1e6], dtype=torch.float64)
    torch.testing.assert_close(symexp(symlog(x)), x)
    torch.testing.assert_close(symlog(symexp(x[2:-2])), x[2:-2])
    assert symlog(torch.tensor(1.0)) == pytest.approx(torch.log(torch.tensor(2.0)).item())


def test_twohot_exact_on_bins():
    bins = symlog_bins(255)
    y = bins[[0, 7, 127, 200, 254]]
    weights = twohot_encode(y, bins)
    assert torch.all(weights.sum(-1) == 1)
    assert torch.all(weights.max(-1).values == 1)  # all mass on one bin
    torch.testing.assert_close((weights * bins).sum(-1), y)


def test_twohot_between_bins_and_decode():
    bins = symlog_bins(255)
    y = 0.25 * bins[100] + 0.75 * bins[101]
    weights = twohot_encode(y[None], bins)[0]
    torch.testing.assert_close(weights[100], torch.tensor(0.25))
    torch.testing.assert_close(weights[101], torch.tensor(0.75))
    assert weights.sum() == pytest.approx(1.0)
    # A TwoHot whose probabilities are exactly the encoding decodes back to x (symexp space).
    x = torch.tensor([-123.4, -2.5, 0.0, 0.3, 1.0, 42.0, 3e3], dtype=torch.float64)
    bins64 = bins.double()
    target = twohot_encode(symlog(x), bins64)
    dist = TwoHot(torch.log(target.clamp(min=1e-300)), bins64)
    torch.testing.assert_close(dist.mean, x)
    # log_prob is maximised at the target: the cross-entropy with its own two-hot.
    assert torch.all(dist.log_prob(x) > TwoHot(torch.zeros(7, 255, dtype=torch.float64), bins64).log_prob(x))


def test_twohot_clamps_outside_range():
    bins = symlog_bins(255)
    weights = twohot_encode(torch.tensor([-50.0, 50.0]), bins)
    assert weights[0, 0] == 1 and weights[1, -1] == 1


def test_unimix_floor():
    dist = OneHotCategorical(torch.tensor([[100.0, 0.0, 0.0, 0.0]]), unimix=0.01)
    assert dist.probs.min() >= 0.01 / 4 - 1e-7
    torch.testing.assert_close(dist.probs.sum(-1), torch.ones(1))


def _latents(stoch=3, classes=4):
    g = torch.Generator().manual_seed(0)
    post_logits = torch.randn(2, stoch, classes, generator=g).mul(3).requires_grad_()
    prior_logits = torch.randn(2, stoch, classes, generator=g).mul(3).requires_grad_()

    def latent(logits):
        return Latent(torch.zeros(2, 1), torch.zeros(2, stoch, classes), torch.log_softmax(logits, -1))

    return post_logits, prior_logits, latent(post_logits), latent(prior_logits)


def test_kl_balancing_routes_gradients():
    # dyn term only: moves only the prior.
    post_w, prior_w, post, prior = _latents()
    loss, _ = kl_loss(post, prior, free_nats=0.0, dyn_scale=1.0, rep_scale=0.0)
    loss.sum().backward()
    assert post_w.grad.abs().max() == 0 and prior_w.grad.abs().max() > 0
    # rep term only: moves only the posterior.
    post_w, prior_w, post, prior = _latents()
    loss, _ = kl_loss(post, prior, free_nats=0.0, dyn_scale=0.0, rep_scale=1.0)
    loss.sum().backward()
    assert prior_w.grad.abs().max() == 0 and post_w.grad.abs().max() > 0
    # Both terms have the same value; the mix is 0.5 dyn + 0.1 rep.
    post_w, prior_w, post, prior = _latents()
    loss, parts = kl_loss(post, prior, free_nats=0.0, dyn_scale=0.5, rep_scale=0.1)
    torch.testing.assert_close(parts["dyn_kl"], parts["rep_kl"])
    torch.testing.assert_close(loss, 0.6 * parts["dyn_kl"])


def test_free_bits_clamp():
    post_w, prior_w, post, prior = _latents()
    _, parts = kl_loss(post, prior, free_nats=0.0, dyn_scale=1.0, rep_scale=1.0)
    kl = parts["dyn_kl"].detach()
    free = float(kl.max()) + 1.0  # above every KL: constant loss, no gradient
    loss, _ = kl_loss(post, prior, free_nats=free, dyn_scale=0.5, rep_scale=0.1)
    torch.testing.assert_close(loss, torch.full_like(loss, 0.6 * free))
    loss.sum().backward()
    assert post_w.grad.abs().max() == 0 and prior_w.grad.abs().max() == 0
    # Below every KL the clamp is inactive.
    loss, _ = kl_loss(post, prior, free_nats=float(kl.min()) - 0.1, dyn_scale=0.5, rep_scale=0.1)
    torch.testing.assert_close(loss, 0.6 * kl)


def test_lambda_return_hand_computed():
    reward = torch.tensor([[1.0, 2.0]])
    value = torch.tensor([[0.5, 1.0, 3.0]])
    discount = torch.tensor([[0.9, 0.8]])
    # R_2 = v_2 = 3
    # R_1 = 2 + 0.8 * (0.5 * 3 + 0.5 * 3)   = 4.4
    # R_0 = 1 + 0.9 * (0.5 * 1 + 0.5 * 4.4) = 3.43
    torch.testing.assert_close(lambda_return(reward, value, discount, lam=0.5), torch.tensor([[3.43, 4.4]]))
    # lam = 0: one-step TD targets; lam = 1: discounted return bootstrapped at the end.
    torch.testing.assert_close(lambda_return(reward, value, discount, 0.0), torch.tensor([[1.9, 4.4]]))
    torch.testing.assert_close(lambda_return(reward, value, discount, 1.0),
                               torch.tensor([[1 + 0.9 * (2 + 0.8 * 3), 2 + 0.8 * 3]]))


def test_return_normalizer_known_stream():
    norm = ReturnNormalizer(low=0.05, high=0.95, rate=0.01, max_scale=1.0)
    stream = torch.arange(101, dtype=torch.float32)  # percentiles exactly 5 and 95
    norm.update(stream)
    torch.testing.assert_close(norm.ema, torch.tensor([0.05, 0.95]))
    assert norm.scale() == 1.0  # range 0.9 < 1: never amplify
    for _ in range(199):
        norm.update(stream)
    expected = (1 - 0.99**200) * torch.tensor([5.0, 95.0])
    torch.testing.assert_close(norm.ema, expected)
    torch.testing.assert_close(norm.scale(), expected[1] - expected[0])
    # Small returns keep scale 1.
    small = ReturnNormalizer()
    for _ in range(500):
        small.update(torch.linspace(0, 0.5, 11))
    assert small.scale() == 1.0


@pytest.mark.parametrize("name", SIZE_RECIPES)
def test_config_roundtrip(name):
    config = agent_config(name)
    restored = from_dict(AgentConfig, json.loads(json.dumps(to_dict(config))))
    assert restored == config


def test_config_rejects_unknown_keys():
    data = to_dict(agent_config("debug"))
    data["behavior"]["not_a_field"] = 1
    with pytest.raises(ValueError, match=r"behavior\.: unknown config keys \['not_a_field'\]"):
        from_dict(AgentConfig, data)


# Each size recipe: CNN depth, (deter, hidden, stoch, classes), (MLP layers, units), batch, precision.
SIZES = {"debug": (8, (64, 64, 8, 8), (1, 64), (4, 16), "float32"),
         "small": (8, (128, 128, 16, 16), (2, 128), (16, 32), "auto"),
         "cpu": (16, (256, 256, 16, 16), (2, 256), (16, 32), "auto"),
         "paper": (96, (4096, 1024, 32, 32), (5, 1024), (16, 32), "auto")}   # LS-Imagine's MineDojo sizes


@pytest.mark.parametrize("name", SIZE_RECIPES)
def test_size_recipes_give_their_sizes_to_every_network(name):
    c = agent_config(name)
    wm, r = c.world_model, c.world_model.rssm
    depth, rssm, (layers, units), batch, precision = SIZES[name]
    assert wm.encoder_cnn.depth == wm.decoder_cnn.depth == depth and (r.deter, r.hidden, r.stoch, r.classes) == rssm
    # one MLP size everywhere; the heads have none of their own and take the decoder's, written out
    mlps = {wm.encoder_mlp, wm.decoder_mlp, c.behavior.actor, c.behavior.critic, *(h.mlp for h in wm.heads)}
    assert mlps == {MLPConfig(layers, units)} and [h.name for h in wm.heads] == ["reward", "cont"]
    assert (c.batch_size, c.batch_length) == batch and c.precision == precision


def test_the_defaults_are_the_cpu_recipe():
    # A run without a size recipe (resolve(recipes=[])) gets the cpu sizes; so does AgentConfig()
    # built directly, whose heads take the decoder's MLP when the networks are built.
    default = AgentConfig()
    assert all(h.mlp is None for h in default.world_model.heads)
    assert dataclasses.replace(default, world_model=default.world_model.with_head_mlps()) == agent_config("cpu")
    assert parameter_counts(default) == parameter_counts(agent_config("cpu"))


def test_size_recipes_follow_the_dreamerv3_recipe():
    for name in SIZE_RECIPES:
        c = agent_config(name)
        assert (c.wm_opt.lr, c.wm_opt.eps, c.wm_opt.clip) == (1e-4, 1e-8, 1000.0)
        assert (c.actor_opt.lr, c.actor_opt.eps, c.actor_opt.clip) == (3e-5, 1e-5, 100.0)
        assert (c.behavior.horizon, c.behavior.gamma, c.behavior.lam, c.behavior.entropy) == (15, 0.997, 0.95, 3e-4)
        assert (c.world_model.dyn_scale, c.world_model.rep_scale, c.world_model.free_nats) == (0.5, 0.1, 1.0)
        assert c.world_model.rssm.unimix == 0.01 and c.world_model.bins == 255
