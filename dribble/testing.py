"""Conformance test suites for plugin authors (in the style of Hydra's ``LauncherTestSuite``).

Subclass one in a pytest module of your package, name your plugin, and pytest collects its
checks: seeding, termination, policy round trips and, when the plugin has a compiled path, that
the compiled and the reference paths agree bit for bit::

    from dribble.testing import SimulatorTestSuite

    class TestWindy(SimulatorTestSuite):
        simulator = "windy"                  # a registered name
        overrides = {"wind": 10.0}           # config fields (optional)

The job around the plugin under test is the default one (``learner=decentralized``, ``q_init=zeros``,
``transfer=none``, ``source=best``, ``simulator=kinematic``) unless the suite says otherwise
(``plugins``). Every check is a few short episodes: seconds, after the kernels are compiled.
"""
from __future__ import annotations


from typing import Any, ClassVar

import numpy as np
from omegaconf import OmegaConf

from .interfaces import TERMINATIONS
from .protocol import BAD_AGENT, STEPS, TERM
from .runner import Plugins, at_noise, build, choose_engine, run_test_protocol, train


def skip(reason: str) -> None:
    """Skip the check that calls it, saying why (pytest's skip: a check that does not apply is reported as
    skipped, never as passed)."""
    import pytest

    pytest.skip(reason)

DEFAULT_JOB = {"simulator": "kinematic", "learner": "decentralized", "q_init": "zeros", "transfer": "none",
               "source": "best"}


class PluginTestSuite:
    """The job the checks run: ``plugins`` (kind -> name) and ``configs`` (kind -> field overrides)."""

    plugins: ClassVar[dict[str, str]] = {}
    configs: ClassVar[dict[str, dict[str, Any]]] = {}
    episodes: ClassVar[int] = 6  # training episodes per check
    test_episodes: ClassVar[int] = 4
    noise: ClassVar[float] = 0.1

    def job(self) -> dict[str, dict[str, Any]]:
        names = {**DEFAULT_JOB, **self.plugins}
        out = {kind: {"name": name, **self.configs.get(kind, {})} for kind, name in names.items()}
        out["learner"].setdefault("episodes", self.episodes)
        out["simulator"].setdefault("noise", self.noise)
        return out

    def build(self, noise: float | None = None) -> Plugins:
        """The job's plugins; with ``noise``, its simulator at that NOISE."""
        from . import registry

        registry.load_plugins()
        job = self.job()
        if noise is not None:
            job["simulator"]["noise"] = noise
        return build(OmegaConf.create(job))

    def run(self, engine: str, seed: int = 0, run: int = 0) -> dict[str, np.ndarray]:
        """One run trained on ``engine`` and its test protocol: the statistics and the learned tables."""
        p = self.build()
        fast = choose_engine(p, engine)
        out = {"train": train(p, fast, seed, run, 100) if p.learner.trains() else np.zeros((0, 7))}
        policy = {k: np.array(v) for k, v in p.learner.policy().items()}
        out.update({f"policy.{k}": v for k, v in policy.items()})
        test = at_noise(p, 0.15)  # the test protocol's NOISE
        out["test"] = run_test_protocol(test, choose_engine(test, engine), seed, run, policy, self.test_episodes,
                                        23.965858, 1, 100)
        return out

    @staticmethod
    def assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
        assert sorted(a) == sorted(b)
        for k in a:
            assert np.array_equal(a[k], b[k]), f"{k} differs"

    # -- the checks every plugin gets ------------------------------------------------------------
    def test_the_same_seed_gives_the_same_numbers(self):
        self.assert_same(self.run("reference"), self.run("reference"))

    def test_another_run_draws_other_numbers(self):
        a, b = self.run("reference", run=0), self.run("reference", run=1)
        assert not np.array_equal(a["test"], b["test"]) or not np.array_equal(a["train"], b["train"])

    def test_the_compiled_path_agrees_bit_for_bit(self):
        p = self.build()
        if choose_engine(p, "auto") is None:
            skip("no compiled path for these plugins: nothing to compare")
        self.assert_same(self.run("fast"), self.run("reference"))

    def test_episodes_end_with_a_known_termination(self):
        stats = self.run("reference")
        for rows in (stats["train"], stats["test"]):
            assert (rows[:, STEPS] >= 1).all()
            assert set(rows[:, TERM].astype(int)) <= set(range(1, len(TERMINATIONS)))  # never "running"
            assert (rows[:, BAD_AGENT] == 0).all()  # no agent's update went non-finite


class SimulatorTestSuite(PluginTestSuite):
    """Set ``simulator`` (a registered name) and optionally ``overrides`` (its config fields)."""

    simulator: ClassVar[str] = "kinematic"
    overrides: ClassVar[dict[str, Any]] = {}
    max_steps: ClassVar[int] = 20000

    def job(self):
        out = super().job()
        out["simulator"] = {"name": self.simulator, "noise": self.noise, **self.overrides}
        return out

    def test_reset_with_a_seed_replays_an_episode(self):
        sims = [self.build().simulator for _ in range(2)]
        runs = []
        for sim in sims:
            obs, _ = sim.reset(seed=7)
            seen = [obs]
            for k in range(30):
                obs, r, terminated, truncated, info = sim.step(np.array([60.0, 5.0 * (k % 3 - 1), 4.0]))
                seen += [obs, r]
                if terminated or truncated:
                    break
            runs.append(seen)
        assert len(runs[0]) == len(runs[1]) and all(np.array_equal(a, b) for a, b in zip(*runs))

    def test_an_episode_ends_and_says_why(self):
        sim = self.build().simulator
        sim.reset(seed=1)
        for _ in range(self.max_steps):
            obs, r, terminated, truncated, info = sim.step(np.array([100.0, 0.0, 0.0]))
            assert np.shape(obs) == (3,) and np.shape(r) == (3,) and isinstance(info["fault"], (bool, np.bool_))
            assert info["termination"] in TERMINATIONS
            if terminated or truncated:
                assert info["termination"] != "running"
                assert not (terminated and truncated)
                assert truncated == (info["termination"] == "time_limit")
                return
        raise AssertionError(f"no episode end within {self.max_steps} steps")

    def test_noise_comes_from_the_config(self):
        assert self.build(noise=0.15).simulator.noise == 0.15
        assert self.build(noise=0.05).simulator.noise == 0.05

    def test_replays_find_the_state_they_draw(self):
        sim = self.build().simulator
        layout = sim.state_layout()
        if layout is None:
            skip("the simulator has no state layout: replays cannot draw it")
        sim.reset(seed=0)
        assert {"x", "y", "theta", "ball_x", "ball_y"} <= set(layout)
        assert all(0 <= i < len(sim.world) for i in layout.values())
        assert {"target", "goal_x", "field_half_width", "thresholds"} <= set(sim.field_geometry())


class LearnerTestSuite(PluginTestSuite):
    """Set ``learner`` (a registered name) and optionally ``overrides``; the policy round trip is checked too."""

    learner: ClassVar[str] = "decentralized"
    overrides: ClassVar[dict[str, Any]] = {}

    def job(self):
        out = super().job()
        out["learner"] = {"name": self.learner, "episodes": self.episodes, **self.overrides}
        return out

    def test_a_loaded_policy_acts_as_the_learned_one(self):
        """policy() -> load_policy() on a fresh learner: the test protocol gives the same numbers."""
        learned = self.run("reference")
        policy = {k.removeprefix("policy."): v for k, v in learned.items() if k.startswith("policy.")}
        p = self.build(noise=0.15)
        stats = run_test_protocol(p, None, 0, 0, policy, self.test_episodes, 23.965858, 1, 100)
        assert np.array_equal(stats, learned["test"])

    def test_a_policy_of_another_shape_is_refused(self):
        p = self.build()
        p.learner.begin_run(np.random.default_rng(0))
        policy = {k: np.array(v) for k, v in p.learner.policy().items()}
        bad = {k: (np.zeros(np.shape(v)[:-1] + (np.shape(v)[-1] + 1,)) if np.ndim(v) else v) for k, v in policy.items()}
        try:
            p.learner.load_policy(bad)
        except (ValueError, KeyError):
            return
        raise AssertionError("load_policy took tables of another shape")


class TransferTestSuite(PluginTestSuite):
    """Set ``transfer`` (a registered name) and optionally ``overrides``."""

    transfer: ClassVar[str] = "none"
    overrides: ClassVar[dict[str, Any]] = {}

    def job(self):
        out = super().job()
        out["transfer"] = {"name": self.transfer, **self.overrides}
        return out

    def test_select_picks_an_action_of_the_row(self):
        t = self.build().transfer
        rng = np.random.default_rng(0)
        q = np.linspace(-1.0, 1.0, 9)
        for first in (True, False):
            for beta in (0.0, 0.5, 1.0):
                a = t.select(q, 4 if t.uses_source else -1, 0.3, beta, first, rng)
                assert 0 <= int(a) < len(q)


class SourceTestSuite(PluginTestSuite):
    """Set ``source`` (a registered name) and optionally ``overrides``; the job transfers from it (CoSh)."""

    source: ClassVar[str] = "best"
    overrides: ClassVar[dict[str, Any]] = {}
    plugins: ClassVar[dict[str, str]] = {"transfer": "cosh"}

    def job(self):
        out = super().job()
        out["source"] = {"name": self.source, **self.overrides}
        return out

    def test_speeds_are_three_finite_numbers(self):
        s = self.build().source
        for obs in ([200.0, 10.0, -5.0], [0.0, 0.0, 0.0], [600.0, -30.0, 30.0]):
            v = np.asarray(s.speeds(np.array(obs)))
            assert v.shape == (3,) and np.isfinite(v).all()
