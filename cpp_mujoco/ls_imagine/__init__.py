"""LS-Imagine (Li et al., ICLR 2025) on the DreamerV3 core: the paper's layer, in one place.

* ``pipeline``            - the affordance map of each frame, virtual zoom-in and the intrinsic reward
                            (the shipped U-Net of `cpp_mujoco.affordance`) for N envs.
* ``jump_labels``         - the jump/Δ/G labels of long-term transitions, written back into replay.
* ``observer``            - both as the training loop's observer (`cpp_mujoco.core.interfaces.Observer`).
* ``long_term``           - the long-term world model: jump predictor, Δ and G heads, the zoomed branch.
* ``mixed_imagination``   - mixed long/short-term imagination and the Δ-aware λ-return.
* ``parts``               - LS-Imagine's agent parts (networks, imagination) and the agents built
                            from them: `ls_imagine_agent`, and `intrinsic_agent` (the core with only
                            LS-Imagine's intrinsic-reward head).

See docs/ls_imagine.md.
"""

from .long_term import (
           LongTermWorldModel,
           LSImagineConfig,
           affordance_channel,
           with_affordance,
)
from .mixed_imagination import (
           LSActorCritic,
           LSTrajectory,
           decide_jump,
           delta_lambda_return,
           mixed_imagine,
)
from .parts import LSImagination, intrinsic_agent, ls_imagine_agent, ls_parts

__all__ = ["LongTermWorldModel",
           "LSImagineConfig", "affordance_channel", "with_affordance", "LSActorCritic", "LSTrajectory",
           "decide_jump", "delta_lambda_return", "mixed_imagine", "LSImagination", "ls_parts", "ls_imagine_agent",
           "intrinsic_agent"]
