"""The examples under examples/ run (each skipped when what it needs is not installed)."""
from __future__ import annotations

import importlib.util
import math
import os
import sys
import types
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


def test_the_sb3_example_runs_one_thread_per_process(monkeypatch):
    pytest.importorskip("gymnasium")
    example = load("train_sb3_dqn")
    counts = []  # a stand-in for torch, which need not be installed
    torch = types.SimpleNamespace(set_num_threads=counts.append, get_num_threads=lambda: counts[-1])
    monkeypatch.setitem(sys.modules, "torch", torch)
    for var in example.THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    assert example.one_thread_per_process() == 1 and counts == [1]
    assert {os.environ[var] for var in example.THREAD_VARS} == {"1"}
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # an exported count wins
    assert example.one_thread_per_process() == 3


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
