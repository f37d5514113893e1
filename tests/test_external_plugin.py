"""A plugin from another installed package, found through the ``dribble.plugins`` entry point.

``tests/external_plugin`` is a complete package (pyproject with the entry point, a q_init and a compiled
transfer). It is
pip-installed into a temporary folder put on the subprocesses' ``PYTHONPATH``, so the test
environment itself is never changed, and then used from config alone.
"""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dribble.results import load_policy

PACKAGE = Path(__file__).resolve().parent / "external_plugin"

pytestmark = pytest.mark.slow


def _can_build_offline() -> bool:
    """setuptools can build a wheel without an isolated build environment (>= 70.1, or with wheel)."""
    if importlib.util.find_spec("setuptools") is None:
        return False
    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, str]:
    """The environment of a process that has the example package installed."""
    tmp = tmp_path_factory.mktemp("external")
    source = tmp / "src"
    shutil.copytree(PACKAGE, source)  # building writes build/ and *.egg-info beside the sources
    target = tmp / "site"
    cmd = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-input", "--disable-pip-version-check",
           "--target", str(target), str(source)]
    if _can_build_offline():
        cmd.insert(4, "--no-build-isolation")
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(target), env.get("PYTHONPATH")]))
    return env


def run(args, env, cwd):
    out = subprocess.run(args, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, env=env, cwd=cwd)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def dribble_plugins_command() -> list[str]:
    script = Path(sys.executable).with_name("dribble-plugins")
    return [str(script)] if script.exists() else [sys.executable, "-c", "from dribble.registry import main; main()"]


def test_not_registered_without_the_package():
    out = subprocess.run(dribble_plugins_command(), capture_output=True, text=True, timeout=120,
                         stdin=subprocess.DEVNULL)
    assert out.returncode == 0 and "uniform_random" not in out.stdout


def test_dribble_plugins_lists_it_with_its_fields(installed, tmp_path):
    text = run(dribble_plugins_command(), installed, tmp_path)
    assert "q_init=uniform_random  (dribble_uniform_random.UniformRandom, from " in text  # class and its package
    block = text.split("q_init=uniform_random", 1)[1].split("\n")[1:4]
    for line, field in zip(block, ["low: float = -1.0", "high: float = 1.0", "seed: int = 0"]):
        assert line.strip().startswith(field)
    assert "transfer=cosh" in text  # the built-ins are still there


def test_runs_from_config_alone(installed, tmp_path):
    cmd = [sys.executable, "-m", "dribble", "q_init=uniform_random", "q_init.low=-2", "q_init.high=3",
           "learner.episodes=2", "runs=1", f"hydra.run.dir={tmp_path}/run", "store=null", "figures=false"]
    run(cmd, installed, tmp_path)
    record = json.loads((tmp_path / "run" / "job.json").read_text())
    assert record["status"] == "ok" and record["method"] == "DL uniform_random"
    W = load_policy(tmp_path / "run" / "policies" / "run_0.npz")[0]["W"]
    # two episodes move few values; the rest are the initial draws, spread over [-2, 3)
    assert np.median(W) == pytest.approx(0.5, abs=0.1)
    assert np.mean((W >= -2.0) & (W < 3.0)) > 0.95


def test_a_bad_value_is_refused_naming_the_key(installed, tmp_path):
    cmd = [sys.executable, "-m", "dribble", "q_init=uniform_random", "q_init.low=1", "q_init.high=0",
           f"hydra.run.dir={tmp_path}/run", "store=null"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
                         env=installed, cwd=tmp_path)
    assert out.returncode == 1
    assert "q_init.high=0.0: expected a number > q_init.low=1.0" in out.stderr


def composed(args, env, cwd) -> str:
    """The job config ``dribble ARGS`` composes (``--cfg job``), without running it."""
    return run([sys.executable, "-m", "dribble", *args, "--cfg", "job"], env, cwd)


def test_its_config_store_entry_is_a_method(installed, tmp_path):
    text = composed(["method=dl_uniform_random"], installed, tmp_path)
    assert "name: uniform_random\n  low: -0.5\n  high: 0.5" in text and "label: DL uniform random" in text


def test_its_own_config_folder_on_the_search_path(installed, tmp_path):
    text = composed(["hydra.searchpath=[pkg://dribble_uniform_random.conf]", "method=dl_uniform_wide"], installed,
                    tmp_path)
    assert "name: uniform_random\n  low: -3.0\n  high: 3.0" in text and "label: DL uniform wide" in text


@pytest.mark.parametrize("how", ["--config-dir", "hydra.searchpath"])
def test_a_users_config_folder(installed, tmp_path, how):
    """A folder of the user's own configs, in dribble's groups, next to the ones dribble ships."""
    (tmp_path / "myconf" / "method").mkdir(parents=True)
    (tmp_path / "myconf" / "method" / "my_nash.yaml").write_text(
        "# @package _global_\ndefaults:\n  - override /transfer: nash\n  - override /q_init: uniform_random\n"
        "simulator:\n  noise: 0.1\nlabel: my NASh\n")
    folder = tmp_path / "myconf"
    args = ["--config-dir", str(folder)] if how == "--config-dir" else [f"hydra.searchpath=[file://{folder}]"]
    text = composed(args + ["method=my_nash"], installed, tmp_path)
    assert "label: my NASh" in text and "name: nash" in text and "name: uniform_random" in text
    assert "\nruns: 5\n" in text and "\nengine: auto\n" in text  # dribble's config.yaml is still the primary config


# -- a compiled transfer from another package ------------------------------------------------

def run_mix(env, cwd: Path, engine: str, name: str) -> tuple[str, pd.DataFrame]:
    """The log and the episodes of a small ``transfer=mix`` job on ``engine``."""
    cmd = [sys.executable, "-m", "dribble", "transfer=mix", "transfer.share=0.8", "simulator.noise=0.1",
           f"engine={engine}", "learner.episodes=6", "runs=2", f"hydra.run.dir={cwd}/{name}", "store=null",
           "figures=false"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL, env=env, cwd=cwd)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout + out.stderr, pd.read_parquet(cwd / name / "episodes.parquet")


def test_its_compiled_transfer_runs_on_the_fast_path_bit_for_bit(installed, tmp_path):
    log, fast = run_mix(installed, tmp_path, "fast", "fast")
    assert "engine: fast (compiled whole episodes)" in log
    log, reference = run_mix(installed, tmp_path, "reference", "reference")
    assert "engine: reference (engine=reference" in log
    pd.testing.assert_frame_equal(fast, reference, check_exact=True)
    assert fast["steps"].nunique() > 1


def test_an_edit_of_its_kernel_is_compiled_not_read_from_the_cache(installed, tmp_path):
    module = Path(installed["PYTHONPATH"].split(os.pathsep)[0]) / "dribble_uniform_random" / "mix.py"
    before = run_mix(installed, tmp_path, "fast", "before")[1]  # compiled and cached
    text = module.read_text()
    try:
        module.write_text(text.replace("rng.random() < t.share * beta", "rng.random() < t.share * beta * beta"))
        fast = run_mix(installed, tmp_path, "fast", "fast")[1]
        reference = run_mix(installed, tmp_path, "reference", "reference")[1]
    finally:
        module.write_text(text)
    pd.testing.assert_frame_equal(fast, reference, check_exact=True)  # the edited code, on both paths
    assert not fast.equals(before)
