"""Which path a job runs on, and why, is logged once per job; ``engine=fast`` names the plugin without a kernel."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from dribble.config import ConfigError
from dribble.interfaces import Source, has_kernel
from dribble.runner import build, choose_engine, engine_line, no_kernel
from dribble_plugins.simulators.kinematic import KinematicSimulator
from dribble_plugins.sources import BestSource, LinearSource
from dribble_plugins.transfers import CoSh


class PlainSource(Source):
    """A source in plain Python: no kernel spec."""

    plugin_name = "plain"

    def speeds(self, obs):
        return np.array([100.0, 0.0, obs[1]])


class TunedSource(LinearSource):
    """The built-in linear source's kernel spec, but its own ``speeds``: the kernel would not be it."""

    plugin_name = "tuned"

    def speeds(self, obs):
        return 2.0 * super().speeds(obs)


class Windy(KinematicSimulator):
    plugin_name = "windy"

    def step(self, speeds):
        return super().step(speeds)


class Restart(KinematicSimulator):
    def reset(self, *, seed=None):
        return super().reset(seed=seed)


class OwnSelect(CoSh):
    def select(self, q, src, eps, beta, first, rng):
        return super().select(q, src, eps, beta, first, rng)


class Relabelled(BestSource):
    label = "Relabelled source"  # its kernel methods untouched: still the built-in's kernel

    def describe(self):
        return super().describe()


def test_has_kernel_is_the_one_test_of_the_fast_path(compose_config):
    p = build(compose_config("transfer=cosh"))
    assert all(map(has_kernel, (p.simulator, p.transfer, p.source)))  # the built-ins
    assert not has_kernel(p.learner) and not has_kernel(p.q_init)  # kinds the kernels take no record of
    assert not has_kernel(build(compose_config("transfer=ppr")).transfer)  # plain Python
    assert not has_kernel(build(compose_config("simulator=physics")).simulator)
    # a subclass overriding a method its base's record stands for runs as written; any other, compiled
    for cls, base in [(Windy, p.simulator), (Restart, p.simulator), (OwnSelect, p.transfer), (TunedSource, p.source),
                      (PlainSource, p.source)]:
        assert not has_kernel(cls(base.cfg)), cls
    assert has_kernel(Relabelled(p.source.cfg))


def line(p, engine="auto") -> str:
    return engine_line(p, engine, choose_engine(p, engine))


def test_the_built_ins_run_whole_compiled_episodes(compose_config):
    assert line(build(compose_config())) == "engine: fast (compiled whole episodes)"
    assert line(build(compose_config("transfer=cosh", "learner=centralized"))) == "engine: fast (compiled whole episodes)"
    assert line(build(compose_config("engine=reference")), "reference").startswith("engine: reference (engine=reference")


def test_a_transfer_without_a_kernel_is_named(compose_config):
    p = build(compose_config("transfer=ppr"))
    assert line(p) == "engine: reference: transfer 'ppr' has no kernel (step by step in Python, tens of times slower)"
    with pytest.raises(ConfigError) as e:
        choose_engine(p, "fast")
    assert str(e.value) == ("engine='fast': expected plugins with a compiled path, but transfer 'ppr' has no kernel "
                            "(use engine=auto or engine=reference)")


@pytest.mark.parametrize("source_cls", [PlainSource, TunedSource])
def test_a_source_in_plain_python_is_named(compose_config, source_cls):
    p = build(compose_config("transfer=cosh"))
    p = dataclasses.replace(p, source=source_cls(p.source.cfg))
    p.learner.source = p.source
    assert choose_engine(p, "auto") is None
    assert no_kernel(p) == f"source {source_cls.plugin_name!r} has no kernel"
    with pytest.raises(ConfigError, match=f"but source '{source_cls.plugin_name}' has no kernel"):
        choose_engine(p, "fast")


def test_a_simulator_that_overrides_step_steps_in_python(compose_config):
    p = build(compose_config())
    p = dataclasses.replace(p, simulator=Windy(p.simulator.cfg))
    assert line(p) == "engine: fast (compiled agents; simulator 'windy' has no kernel and steps in Python)"
    central = build(compose_config("learner=centralized", "simulator=physics"))
    assert line(central) == ("engine: reference: simulator 'physics' has no kernel "
                             "(step by step in Python, tens of times slower)")


@pytest.mark.slow
def test_a_job_logs_its_engine_once(tmp_path):
    dribble = [str(Path(sys.executable).with_name("dribble"))]
    common = ["learner.episodes=2", "runs=2", "store=null", "figures=false", "evaluate.enabled=true",
              "evaluate.episodes=2", "evaluate.window=[1,2]"]
    out = subprocess.run(dribble + ["transfer=ppr", f"hydra.run.dir={tmp_path}/a"] + common, capture_output=True,
                         text=True, timeout=300, stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    log = out.stdout + out.stderr
    assert log.count("engine: ") == 1 and "engine: reference: transfer 'ppr' has no kernel" in log
    out = subprocess.run(dribble + ["transfer=ppr", "engine=fast", f"hydra.run.dir={tmp_path}/b"] + common,
                         capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert out.returncode == 1
    expected = ("engine='fast': expected plugins with a compiled path, but transfer 'ppr' has no kernel "
                "(use engine=auto or engine=reference)")
    assert out.stderr.splitlines()[-1] == f"dribble: error: {expected}"
    assert json.loads((tmp_path / "b" / "job.json").read_text())["error"] == expected


# -- a record that cannot compile is a config error, when the engine is chosen --------------

class Share(NamedTuple):
    share: float


class NoOverload(CoSh):
    """A record of its own, with no overload of the protocol's transfer stub."""

    def kernel_spec(self):
        return Share(0.5)


class WrongField(CoSh):
    """The built-in record, with a text where its kernel does arithmetic."""

    def kernel_spec(self):
        return self.t._replace(spread="wide")


@pytest.mark.parametrize("simulator", ["kinematic", "physics"])  # whole compiled episodes; compiled agents
@pytest.mark.parametrize("cls, why", [
    (NoOverload, "Share(share=0.5): no overload of dribble.protocol.transfer_select takes Share records"),
    (WrongField, "TransferSpec(mode=1, spread='wide', source_branch=0, own_branch=1): its overload of "
                 "dribble.protocol.transfer_select does not type at mul(unicode_type, float64) (selection.py, line "),
])
def test_a_record_that_cannot_compile_names_its_plugin(compose_config, simulator, cls, why):
    p = build(compose_config("transfer=cosh", f"simulator={simulator}"))
    p.learner.transfer = p.transfer = cls(p.transfer.cfg)
    for engine in ("auto", "fast"):
        with pytest.raises(ConfigError) as e:
            choose_engine(p, engine)
        assert str(e.value).startswith("transfer.name='cosh': expected a transfer whose kernel_spec() record "
                                       f"compiles, but {why}")
    assert choose_engine(p, "reference") is None
