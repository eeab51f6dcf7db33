"""The DreamerV3 core against the peer implementation, piece by piece, on the same numbers.

benchmarks/peer_check.py compares whole training runs with sheeprl's DreamerV3 (the `peer` extra).
These tests compare the parts that decide what the agent learns from a batch, calling the peer's
own functions and modules on identical inputs: the lambda returns, the return normaliser, the
two-hot critic distribution, KL balancing with free nats, the image encoder, decoder and loss, the
reward and continue heads and how the world-model loss sums its terms, a filtering step of the
RSSM, and the actor and critic losses of one trajectory with the same weights (their values and
gradients). A mismatch here names the piece where the two
implementations learn differently; a gap between whole runs cannot.

The dev extra installs the peer; without it these tests are skipped."""

from types import SimpleNamespace

import pytest
import torch
from torch import nn

sheeprl = pytest.importorskip("sheeprl", reason="the peer extra (sheeprl) is not installed")
from sheeprl.algos.dreamer_v3.agent import RSSM as PeerRSSM  # noqa: E402
from sheeprl.algos.dreamer_v3.agent import (  # noqa: E402
    Actor,
    CNNDecoder,
    CNNEncoder,
    RecurrentModel,
    RepresentationModel,
)
from sheeprl.algos.dreamer_v3.dreamer_v3 import actor_loss, critic_loss  # noqa: E402
from sheeprl.algos.dreamer_v3.loss import reconstruction_loss  # noqa: E402
from sheeprl.algos.dreamer_v3.utils import Moments, compute_lambda_values  # noqa: E402
from sheeprl.models.models import MLP, LayerNorm  # noqa: E402
from sheeprl.utils.distribution import BernoulliSafeMode, MSEDistribution, TwoHotEncodingDistribution  # noqa: E402
from torch.distributions import Independent  # noqa: E402

from cpp_mujoco.agent import (  # noqa: E402
    RSSM,
    ActorCritic,
    BehaviorConfig,
    ConvConfig,
    MLPConfig,
    ReturnNormalizer,
    RSSMConfig,
    Trajectory,
    lambda_return,
)
from cpp_mujoco.agent.distributions import MSE, Bernoulli, TwoHot, symlog_bins  # noqa: E402
from cpp_mujoco.agent.networks import ConvDecoder, ConvEncoder, Head  # noqa: E402
from cpp_mujoco.agent.rssm import Latent, kl_loss  # noqa: E402

torch.set_num_threads(1)

N, H, F, A, BINS = 6, 5, 12, 2, 255
# The peer's Fabric only gathers across ranks in Moments; one process gathers nothing.
ONE_RANK = SimpleNamespace(all_gather=lambda x: x)


def time_major(x: torch.Tensor) -> torch.Tensor:
    """Ours (N, T, ...) -> the peer's (T, N, ...) with a trailing unit axis for scalars."""
    x = x.transpose(0, 1)
    return x.unsqueeze(-1) if x.dim() == 2 else x


def random_trajectory(gen: torch.Generator) -> Trajectory:
    cont = (torch.rand(N, H + 1, generator=gen) > 0.15).float()
    return Trajectory(
        feat=torch.randn(N, H + 1, F, generator=gen),
        # unclipped actor samples, as REINFORCE takes them
        action=1.3 * torch.randn(N, H, A, generator=gen),
        reward=torch.randn(N, H, generator=gen).abs() * 3,
        cont=cont,
    )


def copy_weights(ours: list[nn.Module], peer: nn.Module) -> None:
    """Load our parameters into the peer's module: both are Linear(no bias) -> LayerNorm -> SiLU
    stacks with a linear output, so the parameters correspond in order."""
    mine = [p for m in ours for p in m.parameters()]
    theirs = list(peer.parameters())
    assert [p.shape for p in mine] == [p.shape for p in theirs]
    with torch.no_grad():
        for a, b in zip(mine, theirs):
            b.copy_(a)


def test_lambda_return_matches_peer():
    gen = torch.Generator().manual_seed(0)
    traj = random_trajectory(gen)
    value = torch.randn(N, H + 1, generator=gen) * 5
    gamma, lam = 0.997, 0.95
    ours = lambda_return(traj.reward, value, gamma * traj.cont[:, 1:], lam)
    # the peer indexes rewards, values and continues by the arrival state s_1..s_H
    peer = compute_lambda_values(time_major(traj.reward), time_major(value[:, 1:]),
                                 time_major(gamma * traj.cont[:, 1:]), lmbda=lam)
    torch.testing.assert_close(time_major(ours), peer)


def test_return_normalizer_matches_moments():
    gen = torch.Generator().manual_seed(1)
    ours, peer = ReturnNormalizer(0.05, 0.95, rate=0.01, max_scale=1.0), Moments(0.99, 1.0, 0.05, 0.95)
    for step in range(20):
        returns = torch.randn(N, H, generator=gen) * (1 + step) + step
        ours.update(returns)
        offset, invscale = peer(time_major(returns), ONE_RANK)
        torch.testing.assert_close(ours.ema[0], offset)
        torch.testing.assert_close(ours.scale(), invscale)
    assert ours.scale() > 1.0   # the comparison went past the max(1, .) floor


def test_twohot_matches_peer():
    gen = torch.Generator().manual_seed(2)
    logits = torch.randn(64, BINS, generator=gen) * 3
    # targets spread over many magnitudes, and some beyond the bins' symexp(20)
    target = torch.randn(64, generator=gen) * torch.logspace(-3, 9, 64)
    ours = TwoHot(logits, symlog_bins(BINS))
    peer = TwoHotEncodingDistribution(logits, dims=1)
    torch.testing.assert_close(ours.mean, peer.mean.squeeze(-1))
    torch.testing.assert_close(ours.log_prob(target), peer.log_prob(target[:, None]))


def test_kl_balancing_matches_peer():
    gen = torch.Generator().manual_seed(3)
    stoch, classes = 8, 16
    # scaled so that some steps' KL falls below the free nats and some above
    scale = torch.linspace(0.05, 1.5, N)[:, None, None, None]
    post_raw = (torch.randn(N, H, stoch, classes, generator=gen) * scale).requires_grad_()
    prior_raw = (torch.randn(N, H, stoch, classes, generator=gen) * scale).requires_grad_()
    post, prior = post_raw.log_softmax(-1), prior_raw.log_softmax(-1)
    ours, parts = kl_loss(Latent(None, None, post), Latent(None, None, prior), 1.0, 0.5, 0.1)
    assert (parts["dyn_kl"] < 1.0).any() and (parts["dyn_kl"] > 1.0).any()
    zero = SimpleNamespace(log_prob=lambda x: torch.zeros_like(x))   # no observation or reward term
    _, _, peer, _, _, _ = reconstruction_loss({"obs": zero}, {"obs": torch.zeros(N, H)}, zero, torch.zeros(N, H),
                                              prior, post,
                                              kl_dynamic=0.5, kl_representation=0.1, kl_free_nats=1.0)
    torch.testing.assert_close(ours.mean(), peer)
    ours_grads = torch.autograd.grad(ours.mean(), (post_raw, prior_raw), retain_graph=True)
    peer_grads = torch.autograd.grad(peer, (post_raw, prior_raw))
    for a, b in zip(ours_grads, peer_grads):
        torch.testing.assert_close(a, b)


def perturb_norms(module: nn.Module) -> None:
    """LayerNorm gains and biases away from 1 and 0, so that a norm over the wrong axis shows."""
    with torch.no_grad():
        for m in module.modules():
            if isinstance(m, nn.LayerNorm):
                m.weight.normal_(1.0, 0.3)
                m.bias.normal_(0.0, 0.3)


def test_image_encoder_decoder_and_loss_match_peer():
    torch.manual_seed(8)
    depth, size = 4, 64
    enc, dec = ConvEncoder(3, size, ConvConfig(depth=depth)), ConvDecoder(F, 3, size, ConvConfig(depth=depth))
    perturb_norms(enc)
    perturb_norms(dec)
    peer_enc = CNNEncoder(["rgb"], [3], (size, size), depth)
    peer_dec = CNNDecoder(["rgb"], [3], depth, F, peer_enc.output_dim, (size, size))
    copy_weights([enc], peer_enc)
    copy_weights([dec], peer_dec)
    gen = torch.Generator().manual_seed(9)
    image = torch.randint(0, 256, (N, 3, size, size), generator=gen).float() / 255 - 0.5   # as both preprocess
    torch.testing.assert_close(enc(image), peer_enc({"rgb": image}))
    feat = torch.randn(N, F, generator=gen)
    pred, peer_pred = dec(feat), peer_dec(feat)["rgb"]
    torch.testing.assert_close(pred, peer_pred)
    torch.testing.assert_close(MSE(pred, dims=3).log_prob(image), MSEDistribution(peer_pred, dims=3).log_prob(image))


def test_rssm_filter_step_matches_peer():
    """One step of filtering: h_t = GRU(MLP([z_{t-1}, a_{t-1}]), h_{t-1}) with LayerNorm on the
    gates, the prior from h_t, the posterior from [h_t, e_t], both unimixed, and the restart from
    the learned initial state where is_first. The same as the peer's once the GRU's weights are laid
    out as the peer keeps them."""
    torch.manual_seed(6)
    cfg = RSSMConfig(deter=24, hidden=16, stoch=4, classes=4)
    embed_dim = 10
    ours = RSSM(cfg, embed_dim=embed_dim, action_dim=A)
    perturb_norms(ours)
    with torch.no_grad():
        ours.initial_deter.normal_(0, 1)
    mlp = dict(activation=nn.SiLU, layer_args={"bias": False}, norm_layer=[LayerNorm],
               norm_args=[{"eps": 1e-3, "normalized_shape": cfg.hidden}])
    recurrent = RecurrentModel(ours.stoch_dim + A, cfg.deter, cfg.hidden, layer_norm_kw={"eps": 1e-3})
    peer = PeerRSSM(recurrent,
                    RepresentationModel(cfg.deter, input_dims=cfg.deter + embed_dim, output_dim=ours.stoch_dim,
                                        hidden_sizes=[cfg.hidden], **mlp),
                    MLP(cfg.deter, ours.stoch_dim, [cfg.hidden], **mlp),
                    distribution_cfg={}, discrete=cfg.classes, unimix=cfg.unimix)
    copy_weights([ours.img_in], recurrent.mlp)
    copy_weights([ours.prior_net], peer.transition_model)
    copy_weights([ours.post_net], peer.representation_model)
    with torch.no_grad():
        # ours multiplies [x, h], the peer [h, x]: the same matrix with its column blocks swapped
        w = ours.gru.linear.weight
        recurrent.rnn.linear.weight.copy_(torch.cat([w[:, cfg.hidden:], w[:, :cfg.hidden]], 1))
        recurrent.rnn.layer_norm.weight.copy_(ours.gru.norm.weight)
        recurrent.rnn.layer_norm.bias.copy_(ours.gru.norm.bias)
        peer.initial_recurrent_state.copy_(ours.initial_deter)

    gen = torch.Generator().manual_seed(7)
    stoch = nn.functional.one_hot(torch.randint(cfg.classes, (N, cfg.stoch), generator=gen), cfg.classes).float()
    action = torch.randn(N, A, generator=gen).clamp(-1, 1)
    deter = torch.randn(N, cfg.deter, generator=gen).tanh()
    embed = torch.randn(N, embed_dim, generator=gen)
    is_first = torch.tensor([1.0, 0, 0, 1, 0, 0])
    post, prior = ours.obs_step(Latent(deter, stoch, stoch), action, embed, is_first)
    h, _, post_logits = peer.dynamic(stoch[None], deter[None], action[None], embed[None], is_first[None, :, None])
    torch.testing.assert_close(post.deter, h[0])
    torch.testing.assert_close(post.logits.flatten(-2), post_logits[0])
    torch.testing.assert_close(prior.logits.flatten(-2), peer.prior_logits(h)[0])


def test_actor_and_critic_losses_match_peer():
    """Same weights, same imagined trajectory: the same losses and the same gradients, for a
    continuous actor learning by REINFORCE (the peer's objective_mix = 1)."""
    torch.manual_seed(4)
    mlp = MLPConfig(2, 32)
    cfg = BehaviorConfig(actor=mlp, critic=mlp)
    ours = ActorCritic(F, A, cfg, BINS, continuous=True)
    # a critic whose outputs are not all zero (ours starts zero-initialised), so values vary
    with torch.no_grad():
        for p in (*ours.critic.parameters(), *ours.slow_critic.parameters()):
            p.normal_(0, 0.3)
    ours.normalizer.ema.copy_(torch.tensor([-2.0, 6.0]))

    norm = dict(layer_norm_cls=LayerNorm, layer_norm_kw={"eps": 1e-3})
    actor = Actor(F, [A], True, {"type": "auto"}, init_std=2.0, min_std=cfg.actor_min_std,
                  max_std=cfg.actor_max_std, dense_units=mlp.units, activation=nn.SiLU,
                  mlp_layers=mlp.layers, unimix=cfg.actor_unimix, action_clip=1.0, **norm)
    critics = [MLP(F, BINS, [mlp.units] * mlp.layers, activation=nn.SiLU, layer_args={"bias": False},
                   norm_layer=LayerNorm, norm_args={"eps": 1e-3, "normalized_shape": mlp.units})
               for _ in range(2)]
    copy_weights([ours.actor.net, ours.actor.out], actor)
    copy_weights([ours.critic.net, ours.critic.out], critics[0])
    copy_weights([ours.slow_critic.net, ours.slow_critic.out], critics[1])
    moments = Moments(1 - cfg.return_rate, cfg.return_max_scale, cfg.return_low, cfg.return_high)
    moments.low.fill_(-2.0)
    moments.high.fill_(6.0)

    traj = random_trajectory(torch.Generator().manual_seed(5))
    ours_actor, ours_critic, _ = ours.loss(traj)

    states = time_major(traj.feat)
    # the peer imagines an action at s_H as well, which no loss reads
    actions = time_major(torch.cat([traj.action, torch.zeros(N, 1, A)], 1))
    cont = time_major(traj.cont)
    values = TwoHotEncodingDistribution(critics[0](states), dims=1).mean.detach()
    lambda_values = compute_lambda_values(time_major(traj.reward), values[1:], cont[1:] * cfg.gamma, lmbda=cfg.lam)
    discount = torch.cumprod(cont * cfg.gamma, 0) / cfg.gamma   # c_0 prod_{k<=t} gamma c_k
    offset, invscale = moments(lambda_values, ONE_RANK)
    peer_actor = actor_loss(actor, states, actions, values, lambda_values, discount, offset, invscale,
                            objective_mix=1.0, is_continuous=True, actions_dim=(A,), ent_coef=cfg.entropy)
    peer_critic = critic_loss(critics[0], critics[1], states, lambda_values, discount)
    torch.testing.assert_close(ours_actor, peer_actor)
    torch.testing.assert_close(ours_critic, peer_critic)
    torch.testing.assert_close(ours.normalizer.scale(), invscale)

    for mine, theirs, a, b in [([ours.actor.net, ours.actor.out], actor, ours_actor, peer_actor),
                               ([ours.critic.net, ours.critic.out], critics[0], ours_critic, peer_critic)]:
        params = [p for m in mine for p in m.parameters()]
        for g_ours, g_peer in zip(torch.autograd.grad(a, params), torch.autograd.grad(b, list(theirs.parameters()))):
            torch.testing.assert_close(g_ours, g_peer, rtol=1e-4, atol=1e-6)


def test_reward_and_continue_heads_and_the_world_model_loss_match_peer():
    """Same weights, same features: the reward head's two-hot loss, the continue head's Bernoulli
    loss, and the world-model loss that sums them with the image and KL terms (Eq. 5 of DreamerV3)."""
    torch.manual_seed(10)
    mlp = MLPConfig(2, 32)
    reward, cont = Head(F, BINS, mlp, zero_init=True), Head(F, 1, mlp)
    assert not reward.out.weight.any()   # zero-initialised, as the peer's Hafner init
    with torch.no_grad():
        reward.out.weight.normal_(0, 0.3)   # so that its predictions vary
    perturb_norms(reward)
    perturb_norms(cont)
    peer = [MLP(F, out, [mlp.units] * mlp.layers, activation=nn.SiLU, layer_args={"bias": False},
                norm_layer=LayerNorm, norm_args={"eps": 1e-3, "normalized_shape": mlp.units}) for out in (BINS, 1)]
    copy_weights([reward], peer[0])
    copy_weights([cont], peer[1])

    gen = torch.Generator().manual_seed(11)
    feat = torch.randn(N, H, F, generator=gen)
    rewards = torch.randn(N, H, generator=gen) * torch.logspace(-2, 2, H)   # rewards of many magnitudes
    terminated = (torch.rand(N, H, generator=gen) > 0.7).float()
    recon = torch.rand(N, H, generator=gen) * 50   # an image term's -log p; both add it as given
    post_logits, prior_logits = (torch.randn(N, H, 4, 8, generator=gen) for _ in range(2))

    ours_reward = -TwoHot(reward(feat), symlog_bins(BINS)).log_prob(rewards)
    ours_cont = -Bernoulli(cont(feat)).log_prob(1 - terminated)
    kl, _ = kl_loss(Latent(None, None, post_logits.log_softmax(-1)), Latent(None, None, prior_logits.log_softmax(-1)),
                    1.0, 0.5, 0.1)
    ours_total = recon.mean() + ours_reward.mean() + ours_cont.mean() + kl.mean()   # WorldModel.loss, unit scales

    image = SimpleNamespace(log_prob=lambda x: -x)
    pr = TwoHotEncodingDistribution(peer[0](time_major(feat)), dims=1)
    pc = Independent(BernoulliSafeMode(logits=peer[1](time_major(feat))), 1)
    total, _, _, peer_reward, _, peer_cont = reconstruction_loss(
        {"rgb": image}, {"rgb": time_major(recon).squeeze(-1)}, pr, time_major(rewards),
        prior_logits.transpose(0, 1), post_logits.transpose(0, 1), kl_dynamic=0.5, kl_representation=0.1,
        kl_free_nats=1.0, pc=pc, continue_targets=time_major(1 - terminated), continue_scale_factor=1.0)
    torch.testing.assert_close(time_major(ours_reward).squeeze(-1), -pr.log_prob(time_major(rewards)))
    torch.testing.assert_close(time_major(ours_cont).squeeze(-1), -pc.log_prob(time_major(1 - terminated)))
    torch.testing.assert_close((ours_reward.mean(), ours_cont.mean(), ours_total), (peer_reward, peer_cont, total))
