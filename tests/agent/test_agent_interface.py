"""The Agent's public interface: shapes, checkpoints, reproducibility and extension points."""

import dataclasses
import io
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch

from cpp_mujoco.agent import (
    Agent,
    AgentConfig,
    HeadConfig,
    MLPConfig,
    parameter_counts,
    resolve_device,
)
from cpp_mujoco.training.config import SIZE_RECIPES, agent_config

B, T = 3, 6


def spaces(size=16):
    obs = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (size, size, 3), np.uint8),
                           "inventory": gym.spaces.Box(0, np.inf, (4,), np.float32)})
    return obs, gym.spaces.Discrete(5)


def random_batch(rng, obs_space, num_actions=5, **extra):
    size = obs_space["rgb"].shape[0]
    batch = {"rgb": rng.integers(0, 256, (B, T, size, size, 3), dtype=np.uint8),
             "inventory": rng.random((B, T, 4), dtype=np.float32),
             "action": rng.integers(0, num_actions, (B, T)),
             "reward": rng.random((B, T), dtype=np.float32),
             "is_first": np.zeros((B, T), bool), "is_terminal": np.zeros((B, T), bool)}
    batch["is_first"][:, 0] = True
    batch["is_terminal"][0, -1] = True
    batch.update(extra)
    return batch


def first_obs(batch, t=0, **extra):
    return {"rgb": batch["rgb"][:, t], "inventory": batch["inventory"][:, t], "is_first": batch["is_first"][:, t],
            **extra}


def test_policy_imagine_decode_shapes():
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    agent = Agent(obs_space, act_space, agent_config("debug"))
    batch = random_batch(np.random.default_rng(0), obs_space)
    action, state, info = agent.policy(first_obs(batch), None, predict=True)
    assert action.shape == (B,) and action.dtype == np.int64 and np.all((0 <= action) & (action < 5))
    assert info["prior_recon"]["rgb"].shape == (B, 16, 16, 3) and info["prior_recon"]["inventory"].shape == (B, 4)
    assert 0 <= info["prior_recon"]["rgb"].min() and info["prior_recon"]["rgb"].max() <= 1
    assert info["prior_reward"].shape == (B,) and info["embed"].shape[0] == B
    action, state, info = agent.policy(first_obs(batch, 1), state, mode="mode")
    assert "prior_recon" not in info  # only computed when asked
    np.testing.assert_array_equal(action, info["action_probs"].argmax(-1))
    imagined = agent.imagine(state, horizon=4)
    assert imagined["action"].shape == (B, 4) and imagined["reward"].shape == (B, 4)
    assert imagined["cont"].shape == (B, 4)
    assert agent.decode(imagined["latent"])["rgb"].shape == (B, 5, 16, 16, 3)
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_is_first_resets_recurrent_state():
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    agent = Agent(obs_space, act_space, agent_config("debug"))
    batch = random_batch(np.random.default_rng(0), obs_space)
    _, state, _ = agent.policy(first_obs(batch), None)
    _, state, _ = agent.policy(first_obs(batch, 1), state)
    obs = first_obs(batch, 2)
    obs["is_first"] = np.ones(B, bool)
    _, after_reset, _ = agent.policy(obs, state)
    _, fresh, _ = agent.policy(obs, None)
    torch.testing.assert_close(after_reset.latent.deter, fresh.latent.deter)


def test_checkpoint_roundtrip_and_compatibility():
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    rng = np.random.default_rng(0)
    agent = Agent(obs_space, act_space, agent_config("debug"))
    for _ in range(2):
        agent.train(random_batch(rng, obs_space))
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)  # as a checkpoint file would
    buffer.seek(0)
    state = torch.load(buffer)
    assert float(agent.behavior.normalizer.ema.abs().sum()) > 0
    debug = agent_config("debug")
    wider = dataclasses.replace(debug, world_model=dataclasses.replace(
        debug.world_model, rssm=dataclasses.replace(debug.world_model.rssm, deter=96)))
    other = Agent(obs_space, act_space, wider)
    before = {k: v.clone() for k, v in other.wm.state_dict().items()}
    with pytest.raises(ValueError, match="world_model"):
        other.load_state_dict(state)
    assert all(torch.equal(before[k], v) for k, v in other.wm.state_dict().items()), "nothing may be loaded"
    # The seed only picks the initial weights, which a checkpoint replaces (init_from of another seed).
    reseeded = Agent(obs_space, act_space, dataclasses.replace(debug, seed=1))
    reseeded.load_state_dict(state)
    torch.testing.assert_close(reseeded.wm.state_dict(), agent.wm.state_dict())
    clone = Agent(obs_space, act_space, agent_config("debug"))
    # a checkpoint saved before the sizes were recipes names them in config["preset"]: it loads
    clone.load_state_dict({**state, "config": {"preset": "debug", **state["config"]}})
    torch.testing.assert_close(clone.behavior.normalizer.ema, agent.behavior.normalizer.ema)
    batch = random_batch(rng, obs_space)
    torch.manual_seed(5)
    expected = agent.train(batch)
    torch.manual_seed(5)
    assert clone.train(batch) == expected  # optimiser moments restored too


def test_a_warm_start_may_change_training_hyperparameters_but_not_networks():
    """init_from (a new curriculum stage) may retune how the agent trains; resuming may not."""
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    debug = dataclasses.replace(agent_config("debug"), head_lr_scale=10.0)
    agent = Agent(obs_space, act_space, debug)
    agent.train(random_batch(np.random.default_rng(0), obs_space))
    state = agent.state_dict()
    retuned = dataclasses.replace(debug, behavior=dataclasses.replace(debug.behavior, entropy=3e-5),
                                  actor_opt=dataclasses.replace(debug.actor_opt, lr=1e-6),
                                  wm_opt=dataclasses.replace(debug.wm_opt, lr=2e-4))
    stage2 = Agent(obs_space, act_space, retuned)
    with pytest.raises(ValueError, match=r"differs in \['actor_opt.lr', 'behavior.entropy', 'wm_opt.lr'\]"):
        stage2.load_state_dict(state)  # a resume must match
    stage2.load_state_dict(state, warm_start=True)
    torch.testing.assert_close(stage2.behavior.state_dict(), agent.behavior.state_dict())
    # Adam's moments come from the checkpoint, the learning rates from the new config (heads at 10x).
    assert stage2.actor_opt.opt.state_dict()["state"].keys() == agent.actor_opt.opt.state_dict()["state"].keys()
    assert [g["lr"] for g in stage2.actor_opt.opt.param_groups] == [1e-6]
    assert [g["lr"] for g in stage2.wm_opt.opt.param_groups] == pytest.approx([2e-4, 2e-3])
    narrower = dataclasses.replace(retuned, behavior=dataclasses.replace(
        retuned.behavior, actor=MLPConfig(layers=1, units=32)))
    with pytest.raises(ValueError, match=r"differs in \['behavior.actor.units'\]"):
        Agent(obs_space, act_space, narrower).load_state_dict(state, warm_start=True)


@pytest.mark.filterwarnings("ignore:precision='bfloat16' on a CPU without native:UserWarning")
def test_bfloat16_precision_keeps_parameters_and_outputs_float32():
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    rng = np.random.default_rng(0)
    fp32 = Agent(obs_space, act_space, agent_config("debug"))
    fp32.train(random_batch(rng, obs_space))
    agent = Agent(obs_space, act_space, dataclasses.replace(agent_config("debug"), precision="bfloat16"))
    agent.load_state_dict(fp32.state_dict())  # precision is a runtime field, like the device
    batch = random_batch(rng, obs_space)
    with torch.no_grad():
        data = agent.wm.preprocess(agent.to_torch(batch))
        with agent.autocast():
            embed = agent.wm.encode(data)
            reward = agent.wm.head_dist("reward", embed.new_zeros(B, agent.wm.feat_dim))
    assert embed.dtype == torch.bfloat16  # the convs did run in bfloat16
    assert reward.logits.dtype == reward.probs.dtype == torch.float32  # distributions do not
    metrics = agent.train(batch)
    assert all(np.isfinite(v) for v in metrics.values())
    assert all(p.dtype == torch.float32 for p in [*agent.wm.parameters(), *agent.behavior.parameters()])
    # Same weights, same data: the bfloat16 losses stay close to the float32 ones.
    fp32.load_state_dict(agent.state_dict())
    torch.manual_seed(3)
    low = agent.train(batch)
    torch.manual_seed(3)
    full = fp32.train(batch)
    assert low["loss/recon"] == pytest.approx(full["loss/recon"], rel=0.05)
    action, state, info = agent.policy(first_obs(batch), None, predict=True)
    assert action.dtype == np.int64 and info["embed"].dtype == np.float32
    assert info["prior_reward"].dtype == np.float32 and state.latent.deter.dtype == torch.float32
    with pytest.raises(ValueError, match="unknown precision 'float16'.*bfloat16"):
        Agent(obs_space, act_space, dataclasses.replace(agent_config("debug"), precision="float16"))


def run_updates(seed_data: int, updates: int = 20):
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    agent = Agent(obs_space, act_space, agent_config("debug"))
    rng = np.random.default_rng(seed_data)
    return [agent.train(random_batch(rng, obs_space)) for _ in range(updates)]


def test_same_seed_gives_identical_losses():
    first, second = run_updates(0), run_updates(0)
    assert first == second
    assert first[0] != first[-1]  # it did learn something


def test_extension_points_cond_extra_actions_masked_heads():
    """What LS-Imagine and CPP build on: extra world-model actions, conditioning of the prior /
    decoder / heads and of actor-critic, extra masked heads summed into the imagined reward."""
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    cfg = agent_config("debug")
    wm = cfg.world_model
    bonus = HeadConfig("bonus", "twohot", target="bonus", mlp=MLPConfig(1, 32), mask="bonus_mask",
                       imagined_reward=True, conditioned=True, zero_init=True)
    cfg = dataclasses.replace(
        cfg, world_model=dataclasses.replace(wm, heads=wm.heads + (bonus,),
                                             rssm=dataclasses.replace(wm.rssm, extra_actions=1, cond_dim=3)),
        behavior=dataclasses.replace(cfg.behavior, cond_dim=2))
    agent = Agent(obs_space, act_space, cfg)
    assert agent.wm.rssm.action_dim == 6
    rng = np.random.default_rng(0)
    phase = np.eye(3, dtype=np.float32)[rng.integers(0, 3, (B, T))]
    batch = random_batch(rng, obs_space, num_actions=6, wm_cond=phase,
                         ac_cond=rng.random((B, T, 2), dtype=np.float32),
                         bonus=rng.random((B, T), dtype=np.float32), bonus_mask=np.zeros((B, T), np.float32))
    metrics = agent.train(batch)
    assert metrics["loss/bonus"] == 0.0  # fully masked
    assert all(p.grad is None or p.grad.abs().max() == 0 for p in agent.wm.heads["bonus"].parameters())
    batch["bonus_mask"][:, 2:] = 1.0
    assert agent.train(batch)["loss/bonus"] > 0
    obs = first_obs(batch, wm_cond=phase[:, 0], ac_cond=batch["ac_cond"][:, 0])
    action, state, info = agent.policy(obs, None, predict=True)
    assert action.shape == (B,) and info["prior_reward"].shape == (B,)


def test_parameter_counts_per_size_recipe():
    counts = {name: parameter_counts(agent_config(name)) for name in SIZE_RECIPES}
    assert counts["debug"]["total"] < counts["small"]["total"] < counts["cpu"]["total"] < counts["paper"]["total"]
    paper = counts["paper"]
    assert paper["total"] == paper["world_model"] + paper["actor"] + paper["critic"]
    assert 1.5e8 < paper["total"] < 3e8  # DreamerV3 ~200M (XL-like) sizes


def test_loss_mask_weights_are_self_normalised_importance_weights():
    # The replay's rewarded_fraction hands per-window weights as "loss_mask": scaling them all
    # leaves the world-model loss unchanged, reweighting windows changes it.
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    agent = Agent(obs_space, act_space, agent_config("debug"))
    batch = random_batch(np.random.default_rng(0), obs_space)

    def loss(mask):
        torch.manual_seed(0)
        extra = {} if mask is None else {"loss_mask": np.repeat(np.asarray(mask, np.float32)[:, None], T, 1)}
        with torch.no_grad():
            return agent.wm.loss(agent.wm.preprocess(agent.to_torch({**batch, **extra})))[2]

    plain, doubled, tilted = loss(None), loss([2.0] * B), loss([4.0] + [0.1] * (B - 1))
    for key in ("loss/reward", "loss/cont", "loss/recon", "loss/kl", "loss/world_model"):
        torch.testing.assert_close(plain[key], doubled[key])
    for key in ("loss/cont", "loss/recon", "loss/world_model"):  # (the zero-initialised reward head's loss is log 255 anywhere)
        assert not torch.isclose(plain[key], tilted[key])
    metrics = agent.train({**batch, "loss_mask": np.full((B, T), 0.5, np.float32)})
    assert np.isfinite(metrics["loss/world_model"])


def test_head_lr_scale_speeds_up_the_heads_only():
    # Adam's first step is lr * sign(gradient): with head_lr_scale 10 every head parameter moves 10x
    # as far as at scale 1, every other world-model parameter the same distance.
    torch.set_num_threads(1)
    obs_space, act_space = spaces()
    batch = random_batch(np.random.default_rng(0), obs_space)

    def step(scale):
        agent = Agent(obs_space, act_space, dataclasses.replace(agent_config("debug"), head_lr_scale=scale))
        before = {k: v.clone() for k, v in agent.wm.named_parameters()}
        torch.manual_seed(1)
        agent.train_world_model(agent.wm.preprocess(agent.to_torch(batch)))
        return agent, {k: (v - before[k]).detach() for k, v in agent.wm.named_parameters()}

    plain, moved = step(1.0)
    fast, fast_moved = step(10.0)
    assert len(plain.wm_opt.opt.param_groups) == 1  # the default keeps the checkpoint layout
    assert [g["lr"] for g in fast.wm_opt.opt.param_groups] == pytest.approx([1e-4, 1e-3])
    heads = [k for k in moved if k.startswith("heads.")]
    assert heads and len(heads) < len(moved)
    for k in moved:
        torch.testing.assert_close(fast_moved[k], moved[k] * (10.0 if k in heads else 1.0), rtol=1e-3, atol=1e-9)
    with pytest.raises(ValueError, match="head_lr_scale"):
        plain.load_state_dict(fast.state_dict())
    with pytest.raises(ValueError, match="lr_scale must be > 0"):
        Agent(obs_space, act_space, dataclasses.replace(agent_config("debug"), head_lr_scale=0.0))


def test_bfloat16_on_a_cpu_without_native_units_warns(tmp_path, monkeypatch):
    from cpp_mujoco.agent import agent as agent_module

    emulated, native = tmp_path / "emulated", tmp_path / "native"
    emulated.write_text("flags\t: fpu sse avx2 avx512f avx512bw avx512_vnni\n")
    native.write_text("flags\t: fpu sse avx2 avx512f avx512_bf16 amx_tile\n")
    assert agent_module.cpu_has_native_bfloat16(emulated) is False
    assert agent_module.cpu_has_native_bfloat16(native) is True
    assert agent_module.cpu_has_native_bfloat16(tmp_path / "missing") is None
    obs_space, act_space = spaces()
    config = dataclasses.replace(agent_config("debug"), precision="bfloat16")
    monkeypatch.setattr(agent_module, "cpu_has_native_bfloat16", lambda: False)
    with pytest.warns(UserWarning, match="without native bfloat16"):
        Agent(obs_space, act_space, config)
    monkeypatch.setattr(agent_module, "cpu_has_native_bfloat16", lambda: True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Agent(obs_space, act_space, config)
        Agent(obs_space, act_space, agent_config("debug"))  # float32 never warns


@pytest.mark.parametrize("native, device, expected", [(True, "cpu", "bfloat16"), (False, "cpu", "float32"),
                                                      (None, "cpu", "float32"), (False, "cuda", "bfloat16")])
def test_auto_precision_is_bfloat16_only_where_it_is_native(monkeypatch, native, device, expected):
    from cpp_mujoco.agent import agent as agent_module

    monkeypatch.setattr(agent_module, "cpu_has_native_bfloat16", lambda: native)
    assert agent_module.resolve_precision("auto", torch.device(device)) == expected
    assert agent_module.resolve_precision("float32", torch.device(device)) == "float32"   # an explicit choice stays
    if device == "cpu":
        obs_space, act_space = spaces()
        auto = dataclasses.replace(agent_config("debug"), precision="auto")
        with warnings.catch_warnings():
            warnings.simplefilter("error")   # auto never picks the emulated (warned) dtype
            assert Agent(obs_space, act_space, auto).config.precision == expected
    assert agent_config("cpu").precision == agent_config("paper").precision == "auto" and agent_config("debug").precision == "float32"
