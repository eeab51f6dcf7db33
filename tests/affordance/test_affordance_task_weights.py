"""Per-task specialist weights: MineIronOre frames go to weights/mine_iron_ore.pt, the other tasks'
frames to weights/unet.pt exactly as before; mixed batches route per frame."""

from importlib import resources

import numpy as np
import pytest
import torch

from cpp_mujoco.affordance import TASKS
from cpp_mujoco.affordance.predictor import TASK_WEIGHTS, WEIGHTS, AffordancePredictor
from cpp_mujoco.affordance.train import save_checkpoint
from cpp_mujoco.affordance.unet import AffordanceUNet, UNetConfig

ORE = TASKS.index("MineIronOre-v0")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def general():
    path = resources.files("cpp_mujoco.affordance").joinpath(WEIGHTS)
    return AffordancePredictor.load(path)   # unet.pt alone, no specialist


def _rgb(n, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (n, 64, 64, 3), dtype=np.uint8)


def test_shipped_specialist_present_small_and_routed(general):
    ref = resources.files("cpp_mujoco.affordance").joinpath(TASK_WEIGHTS["MineIronOre-v0"])
    assert ref.is_file()
    assert len(ref.read_bytes()) < 1024 * 1024          # the package ships it: keep it small
    shipped = AffordancePredictor.load()
    assert set(shipped.task_models) == {ORE}
    assert shipped.task_checkpoints["MineIronOre-v0"]["weights"].endswith("mine_iron_ore.pt")
    rgb = _rgb(3)
    for t in range(len(TASKS)):
        a, b = shipped.predict(rgb, t), general.predict(rgb, t)
        if t == ORE:
            assert np.abs(a - b).max() > 1e-3           # the specialist, not unet.pt
        else:
            np.testing.assert_array_equal(a, b)          # other tasks: unet.pt, bit for bit


def test_task_weights_override_and_mixed_batch(tmp_path, general):
    torch.manual_seed(0)
    cfg = UNetConfig(n_tasks=len(TASKS), full_res=True)
    other = AffordanceUNet(cfg)
    with torch.no_grad():
        other.head.bias.fill_(0.0)                       # a visibly different model (maps ~0.5)
    path = save_checkpoint(other, tmp_path / "ore.pt", {"note": "test"})
    pred = AffordancePredictor.load(resources.files("cpp_mujoco.affordance").joinpath(WEIGHTS),
                                    task_weights={"MineIronOre-v0": path})
    assert pred.task_checkpoints["MineIronOre-v0"]["train"] == {"note": "test"}
    rgb = _rgb(4, seed=1)
    tasks = [0, ORE, 3, ORE]
    mixed = pred.predict(rgb, tasks)
    x = torch.from_numpy(rgb).permute(0, 3, 1, 2).float() / 255.0
    with torch.no_grad():
        want_ore = other.eval()(x[[1, 3]], torch.tensor([ORE, ORE])).numpy()
    np.testing.assert_allclose(mixed[[1, 3]], want_ore, atol=1e-6)
    np.testing.assert_allclose(mixed[[0, 2]], general.predict(rgb[[0, 2]], [0, 3]), atol=1e-6)
    # None drops a specialist: MineIronOre frames then go to unet.pt too
    plain = AffordancePredictor.load(task_weights={"MineIronOre-v0": None})
    assert plain.task_models == {}
    np.testing.assert_array_equal(plain.predict(rgb, ORE), general.predict(rgb, ORE))


def test_zoom_label_nets_replace_only_their_tasks(general):
    """``labels="zoom"`` adds the nets trained on virtual zoom-in labels; every other task's frames
    are scored exactly as with the default (reach-label) weights."""
    from cpp_mujoco.affordance.predictor import STYLE_WEIGHTS, check_style

    zoom_tasks = set(STYLE_WEIGHTS["zoom"])
    assert zoom_tasks == {"HarvestLog-v0"}
    ref = resources.files("cpp_mujoco.affordance").joinpath(STYLE_WEIGHTS["zoom"]["HarvestLog-v0"])
    assert ref.is_file() and len(ref.read_bytes()) < 1024 * 1024
    zoom, reach = AffordancePredictor.load(labels="zoom"), AffordancePredictor.load()
    assert set(zoom.task_checkpoints) == {"MineIronOre-v0", "HarvestLog-v0"}
    rgb = _rgb(3, seed=2)
    for t, name in enumerate(TASKS):
        a, b = zoom.predict(rgb, t), reach.predict(rgb, t)
        if name in zoom_tasks:
            assert np.abs(a - b).max() > 1e-3
        else:
            np.testing.assert_array_equal(a, b)
    check_style("zoom", "cpp_mujoco/HarvestLog-v0")
    with pytest.raises(ValueError, match="no shipped 'zoom'-label affordance net for ShearSheep-v0"):
        check_style("zoom", "ShearSheep-v0")
    with pytest.raises(ValueError, match="valid: reach, zoom"):
        AffordancePredictor.load(labels="sharp")
    with pytest.raises(ValueError, match="task_weights"):
        AffordancePredictor.load(resources.files("cpp_mujoco.affordance").joinpath(WEIGHTS), labels="zoom")
