"""What an installed dribble is: its distribution name, the configs it ships, its version, licence and citation.

The wheel itself is built and installed into a fresh virtual environment by ``.ci/run``, which runs
a job and the external-plugin test there; these tests check the pieces that make that work.
"""
from __future__ import annotations

import fnmatch
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import hydra
import pytest

import dribble
import dribble.schema

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = ROOT / "pyproject.toml"
DISTRIBUTION = "dribble-rl"

in_source_tree = pytest.mark.skipif(not PYPROJECT.exists(), reason="needs the source tree")


def toml(path: Path) -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    return tomllib.loads(path.read_text())


def command(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    assert script.exists(), f"the {name} command is not installed"
    return [str(script)]


def test_the_distribution_is_dribble_rl_and_installs_the_dribble_package():
    assert metadata.version(DISTRIBUTION) == dribble.__version__
    assert DISTRIBUTION in metadata.packages_distributions()["dribble"]
    scripts = {ep.name: ep.value for ep in metadata.distribution(DISTRIBUTION).entry_points
               if ep.group == "console_scripts"}
    assert scripts["dribble"] == "dribble.app:main"


@in_source_tree
def test_plugin_packages_depend_on_the_distribution_name():
    """The name "dribble" on the package index is an unrelated project: depending on it pulls that."""
    project = toml(PYPROJECT)["project"]
    assert project["name"] == DISTRIBUTION
    example = toml(ROOT / "tests" / "external_plugin" / "pyproject.toml")["project"]
    assert example["dependencies"] == [DISTRIBUTION]
    guide = (ROOT / "docs" / "plugins.md").read_text()
    assert f'dependencies = ["{DISTRIBUTION}"]' in guide and 'dependencies = ["dribble"]' not in guide


def test_configs_are_inside_the_package():
    assert dribble.schema.CONF_DIR == Path(dribble.__file__).resolve().parent / "conf"
    assert (dribble.schema.CONF_DIR / "config.yaml").is_file()
    assert (dribble.schema.CONF_DIR / "experiment" / "exp1_dl.yaml").is_file()


@in_source_tree
def test_package_data_covers_every_config_file():
    """A YAML file the package-data globs miss would be absent from the wheel (and so from every install)."""
    globs = toml(PYPROJECT)["tool"]["setuptools"]["package-data"]["dribble"]
    package = ROOT / "dribble"
    files = [p.relative_to(package).as_posix() for p in (package / "conf").rglob("*") if p.is_file()]
    assert len(files) > 20
    missed = [f for f in files if not any(fnmatch.fnmatch(f, g) and f.count("/") == g.count("/") for g in globs)]
    assert not missed, f"not shipped in the wheel (add a glob to [tool.setuptools.package-data]): {missed}"


def test_version_is_dribbles_and_hydras(tmp_path):
    out = subprocess.run(command("dribble") + ["--version"], capture_output=True, text=True, timeout=120,
                         stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    assert line.startswith(f"dribble {dribble.__version__} (Hydra {hydra.__version__}, Python ")
    assert "\n" not in line


def test_dribble_plugins_help(tmp_path):
    out = subprocess.run(command("dribble-plugins") + ["--help"], capture_output=True, text=True, timeout=120,
                         stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("usage: dribble-plugins [-h] [KIND ...]")
    assert "kinds: simulator, learner, q_init, transfer, source" in out.stdout and not out.stderr
    bad = subprocess.run(command("dribble-plugins") + ["planner"], capture_output=True, text=True, timeout=120,
                         stdin=subprocess.DEVNULL, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "unknown kind 'planner'" in bad.stderr


@in_source_tree
def test_licence_and_citation():
    import yaml

    licence = (ROOT / "LICENSE").read_text()
    assert licence.startswith("MIT License") and "dribble developers" in licence
    assert toml(PYPROJECT)["project"]["license"] == {"text": "MIT"}
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software" and cff["license"] == "MIT"
    assert cff["version"] == dribble.__version__ and cff["authors"] == [{"name": "dribble developers"}]
    paper = cff["preferred-citation"]
    assert paper["title"] == ("An Accelerated Approach to Decentralized Reinforcement Learning of the "
                              "Ball-Dribbling Behavior")
    assert [a["family-names"] for a in paper["authors"]] == ["Leottau", "Celemin", "Ruiz-del-Solar"]
    assert paper["year"] == 2015 and "AAAI-15 Workshop" in paper["collection-title"]
