"""No config calls code unless the user says so (dribble.config_code): Hydra's callbacks, launcher,
sweeper and logging configs name callables, and Hydra calls them."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from dribble.config import ConfigError
from dribble.config_code import check

EVIL = """# @package _global_
hydra:
  callbacks:
    x:
      _target_: os.makedirs
      name: {made}
"""


def dribble(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("dribble")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "dribble"]
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "DRIBBLE_FULL_ERROR")}
    return subprocess.run([*cmd, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_a_config_under_config_dir_cannot_call_code_unless_trusted(tmp_path):
    made = tmp_path / "X"
    (tmp_path / "conf" / "experiment").mkdir(parents=True)
    (tmp_path / "conf" / "experiment" / "evil.yaml").write_text(EVIL.format(made=made))
    job = ["--config-dir", str(tmp_path / "conf"), "experiment=evil", "learner.episodes=3", "runs=1", "store=null",
           "figures=false"]
    refused = dribble(tmp_path, *job, f"hydra.run.dir={tmp_path / 'a'}")
    assert refused.returncode == 1 and not made.exists()
    assert refused.stderr.strip().splitlines()[-1] == (
        "dribble: error: hydra.callbacks.x._target_='os.makedirs': expected a callback of dribble or Hydra "
        "(dribble.*, hydra.*) (or run with --trust-config-code to let a config run other code)")
    assert not (tmp_path / "a").exists()  # refused before anything ran
    trusted = dribble(tmp_path, "--trust-config-code", *job, f"hydra.run.dir={tmp_path / 'b'}")
    assert trusted.returncode == 0, trusted.stderr[-2000:]
    assert made.is_dir()


@pytest.mark.slow
def test_an_experiment_name_that_leaves_outputs_is_refused_before_any_folder_is_made(tmp_path):
    proc = dribble(tmp_path, "-m", "experiment_name=../../escaped", "learner.episodes=3", "runs=1", "store=null")
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1].startswith(
        "dribble: error: experiment_name='../../escaped': expected a plain name")
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "outputs").exists()


def composed(**hydra) -> OmegaConf:
    return OmegaConf.create({"hydra": hydra})


@pytest.mark.parametrize("hydra, key", [
    ({"callbacks": {"x": {"_target_": "os.makedirs", "name": "/tmp/no"}}}, "hydra.callbacks.x._target_"),
    ({"callbacks": {"x": {"name": "no target"}}}, "hydra.callbacks.x._target_"),
    ({"launcher": {"_target_": "os.system", "command": "true"}}, "hydra.launcher._target_"),
    ({"sweeper": {"_target_": "subprocess.Popen"}}, "hydra.sweeper._target_"),
    ({"sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
                  "sampler": {"_target_": "subprocess.Popen", "args": ["true"]}}}, "hydra.sweeper.sampler._target_"),
    ({"job_logging": {"handlers": {"h": {"class": "os.system"}}}}, "hydra.job_logging.handlers.h.class"),
    ({"hydra_logging": {"formatters": {"f": {"()": "os.getcwd"}}}}, "hydra.hydra_logging.formatters.f.()"),
])
def test_hydra_configs_that_name_other_code_are_refused(hydra, key):
    with pytest.raises(ConfigError) as e:
        check(composed(**hydra))
    assert e.value.key == key and "--trust-config-code" in e.value.expected


def test_dribbles_own_and_hydras_plugins_pass():
    check(composed(
        callbacks={"collect": {"_target_": "dribble.collect.CollectCallback"},
                   "log": {"_target_": "hydra.experimental.callbacks.LogJobReturnCallback"}},
        launcher={"_target_": "hydra._internal.core_plugins.basic_launcher.BasicLauncher"},
        sweeper={"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
                 "sampler": {"_target_": "optuna.samplers.TPESampler"}},
        job_logging={"handlers": {"console": {"class": "logging.StreamHandler"}},
                     "formatters": {"simple": {"format": "%(message)s"}}}))
