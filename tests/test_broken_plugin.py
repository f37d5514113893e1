"""A plugin package that fails to import breaks only its own plugins, reported in one line.

The broken package is laid out as an installed distribution (a module plus its ``.dist-info`` with
the ``dribble.plugins`` entry point) in a temporary folder on the subprocesses' ``PYTHONPATH``, so
``importlib.metadata`` finds it as it finds a pip-installed one and the test environment is unchanged.
It registers one q_init, then fails on an import that does not exist, before registering a transfer.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

BROKEN = textwrap.dedent('''
    from dataclasses import dataclass

    import numpy as np

    from dribble.config import PluginConfig
    from dribble.interfaces import QInit, Transfer
    from dribble.registry import register


    @dataclass
    class HalfConfig(PluginConfig):
        name: str = "half_registered"


    @register("q_init", "half_registered", HalfConfig)
    class Half(QInit):
        def initial(self, shape):
            return np.full(shape, 0.5)


    from dribble.config import no_such_name  # noqa: E402  (the package's bug)


    @dataclass
    class NeverConfig(PluginConfig):
        name: str = "never_registered"


    @register("transfer", "never_registered", NeverConfig)
    class Never(Transfer):
        def select(self, q, src, eps, beta, first, rng):
            return 0
''')
ERROR = "ImportError: cannot import name 'no_such_name' from 'dribble.config'"
# the error's own words end with the module's file
LINE = re.escape("plugin package 'broken' (dribble_broken, from dribble-broken 0.3.0) failed to load: " + ERROR) \
    + r" \(\S+config\.py\)"


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict[str, str]:
    site = tmp_path_factory.mktemp("broken-site")
    (site / "dribble_broken").mkdir()
    (site / "dribble_broken" / "__init__.py").write_text(BROKEN)
    info = site / "dribble_broken-0.3.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dribble-broken\nVersion: 0.3.0\n")
    (info / "entry_points.txt").write_text("[dribble.plugins]\nbroken = dribble_broken\n")
    return {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")])),
            "CI": "true"}


def command(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    assert script.exists(), f"the {name} command is not installed"
    return [str(script)]


def run(args, env, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, env=env,
                          cwd=cwd)


def warning_only(stderr: str) -> None:
    """stderr is the one warning line, naming the entry point and its error."""
    assert re.fullmatch(f"dribble: warning: {LINE}; its plugins are unavailable\n", stderr), stderr


def test_help_still_works_with_one_line_naming_the_entry_point(env, tmp_path):
    out = run(command("dribble") + ["--help"], env, tmp_path)
    assert out.returncode == 0 and "Traceback" not in out.stderr
    warning_only(out.stderr)
    assert "transfer: cosh, nash, none, ppr" in out.stdout  # the built-ins are all there


def test_dribble_plugins_lists_it_as_unavailable(env, tmp_path):
    out = run(command("dribble-plugins"), env, tmp_path)
    assert out.returncode == 0
    warning_only(out.stderr)
    listed, unavailable = out.stdout.split("\nunavailable:\n", 1)
    assert "transfer=cosh" in listed and "q_init=half_registered" not in listed
    unavailable = unavailable.splitlines()
    assert len(unavailable) == 1
    assert re.fullmatch(f"  {LINE}  " + re.escape("(provides q_init=half_registered, transfer=never_registered)"),
                        unavailable[0])


@pytest.mark.parametrize("selected", ["q_init=half_registered", "transfer=never_registered"])
def test_a_job_that_selects_one_of_its_plugins_fails_with_that_line(env, tmp_path, selected):
    out = run(command("dribble") + [selected, f"hydra.run.dir={tmp_path}/run", "store=null"], env, tmp_path)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    lines = out.stderr.splitlines()
    assert re.fullmatch(f"dribble: error: {selected}: {LINE}", lines[-1]), out.stderr
    assert len(lines) == 2  # the warning, then the error


def test_a_sweep_that_selects_it_fails_with_that_line(env, tmp_path):
    out = run(command("dribble") + ["-m", "q_init=zeros,half_registered", "learner.episodes=2", "runs=1",
                                    f"hydra.sweep.dir={tmp_path}/sweep", "store=null", "figures=false"], env, tmp_path)
    assert out.returncode == 1
    assert re.fullmatch(f"dribble: error: q_init=half_registered: {LINE}", out.stderr.splitlines()[-1]), out.stderr


def test_every_other_plugin_still_runs(env, tmp_path):
    out = run(command("dribble") + ["q_init=optimistic", "transfer=nash", "learner.episodes=2", "runs=1",
                                    f"hydra.run.dir={tmp_path}/run", "store=null", "figures=false"], env, tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "run" / "job.json").exists()


def test_registry_keeps_the_reason(env, tmp_path):
    code = textwrap.dedent("""
        from dribble import registry
        [bad] = registry.unavailable()
        print(bad.entry_point, bad.plugins)
        try:
            registry.get("q_init", "half_registered")
        except registry.RegistryError as e:
            print(e)
    """)
    out = run([sys.executable, "-c", code], env, tmp_path)
    assert out.returncode == 0, out.stderr
    plugins, message = out.stdout.splitlines()
    assert plugins == "broken (('q_init', 'half_registered'), ('transfer', 'never_registered'))"
    assert re.fullmatch(f"q_init=half_registered: {LINE}", message)
