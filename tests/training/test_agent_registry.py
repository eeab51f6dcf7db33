"""The agent registry: names, ablations as recipes, and what a run is reported under."""

import pytest

from cpp_mujoco.agents import REGISTRY
from cpp_mujoco.training.config import resolve


def sections(cfg):
    d = cfg.to_dict()
    return {k: d[k] for k in ("replay", "env", "agent", "ls_imagine", "cpp")}


@pytest.mark.parametrize("ablation, recipe", [("cpp_no_pacc", "no_pacc"), ("cpp_no_dmis", "no_dmis"),
                                              ("cpp_no_umpr", "no_umpr")])
def test_an_ablation_name_is_cpp_with_its_recipe(ablation, recipe):
    by_name = resolve({"run.agent": ablation}, ["debug"])
    by_recipe = resolve({"run.agent": "cpp"}, ["debug", recipe])
    assert by_name.recipes == by_recipe.recipes == ["debug", recipe]
    assert sections(by_name) == sections(by_recipe) != sections(resolve({"run.agent": "cpp"}, ["debug"]))
    assert REGISTRY.label(by_name.run.agent, by_name.recipes) == ablation
    assert REGISTRY.label(by_recipe.run.agent, by_recipe.recipes) == ablation
    assert by_recipe.run.logdir == by_name.run.logdir == f"runs/HarvestLog-v0-{ablation}-0"


def test_the_switches_of_each_ablation():
    cpp = resolve({"run.agent": "cpp"}, ["debug"]).cpp
    assert cpp.phase.fixed_phase is None and cpp.memory.enabled and cpp.regulator.modulate
    no_pacc = resolve({"run.agent": "cpp_no_pacc"}, ["debug"]).cpp
    assert no_pacc.phase.fixed_phase == "approach" and no_pacc.memory.enabled and no_pacc.regulator.modulate
    no_dmis = resolve({"run.agent": "cpp_no_dmis"}, ["debug"]).cpp
    assert not no_dmis.memory.enabled and not no_dmis.phase.use_memory_term and no_dmis.regulator.modulate
    no_umpr = resolve({"run.agent": "cpp_no_umpr"}, ["debug"]).cpp
    assert not no_umpr.regulator.modulate and no_umpr.memory.enabled and no_umpr.phase.fixed_phase is None


def test_an_agent_s_recipe_is_refused_for_another_agent():
    with pytest.raises(ValueError, match=r"unknown recipe 'no_dmis' \('no_dmis' is a recipe of cpp\)"):
        resolve({"run.agent": "ls_imagine"}, ["debug", "no_dmis"])
    with pytest.raises(ValueError, match=r"'intrinsic' is a recipe of dreamerv3"):
        resolve({"run.agent": "cpp"}, ["debug", "intrinsic"])


def test_names_families_and_table_rows():
    assert REGISTRY.family("cpp") == REGISTRY.family("cpp_no_umpr") == (
        "cpp", "cpp_no_pacc", "cpp_no_dmis", "cpp_no_umpr")
    assert REGISTRY.family("dreamerv3") == ("dreamerv3",)
    main, ablations = REGISTRY.table_rows()
    assert main == [("dreamerv3", "DreamerV3"), ("ls_imagine", "LS-Imagine"), ("cpp", "CPP (Ours)")]
    assert ablations == [("cpp", "Full CPP"), ("cpp_no_pacc", "w/o PACC"), ("cpp_no_dmis", "w/o DMIS"),
                         ("cpp_no_umpr", "w/o UMPR")]
    assert REGISTRY.label("dreamerv3", ["debug", "intrinsic"]) == "dreamerv3"
    assert REGISTRY.label("cpp", ["debug", "no_dmis", "no_umpr"]) == "cpp_no_dmis+cpp_no_umpr"   # in no table
