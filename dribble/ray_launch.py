"""A sweep under Hydra's Ray launcher on a running Ray cluster.

hydra-ray-launcher 1.2.2 gives ``ray.init`` an object store of 78643200 bytes unless the config names
one (``launcher.ray_cfg.init.setdefault("object_store_memory", ...)``, a size for its own CI). Ray
refuses any object-store size when it connects to a running cluster ("When connecting to an
existing cluster, object_store_memory must not be provided"), so every sweep with
``+hydra.launcher.ray.init.address=...`` failed before its first job (Hydra issue 2893, fixed after
1.2.2). :func:`install` makes the launcher leave the size to the cluster when it connects to one: the
config names an address other than ``local``, or ``RAY_ADDRESS`` does, and no size. A local instance
(no address) keeps the launcher's size; a size the user names is passed on as it is.
"""
from __future__ import annotations

import os
from typing import Any

HYDRA_RAY = "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"


def connects(init: Any) -> bool:
    """Whether ``ray.init(**init)`` connects to a running cluster rather than starting a local instance."""
    address = init.get("address") or os.environ.get("RAY_ADDRESS") or None
    return address not in (None, "local")


def cluster_init(init: Any) -> None:
    """``hydra.launcher.ray.init`` (a DictConfig) without an object-store size when it connects to a cluster
    and names none (``object_store_memory: null``, which ``ray.init`` takes as the cluster's own)."""
    from omegaconf import open_dict

    if connects(init) and "object_store_memory" not in init:
        with open_dict(init):
            init.object_store_memory = None


def install() -> None:
    """In the launching process, once Hydra has found its plugins (``SweepProgress.on_multirun_start``):
    Hydra's Ray launcher, where it is installed, launches with :func:`cluster_init` applied to its
    ``ray.init`` config. (Hydra executes each plugin module again as it scans them, so the class patched
    is the one it found.)"""
    from hydra.core.plugins import Plugins

    ray_launcher = Plugins.instance().class_name_to_class.get(HYDRA_RAY)
    if ray_launcher is None or getattr(ray_launcher.launch, "cluster_init", False):
        return
    original = ray_launcher.launch

    def launch(self, job_overrides, initial_job_idx):
        cluster_init(self.ray_cfg.init)
        return original(self, job_overrides, initial_job_idx)

    launch.cluster_init = True
    ray_launcher.launch = launch
