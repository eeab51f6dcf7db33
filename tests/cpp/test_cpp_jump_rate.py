"""CPP's Eq. 12 decisions become jump labels on HarvestSand at the rate of LS-Imagine's own rule, on
the same oracle frames (docs/decisions.md "CPP's jump labels on every task").

A sand frame whose map peak beats θ_t shows the beach as a strip across the whole view, whose peak
region already covers about the zoom's fill, so the zoom window spans 0.6-0.95 of the frame (all of
it in reach) and the zoomed score gains -0.005 to +0.03; the arrival frames (s_t up to 0.78) set
the score's std, so LS-Imagine's gate s' >= s + 2 std(s) rejected every CPP zoom. CPP's gate
measures the gain in the std of one-step score changes instead (`RegulatorConfig.jump_gate_spread`).
On the old rule this test's CPP count is the third one, 0."""

import gymnasium as gym
import numpy as np
import pytest

import cpp_mujoco  # noqa: F401  (registers the tasks)
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.cpp.acting import Cognition
from cpp_mujoco.cpp.observer import CognitionObserver
from cpp_mujoco.envs.oracles import POLICIES
from cpp_mujoco.ls_imagine.observer import AffordanceObserver
from cpp_mujoco.training.config import resolve
from cognition_configs import collect_step

TASK = "HarvestSand-v0"
SEEDS, MAX_STEPS = range(20000, 20005), 250   # benchmarks/jump_stats.py's oracle rows


@pytest.fixture(scope="module")
def episodes():
    """Oracle episodes of TASK: per episode the (frame, reward) of every step."""
    env = gym.make(f"cpp_mujoco/{TASK}")
    out = []
    for seed in SEEDS:
        obs, info = env.reset(seed=seed)
        pi = POLICIES["oracle"](env, seed=seed)
        steps = [(obs["rgb"], 0.0, 0)]
        for _ in range(MAX_STEPS):
            a = int(pi(obs, info))
            obs, r, term, trunc, info = env.step(a)
            steps.append((obs["rgb"], float(r), a))
            if term or trunc:
                break
        out.append(steps)
    env.close()
    return out


class _Cached:
    """The shipped U-Net with its maps kept per frame, so the observers, which see the same frames
    (and the two CPP ones the same zooms), run it once per distinct frame."""

    def __init__(self):
        self.net, self.maps = AffordancePredictor.load(), {}

    def predict(self, rgb, task, **kwargs):
        rgb = np.asarray(rgb)
        keys = [frame.tobytes() for frame in rgb]
        todo = [i for i, k in enumerate(keys) if k not in self.maps]
        if todo:
            for i, m in zip(todo, self.net.predict(rgb[todo], task)):
                self.maps[keys[i]] = m
        return np.stack([self.maps[k] for k in keys])

    def predict_zoomed(self, zoomed_rgb, task, current_maps=None, windows=None):
        return self.predict(zoomed_rgb, task)


@pytest.fixture(scope="module")
def predictor(one_torch_thread):
    return _Cached()


def labels_per_1000(observer, episodes, cognition: bool) -> float:
    """Jump labels per 1,000 steps of ``observer`` on ``episodes``, stepped as the training loop does;
    a CPP observer's cognition gets a stand-in for the networks (random embedding, the frame as its
    prior prediction)."""
    rng = np.random.default_rng(0)
    replay = type("Replay", (), {"set": lambda *args: None})()
    jumps = steps = 0
    for ep in episodes:
        for t, (rgb, r, a) in enumerate(ep):
            step = {"rgb": rgb[None], "is_first": np.array([t == 0]), "is_terminal": np.array([False]),
                    "action": np.array([a]), "reward": np.array([r], np.float32)}
            info = {"embed": rng.normal(size=(1, 8)), "prior_reward": np.zeros(1), "prior_recon": {"rgb": rgb[None]}}
            out = collect_step(observer, observer.cognition if cognition else None, step, info, steps, replay)
            jumps += int(out["jump"][0])
            steps += 1
    return 1000.0 * jumps / steps


def cpp_observer(predictor, **settings):
    cfg = resolve({"run.agent": "cpp", "env.task": f"cpp_mujoco/{TASK}", **settings}, ["debug"]).cpp
    aff = AffordanceObserver(TASK, 1, (64, 64, 3), predictor=predictor, gate_spread=cfg.regulator.jump_gate_spread)
    return CognitionObserver(aff, Cognition(cfg, 1, 8, 12))


def test_cpp_labels_sand_at_ls_imagines_rate(episodes, predictor):
    ls = labels_per_1000(AffordanceObserver(TASK, 1, (64, 64, 3), predictor=predictor), episodes, False)
    cpp = labels_per_1000(cpp_observer(predictor), episodes, True)
    old = labels_per_1000(cpp_observer(predictor, **{"cpp.regulator.jump_gate_spread": "score"}), episodes, True)
    print(f"labels per 1000 steps: LS-Imagine {ls:.1f}, CPP {cpp:.1f}, CPP with LS-Imagine's gate {old:.1f}")
    assert ls > 0 and cpp > 0 and 0.2 < cpp / ls < 5.0
    assert old == 0.0
