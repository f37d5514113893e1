"""Every YAML file under dribble/conf/ composes into a valid job config; the paper profile does what it lists."""
from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf, open_dict

import dribble.schema
from dribble.job_checks import check_top_level
from dribble.runner import build

CONF = dribble.schema.CONF_DIR
PLUGIN_KINDS = ("simulator", "learner", "q_init", "transfer", "source")


def conf_files():
    """(id, overrides) per YAML file: the primary config, and ``group=name`` for a file in a group."""
    out = []
    for path in sorted(CONF.rglob("*.yaml")):
        rel = path.relative_to(CONF)
        if rel == Path("config.yaml"):
            out.append(pytest.param([], id="config"))
        else:
            group, name = rel.parent.as_posix(), rel.stem
            out.append(pytest.param([f"{group}={name}"], id=f"{group}={name}"))
    return out


def experiments():
    return sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))


@pytest.fixture
def resolved(compose_config):
    """The composed job config with every interpolation resolved, as the app sees it in a job."""

    def _resolved(*overrides: str):
        full = compose_config(*overrides, hydra=True)
        HydraConfig.instance().set_config(full)  # for ${hydra:...} interpolations
        try:
            cfg = full.copy()
            with open_dict(cfg):
                del cfg["hydra"]
            return OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
        finally:
            HydraConfig.instance().cfg = None

    return _resolved


def check_job(cfg) -> None:
    """What a job checks before it starts: top-level values and every plugin config."""
    check_top_level(cfg)
    plugins = build(cfg)
    for kind in PLUGIN_KINDS:
        assert getattr(plugins, kind).plugin_name == cfg[kind].name


@pytest.mark.parametrize("overrides", conf_files())
def test_every_config_file_composes(resolved, overrides):
    check_job(resolved(*overrides))


def test_config_files_include_the_primary_config_and_both_profiles():
    ids = {p.id for p in conf_files()}
    assert {"config", "profile=original", "profile=paper"} <= ids


@pytest.mark.parametrize("name", experiments())
def test_every_job_of_an_experiment_sweep_composes(compose_config, resolved, name):
    """An experiment's sweep (``hydra.sweeper.params``) expands to jobs that each compose and build."""
    params = compose_config(f"experiment={name}", hydra=True).hydra.sweeper.params or {}
    parser = OverridesParser.create()
    axes = []
    for key, value in params.items():
        override = parser.parse_override(f"{key}={value}")
        if override.is_interval_sweep():  # a search space (Optuna's sweeper): its two ends
            interval = override.value()
            choices = [str(interval.start), str(interval.end)]
        else:
            choices = list(override.sweep_string_iterator()) if override.is_sweep_override() else [str(value)]
        axes.append([f"{override.get_key_element()}={c}" for c in choices])
    jobs = list(itertools.product(*axes))
    for job in jobs:
        cfg = resolved(f"experiment={name}", *job)
        check_job(cfg)
    assert jobs


# -- profiles ------------------------------------------------------------------------------

def leaves(node, prefix=""):
    """Dotted keys of every leaf value in a (nested) mapping."""
    out = {}
    for key, value in node.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(leaves(value, dotted + "."))
        else:
            out[dotted] = value
    return out


def paper_profile_values():
    return leaves(OmegaConf.to_container(OmegaConf.load(CONF / "profile" / "paper.yaml")))


def test_paper_profile_sets_every_value_it_lists(compose_config):
    listed = paper_profile_values()
    assert listed
    paper = compose_config("profile=paper")
    for key, value in listed.items():
        assert OmegaConf.select(paper, key) == value, key


def test_paper_profile_changes_only_what_it_lists(compose_config):
    listed = paper_profile_values()
    original = leaves(OmegaConf.to_container(compose_config(), resolve=False))
    paper = leaves(OmegaConf.to_container(compose_config("profile=paper"), resolve=False))
    changed = {k for k in original.keys() | paper.keys() if original.get(k) != paper.get(k)}
    assert changed <= listed.keys()
    # the profile's substance: a different model of the paper's text (MODEL.md, Two profiles)
    assert {"profile_name", "runs", "learner.features", "learner.gamma", "learner.eps_kappa",
            "learner.actions.vx.max", "learner.state.gamma.n", "simulator.vmax"} <= changed


def test_a_single_value_stays_overridable_with_the_paper_profile(compose_config):
    cfg = compose_config("profile=paper", "learner.gamma=0.9", "runs=3", "learner.actions.vx.n=11")
    assert cfg.learner.gamma == 0.9 and cfg.runs == 3 and cfg.learner.actions.vx.n == 11
    assert cfg.learner.features == "rbf" and cfg.profile_name == "paper"  # the rest of the profile holds
    assert cfg.learner.actions.vx.max == 150.0


def test_original_profile_is_the_plugins_defaults(compose_config):
    cfg = compose_config("profile=original")
    assert cfg == compose_config()
    assert cfg.profile_name == "original" and cfg.learner.features == "onehot"


def test_a_typo_fails_at_compose_time(compose_config):
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException):
        compose_config("learner.alpah=0.3")
