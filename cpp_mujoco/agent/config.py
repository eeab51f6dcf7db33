"""Typed configuration of the DreamerV3 agent core and its presets.

Every field is a typed dataclass attribute; `to_dict` / `from_dict` (the project's one serialiser,
`cpp_mujoco.core.config`) turn a config into JSON-able plain data and back.

Presets (`preset(name)`):
  debug  tiny widths so that tests run in seconds on a CPU,
  cpu    fits a 2-core CPU,
  paper  LS-Imagine's MineDojo sizes (DreamerV3 2023 recipe).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from typing import Literal

from cpp_mujoco.core.config import flatten, from_dict, to_dict

HeadDist = Literal["twohot", "bernoulli", "symlog_mse", "mse"]
Precision = Literal["auto", "float32", "bfloat16"]
PRECISIONS: tuple[str, ...] = ("float32", "bfloat16")   # what "auto" resolves to
# AgentConfig fields that may differ between a checkpoint and the run that loads or resumes it:
# how the numbers are computed, not what is learned.
RUNTIME_FIELDS = ("device", "compile", "precision")
# Dotted AgentConfig fields a warm start (`init_from`, a new curriculum stage) may change as well:
# how the agent trains, not the shape of its networks or of its optimiser state. The optimisers
# take their learning rates and eps from the loading run's config. Resuming requires them equal.
TUNABLE_FIELDS = (
    "wm_opt.lr", "wm_opt.eps", "wm_opt.clip", "actor_opt.lr", "actor_opt.eps", "actor_opt.clip",
    "critic_opt.lr", "critic_opt.eps", "critic_opt.clip", "batch_size", "batch_length",
    *(f"behavior.{k}" for k in ("horizon", "gamma", "lam", "entropy", "actor_unimix", "actor_min_std",
                                "actor_max_std", "return_low", "return_high", "return_rate",
                                "return_max_scale", "slow_critic_rate", "slow_critic_every", "slow_critic_reg")),
)


@dataclass(frozen=True)
class MLPConfig:
    """A stack of `layers` x (Linear(units) -> LayerNorm -> SiLU)."""

    layers: int = 2
    units: int = 256


@dataclass(frozen=True)
class ConvConfig:
    """CNN encoder/decoder. Resolution halves per stage until `min_res`, channels double per
    stage: 64x64 with min_res 4 gives 4 stages with depth multipliers 1, 2, 4, 8."""

    depth: int = 16
    kernel: int = 4
    min_res: int = 4


@dataclass(frozen=True)
class RSSMConfig:
    """Recurrent state-space model: GRU deter state + `stoch` categorical latents of `classes`."""

    deter: int = 512
    hidden: int = 256
    stoch: int = 32
    classes: int = 16
    unimix: float = 0.01
    # World-model-only actions appended to the env's action one-hot (LS-Imagine's jump action).
    extra_actions: int = 0
    # Size of a conditioning vector (batch key "wm_cond") that enters the prior, the decoder and
    # heads marked `conditioned` (CPP's phase one-hot). 0 disables it.
    cond_dim: int = 0


@dataclass(frozen=True)
class HeadConfig:
    """A world-model prediction head trained by negative log-likelihood of `target`.

    `target` and `mask` name batch keys (shape (B, T) or (B, T, D)); a mask weights the loss per
    step. Heads with `imagined_reward` are summed to form the reward used in imagination.
    `input_features` is how many model features are concatenated as input (1: [f_t]; 2 lets an
    extension feed e.g. [f_t, f'_t] by overriding `WorldModel.head_inputs`)."""

    name: str
    dist: HeadDist
    target: str
    mlp: MLPConfig = MLPConfig()
    out_dim: int = 1
    scale: float = 1.0
    mask: str | None = None
    imagined_reward: bool = False
    conditioned: bool = False
    input_features: int = 1
    zero_init: bool = False


@dataclass(frozen=True)
class WorldModelConfig:
    encoder_cnn: ConvConfig = ConvConfig()
    encoder_mlp: MLPConfig = MLPConfig()
    decoder_cnn: ConvConfig = ConvConfig()
    decoder_mlp: MLPConfig = MLPConfig()
    rssm: RSSMConfig = RSSMConfig()
    heads: tuple[HeadConfig, ...] = ()
    symlog_inputs: bool = True
    bins: int = 255  # two-hot bins, equally spaced in symlog space on [-20, 20]
    recon_scale: float = 1.0
    # KL balancing (DreamerV3): dyn trains the prior towards the posterior, rep the reverse.
    dyn_scale: float = 0.5
    rep_scale: float = 0.1
    free_nats: float = 1.0


@dataclass(frozen=True)
class BehaviorConfig:
    """Actor-critic learned in imagination."""

    actor: MLPConfig = MLPConfig()
    critic: MLPConfig = MLPConfig()
    horizon: int = 15
    gamma: float = 0.997
    lam: float = 0.95
    entropy: float = 3e-4
    actor_unimix: float = 0.01   # discrete actions
    actor_min_std: float = 0.1   # continuous actions: the std range of the BoundedNormal actor
    actor_max_std: float = 1.0
    # Return normaliser: EMA of the 5th and 95th return percentiles, scale = max(1, high - low).
    return_low: float = 0.05
    return_high: float = 0.95
    return_rate: float = 0.01
    return_max_scale: float = 1.0
    # Slow critic: EMA of the critic weights, used as a regression target for the critic.
    slow_critic_rate: float = 0.02
    slow_critic_every: int = 1
    slow_critic_reg: float = 1.0
    # Size of an extra vector (batch key "ac_cond") appended to actor and critic inputs
    # (CPP's [phase, memory context]); held fixed along an imagined trajectory. 0 disables it.
    cond_dim: int = 0


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 1e-4
    eps: float = 1e-8
    clip: float = 1000.0


@dataclass(frozen=True)
class AgentConfig:
    preset: str = "cpu"
    seed: int = 0
    device: str = "auto"  # "auto" picks CUDA when present
    compile: bool = False  # torch.compile the networks (keeps state_dict keys unchanged)
    # Compute dtype of matmuls and convs: "bfloat16" autocasts them (DreamerV3's compute dtype;
    # on CPUs with AMX/AVX-512 BF16 several times faster). Parameters, optimiser state, the
    # recurrent state and every distribution stay float32. "auto": bfloat16 on CUDA and on a CPU
    # with native bfloat16, float32 where it would be emulated (agent.resolve_precision).
    precision: Precision = "auto"
    world_model: WorldModelConfig = WorldModelConfig()
    behavior: BehaviorConfig = BehaviorConfig()
    wm_opt: OptimConfig = OptimConfig(lr=1e-4, eps=1e-8, clip=1000.0)
    # The world model's prediction heads (reward, continue, extensions) train at wm_opt.lr times
    # this. 1 is DreamerV3; >1 lets a head learn a rare reward in fewer updates than a CPU
    # budget allows (docs/decisions.md "`head_lr_scale`").
    head_lr_scale: float = 1.0
    actor_opt: OptimConfig = OptimConfig(lr=3e-5, eps=1e-5, clip=100.0)
    critic_opt: OptimConfig = OptimConfig(lr=3e-5, eps=1e-5, clip=100.0)
    # Replay sampling shape, read by the training loop (the train ratio is the run's: `run.train_ratio`).
    batch_size: int = 16
    batch_length: int = 32


def default_heads(mlp: MLPConfig) -> tuple[HeadConfig, ...]:
    """DreamerV3's reward (two-hot, zero-initialised output) and continue (Bernoulli) heads."""
    return (
        HeadConfig("reward", "twohot", target="reward", mlp=mlp, imagined_reward=True, zero_init=True),
        HeadConfig("cont", "bernoulli", target="cont", mlp=mlp),
    )


def _make(name: str, depth: int, deter: int, hidden: int, stoch: int, classes: int, mlp: MLPConfig,
          batch_size: int, batch_length: int, precision: Precision = "auto") -> AgentConfig:
    conv = ConvConfig(depth=depth)
    return AgentConfig(
        preset=name, precision=precision,
        world_model=WorldModelConfig(
            encoder_cnn=conv, encoder_mlp=mlp, decoder_cnn=conv, decoder_mlp=mlp,
            rssm=RSSMConfig(deter=deter, hidden=hidden, stoch=stoch, classes=classes),
            heads=default_heads(mlp),
        ),
        behavior=BehaviorConfig(actor=mlp, critic=mlp),
        batch_size=batch_size, batch_length=batch_length,
    )


PRESETS = ("debug", "small", "cpu", "paper")


def preset(name: str) -> AgentConfig:
    """Return the named preset (one of PRESETS)."""
    if name == "debug":
        # float32 everywhere: tiny matmuls gain nothing from bfloat16, and tests compare numbers.
        return _make("debug", precision="float32", depth=8, deter=64, hidden=64, stoch=8, classes=8, mlp=MLPConfig(1, 64),
                     batch_size=4, batch_length=16)
    if name == "small":
        # `cpu` at half width, for many more updates per hour: 0.92 s per update against 2.07 s on
        # one EPYC core (benchmarks/peer_check.py trains dm_control at it; docs/results.md).
        return _make("small", depth=8, deter=128, hidden=128, stoch=16, classes=16, mlp=MLPConfig(2, 128),
                     batch_size=16, batch_length=32)
    if name == "cpu":
        # Sized by benchmarks/training_profile.py: with deter 512 / 32x16 latents, imagination and
        # the critic over B*T*(H+1) states took half of all training time on a 2-core CPU.
        return _make("cpu", depth=16, deter=256, hidden=256, stoch=16, classes=16, mlp=MLPConfig(2, 256),
                     batch_size=16, batch_length=32)
    if name == "paper":
        return _make("paper", depth=96, deter=4096, hidden=1024, stoch=32, classes=32, mlp=MLPConfig(5, 1024),
                     batch_size=16, batch_length=32)
    raise ValueError(f"unknown preset {name!r}; expected one of {PRESETS}")


__all__ = ["MLPConfig", "ConvConfig", "RSSMConfig", "HeadConfig", "WorldModelConfig", "BehaviorConfig",
           "OptimConfig", "AgentConfig", "default_heads", "preset", "PRESETS", "to_dict", "from_dict", "flatten"]
