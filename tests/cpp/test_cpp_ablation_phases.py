"""Each CPP ablation removes only its own module: with a run's default config, PACC moves through
all three phases on r^c alone when DMIS is off (docs/decisions.md "PACC calibration").

The score sequences are the shipped U-Net's measured mean score per phase_gt on oracle episodes
(benchmarks/results/pacc_calibration/score_range.md): far from any target, then a linear approach,
then within reach. With `pacc=paper`, the old default, r^c = r_ext + s_t stays below 0.32 on every
task, so `cpp_no_dmis`'s Progress (the 20-step mean of r^c) never passes tau_explore = 0.4."""

import numpy as np
import pytest

from cpp_mujoco.cpp import CognitionBatch
from cpp_mujoco.training.config import resolve
from cognition_configs import CPP_NAMES

# mean U-Net score with phase_gt explore / complete on oracle episodes (score_range.md)
SCORES = {"HarvestLog-v0": (0.003, 0.102), "HarvestWater-v0": (0.002, 0.228), "HarvestSand-v0": (0.011, 0.319),
          "ShearSheep-v0": (0.003, 0.046), "MineIronOre-v0": (0.003, 0.080)}
D, A = 16, 12


def episode_scores(far: float, near: float) -> np.ndarray:
    """60 steps with no target near, a 40-step approach, 30 steps within reach."""
    return np.concatenate([np.full(60, far), np.linspace(far, near, 40), np.full(30, near)])


def phases(agent: str, task: str, episodes: int = 2, **settings) -> list[int]:
    cfg = resolve({"run.agent": agent, "env.task": f"cpp_mujoco/{task}", **settings}, ["debug"]).cpp
    cog = CognitionBatch(cfg, 1, D, A)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(episodes):
        cog.reset()
        for s in episode_scores(*SCORES[task]):
            o = cog.observe(rng.normal(size=(1, D)), [0.0], [s], [0.0], [0.1])
            cog.commit(rng.integers(0, A, 1))
            out.append(int(o.phase[0]))
    return out


@pytest.mark.parametrize("task", sorted(SCORES))
@pytest.mark.parametrize("agent", [a for a in CPP_NAMES if a != "cpp_no_pacc"])
def test_pacc_visits_every_phase_with_each_other_module_removed(agent, task):
    ph = phases(agent, task)
    assert set(ph) == {0, 1, 2}, np.bincount(ph, minlength=3)
    assert ph[59] == 0 and ph[-1] == 2        # explore far from the target, complete within reach


@pytest.mark.parametrize("task", sorted(SCORES))
def test_cpp_no_pacc_holds_its_phase(task):
    assert set(phases("cpp_no_pacc", task)) == {1}


def test_the_literal_inputs_leave_cpp_no_dmis_in_explore():
    """Why `paper` is no longer the default: without the memory term nothing lifts Progress."""
    for task in SCORES:
        assert set(phases("cpp_no_dmis", task, **{"cpp.pacc": "paper"})) == {0}
