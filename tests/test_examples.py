"""The examples under examples/ run (each skipped when what it needs is not installed)."""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str):
    path = EXAMPLES / f"{name}.py"
    if not path.exists():
        pytest.skip("needs the source tree's examples/")
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_sb3_dqn_trains_on_the_joint_discrete_action(tmp_path):
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")  # not a test dependency: it brings PyTorch
    example = load("train_sb3_dqn")
    env = example.make_env()
    assert env.action_space.n == 17 ** 3 and env.observation_space.low.tolist() == [-1.0] * 3
    result = example.main(["--steps", "2000", "--episodes", "2", "--save", str(tmp_path / "dqn.zip")])
    assert (tmp_path / "dqn.zip").stat().st_size > 0
    for r in result.values():
        assert math.isfinite(r["return"]) and r["steps"] >= 1
