"""The open-world foraging benchmark: five MineDojo-like tasks in MuJoCo."""

from cpp_mujoco.envs.forage_env import ForageEnv
from cpp_mujoco.envs.forager import ACTIONS
from cpp_mujoco.envs.registration import get_spec, make, register_envs, specs
from cpp_mujoco.envs.spec import BLOCKS, ITEMS, PHASES, TaskSpec

__all__ = ["ACTIONS", "BLOCKS", "ITEMS", "PHASES", "ForageEnv", "TaskSpec", "get_spec", "make", "register_envs", "specs"]
