"""Typed configuration of the DreamerV3 agent core.

Every field is a typed dataclass attribute; `to_dict` / `from_dict` (the project's one serialiser,
`cpp_mujoco.core.config`) turn a config into JSON-able plain data and back.

The defaults are the `cpu` sizes, the project's default recipe. The other sizes are recipes
(cpp_mujoco/recipes/{debug,small,cpu,paper}.yaml) that set `agent.*` keys like any other section;
`cpp_mujoco.training.config.agent_config(name)` gives the agent section of one on its own.
"""

from __future__ import annotations

import dataclasses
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
    """Number of Linear -> LayerNorm -> SiLU blocks; 0 passes the input through unchanged."""
    units: int = 256
    """Width of every block, and so the output width (when layers > 0)."""


@dataclass(frozen=True)
class ConvConfig:
    """CNN encoder/decoder. Resolution halves per stage until `min_res`, channels double per
    stage: 64x64 with min_res 4 gives 4 stages with depth multipliers 1, 2, 4, 8."""

    depth: int = 16
    """Channels of the first encoder stage; stage i has depth * 2^i (the decoder mirrors it)."""
    kernel: int = 4
    """Kernel size of every stride-2 conv and transposed conv."""
    min_res: int = 4
    """Resolution of the smallest feature map; the image size must be min_res * 2^k."""


@dataclass(frozen=True)
class RSSMConfig:
    """Recurrent state-space model: GRU deter state + `stoch` categorical latents of `classes`."""

    deter: int = 256
    """GRU deterministic state size."""
    hidden: int = 256
    """Width of the hidden layer before the GRU and in the prior and posterior networks."""
    stoch: int = 16
    """Number of categorical latent variables."""
    classes: int = 16
    """Classes of each categorical latent."""
    unimix: float = 0.01
    """Uniform mixture weight of the prior and posterior categoricals (probabilities stay above
    unimix / classes)."""
    extra_actions: int = 0
    """World-model-only actions appended to the env's action one-hot (LS-Imagine's jump action)."""
    cond_dim: int = 0
    """Size of a conditioning vector (batch key "wm_cond") that enters the prior, the decoder and
    heads marked `conditioned` (CPP's phase one-hot). 0 disables it."""


@dataclass(frozen=True)
class HeadConfig:
    """A world-model prediction head trained by negative log-likelihood of `target`.

    `target` and `mask` name batch keys (shape (B, T) or (B, T, D)); a mask weights the loss per
    step. Heads with `imagined_reward` are summed to form the reward used in imagination.
    `input_features` is how many model features are concatenated as input (1: [f_t]; 2 lets an
    extension feed e.g. [f_t, f'_t] by overriding `WorldModel.head_inputs`)."""

    name: str
    """Unique head name; its loss is logged as "loss/<name>" (a "cont" head is required)."""
    dist: HeadDist
    """Output distribution: two-hot over the world model's `bins`, Bernoulli, or (symlog) MSE."""
    target: str
    """Batch key of the value the head predicts."""
    mlp: MLPConfig | None = None
    """Hidden layers before the linear output layer; None: the world model's `decoder_mlp`
    (DreamerV3 sizes every MLP alike, so a size recipe sets the heads through the decoder's)."""
    out_dim: int = 1
    """Output size of the MSE distributions (two-hot uses `bins`, Bernoulli 1)."""
    scale: float = 1.0
    """Weight of this head's loss in the world-model loss."""
    mask: str | None = None
    """Batch key of a per-step weight of this head's loss, multiplied with "loss_mask"; None: none."""
    imagined_reward: bool = False
    """Add this head's mean to the reward used in imagination."""
    conditioned: bool = False
    """Append the conditioning vector (`RSSMConfig.cond_dim`) to the head's input."""
    input_features: int = 1
    """How many model features are concatenated as input."""
    zero_init: bool = False
    """Zero-initialise the output layer, so that first predictions are 0."""


def default_heads() -> tuple[HeadConfig, ...]:
    """DreamerV3's reward (two-hot, zero-initialised output) and continue (Bernoulli) heads."""
    return (
        HeadConfig("reward", "twohot", target="reward", imagined_reward=True, zero_init=True),
        HeadConfig("cont", "bernoulli", target="cont"),
    )


@dataclass(frozen=True)
class WorldModelConfig:
    encoder_cnn: ConvConfig = ConvConfig()
    """CNN that encodes the image observations."""
    encoder_mlp: MLPConfig = MLPConfig()
    """MLP that encodes the concatenated vector observations."""
    decoder_cnn: ConvConfig = ConvConfig()
    """Transposed CNN that reconstructs the image observations."""
    decoder_mlp: MLPConfig = MLPConfig()
    """MLP that reconstructs the vector observations."""
    rssm: RSSMConfig = RSSMConfig()
    """The recurrent state-space model."""
    heads: tuple[HeadConfig, ...] = default_heads()
    """Prediction heads on the model features (`default_heads`: reward and continue)."""
    symlog_inputs: bool = True
    """Squash vector observations with symlog before the encoder MLP."""
    bins: int = 255
    """Two-hot bins, equally spaced in symlog space on [-20, 20] (heads and critic)."""
    recon_scale: float = 1.0
    """Weight of the reconstruction loss."""
    dyn_scale: float = 0.5
    """KL balancing (DreamerV3): weight of the dynamics term, which trains the prior towards the
    posterior."""
    rep_scale: float = 0.1
    """KL balancing: weight of the representation term, which trains the posterior towards the prior."""
    free_nats: float = 1.0
    """Free bits: each KL term is clipped below at this value."""

    def head_mlp(self, head: HeadConfig) -> MLPConfig:
        """The hidden layers of `head`: its own, else the decoder's."""
        return head.mlp if head.mlp is not None else self.decoder_mlp

    def with_head_mlps(self) -> "WorldModelConfig":
        """This config with every head's `mlp` written out (`head_mlp`), as a run's config records it."""
        return dataclasses.replace(self, heads=tuple(dataclasses.replace(h, mlp=self.head_mlp(h)) for h in self.heads))


@dataclass(frozen=True)
class BehaviorConfig:
    """Actor-critic learned in imagination."""

    actor: MLPConfig = MLPConfig()
    """Hidden layers of the actor."""
    critic: MLPConfig = MLPConfig()
    """Hidden layers of the two-hot critic (and of its slow copy)."""
    horizon: int = 15
    """Imagination horizon H: imagined steps from each start state."""
    gamma: float = 0.997
    """Discount factor; the per-step discount is gamma times the predicted continue probability."""
    lam: float = 0.95
    """lambda of the TD(lambda) return."""
    entropy: float = 3e-4
    """Entropy coefficient eta of the actor loss."""
    actor_unimix: float = 0.01
    """Discrete actions: uniform mixture weight of the actor's categorical."""
    actor_min_std: float = 0.1
    """Continuous actions: the lower end of the std range of the BoundedNormal actor."""
    actor_max_std: float = 1.0
    """Continuous actions: the upper end of the std range of the BoundedNormal actor."""
    return_low: float = 0.05
    """Return normaliser (EMA of the 5th and 95th return percentiles, scale = max(1, high - low)):
    the low percentile, as a fraction."""
    return_high: float = 0.95
    """Return normaliser: the high percentile, as a fraction."""
    return_rate: float = 0.01
    """Return normaliser: EMA rate of the percentiles."""
    return_max_scale: float = 1.0
    """Return normaliser: the floor of the scale (the 1 in max(1, high - low)), so that small
    returns are never amplified."""
    slow_critic_rate: float = 0.02
    """Slow critic (an EMA of the critic weights, used as a regression target for the critic): the
    EMA rate."""
    slow_critic_every: int = 1
    """Slow critic: update the EMA every this many updates."""
    slow_critic_reg: float = 1.0
    """Slow critic: weight of the regression towards the slow critic's value in the critic loss."""
    cond_dim: int = 0
    """Size of an extra vector (batch key "ac_cond") appended to actor and critic inputs
    (CPP's [phase, memory context]); held fixed along an imagined trajectory. 0 disables it."""


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 1e-4
    """Adam learning rate."""
    eps: float = 1e-8
    """Adam epsilon."""
    clip: float = 1000.0
    """Clip of the global gradient norm before each step."""


@dataclass(frozen=True)
class AgentConfig:
    """The agent core; the defaults are the `cpu` recipe's sizes."""

    seed: int = 0
    """Seed of torch's global RNG at construction (training sets it to `run.seed`)."""
    device: str = "auto"
    """Torch device; "auto" picks CUDA when present."""
    compile: bool = False
    """torch.compile the networks (keeps state_dict keys unchanged)."""
    precision: Precision = "auto"
    """Compute dtype of matmuls and convs: "bfloat16" autocasts them (DreamerV3's compute dtype;
    on CPUs with AMX/AVX-512 BF16 several times faster). Parameters, optimiser state, the
    recurrent state and every distribution stay float32. "auto": bfloat16 on CUDA and on a CPU
    with native bfloat16, float32 where it would be emulated (agent.resolve_precision)."""
    world_model: WorldModelConfig = WorldModelConfig()
    """Encoder, RSSM, decoder and prediction heads."""
    behavior: BehaviorConfig = BehaviorConfig()
    """Actor-critic learned in imagination."""
    wm_opt: OptimConfig = OptimConfig(lr=1e-4, eps=1e-8, clip=1000.0)
    """Optimiser of the world model."""
    head_lr_scale: float = 1.0
    """The world model's prediction heads (reward, continue, extensions) train at wm_opt.lr times
    this. 1 is DreamerV3; >1 lets a head learn a rare reward in fewer updates than a CPU
    budget allows (docs/decisions.md "`head_lr_scale`")."""
    actor_opt: OptimConfig = OptimConfig(lr=3e-5, eps=1e-5, clip=100.0)
    """Optimiser of the actor."""
    critic_opt: OptimConfig = OptimConfig(lr=3e-5, eps=1e-5, clip=100.0)
    """Optimiser of the critic."""
    batch_size: int = 16
    """Replay sampling shape, read by the training loop (the train ratio is the run's:
    `run.train_ratio`): sequences per batch."""
    batch_length: int = 32
    """Replay sampling shape: steps per sampled sequence."""


# Keys of the `agent` section that older runs saved and that no longer exist: a run's config.json or a
# checkpoint's config with them still loads (`drop_legacy`). "preset" named the sizes, which are recipes now.
LEGACY_FIELDS = ("preset",)


def drop_legacy(data: dict[str, typing.Any]) -> dict[str, typing.Any]:
    """A saved `agent` section (plain data) without the LEGACY_FIELDS, for `from_dict`."""
    return {k: v for k, v in data.items() if k not in LEGACY_FIELDS}


__all__ = ["MLPConfig", "ConvConfig", "RSSMConfig", "HeadConfig", "WorldModelConfig", "BehaviorConfig",
           "OptimConfig", "AgentConfig", "default_heads", "drop_legacy", "to_dict", "from_dict", "flatten"]
