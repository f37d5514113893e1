"""A bad config fails before any work starts, with one line naming the key, the value and what was expected.

Two layers: Hydra refuses unknown keys and wrong types while composing (the plugins' structured
configs in the ConfigStore), ``dribble.config.validate`` refuses values outside their domain when
the job builds its plugins. The subprocess tests run the real ``dribble`` command; the in-process
ones check the same messages without paying for a process each.
"""
from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import HydraException

from dribble import registry, runner
from dribble.config import ConfigError, Grid, error_line, validate
from dribble.job import Job
from dribble.job_checks import check_top_level
from dribble_plugins.learners.decentralized import DecentralizedConfig

# Fast, harmless settings first: a case's own override comes later and wins.
QUICK = ["learner.episodes=1", "runs=1", "figures=false", "store=null"]


def dribble_command() -> list[str]:
    script = Path(sys.executable).with_name("dribble")
    found = str(script) if script.exists() else shutil.which("dribble")
    assert found, "the dribble command is not installed"
    return [found]


def run_dribble(tmp_path: Path, *overrides: str, full_error: bool = False) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("HYDRA_FULL_ERROR", "DRIBBLE_FULL_ERROR")}
    if full_error:
        env["HYDRA_FULL_ERROR"] = "1"
    args = QUICK + list(overrides) + [f"hydra.run.dir={tmp_path / 'job'}"]
    return subprocess.run(dribble_command() + args, cwd=tmp_path, env=env, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=300)


def error_of(out: subprocess.CompletedProcess) -> str:
    """The one line the command printed on stderr, after checking it failed without a traceback."""
    assert out.returncode != 0, f"expected a failure, got:\n{out.stdout}\n{out.stderr}"
    assert "Traceback" not in out.stderr, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{out.stderr}"
    assert lines[0].startswith("dribble: error: "), lines[0]
    return lines[0].removeprefix("dribble: error: ")


def nothing_trained(tmp_path: Path) -> bool:
    job = tmp_path / "job"
    return not (job / "episodes.parquet").exists() and not (job / "policies").exists()


# -- the command line, both layers --------------------------------------------------------------

COMPOSE_TIME = [  # refused by Hydra's structured configs before our code runs
    ("learner.alpah=0.1", "learner.alpah=0.1: expected a key of DecentralizedConfig", "did you mean alpha?"),
    ("learner.alpha=abc", "learner.alpha='abc': expected a number", ""),
    ("learner.episodes=2.5", "learner.episodes=2.5: expected an integer", ""),
    ("simulator.dmax_fraction=5", "simulator.dmax_fraction=5: expected a list", ""),
    ("transfer=nosuch", "transfer='nosuch': expected one of cosh, nash, none", ""),
    ("learner=[1", "learner=[1: expected an override key=value", ""),
]

JOB_TIME = [  # refused by our domain checks when the job builds its plugins
    ("learner.episodes=0", "learner.episodes=0: expected an integer > 0"),
    ("learner.alpha=0", "learner.alpha=0.0: expected a number in (0, 1]"),
    ("learner.lam=1.2", "learner.lam=1.2: expected a number in [0, 1]"),
    ("learner.gamma=-0.1", "learner.gamma=-0.1: expected a number in [0, 1]"),
    ("simulator.noise=-0.05", "simulator.noise=-0.05: expected a finite number >= 0"),
    ("learner.actions.vx.n=1", "learner.actions.vx.n=1: expected an integer >= 2"),
    ("q_init.value=inf", "q_init.value=inf: expected a finite number"),
    ("+learner.foo=1", "learner.foo=1: expected a key of DecentralizedConfig"),
    ("+runz=3", "runz=3: expected a key of DribbleConfig"),
    ("seed=-1", "seed=-1: expected an integer >= 0"),
]


@pytest.mark.slow
@pytest.mark.parametrize("override, message, hint", COMPOSE_TIME, ids=[c[0] for c in COMPOSE_TIME])
def test_compose_time_error_is_one_line(tmp_path, override, message, hint):
    line = error_of(run_dribble(tmp_path, override))
    assert line.startswith(message), line
    assert hint in line
    assert not (tmp_path / "job").exists()  # Hydra stopped before the job folder was made


@pytest.mark.slow
@pytest.mark.parametrize("override, message", JOB_TIME, ids=[c[0] for c in JOB_TIME])
def test_job_time_error_is_one_line_and_nothing_is_trained(tmp_path, override, message):
    line = error_of(run_dribble(tmp_path, override))
    assert line.startswith(message), line
    assert nothing_trained(tmp_path)


@pytest.mark.slow
def test_full_error_shows_the_traceback(tmp_path):
    out = run_dribble(tmp_path, "learner.alpah=0.1", full_error=True)
    assert out.returncode != 0
    assert "Traceback" in out.stderr and "alpah" in out.stderr


# -- only registered plugins are built --------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("node", ["simulator", "learner.state.rho"])
def test_target_is_refused_and_nothing_is_called(tmp_path, node):
    witness = tmp_path / "called"
    line = error_of(run_dribble(tmp_path, f"+{node}._target_=os.system", f"+{node}._args_=['touch {witness}']"))
    assert line.startswith(f"{node}._target_='os.system': expected no _target_"), line
    assert "registered name" in line
    assert not witness.exists()
    assert nothing_trained(tmp_path)


@pytest.mark.parametrize("key", ["_target_", "_partial_", "_args_", "_recursive_", "_convert_"])
def test_instantiate_keys_are_refused_anywhere(key):
    node = {"name": "decentralized", "state": {"rho": {"n": 3, key: "dribble_nonexistent_module.boom"}}}
    with pytest.raises(ConfigError, match=rf"^learner\.state\.rho\.{key}="):
        runner.plugin_config("learner", node)


def test_a_node_must_name_a_registered_plugin():
    with pytest.raises(ConfigError, match=r"^simulator\.name='os\.system': expected a registered simulator"):
        runner.plugin_config("simulator", {"name": "os.system"})
    with pytest.raises(ConfigError, match=r"^q_init=\{'value': 1\.0\}: expected a q_init config with a 'name'"):
        runner.plugin_config("q_init", {"value": 1.0})


# -- the same messages in process ---------------------------------------------------------------------

@pytest.mark.parametrize("override, message", JOB_TIME + [
    ("learner.episodes=-3", "learner.episodes=-3: expected an integer > 0"),
    ("learner.alpha=1.5", "learner.alpha=1.5: expected a number in (0, 1]"),
    ("learner.state.rho.n=1", "learner.state.rho.n=1: expected an integer >= 2"),
    ("learner.state.gamma.max=-40", "learner.state.gamma.max=-40.0: expected a number > learner.state.gamma.min"),
    ("learner.gamma=1.01", "learner.gamma=1.01: expected a number in [0, 1]"),
    ("learner.lam=-0.1", "learner.lam=-0.1: expected a number in [0, 1]"),
    ("learner.alpha=nan", "learner.alpha=nan: expected a number in (0, 1]"),
    ("learner.features=tiles", "learner.features='tiles': expected one of onehot, rbf"),
    ("simulator.goal_x=inf", "simulator.goal_x=inf: expected a finite number"),
    ("simulator.dmax_fraction=[1,2]", "simulator.dmax_fraction=[1, 2]: expected a list of 3 values"),
    ("simulator.vmax=[100,40,-50]", "simulator.vmax=[100, 40, -50]: expected each vmax > vmin"),
    ("simulator.name=nosuch", "simulator.name='nosuch': expected a registered simulator (one of "),
    ("+simulator._target_=os.system", "simulator._target_='os.system': expected no _target_"),
    ("transfer=nash transfer.spread=-1", "transfer.spread=-1.0: expected a finite number >= 0"),
    ("runs=0", "runs=0: expected an integer > 0"),
    ("chunk=0", "chunk=0: expected an integer > 0"),
    ("engine=turbo", "engine='turbo': expected one of auto, fast, reference"),
    ("fitness.t_dp_max=0", "fitness.t_dp_max=0.0: expected a finite number > 0"),
    ("evaluate.enabled=true evaluate.window=[50,120]", "evaluate.window=[50, 120]: expected [first, last] with"),
    ("evaluate.enabled=true evaluate.noise=-1", "evaluate.noise=-1.0: expected a finite number >= 0"),
    ("evaluate.enabled=true evaluate.window=[0,100]", "evaluate.window=[0, 100]: expected a list of 2 values"),
    ("evaluate.enabled=true evaluate.simulator=nosuch", "evaluate.simulator='nosuch': expected null or a registered"),
    ("evaluate.table2_row=best", "evaluate.table2_row='best': expected one of test, learning"),
    ("report.band=iqr", "report.band='iqr': expected one of sd_bars, ci, sd"),
    ("report.smoother=gauss", "report.smoother='gauss': expected one of rloess, moving"),
    ("report.span=0", "report.span=0.0: expected a fraction of the episodes in (0, 1) or a whole number of episodes"),
    ("fitness.t_max=largest", "fitness.t_max='largest': expected 'compared' or a positive number"),
    ("fitness.crossing=last", "fitness.crossing='last': expected one of after_peak, first"),
    ("fitness.smooth=0", "fitness.smooth=0: expected an integer > 0"),
    ("experiment_name=../../x", "experiment_name='../../x': expected a plain name"),
    ("runs=1000000000", "runs=1000000000: expected a size that fits in memory: 1000000000 runs of"),
    ("learner.episodes=100000000000", "learner.episodes=100000000000: expected a size that fits in memory"),
    ("fitness.thresholds=[0.1,nan]", "fitness.thresholds=[0.1, nan]: expected a list of finite numbers"),
    ("seed=9223372036854775808", "seed=9223372036854775808: expected an integer <= 2**63 - 1"),
    ("learner.alpha=${oc.env:DRIBBLE_TEST_UNSET_VARIABLE}",
     "learner.alpha='${oc.env:DRIBBLE_TEST_UNSET_VARIABLE}': expected an interpolation that resolves"),
    ("runs=${oc.env:DRIBBLE_TEST_UNSET_VARIABLE}",
     "runs='${oc.env:DRIBBLE_TEST_UNSET_VARIABLE}': expected an interpolation that resolves"),
])
def test_job_refuses_before_building(compose_config, tmp_path, monkeypatch, override, message):
    monkeypatch.delenv("DRIBBLE_TEST_UNSET_VARIABLE", raising=False)
    cfg = compose_config(*QUICK, *override.split())
    with pytest.raises(ConfigError) as info:
        Job(cfg, tmp_path)
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("override, message", [c[:2] for c in COMPOSE_TIME] + [
    ("nosuch=1", "nosuch=1: expected a key of DribbleConfig"),
    ("learner.state.rho=3", "learner.state.rho=3: expected a Grid (min, max, n)"),
    ("learner.reset_traces=maybe", "learner.reset_traces='maybe': expected true or false"),
    ("label={a:1}", "label={'a': 1}: expected a string or null"),
    ("experiment=nosuch", "experiment='nosuch': expected one of"),
    ("learner.alpha=0.1,0.2", "Ambiguous value for argument 'learner.alpha=0.1,0.2'"),
])
def test_compose_errors_read_as_one_line(compose_config, override, message):
    with pytest.raises(HydraException) as info:
        compose_config(override)
    line = error_line(info.value, [override])
    assert line.startswith(message), line
    assert "\n" not in line


def test_the_test_protocols_values_are_checked_whether_or_not_it_runs(compose_config):
    # a wrong evaluate.* value fails in the job that sets it, not later in one that turns the protocol on
    with pytest.raises(ConfigError, match=r"^evaluate.noise=-1.0: expected a finite number >= 0"):
        check_top_level(compose_config(*QUICK, "evaluate.noise=-1"))
    with pytest.raises(ConfigError, match=r"^evaluate.window=\[70, 100\]: expected \[first, last\] with"):
        check_top_level(compose_config(*QUICK, "evaluate.episodes=10"))
    with pytest.raises(ConfigError, match=r"^evaluate.episodes=0: expected an integer > 0"):
        check_top_level(compose_config(*QUICK, "evaluate.enabled=true", "evaluate.episodes=0"))
    check_top_level(compose_config(*QUICK, "evaluate.episodes=10", "evaluate.window=[5,10]"))


def test_the_reports_defaults_are_the_configs(compose_config):
    from dribble.report import Settings

    composed = Settings.from_config(compose_config())  # one place for the defaults: dribble.schema
    assert dataclasses.replace(composed, experiment="") == Settings()
    assert Settings().thresholds == (0.12, 0.20, 0.40)


def test_a_missing_plugin_group_is_refused(compose_config):
    with pytest.raises(ConfigError, match=r"^learner=None: expected a learner \(one of .*decentralized"):
        check_top_level(compose_config("~learner"))


def test_valid_configs_build(compose_config):
    for overrides in ([], ["transfer=nash", "q_init=optimistic"], ["profile=paper"], ["learner=rl_flc"]):
        cfg = compose_config(*QUICK, *overrides)
        check_top_level(cfg)
        runner.build(cfg)


def test_every_registered_config_validates_its_defaults():
    for entry in registry.entries():
        validate(entry.config_cls(), entry.kind)


def test_float_fields_without_a_check_must_be_finite():
    cfg = DecentralizedConfig()
    cfg.state.rho = Grid(0.0, float("nan"), 13)
    with pytest.raises(ConfigError, match=r"^learner\.state\.rho\.max=nan: expected a finite number$"):
        validate(cfg, "learner")


@pytest.mark.slow
def test_a_sweep_checks_every_jobs_config_before_the_first_job_trains(tmp_path):
    """A domain error in the sweep's last job stops it before job 0 has trained, naming the job."""
    sweep = tmp_path / "sweep"
    out = subprocess.run(dribble_command() + ["-m", *QUICK, "learner.alpha=0.1,0.2,-3", f"hydra.sweep.dir={sweep}"],
                         cwd=tmp_path, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    line = error_of(out)
    assert line.startswith("job 2 (learner.alpha=-3): ") and "learner.alpha=-3.0: expected a number in (0, 1]" in line
    assert line.endswith("no job of the sweep was run")
    assert not [p for p in sweep.iterdir() if p.is_dir()]  # no job folder at all
