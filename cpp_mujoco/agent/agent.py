"""The DreamerV3 agent: world model + actor-critic + optimisers behind a small interface.

Observations (`policy`): a dict of arrays with a leading batch axis B (one row per env):
  image keys  uint8 (B, H, W, C), channels last (rank-3 Box in obs_space, e.g. "rgb")
  vector keys float32 (B, D) (rank-1 Box in obs_space)
  "is_first"  bool (B,): True on the first step of an episode (resets the recurrent state)
  optional "wm_cond" float (B, rssm.cond_dim), "ac_cond" float (B, behavior.cond_dim), unless the
  agent computes them itself: an agent with a conditioner (`Parts.conditioner`, CPP's cognition)
  reads the keys in `Agent.inputs` too and returns what the step records in info["record"]

Training batches (`train`): numpy arrays or tensors of shape (B, T, ...):
  every obs key as above, with the extra time axis T
  "action"       the action that LED TO obs t (value ignored where is_first): for a Discrete
                 act_space int64 (B, T) indices, where indices >= act_space.n are world-model-only
                 actions (extra_actions); for a Box in [-1, 1] float32 (B, T, A) vectors
  "reward"       float32 (B, T): reward received on arriving at obs t
  "is_first"     bool (B, T)
  "is_terminal"  bool (B, T): obs t is terminal (continue target = 1 - is_terminal)
  optional       "wm_cond" (B, T, C_wm), "ac_cond" (B, T, C_ac), "loss_mask" (B, T),
                 "entropy_scale" (B, T) (multiplies the actor's entropy coefficient per imagination
                 start; CPP's Eq. 2), and any keys named by extra heads' `target` / `mask`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from pathlib import Path
from typing import Any, Callable, Literal, NamedTuple, Sequence

import gymnasium as gym
import numpy as np
import torch

from cpp_mujoco.core.actions import ActionSpec

from .behavior import ActorCritic, Trajectory
from .conditioner import Conditioner
from .config import (
    PRECISIONS,
    RUNTIME_FIELDS,
    TUNABLE_FIELDS,
    AgentConfig,
    drop_legacy,
    flatten,
    from_dict,
    to_dict,
)
from .optim import Optimizer
from .rssm import Latent
from .world_model import WorldModel

Tensor = torch.Tensor


class PolicyState(NamedTuple):
    """State carried between `policy` calls: posterior latent and last action (one-hot), None
    before the first network step, and the conditioner the steps run through (None for an agent
    without one; the run's, or a fork of it for evaluation)."""

    latent: Latent | None
    action: Tensor | None
    conditioner: Conditioner | None = None


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


# CPU flags of native bfloat16 matmuls. Without them oneDNN emulates bfloat16 on AVX-512, and an
# update of the `cpu` preset took 3.85 s instead of float32's 1.60 s (docs/decisions.md "`precision`").
NATIVE_BF16_FLAGS = ("amx_bf16", "avx512_bf16")


def cpu_has_native_bfloat16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool | None:
    """Whether the CPU lists a native bfloat16 flag in `cpuinfo`; None where that cannot be read
    (not Linux)."""
    try:
        flags = set(cpuinfo.read_text().split())
    except OSError:
        return None
    return any(f in flags for f in NATIVE_BF16_FLAGS)


def resolve_precision(precision: str, device: torch.device) -> str:
    """The compute dtype that "auto" means on `device`: bfloat16 on CUDA and on a CPU that lists a
    native bfloat16 flag, float32 elsewhere (emulated bfloat16 is 2.4x slower than float32)."""
    if precision != "auto":
        return precision
    native = device.type == "cuda" or (device.type == "cpu" and cpu_has_native_bfloat16() is True)
    return "bfloat16" if native else "float32"


def build_networks(obs_space: gym.spaces.Dict, act_space: gym.Space, config: AgentConfig
                   ) -> tuple[WorldModel, ActorCritic]:
    actions = ActionSpec.of(act_space)
    wm = WorldModel(obs_space, actions.size, config.world_model, continuous=actions.continuous)
    behavior = ActorCritic(wm.feat_dim, actions.size, config.behavior, config.world_model.bins,
                           continuous=actions.continuous)
    return wm, behavior


@dataclasses.dataclass
class Rollout:
    """What `Imagination.rollout` returns: N imagined trajectories, each tied to the batch step
    whose conditioning it takes."""

    latent: Latent  # (N, H + 1, ...) s_0..s_H
    action: Tensor  # (N, H, A) a_0..a_{H-1}
    source: Tensor  # (N,) int64: flat index into the batch's B * T steps
    cont0: Tensor | None = None  # (N,) c_0; None: the source steps' continue (1 - is_terminal)
    fields: dict[str, Tensor] = dataclasses.field(default_factory=dict)  # more trajectory fields


class Imagination:
    """DreamerV3's imagination: H prior steps with the actor from every start. An agent's parts may
    replace it (LS-Imagine's mixed imagination, `cpp_mujoco.ls_imagine.parts.LSImagination`)."""

    trajectory_cls = Trajectory   # what the behaviour loss reads (a subclass adds fields)

    def open_loop(self, wm: WorldModel, start: Latent, act: Callable[[Latent], Tensor], horizon: int,
                  wm_cond: Tensor | None) -> dict[str, Any]:
        """Imagination for inspection (`Agent.imagine`): {"latent" (N, H+1), "action" (N, H, A)}
        plus any fields of the replacing rule."""
        latents, actions = wm.imagine(start, act, horizon, wm_cond)
        return {"latent": latents, "action": actions}

    def rollout(self, wm: WorldModel, start: Latent, act: Callable[[Latent, Tensor | None], Tensor],
                horizon: int, wm_cond: Tensor | None, ac_cond: Tensor | None, data: dict[str, Tensor]) -> Rollout:
        """The imagined trajectories for training from the B * T starts `start` (N, ...), whose
        conditioning is wm_cond, ac_cond (N, C) or None; act(s, ac_cond) samples the actor. The
        bookkeeping around it (rewards, continues, per-trajectory conditioning) is
        `Agent._imagine_for_training`'s."""
        latents, actions = wm.imagine(start, lambda s: act(s, ac_cond), horizon, wm_cond)
        return Rollout(latents, actions, torch.arange(start.deter.shape[0], device=start.deter.device))


NetworkBuilder = Callable[[gym.spaces.Dict, gym.Space, AgentConfig], "tuple[WorldModel, ActorCritic]"]
# feature dim (the encoder's embedding size) -> the run's conditioner
ConditionerFactory = Callable[[int], Conditioner]


@dataclasses.dataclass(frozen=True)
class Parts:
    """What an agent is made of besides its core config: how its networks are built, how it
    imagines, the conditioner its acting step runs through (`cpp_mujoco.agent.conditioner`), and
    the identity its checkpoints carry. DreamerV3 is the default; LS-Imagine and CPP are built from
    parts of their own (`cpp_mujoco.ls_imagine.parts`), not from subclasses of `Agent`."""

    networks: NetworkBuilder = build_networks
    imagination: Imagination = dataclasses.field(default_factory=Imagination)
    conditioner: ConditionerFactory | None = None
    # Saved with the weights ("variant") and compared on load: e.g. {"agent": "cpp", "ls": {...}}.
    identity: dict[str, Any] = dataclasses.field(default_factory=dict)
    # Dotted identity keys a checkpoint may differ in (LS-Imagine's reward settings, which a warm
    # start may change).
    loose: tuple[str, ...] = ()


class Agent:
    """DreamerV3 agent for Dict observation spaces and Discrete or [-1, 1]-Box actions.

    Construction seeds torch's global RNG with `config.seed`, so that two agents built and trained
    the same way produce identical numbers on CPU."""

    def __init__(self, obs_space: gym.spaces.Dict, act_space: gym.Space, config: AgentConfig,
                 parts: Parts | None = None):
        self.parts = parts or Parts()
        if config.precision not in ("auto", *PRECISIONS):
            raise ValueError(f"unknown precision {config.precision!r}; expected auto or one of {PRECISIONS}")
        torch.manual_seed(config.seed)
        self.device = resolve_device(config.device)
        config = dataclasses.replace(config, precision=resolve_precision(config.precision, self.device))
        self.config = config
        if config.precision == "bfloat16" and self.device.type == "cpu" and cpu_has_native_bfloat16() is False:
            warnings.warn(f"precision='bfloat16' on a CPU without native bfloat16 (none of {NATIVE_BF16_FLAGS} "
                          "in /proc/cpuinfo): autocast is emulated and slower than float32 here", stacklevel=2)
        self.obs_space, self.act_space = obs_space, act_space
        self.actions = ActionSpec.of(act_space)
        self.num_actions = self.actions.size
        self.wm, self.behavior = (m.to(self.device) for m in self.parts.networks(obs_space, act_space, config))
        self.wm_opt = Optimizer(self.wm.parameters(), config.wm_opt, scaled=self.wm.heads.parameters(),
                                lr_scale=config.head_lr_scale)
        self.actor_opt = Optimizer(self.behavior.actor.parameters(), config.actor_opt)
        self.critic_opt = Optimizer(self.behavior.critic.parameters(), config.critic_opt)
        make = self.parts.conditioner
        # The run's conditioner; evaluation forks it (`start`).
        self.conditioner = None if make is None else make(self.wm.encoder.out_dim)
        if config.compile:
            self._compile()

    def _compile(self) -> None:
        # The hot paths: the RSSM steps (run per time step and per imagined step) and the conv
        # nets. Instance attributes and Module.compile keep parameter names (checkpoints)
        # unchanged. MLP heads stay eager: they are cheap and share one forward, which would make
        # dynamo recompile for every head.
        rssm = self.wm.rssm
        rssm.img_step = torch.compile(rssm.img_step)
        rssm.obs_step = torch.compile(rssm.obs_step)
        self.wm.encoder.compile()
        self.wm.decoder.compile()

    def autocast(self) -> contextlib.AbstractContextManager:
        """The compute-dtype context of the update's forward passes (AgentConfig.precision); backward
        runs outside it, in the dtypes autocast chose for the forward ops. Acting stays float32:
        at one env per call, casting the weights to bfloat16 on every step costs more than the
        matmuls save (the policy's share of a training run went from 4.8 % to 12.3 %)."""
        if self.config.precision == "float32":
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    # -- data ---------------------------------------------------------------------------------
    def to_torch(self, data: dict[str, Any]) -> dict[str, Tensor]:
        """A dict of arrays (a batch as `train` takes it, or a policy step) as tensors on the agent's device."""
        return {k: torch.as_tensor(v, device=self.device) for k, v in data.items()}

    def initial_state(self, batch: int, wm_cond: Tensor | None = None) -> PolicyState:
        latent = self.wm.rssm.initial(batch, wm_cond)
        return PolicyState(latent, torch.zeros(batch, self.wm.rssm.action_dim, device=self.device))

    # -- acting -------------------------------------------------------------------------------
    @property
    def inputs(self) -> tuple[str, ...]:
        """Step keys the acting step reads beyond the observation keys (the conditioner's)."""
        return () if self.conditioner is None else tuple(self.conditioner.inputs)

    @property
    def fields(self) -> dict[str, tuple[tuple[int, ...], Any]]:
        """What the acting step records with every step (the conditioner's replay fields)."""
        return {} if self.conditioner is None else dict(self.conditioner.fields)

    def start(self, batch: int, conditioner: Conditioner | None = None) -> PolicyState:
        """The policy state before a batch's first step: with `conditioner` (a fork of the run's:
        evaluation, the viewer), or the run's own (`self.conditioner`, the training envs')."""
        conditioner = conditioner if conditioner is not None else self.conditioner
        if conditioner is not None and conditioner.num_envs != batch:
            raise ValueError(f"the conditioner is for {conditioner.num_envs} envs, the batch has {batch}; "
                             f"act on other envs with agent.start({batch}, agent.conditioner.fork({batch}))")
        return PolicyState(None, None, conditioner)

    def settle(self, obs: dict[str, Any], state: PolicyState | None = None) -> None:
        """The step's arrival, for a conditioner (the state's, or the run's): it takes in what the
        previous action led to (CPP: commits step t-1 to the memories) now, not at the next
        `policy` call, so its state is current when the run is evaluated or checkpointed."""
        conditioner = state.conditioner if state is not None else self.conditioner
        if conditioner is not None:
            conditioner.settle(obs)

    def random_step(self, obs: dict[str, Any], state: PolicyState | None, rng: np.random.Generator
                    ) -> tuple[np.ndarray, PolicyState, dict[str, Any]]:
        """Prefill's step: uniform random actions from `rng`, with no network run. A conditioner
        begins the step, so it is recorded as every step is (info["record"]), and is not ended:
        prefill steps have no embedding and enter no cognition."""
        batch = len(obs["is_first"])
        state = state if state is not None else self.start(batch)
        info = {} if state.conditioner is None else {"record": state.conditioner.begin(obs)}
        return self.actions.random(rng, batch), state, info

    @torch.no_grad()
    def policy(self, obs: dict[str, Any], state: PolicyState | None = None,
               mode: Literal["sample", "mode"] = "sample", predict: bool = False,
               generator: Sequence[torch.Generator] | None = None
               ) -> tuple[np.ndarray, PolicyState, dict[str, Any]]:
        """One step for a batch of envs. Returns (action, new state, info): int64 indices (B,) for a
        Discrete act_space, float32 vectors (B, A) clipped to [-1, 1] for a Box.

        Every draw (the prior's and posterior's z_t, the actor's sample) comes from torch's global
        RNG, or with `generator` (B,) from row i's own torch.Generator (on the agent's device), so an
        env's actions do not depend on which envs share its batch (evaluation).

        info["action_probs"] (B, n): the actor's probabilities (Discrete only). info["embed"]: encoder
        embedding (B, E) of the current obs. With predict=True also the
        prior's prediction of the current step made before seeing it: info["prior_recon"]
        (dict key -> (B, H, W, C) in [0, 1] for images, (B, D) for vectors) and
        info["prior_reward"] (B,), the extrinsic reward head's r̂_t (not the intrinsic head's:
        CPP compares it with the env's reward, Eqs. 19 and 23).

        With a conditioner (the state's; `start`) the step runs through it: its `begin` gives
        wm_cond and ac_cond (not read from obs) and info["record"] (what the step records), its
        `end` sees the info (always with the prior's predictions) and adds its per-env values."""
        assert mode in ("sample", "mode"), mode
        state = state if state is not None else self.start(len(obs["is_first"]))
        conditioner = state.conditioner
        record = conditioner.begin(obs) if conditioner is not None else None
        predict = predict or conditioner is not None
        data = self.wm.preprocess(self.to_torch(obs))
        batch = data["is_first"].shape[0]
        cond = self.to_torch({k: record[k] for k in ("wm_cond", "ac_cond")}) if record is not None else data
        wm_cond, ac_cond = cond.get("wm_cond"), cond.get("ac_cond")
        if state.latent is None:
            state = self.initial_state(batch, wm_cond)._replace(conditioner=conditioner)
        embed = self.wm.encode(data)
        latent, prior = self.wm.rssm.obs_step(state.latent, state.action, embed, data["is_first"], wm_cond,
                                              generator=generator)
        dist = self.behavior.actor_dist(self.behavior.inputs(latent.feat(), ac_cond))
        action = dist.sample(generator) if mode == "sample" else dist.mode()
        info: dict[str, Any] = {"embed": embed.cpu().numpy()}
        if not self.actions.continuous:
            info["action_probs"] = dist.probs.cpu().numpy()
        if predict:
            info["prior_recon"] = self.decode(prior, wm_cond)
            reward = self.wm.head_dist("reward", self.wm.head_input("reward", prior.feat(), wm_cond))
            info["prior_reward"] = reward.mean.cpu().numpy()
        if conditioner is not None:
            info["record"] = record
            info.update(conditioner.end(obs, info))
        new_state = PolicyState(latent, self.wm.pad_action(action), conditioner)
        return self._env_action(action).cpu().numpy(), new_state, info

    def _env_action(self, action: Tensor) -> Tensor:
        """The actor's one-hot or continuous sample (..., A) -> what the env takes: an index (...),
        or the sample clipped to [-1, 1] (..., A)."""
        return action.clamp(-1.0, 1.0) if self.actions.continuous else action.argmax(-1)

    # -- inspection ---------------------------------------------------------------------------
    @torch.no_grad()
    def decode(self, latent: Latent, wm_cond: Tensor | None = None) -> dict[str, np.ndarray]:
        """Decoded observations of latents (*L, ...): images (*L, H, W, C) in [0, 1], vectors (*L, D)."""
        out = {}
        for k, d in self.wm.decode(latent.feat(), wm_cond).items():
            x = d.mean
            if k in self.wm.image_keys:
                x = (x + 0.5).clamp(0, 1).movedim(-3, -1)
            out[k] = x.cpu().numpy()
        return out

    @torch.no_grad()
    def imagine(self, start: PolicyState | Latent, horizon: int, mode: Literal["sample", "mode"] = "sample",
                wm_cond: Tensor | None = None, ac_cond: Tensor | None = None) -> dict[str, Any]:
        """Open-loop imagination with the actor from `start` (N, ...). Returns latents (N, H+1, ...),
        actions (N, H) indices or (N, H, A) vectors, reward (N, H) and continue probability (N, H)
        for s_1..s_H."""
        latent = start.latent if isinstance(start, PolicyState) else start

        def act(s: Latent) -> Tensor:
            dist = self.behavior.actor_dist(self.behavior.inputs(s.feat(), ac_cond))
            return dist.sample() if mode == "sample" else dist.mode()

        out = self.parts.imagination.open_loop(self.wm, latent, act, horizon, wm_cond)
        feat = out["latent"].feat()[:, 1:]
        cond = None if wm_cond is None else wm_cond[:, None].expand(-1, horizon, -1)
        out["action"] = self._env_action(out["action"])
        out["reward"] = self.wm.imagined_reward(feat, cond)
        out["cont"] = self.wm.continue_prob(feat, cond)
        return out

    # -- learning -----------------------------------------------------------------------------
    def train(self, batch: dict[str, Any]) -> dict[str, float]:
        """One update of world model, actor and critic on a batch (B, T, ...). Returns metrics."""
        data = self.wm.preprocess(self.to_torch(batch))
        post, metrics = self.train_world_model(data)
        metrics.update(self.train_behavior(post, data))
        return {k: float(v.detach()) for k, v in metrics.items()}

    def train_world_model(self, data: dict[str, Tensor]) -> tuple[Latent, dict[str, Tensor]]:
        """World-model update on a preprocessed batch; returns the posteriors (B, T) and metrics."""
        with self.autocast():
            wm_loss, post, metrics = self.wm.loss(data)
        metrics["grad_norm/world_model"] = self.wm_opt.step(wm_loss)
        return post, metrics

    def train_behavior(self, post: Latent, data: dict[str, Tensor]) -> dict[str, Tensor]:
        """Actor and critic update on imagination started from every posterior state."""
        with self.autocast():
            traj = self._imagine_for_training(post, data)
            actor_loss, critic_loss, metrics = self.behavior.loss(traj)
        metrics["grad_norm/actor"] = self.actor_opt.step(actor_loss)
        metrics["grad_norm/critic"] = self.critic_opt.step(critic_loss)
        self.behavior.update_slow_critic()
        return metrics

    @torch.no_grad()
    def _imagine_for_training(self, post: Latent, data: dict[str, Tensor]) -> Trajectory:
        """Imagine `horizon` steps from every posterior state of the batch (B * T starts) and from
        any starts the parts' imagination adds (`Imagination.rollout`). Each trajectory takes its
        conditioning (wm_cond, ac_cond, the optional batch key "entropy_scale") and c_0 from its
        source step (`Rollout.source`), unless the rollout gives its own c_0."""
        horizon = self.config.behavior.horizon
        start = post.map(lambda x: x.reshape(-1, *x.shape[2:]))
        n = start.deter.shape[0]

        def flat(key: str) -> Tensor | None:
            return data[key].reshape(n, -1).float() if key in data else None

        def act(s: Latent, ac_cond: Tensor | None) -> Tensor:
            return self.behavior.actor_dist(self.behavior.inputs(s.feat(), ac_cond)).sample()

        imagination = self.parts.imagination
        rollout = imagination.rollout(self.wm, start, act, horizon, flat("wm_cond"), flat("ac_cond"), data)
        source = rollout.source
        m = source.shape[0]

        def per_trajectory(key: str) -> Tensor | None:
            x = flat(key)
            return None if x is None else x[source]

        wm_cond, ac_cond = per_trajectory("wm_cond"), per_trajectory("ac_cond")
        scale = per_trajectory("entropy_scale")
        feat = rollout.latent.feat()
        assert feat.shape == (m, horizon + 1, self.wm.feat_dim), feat.shape
        cond = None if wm_cond is None else wm_cond[:, None].expand(-1, horizon, -1)
        reward = self.wm.imagined_reward(feat[:, 1:], cond)
        cont0 = data["cont"].reshape(n)[source] if rollout.cont0 is None else rollout.cont0
        assert cont0.shape == (m,), cont0.shape
        cont = torch.cat([cont0[:, None].float(), self.wm.continue_prob(feat[:, 1:], cond)], 1)
        return imagination.trajectory_cls(feat=feat, action=rollout.action, reward=reward, cont=cont, cond=ac_cond,
                                   entropy_scale=None if scale is None else scale.reshape(m), **rollout.fields)

    # -- checkpoints --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers, return normaliser (inside behavior), the config as a plain dict,
        the parts' identity ("variant") and the run's conditioner ("conditioner": CPP's memories)."""
        state = {"config": to_dict(self.config), "world_model": self.wm.state_dict(),
                 "behavior": self.behavior.state_dict(), "wm_opt": self.wm_opt.state_dict(),
                 "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict()}
        if self.parts.identity:
            state["variant"] = dict(self.parts.identity)
        if self.conditioner is not None:
            state["conditioner"] = self.conditioner.state_dict()
        return state

    def _check_identity(self, saved: dict[str, Any] | None) -> None:
        mine = self.parts.identity
        if saved is None or not mine:
            return
        if saved.get("agent") != mine.get("agent"):
            raise ValueError(f"checkpoint is a {saved.get('agent')!r} agent, not {mine.get('agent')!r}")
        a, b = flatten(saved), flatten(mine)
        diff = sorted(k for k in b if k not in self.parts.loose and a.get(k) != b[k])
        if diff:
            raise ValueError(f"checkpoint's agent parts differ in {diff}")

    def load_state_dict(self, state: dict[str, Any], warm_start: bool = False) -> None:
        """Load a checkpoint; raises ValueError, loading nothing, when its config differs beyond
        the runtime fields and the seed (loaded weights replace what the seed initialised) and,
        for a `warm_start` (a new run initialised from another's agent), the TUNABLE_FIELDS, or
        when its parts' identity differs (`Parts.identity`, beyond `Parts.loose`), or when the
        conditioner's state does not fit. A warm start keeps this agent's fresh conditioner: its
        state belongs to the other run's env streams."""
        self._check_identity(state.get("variant"))
        saved = flatten(to_dict(from_dict(AgentConfig, drop_legacy(state["config"]))))
        mine = flatten(to_dict(self.config))
        free = {*RUNTIME_FIELDS, "seed", *(TUNABLE_FIELDS if warm_start else ())}
        diff = sorted(k for k in mine if k not in free and saved.get(k) != mine[k])
        if diff:
            raise ValueError(f"checkpoint config differs in {diff}")
        own = self.conditioner is not None and not warm_start
        if own:
            if "conditioner" not in state:
                raise ValueError("checkpoint holds no conditioner state (the agent's cognition)")
            # A trial load first: a state that does not fit is refused before anything is loaded.
            self.parts.conditioner(self.wm.encoder.out_dim).load_state_dict(state["conditioner"])
        self.wm.load_state_dict(state["world_model"])
        self.behavior.load_state_dict(state["behavior"])
        self.wm_opt.load_state_dict(state["wm_opt"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        if own:   # into the run's own object: observers that log it hold a reference
            self.conditioner.load_state_dict(state["conditioner"])


def parameter_counts(config: AgentConfig, obs_space: gym.spaces.Dict | None = None,
                     act_space: gym.spaces.Discrete | None = None) -> dict[str, int]:
    """Trainable parameters per component of a config (a size recipe's:
    `cpp_mujoco.training.config.agent_config`). Defaults to the forager's spaces: 64x64x3 "rgb",
    an 8-item "inventory" vector and Discrete(12). Built on the meta device, so even the paper
    sizes cost no memory."""
    obs_space = obs_space or gym.spaces.Dict({
        "rgb": gym.spaces.Box(0, 255, (64, 64, 3), np.uint8),
        "inventory": gym.spaces.Box(0, np.inf, (8,), np.float32)})
    act_space = act_space or gym.spaces.Discrete(12)
    with torch.device("meta"):
        wm, behavior = build_networks(obs_space, act_space, config)

    def count(module: torch.nn.Module) -> int:
        return sum(p.numel() for p in module.parameters() if p.requires_grad)

    counts = {"encoder": count(wm.encoder), "rssm": count(wm.rssm), "decoder": count(wm.decoder)}
    counts.update({f"head/{k}": count(h) for k, h in wm.heads.items()})
    counts.update({"world_model": count(wm), "actor": count(behavior.actor), "critic": count(behavior.critic)})
    counts["total"] = counts["world_model"] + counts["actor"] + counts["critic"]
    return counts
