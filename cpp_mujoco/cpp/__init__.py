"""CPP, the paper's own layer on LS-Imagine: the cognition modules (Secs. 3.3-3.6, Appendix A; pure
numpy, stateful, per env), their training-loop observer and the CPP agent.

* ``features``  - f(o): running-mean centring + L2 normalisation of encoder embeddings.
* ``phase``     - PACC, Eqs. 1-3 and 15-18.
* ``memory``    - DMIS, Eqs. 4-7 and 19-22, and the memory context vector c of Eq. 14.
* ``reward``    - r^c, the reward signal of Eqs. 15, 17, 23 and 26-28.
* ``regulator`` - UMPR, Eqs. 8-10 and 23-28, and the jump flag of Eq. 12.
* ``stack``     - :class:`CognitionBatch`, the three together for N envs, and :class:`CognitionConfig`.
* ``observer``  - the stack as the training loop's observer: φ and c into the batch, r^c, θ_t.
* ``conditioning`` - `cpp_agent`: LS-Imagine's parts with the φ-conditioned world model and the
                  [φ, c]-conditioned actor-critic.

See docs/cpp.md for the choices made where the paper is ambiguous.
"""

from .features import FeatureConfig, FeatureNormalizer, cosine_similarity, l2_normalize
from .memory import (
                     DualMemory,
                     EpisodicMemory,
                     MemoryConfig,
                     WorkingMemory,
                     context_dim,
                     context_layout,
                     observation_rmse,
                     retrieval_scores,
                     surprise,
                     working_memory_attention,
)
from .phase import (
                     APPROACH,
                     COMPLETE,
                     EXPLORE,
                     PHASES,
                     PhaseConfig,
                     PhaseController,
                     phase_index,
)
from .regulator import Regulator, RegulatorConfig, jump_flag, peak_near_center
from .reward import cognitive_reward
from .stack import CognitionBatch, CognitionConfig, CognitionOutput

__all__ = [
    "CognitionConfig", "CognitionBatch", "CognitionOutput", "cognitive_reward",
    "FeatureConfig", "FeatureNormalizer", "cosine_similarity", "l2_normalize",
    "PhaseConfig", "PhaseController", "PHASES", "EXPLORE", "APPROACH", "COMPLETE", "phase_index",
    "MemoryConfig", "WorkingMemory", "EpisodicMemory", "DualMemory", "surprise", "observation_rmse",
    "working_memory_attention", "retrieval_scores", "context_dim", "context_layout",
    "RegulatorConfig", "Regulator", "jump_flag", "peak_near_center",
]
