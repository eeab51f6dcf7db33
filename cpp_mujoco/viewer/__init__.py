"""Live browser viewer (viser): the world in 3D, the forager's view, and an agent's cognitive state.

``serve(task, policy, seed, port)`` is what ``cpp-mujoco view`` calls; :class:`Viewer` is the
programmatic API; :class:`AgentProbe` is what an agent implements to fill the agent panels.
"""

from cpp_mujoco.viewer.app import POLICY_NAMES, Viewer, serve
from cpp_mujoco.viewer.panels import AgentProbe

__all__ = ["AgentProbe", "POLICY_NAMES", "Viewer", "serve"]
