"""Hydra's Ray launcher: a sweep on a running Ray cluster."""
from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from dribble.ray_launch import cluster_init, connects


@pytest.mark.parametrize("init,environ,size", [
    ({"address": "127.0.0.1:6379"}, None, None),  # a cluster: Ray refuses a size
    ({"address": "auto"}, None, None),
    ({"address": None}, "10.0.0.1:6379", None),  # RAY_ADDRESS names the cluster
    ({"address": "auto", "object_store_memory": 10**8}, None, 10**8),  # the user's own size, as it is
])
def test_a_ray_sweep_connecting_to_a_cluster_names_no_object_store_size(init, environ, size, monkeypatch):
    """hydra-ray-launcher 1.2.2 sets object_store_memory unless the config names it, which Ray refuses when it
    connects to a running cluster (every sweep there failed before its first job)."""
    if environ is None:
        monkeypatch.delenv("RAY_ADDRESS", raising=False)
    else:
        monkeypatch.setenv("RAY_ADDRESS", environ)
    cfg = OmegaConf.create(init)
    assert connects(cfg)
    cluster_init(cfg)
    assert "object_store_memory" in cfg and cfg.object_store_memory == size


@pytest.mark.parametrize("address", [None, "local"])
def test_a_local_ray_instance_keeps_the_launchers_object_store_size(address, monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    cfg = OmegaConf.create({"address": address})
    assert not connects(cfg)
    cluster_init(cfg)
    assert "object_store_memory" not in cfg  # the launcher's setdefault gives it its size
