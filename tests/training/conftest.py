from __future__ import annotations

import shutil

import pytest
from training_helpers import cli, train_args


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A finished tiny debug training run (seed 0, 240 env steps) made through the CLI."""
    logdir = tmp_path_factory.mktemp("runs") / "HarvestLog-v0-dreamerv3-0"
    result = cli(train_args(logdir))
    assert result.returncode == 0, result.stdout + result.stderr
    return logdir, result


@pytest.fixture(scope="session")
def tiny_intrinsic_run(tmp_path_factory):
    """The tiny run with LS-Imagine's intrinsic reward (`--configs intrinsic`): an intrinsic head."""
    logdir = tmp_path_factory.mktemp("runs") / "HarvestLog-v0-dreamerv3-intrinsic-0"
    result = cli(train_args(logdir, extra=["--configs", "intrinsic"]))
    assert result.returncode == 0, result.stdout + result.stderr
    return logdir, result


@pytest.fixture
def run_copy(tiny_run, tmp_path):
    """A private copy of the tiny run that a test may damage."""
    dst = tmp_path / "run"
    shutil.copytree(tiny_run[0], dst)
    return dst
