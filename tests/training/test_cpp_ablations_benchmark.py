"""benchmarks/cpp_ablations.py: the per-variant rollout and the loss-share bookkeeping behind the
committed before/after table."""

import numpy as np
import pytest
import torch
from training_helpers import load_benchmark


@pytest.mark.parametrize("variant", ["cpp", "cpp_no_dmis"])
def test_rollout_and_loss_shares_of_a_variant(variant):
    bench = load_benchmark("cpp_ablations")
    torch.manual_seed(0)
    _, built = bench.build_variant(variant, "ShearSheep-v0", None, recipe="debug")
    _, ls_built = bench.build_variant("ls_imagine", "ShearSheep-v0", None, recipe="debug")
    r = bench.rollout("ShearSheep-v0", built.agent, built.observers[0], ls_built.observers[0],
                      episodes=2, max_steps=40, seed0=0)
    n = len(r["rec"]["phase"])
    assert n == len(r["stream"]["reward"]) and 2 <= n <= 82 and r["stream"]["is_first"].sum() == 2
    assert {"zoom_mask", "long_mask", "zoom_intrinsic", "theta", "wm_cond"} <= set(r["stream"])
    # The agent's own cognition recorded the steps (and observed the last one); the stand-in replay
    # keeps replay fields only, not the step's U-Net maps.
    assert built.agent.conditioner.observed and "affordance_maps" not in r["stream"]
    shares = bench.loss_shares(built.agent, r["stream"], length=16, batch=4, seed=0)
    # The parts are the loss as the code weighs it: they add up to the total (asserted inside) and
    # every term of both row kinds is named.
    assert set(shares["share"]) == set(bench.ORDINARY) | set(bench.LONG)
    assert sum(shares["share"].values()) == pytest.approx(1.0, abs=1e-3)
    assert all(v >= 0 for v in shares["share"].values()) and shares["share"]["recon"] > 0
    s = bench.summarise(r, shares)
    for row in s["occupancy"]:
        assert row[0] is None or sum(row) == pytest.approx(1.0)
    assert 0.0 <= s["agreement"] <= 1.0 and s["steps"] == n and np.all(np.diff(s["theta_q"]) >= 0)
