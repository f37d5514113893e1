"""The conformance suites of ``dribble.testing`` on the built-in plugins, and on a simulator written in
Python: a subclass of the kinematic one that steps its world through Python, so its jobs run the
step-by-step path (compiled agents, ``StepTrainer``), which must agree bit for bit with the reference
path and with the whole compiled episodes of the kinematic simulator it reproduces."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hydra.core.config_store import ConfigStore

from dribble import registry
from dribble.interfaces import has_kernel
from dribble.testing import LearnerTestSuite, SimulatorTestSuite, SourceTestSuite, TransferTestSuite
from dribble_plugins.learners.decentralized import CompiledTrainer, StepTrainer
from dribble_plugins.simulators.kinematic import KinematicConfig, KinematicSimulator


@dataclass
class PyKinematicConfig(KinematicConfig):
    name: str = "py_kinematic"


class PyKinematic(KinematicSimulator):
    """The kinematic model stepped from Python: no kernel spec, the same numbers."""

    def step(self, speeds):
        return super().step(speeds)


@pytest.fixture(scope="module", autouse=True)
def py_kinematic():
    registry.load_plugins()
    registry.register("simulator", "py_kinematic", PyKinematicConfig)(PyKinematic)
    yield
    registry.unregister("simulator", "py_kinematic")
    ConfigStore.instance().repo.get("simulator", {}).pop("py_kinematic.yaml", None)


class TestKinematic(SimulatorTestSuite):
    simulator = "kinematic"


class TestPhysics(SimulatorTestSuite):
    simulator = "physics"
    episodes = 2
    test_episodes = 2


class TestPythonSimulator(SimulatorTestSuite):
    simulator = "py_kinematic"
    plugins = {"transfer": "nash", "q_init": "optimistic"}

    def test_the_compiled_path_is_the_step_by_step_one(self):
        p = self.build()
        assert not has_kernel(p.simulator) and isinstance(p.learner.compiled(p.simulator), StepTrainer)

    def test_step_by_step_agrees_with_whole_compiled_episodes(self):
        step_by_step = self.run("fast")
        whole = type("Whole", (SimulatorTestSuite,), {"simulator": "kinematic", "plugins": self.plugins})().run("fast")
        self.assert_same(step_by_step, whole)


def test_the_kinematic_simulator_runs_whole_compiled_episodes():
    p = TestKinematic().build()
    assert type(p.learner.compiled(p.simulator)) is CompiledTrainer


class TestDecentralized(LearnerTestSuite):
    learner = "decentralized"


class TestDecentralizedTextbook(LearnerTestSuite):
    learner = "decentralized"
    overrides = {"reset_traces": True, "bootstrap_terminal": False}


class TestRLFLC(LearnerTestSuite):
    learner = "rl_flc"


class TestCentralized(LearnerTestSuite):
    learner = "centralized"
    overrides = {"actions": {"vx": {"n": 5}, "vy": {"n": 5}, "vtheta": {"n": 5}}}
    plugins = {"transfer": "cosh"}


class TestSourceOnly(LearnerTestSuite):
    learner = "source_only"  # nothing is learned: another run differs by its world's (test) draws alone


# Every built-in transfer and source through its suite, one test per check, so that one failing check
# cannot hide the others.
class TestCoSh(TransferTestSuite):
    transfer = "cosh"


class TestNASh(TransferTestSuite):
    transfer = "nash"


class TestPPR(TransferTestSuite):
    transfer = "ppr"  # plain Python: its compiled-path check is skipped, saying why


class TestBestSource(SourceTestSuite):
    source = "best"


class TestFastSource(SourceTestSuite):
    source = "fast"


class TestSlowSource(SourceTestSuite):
    source = "slow"


def test_a_plain_python_transfer_is_run_step_by_step():
    p = type("T", (TransferTestSuite,), {"transfer": "ppr"})().build()
    assert not has_kernel(p.transfer) and p.learner.compiled(p.simulator) is None
