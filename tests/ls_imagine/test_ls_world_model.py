"""LS-Imagine agent: masked heads, the long-term transition, mixed imagination, end-to-end training."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import ls_batches
import torch

from cpp_mujoco.agent.rssm import Latent, kl_loss
from cpp_mujoco.agent import Agent
from cpp_mujoco.ls_imagine.parts import intrinsic_agent, ls_imagine_agent
from cpp_mujoco.ls_imagine.long_term import LSImagineConfig
from cpp_mujoco.ls_imagine.mixed_imagination import mixed_imagine
from cpp_mujoco.training.config import agent_config

SIZE, B, T, A = 16, 2, 8, 12


def space(inventory: bool = True) -> gym.spaces.Dict:
    spaces = {"rgb": gym.spaces.Box(0, 255, (SIZE, SIZE, 3), np.uint8)}
    if inventory:
        spaces["inventory"] = gym.spaces.Box(0, np.inf, (4,), np.float32)
    return gym.spaces.Dict(spaces)


def config(**changes):
    cfg = dataclasses.replace(agent_config("debug"), device="cpu", **changes)
    return dataclasses.replace(cfg, behavior=dataclasses.replace(cfg.behavior, horizon=5))


def ls_batch(seed: int = 0, jump_rate: float = 0.5, wm_cond: int = 0, ac_cond: int = 0) -> dict[str, np.ndarray]:
    return ls_batches.ls_batch(B, T, SIZE, A, seed, jump_rate, wm_cond, ac_cond)


@pytest.fixture(scope="module")
def agent() -> Agent:
    return ls_imagine_agent(space(), gym.spaces.Discrete(A), config())


def wm_grads(agent, batch):
    wm = agent.wm
    wm.zero_grad()
    loss, _, metrics = wm.loss(wm.preprocess(agent.to_torch(batch)))
    loss.backward()
    return loss.detach(), {k: (torch.zeros_like(p) if p.grad is None else p.grad.clone())
                           for k, p in wm.named_parameters()}


def test_obs_space_and_heads(agent):
    assert agent.obs_space["affordance"].shape == (SIZE, SIZE, 1)
    assert agent.config.world_model.rssm.extra_actions == 1 and agent.wm.jump_action == A
    assert set(agent.wm.heads) == {"reward", "cont", "intrinsic", "jump", "delta", "long_return"}
    assert agent.wm.encoder.cnn.net[0].in_channels == 4  # rgb + affordance channel
    assert agent.wm.head_cfgs["delta"].input_features == 2


def test_masked_labels_give_zero_gradient(agent):
    batch = ls_batch(1)
    batch["jump_mask"][:] = 0
    batch["zoom_mask"][:] = 0
    batch["long_mask"][:] = 0
    _, grads = wm_grads(agent, batch)
    for head in ("jump", "delta", "long_return"):
        assert all(torch.all(g == 0) for k, g in grads.items() if k.startswith(f"heads.{head}.")), head
    assert any(torch.any(g != 0) for k, g in grads.items() if k.startswith("heads.intrinsic."))
    # Partially masked: garbage (NaN, huge) labels and zoomed frames at masked steps change nothing.
    batch = ls_batch(2)
    other = {k: v.copy() for k, v in batch.items()}
    off, unzoomed = other["long_mask"] == 0, other["zoom_mask"] == 0
    assert (off & ~unzoomed).any()   # zoomed rows whose Δ, G are masked
    other["delta"][off], other["long_return"][off] = np.nan, 1e6
    other["zoom_rgb"][unzoomed], other["zoom_affordance"][unzoomed] = 255 - other["zoom_rgb"][unzoomed], 7
    other["zoom_intrinsic"][unzoomed] = 5.0
    other["jump_mask"][0, :3] = 0
    other["jump"][0, :3] = np.nan
    batch["jump_mask"][0, :3] = 0
    torch.manual_seed(0)
    loss2, grads2 = wm_grads(agent, other)
    assert torch.isfinite(loss2)
    torch.manual_seed(0)
    loss1, grads1 = wm_grads(agent, batch)
    torch.testing.assert_close(loss1, loss2)
    for k in grads1:
        torch.testing.assert_close(grads1[k], grads2[k], msg=k)


def test_long_term_branch_on_zoomed_rows_equals_full_batch(agent):
    """The loss runs the long-term branch only on the zoomed rows; its KL (deterministic given the
    posterior features) must equal the zoom_mask mean of the branch run on every step."""
    wm = agent.wm
    data = wm.preprocess(agent.to_torch(ls_batch(3, jump_rate=0.3)))
    assert 0 < float(data["zoom_mask"].sum()) < B * T
    with torch.no_grad():
        _, post, metrics = wm.loss(data)
        post_long, prior_long = wm.long_term(post.feat(), data)  # all B*T steps
        kl, _ = kl_loss(post_long, prior_long, wm.cfg.free_nats, wm.cfg.dyn_scale, wm.cfg.rep_scale)
    mask = data["zoom_mask"].float()
    assert kl.shape == (B, T)
    torch.testing.assert_close(metrics["loss/long_kl"], (kl * mask).sum() / mask.sum())
    rows = torch.nonzero(mask.reshape(-1)).squeeze(-1)
    assert torch.equal(wm.last_zoomed.rows, rows) and wm.last_zoomed.latent.deter.shape[0] == rows.numel()
    assert not wm.last_zoomed.latent.deter.requires_grad


def test_zoomed_row_weighs_like_an_ordinary_row(agent):
    """LS-Imagine's weighting: the B*T ordinary rows and the R zoomed rows form one batch, the loss
    is its mean, and only the zoomed rows' branch terms (not their KL) carry long_term_branch_weight.
    The old rule added each long-term term's mean over the zoomed rows at full weight, so one zoomed
    row outweighed the whole batch."""
    wm = agent.wm
    data = wm.preprocess(agent.to_torch(ls_batch(7, jump_rate=0.2)))
    unzoomed = dict(data, zoom_mask=torch.zeros_like(data["zoom_mask"]))
    torch.manual_seed(0)
    with torch.no_grad():
        core, _, _ = wm.loss(unzoomed)
    torch.manual_seed(0)
    with torch.no_grad():
        total, _, m = wm.loss(data)
    n, r = B * T, float(data["zoom_mask"].sum())
    resolved = float((data["long_mask"] * data["zoom_mask"]).sum())
    assert 0 < r < n and 0 < resolved < r
    heads = {k[len("loss/zoom_"):]: v for k, v in m.items() if k.startswith("loss/zoom_") and k != "loss/zoom_recon"}
    assert set(heads) == {"reward", "cont", "intrinsic", "jump"}
    branch = r * (wm.cfg.recon_scale * m["loss/zoom_recon"] + sum(wm.head_cfgs[k].scale * v for k, v in heads.items())) \
        + resolved * (m["loss/delta"] + m["loss/long_return"])
    want = (n * core + branch + r * m["loss/long_kl"]) / (n + r)
    assert total.item() == pytest.approx(want.item(), rel=1e-5)
    assert m["weight/zoomed"].item() == pytest.approx(r / (n + r))
    # long_term_branch_weight scales the branch terms and nothing else.
    half = ls_imagine_agent(space(), gym.spaces.Discrete(A), config(), LSImagineConfig(long_term_branch_weight=0.5))
    half.wm.load_state_dict(wm.state_dict())
    torch.manual_seed(0)
    with torch.no_grad():
        total_half, _, _ = half.wm.loss(data)
    want_half = (n * core + 0.5 * branch + r * m["loss/long_kl"]) / (n + r)
    assert total_half.item() == pytest.approx(want_half.item(), rel=1e-5)


def test_long_term_loss_routes_to_jump_action(agent):
    """The long-term terms train the jump action's input weights; the short-term terms cannot."""
    wm = agent.wm
    column = wm.rssm.stoch_dim + wm.jump_action  # img_in's input is [z, one-hot action]
    data = wm.preprocess(agent.to_torch(ls_batch(3)))
    wm.zero_grad()
    _, _, metrics = wm.loss(data)
    (metrics["loss/long_kl"] + metrics["loss/zoom_recon"]).backward()
    assert wm.rssm.img_in[0].weight.grad[:, column].abs().sum() > 0
    wm.zero_grad()
    _, _, metrics = wm.loss(data)
    (metrics["loss/recon"] + metrics["loss/kl"]).backward()
    assert torch.all(wm.rssm.img_in[0].weight.grad[:, column] == 0)
    # Zoomed rows whose Δ and G never resolved (expired or open labels) still train the jump
    # transition, as in LS-Imagine (only its Δ and G heads are masked by is_calculated).
    data["long_mask"] = torch.zeros_like(data["long_mask"])
    wm.zero_grad()
    loss, _, _ = wm.loss(data)
    loss.backward()
    assert wm.rssm.img_in[0].weight.grad[:, column].abs().sum() > 0
    assert all(torch.all(p.grad == 0) for p in wm.heads["delta"].parameters())
    data["zoom_mask"] = torch.zeros_like(data["zoom_mask"])
    wm.zero_grad()
    loss, _, _ = wm.loss(data)
    loss.backward()
    assert torch.all(wm.rssm.img_in[0].weight.grad[:, column] == 0)


def test_long_term_prior_learns_zoomed_posterior():
    agent = ls_imagine_agent(space(False), gym.spaces.Discrete(A), config())
    wm = agent.wm
    data = wm.preprocess(agent.to_torch(ls_batch(4, jump_rate=1.0)))
    with torch.no_grad():
        post, _ = wm.rssm.observe(wm.encode(data), wm.action_input(data["action"]), data["is_first"])
    feat = post.feat()
    opt = torch.optim.Adam(wm.rssm.parameters(), lr=1e-2)
    kls = []
    for _ in range(12):
        post_long, prior_long = wm.long_term(feat, data)
        _, parts = kl_loss(post_long, prior_long, 0.0, 1.0, 0.0)  # dyn only: prior -> sg(posterior)
        kls.append(parts["dyn_kl"].mean().item())
        opt.zero_grad()
        parts["dyn_kl"].mean().backward()
        opt.step()
    assert kls[-1] < 0.5 * kls[0], kls
    print("long-term dyn KL", [round(k, 2) for k in kls])


def _forced_imagination(agent, p_jump, p_end, delta=4.0, g=0.25):
    """Imagination with forced head outputs; p_jump, p_end: (H, N) schedules."""
    wm = agent.wm
    step = {"jump": 0, "cont": 0}
    n = p_jump.shape[1]

    def fake_jump(feat, cond=None):
        step["jump"] += 1
        return p_jump[step["jump"] - 1]

    def fake_cont(feat, cond=None):
        step["cont"] += 1
        return 1.0 - p_end[step["cont"] - 1]

    marker = 7.0

    def fake_long_step(state, cond=None, sample=True):
        return Latent(torch.full_like(state.deter, marker), state.stoch, state.logits)

    seen = []

    def policy(s):
        seen.append(torch.all(s.deter == marker, -1))
        return torch.nn.functional.one_hot(torch.zeros(n, dtype=torch.long), A).float()

    fakes = dict(jump_prob=fake_jump, continue_prob=fake_cont, long_step=fake_long_step,
                 delta_pred=lambda f, fl, c=None: torch.full((n,), delta),
                 long_return_pred=lambda f, fl, c=None: torch.full((n,), g))
    try:
        for k, f in fakes.items():
            setattr(wm, k, f)
        start = wm.rssm.initial(n)
        out = mixed_imagine(wm, start, policy, p_jump.shape[0], threshold=agent.parts.imagination.ls.jump_threshold)
    finally:
        for k in fakes:
            delattr(wm, k)  # back to the class's methods
    return out, torch.stack(seen, 1)


def test_mixed_imagination_jumps_exactly_where_rule_holds(agent):
    # Columns = samples, rows = imagined steps; boundary cases 1.0 * (1 - 0.5) = 0.5 do not jump.
    p_jump = torch.tensor([[1.0, 1.0, 0.9, 0.2, 0.6], [0.0, 0.7, 1.0, 1.0, 0.5], [0.55, 0.99, 0.3, 1.0, 0.8]])
    p_end = torch.tensor([[0.5, 0.49, 0.1, 0.0, 0.0], [0.0, 0.2, 0.0, 0.6, 0.0], [0.0, 0.4, 0.0, 0.0, 0.3]])
    expected = (p_jump * (1 - p_end) > 0.5).T
    assert expected.any() and not expected.all()
    out, long_src = _forced_imagination(agent, p_jump, p_end)
    assert torch.equal(out["is_jump"], expected)
    assert torch.equal(long_src, expected)  # the ordinary step after a jump starts from s'_t
    torch.testing.assert_close(out["delta"], torch.where(expected, 4.0, 1.0))
    torch.testing.assert_close(out["long_return"], torch.where(expected, 0.25, 0.0))
    assert out["latent"].deter.shape[:2] == (5, 4) and out["action"].shape == (5, 3, A)


def test_ls_imagine_trains_end_to_end_and_round_trips():
    ls = LSImagineConfig(jump_threshold=-1.0, jump_prob=1.0)  # always jump
    cfg = config()
    cfg = dataclasses.replace(cfg, world_model=dataclasses.replace(
        cfg.world_model, rssm=dataclasses.replace(cfg.world_model.rssm, cond_dim=3)),
        behavior=dataclasses.replace(cfg.behavior, cond_dim=5))
    agent = ls_imagine_agent(space(), gym.spaces.Discrete(A), cfg, ls)
    batch = ls_batch(5, wm_cond=3, ac_cond=5)
    for _ in range(2):
        metrics = agent.train(batch)
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert metrics["imagine/jump_rate"] == 1.0 and metrics["loss/long_kl"] > 0 and metrics["loss/delta"] > 0

    obs = {k: batch[k][:, 0] for k in ("rgb", "affordance", "inventory", "is_first", "wm_cond", "ac_cond")}
    torch.manual_seed(0)  # the posterior latent is sampled
    action, state, info = agent.policy(obs, mode="mode")
    assert action.shape == (B,) and action.max() < A
    out = agent.imagine(state, 4, mode="mode", wm_cond=torch.as_tensor(batch["wm_cond"][:, 0]),
                        ac_cond=torch.as_tensor(batch["ac_cond"][:, 0]))
    assert out["is_jump"].shape == (B, 4) and out["is_jump"].all()
    frames = agent.decode(out["latent"], torch.as_tensor(batch["wm_cond"][:, 0])[:, None].expand(-1, 5, -1))
    assert frames["rgb"].shape == (B, 5, SIZE, SIZE, 3) and frames["affordance"].shape == (B, 5, SIZE, SIZE, 1)

    # Another seed only picked other initial weights, which the checkpoint replaces.
    other = ls_imagine_agent(space(), gym.spaces.Discrete(A), dataclasses.replace(cfg, seed=1), ls)
    other.load_state_dict(agent.state_dict())
    for (k, p), (_, q) in zip(agent.wm.state_dict().items(), other.wm.state_dict().items()):
        torch.testing.assert_close(p, q, msg=k)
    torch.manual_seed(0)
    again, _, _ = other.policy(obs, mode="mode")
    np.testing.assert_array_equal(action, again)
    changed = ls_imagine_agent(space(), gym.spaces.Discrete(A), cfg, LSImagineConfig(jump_threshold=0.6))
    with pytest.raises(ValueError, match="jump_threshold"):
        changed.load_state_dict(agent.state_dict())


def test_dreamerv3_variant_with_optional_intrinsic_head():
    plain = Agent(space(), gym.spaces.Discrete(A), config())
    assert set(plain.wm.heads) == {"reward", "cont"} and "affordance" not in plain.obs_space.spaces
    intr = intrinsic_agent(space(), gym.spaces.Discrete(A), config())
    assert set(intr.wm.heads) == {"reward", "cont", "intrinsic"} and intr.wm.head_cfgs["intrinsic"].imagined_reward
    batch = {k: v for k, v in ls_batch(6).items() if k in ("rgb", "inventory", "action", "reward", "is_first",
                                                           "is_terminal", "intrinsic")}
    metrics = intr.train(batch)
    assert np.isfinite(metrics["loss/intrinsic"])
    with pytest.raises(ValueError, match="Discrete action space"):
        intrinsic_agent(space(), gym.spaces.Box(-1, 1, (3,)), config())


def test_zoomed_posterior_trains_the_heads_with_jump_target_zero():
    """LS-Imagine's long-term branch: the single-state heads also learn on the zoomed posterior s'_t,
    with the step's own reward and continue targets, the zoomed frame's intrinsic reward
    (intrinsic_on_zoomed) and jump = 0 (not the step's jump = 1); Δ and G read [f_t, f'_t]."""
    agent = ls_imagine_agent(space(), gym.spaces.Discrete(A), config())
    wm = agent.wm
    for name in ("jump", "intrinsic"):     # heads that do not predict one constant everywhere
        for p in wm.heads[name].parameters():
            torch.nn.init.normal_(p, std=0.3)
    batch = ls_batch(2)
    batch["zoom_intrinsic"] = np.where(batch["zoom_mask"] > 0, 0.5, 0.0).astype(np.float32)  # far from "intrinsic"
    data = wm.preprocess(agent.to_torch(batch))
    torch.manual_seed(0)
    with torch.no_grad():
        _, _, metrics = wm.loss(data)
    zoomed = wm.last_zoomed
    rows, feat = zoomed.rows, zoomed.latent.feat()
    assert {"loss/zoom_reward", "loss/zoom_cont", "loss/zoom_intrinsic", "loss/zoom_jump"} <= set(metrics)
    assert (data["zoom_mask"].reshape(-1)[rows] == 1).all() and rows.numel() == int(data["zoom_mask"].sum())
    with torch.no_grad():
        p_jump = wm.jump_prob(feat)
        intrinsic = wm.head_dist("intrinsic", feat)
    assert metrics["loss/zoom_jump"].item() == pytest.approx(-torch.log1p(-p_jump).mean().item(), rel=1e-4)
    assert metrics["loss/zoom_jump"].item() != pytest.approx(-torch.log(p_jump).mean().item(), rel=1e-2)
    zoom_target = data["zoom_intrinsic"].reshape(-1)[rows]
    step_target = data["intrinsic"].reshape(-1)[rows]
    want = -intrinsic.log_prob(zoom_target).mean()
    assert metrics["loss/zoom_intrinsic"].item() == pytest.approx(want.item(), rel=1e-4)
    assert metrics["loss/zoom_intrinsic"].item() != pytest.approx(-intrinsic.log_prob(step_target).mean().item(),
                                                                  rel=1e-2)
