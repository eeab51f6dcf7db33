"""Adding an agent: a spec registered from outside the package trains through the CLI.

The module below is written to a folder of its own and named as `--agent module:name`, so the
CLI imports it (which registers its spec) the way a user's package would be imported."""

import json
import textwrap

import pytest

from cpp_mujoco import agents
from cpp_mujoco.cli import main

PLUGIN = textwrap.dedent('''
    """A seventh agent: plain DreamerV3 with an observer that stores each step's env index."""
    import numpy as np

    from cpp_mujoco.agent import Agent, Parts
    from cpp_mujoco.agents import AgentSpec, register
    from cpp_mujoco.core.interfaces import Built, Observer

    BUILT = []   # what the builder made, for the test to look at


    class EnvIndex(Observer):
        fields = {"env_index": ((), np.float32)}

        def on_step(self, step, info):
            return {"env_index": np.arange(len(step["is_first"]), dtype=np.float32)}


    def build(cfg, obs_space, act_space):
        agent = Agent(obs_space, act_space, cfg.agent, Parts(identity={"agent": "toy"}))
        BUILT.append(agent)
        return Built(agent, [EnvIndex()])


    register(AgentSpec(name="toy", title="Toy", summary="DreamerV3 with an env-index observer", build=build))
''')


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """The plugin's folder on sys.path, and the registry restored afterwards."""
    folder = tmp_path / "plugin"
    folder.mkdir()
    (folder / "toy_agents.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr(agents.REGISTRY, "_specs", dict(agents.REGISTRY._specs))
    monkeypatch.setattr(agents.REGISTRY, "_variants", dict(agents.REGISTRY._variants))
    monkeypatch.delitem(__import__("sys").modules, "toy_agents", raising=False)
    return folder


def test_an_agent_registered_outside_the_package_trains_through_the_cli(plugin_dir, tmp_path, capsys):
    logdir = tmp_path / "run"
    rc = main(["train", "--agent", "toy_agents:toy", "--preset", "debug", "--task", "HarvestLog-v0",
               "--steps", "160", "--prefill", "64", "--num-envs", "2", "--eval-every", "0", "--log-every", "32",
               "--eval-episodes", "1", "--max-episode-steps", "40",
               "--checkpoint-every", "80", "--video-every", "0", "--threads", "1", "--no-progress",
               "--logdir", str(logdir)])
    assert rc == 0
    import toy_agents

    assert len(toy_agents.BUILT) == 1 and "toy" in agents.REGISTRY.names()
    cfg = json.loads((logdir / "config.json").read_text())
    assert cfg["run"]["agent"] == "toy_agents:toy" and cfg["ls_imagine"] is None and cfg["cpp"] is None
    rows = [json.loads(line) for line in (logdir / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in rows if r["kind"] == "train"]
    assert train[-1]["counters/updates"] > 0 and "train/loss/world_model" in train[-1]
    from cpp_mujoco.training import checkpoint as ckpt

    manifest, state, _ = ckpt.load(ckpt.find(logdir), with_replay=False)
    assert manifest["step"] == 160 and state["agent"]["variant"] == {"agent": "toy"}


def test_a_spec_cannot_take_a_registered_name(plugin_dir):
    spec = agents.REGISTRY.resolve("dreamerv3")[0]
    with pytest.raises(ValueError, match="'dreamerv3' is already registered"):
        agents.register(spec)
    with pytest.raises(ValueError, match="unknown agent 'nope'.*valid agents: dreamerv3, ls_imagine, cpp"):
        agents.REGISTRY.resolve("nope")
