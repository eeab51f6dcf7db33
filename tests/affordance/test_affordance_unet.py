"""The U-Net: shapes, output range, conditioning, size; the shipped weights load and predict."""

import numpy as np
import pytest
import torch

from cpp_mujoco.affordance import TASKS, task_index
from cpp_mujoco.affordance.predictor import AffordancePredictor
from cpp_mujoco.affordance.train import (
    load_checkpoint,
    loss_fn,
    peak_loss,
    save_checkpoint,
)
from cpp_mujoco.affordance.unet import (
    AffordanceUNet,
    UNetConfig,
    grow_full_res,
    n_params,
    to_input,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def shipped():
    return AffordancePredictor.load()


def test_unet_shapes_range_and_size():
    torch.manual_seed(0)
    m = AffordanceUNet().eval()
    x = torch.rand(3, 3, 64, 64)
    with torch.no_grad():
        y = m(x, torch.tensor([0, 2, 4]))
        lg = m.logits(x, torch.tensor([0, 2, 4]))
    assert y.shape == (3, 64, 64) and lg.shape == (3, 64, 64)
    assert float(y.min()) >= 0.0 and float(y.max()) <= 1.0
    torch.testing.assert_close(torch.sigmoid(lg), y)
    assert n_params(m) < 250_000                   # < 1 MB of float32 weights
    with torch.no_grad():
        y128 = m(torch.rand(1, 3, 128, 128), torch.tensor([1]))
    assert y128.shape == (1, 128, 128)


def test_grow_full_res_starts_as_identity():
    torch.manual_seed(2)
    m = AffordanceUNet().eval()
    g = grow_full_res(m).eval()
    assert g.config.full_res and n_params(g) == n_params(m) + 953   # 224 + 656 + 73
    x = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        torch.testing.assert_close(g(x, torch.tensor([0, 4])), m(x, torch.tensor([0, 4])))


def test_unet_batch_independence():
    torch.manual_seed(0)
    m = AffordanceUNet().eval()
    x = torch.rand(4, 3, 64, 64)
    t = torch.tensor([0, 1, 2, 3])
    with torch.no_grad():
        full = m(x, t)
        one = m(x[2:3], t[2:3])
    torch.testing.assert_close(full[2:3], one, atol=1e-5, rtol=1e-4)


def test_loss_weights_target_pixels():
    logits = torch.zeros(1, 2, 2)
    labels = torch.tensor([[[1.0, 0.0], [0.0, 0.0]]])
    # BCE at logit 0 is log 2 per pixel; weights (4, 1, 1, 1) -> mean 7/4 log 2
    assert float(loss_fn(logits, labels)) == pytest.approx(7 / 4 * np.log(2))


def test_peak_loss_hand_values_and_size_invariance():
    # uniform logits over 4 pixels: cross-entropy log 4 whatever the target's size
    labels = torch.tensor([[[1.0, 0.0], [0.0, 0.0]], [[0.5, 0.5], [0.5, 0.5]], [[0.05, 0.0], [0.0, 0.0]]])
    assert float(peak_loss(torch.zeros(3, 2, 2), labels)) == pytest.approx(np.log(4))  # 3rd frame: no target
    # the peak on the target lowers it; on the background raises it
    on = torch.tensor([[[3.0, 0.0], [0.0, 0.0]]])
    off = torch.tensor([[[0.0, 3.0], [0.0, 0.0]]])
    assert float(peak_loss(on, labels[:1])) < np.log(4) < float(peak_loss(off, labels[:1]))
    assert float(peak_loss(torch.zeros(1, 2, 2), labels[2:])) == 0.0
    # loss_fn adds it with its weight; weight 0 is the plain weighted BCE
    lg = torch.randn(2, 2, 2)
    base = float(loss_fn(lg, labels[:2]))
    assert float(loss_fn(lg, labels[:2], peak_weight=0.0)) == base
    assert float(loss_fn(lg, labels[:2], peak_weight=0.5)) == pytest.approx(base + 0.5 * float(peak_loss(lg, labels[:2])))


def test_checkpoint_round_trip(tmp_path):
    torch.manual_seed(1)
    m = AffordanceUNet(UNetConfig(widths=(8, 8, 8, 8)))
    path = save_checkpoint(m, tmp_path / "u.pt", {"note": "x"})
    m2, ckpt = load_checkpoint(path)
    assert ckpt["train"] == {"note": "x"} and ckpt["config"]["widths"] == [8, 8, 8, 8]
    x = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        torch.testing.assert_close(m.eval()(x, torch.tensor([0, 1])), m2(x, torch.tensor([0, 1])))


def test_task_index_by_name_id_prompt():
    assert task_index("HarvestLog-v0") == 0
    assert task_index("cpp_mujoco/MineIronOre-v0") == 4
    assert task_index("Obtain wool") == TASKS.index("ShearSheep-v0")
    with pytest.raises(ValueError):
        task_index("Fly to the moon")


def test_shipped_weights_load_and_predict(shipped):
    assert shipped.mode == "unet"
    assert tuple(shipped.checkpoint["tasks"]) == TASKS
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    out = shipped.predict(rgb, ["HarvestLog-v0", 3])
    assert out.shape == (2, 64, 64) and out.dtype == np.float32
    assert out.min() >= 0.0 and out.max() <= 1.0
    single = shipped.predict(rgb[0], "Cut a tree")
    np.testing.assert_allclose(single[0], out[0], atol=1e-5)
    with pytest.raises(ValueError):
        shipped.predict(rgb, [0])


def test_shipped_weights_conditioned_on_task(shipped):
    rgb = np.random.default_rng(1).integers(0, 256, (1, 64, 64, 3), dtype=np.uint8)
    maps = np.stack([shipped.predict(rgb, t)[0] for t in range(len(TASKS))])
    assert np.abs(maps[0] - maps[4]).max() > 1e-3   # different prompts, different maps


def test_shipped_weights_find_a_tree():
    """On an oracle rollout's frames near a tree, the map's peak lands on the trunk/log pixels."""
    import gymnasium as gym

    from cpp_mujoco.envs.oracles import POLICIES

    env = gym.make("cpp_mujoco/HarvestLog-v0")
    obs, info = env.reset(seed=123457)
    pol = POLICIES["oracle"](env, seed=0)
    frames, labels = [], []
    for _ in range(200):
        obs, _, term, trunc, info = env.step(pol(obs, info))
        lab = env.unwrapped.affordance_label()
        if lab.max() > 0.3:
            frames.append(obs["rgb"])
            labels.append(lab)
        if term or trunc or len(frames) >= 10:
            break
    env.close()
    assert len(frames) >= 5
    pred = AffordancePredictor.load()
    maps = pred.predict(np.stack(frames), 0)
    flat = maps.reshape(len(maps), -1).argmax(1)
    hits = np.stack(labels).reshape(len(labels), -1)[np.arange(len(labels)), flat] > 0.1
    assert hits.mean() >= 0.6


def test_oracle_mode_returns_simulator_labels():
    import gymnasium as gym

    env = gym.make("cpp_mujoco/HarvestLog-v0")
    obs, _ = env.reset(seed=5)
    oracle = AffordancePredictor.oracle()
    out = oracle.predict(obs["rgb"], "HarvestLog-v0", envs=[env])
    np.testing.assert_array_equal(out[0], env.unwrapped.affordance_label())
    with pytest.raises(ValueError):
        oracle.predict(obs["rgb"], 0)
    env.close()


def test_to_input():
    x = to_input(np.full((64, 64, 3), 255, np.uint8))
    assert x.shape == (1, 3, 64, 64) and float(x.max()) == 1.0
