"""A sharded sweep under Hydra's Ray launcher on a Ray cluster of two nodes, both on this machine.

The cluster is started here as a user starts one (``ray start --head``, then ``ray start --address``
for the second node), one CPU a node, in a temporary Ray folder, on free ports, with a token of its
own (Ray's token authentication is on by default). ``dribble -m runs=8 shards=4
hydra/launcher=ray +hydra.launcher.ray.init.address=HEAD`` runs its four jobs as Ray tasks on
both nodes, and the collected table is the unsharded ``runs=8`` job's row for row
(docs/scaling.md). The cluster's processes are killed when the module's tests end, passed or not.
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from omegaconf import OmegaConf

from dribble.ray_launch import cluster_init, connects
from test_app import dribble_command, run_app
from test_launchers import run_sweep, unthreaded_env
from test_replicates import SHORT, assert_one_job_rows

MISSING = [m for m in ("ray", "hydra_plugins.hydra_ray_launcher") if importlib.util.find_spec(m) is None]
needs_ray = pytest.mark.skipif(bool(MISSING), reason="hydra-ray-launcher is not installed (pip install -e '.[ray]')")
RUNS, SHARDS = 8, 4
STARTED = "Ray runtime started."
# The cluster's state, as Ray's state API reports it (it asks the head's dashboard), printed as JSON
# by a process of its own: Ray is not imported into the test process.
STATE = r"""
import json, sys, time
from ray.util.state import list_nodes, list_tasks

address, want_nodes = sys.argv[1], int(sys.argv[2])
deadline = time.monotonic() + 60
while True:
    try:
        nodes = [n for n in list_nodes(address=address) if n.state == "ALIVE"]
    except Exception:  # the dashboard is not serving yet
        nodes = []
    if len(nodes) >= want_nodes or time.monotonic() > deadline:
        break
    time.sleep(0.5)
tasks = list_tasks(address=address, detail=True, limit=1000) if len(nodes) >= want_nodes else []
print(json.dumps({"nodes": [n.node_id for n in nodes], "head": [n.node_id for n in nodes if n.is_head_node],
                  "tasks": [{"name": t.name, "state": t.state, "node": t.node_id, "pid": t.worker_pid} for t in tasks]}))
"""


def free_ports(n: int) -> list[int]:
    """``n`` TCP ports nothing listens on now (bound together, so they differ)."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def ray_bin() -> str:
    script = Path(sys.executable).with_name("ray")
    assert script.exists(), f"no ray command next to {sys.executable}"
    return str(script)


def node_ports(ports: list[int]) -> list[str]:
    """The options of one node's ports that are fixed by default (and would collide with another Ray)."""
    return [f"--dashboard-agent-listen-port={ports[0]}", f"--dashboard-agent-grpc-port={ports[1]}",
            f"--metrics-export-port={ports[2]}", f"--runtime-env-agent-port={ports[3]}"]


def start_node(args: list[str], log: Path, env: dict, nodes: list) -> None:
    """``ray start --block ARGS`` in a session of its own (so every process of the node can be killed by
    its process group), until it says the node has started."""
    out = log.open("w")
    node = subprocess.Popen([ray_bin(), "start", "--block", "--num-cpus=1", "--disable-usage-stats", *args],
                            env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)
    nodes.append(node)
    deadline = time.monotonic() + 90
    while STARTED not in log.read_text():
        assert node.poll() is None, f"ray start {' '.join(args)} ended ({node.returncode}):\n{log.read_text()}"
        assert time.monotonic() < deadline, f"ray start {' '.join(args)} did not start in 90 s:\n{log.read_text()}"
        time.sleep(0.2)


def stop_cluster(nodes: list, ray_dir: str) -> None:
    """Kill every process of the nodes (their process groups), then any process left that names the
    cluster's folder (a worker in a session of its own): only this cluster's processes."""
    for node in nodes:
        try:
            os.killpg(node.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        node.wait(timeout=30)
    for _ in range(3):
        left = []
        for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
            try:
                if ray_dir.encode() in cmdline.read_bytes():
                    left.append(int(cmdline.parent.name))
            except OSError:
                pass
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if not left:
            break
        time.sleep(0.5)


def cluster_state(address: str, env: dict, want_nodes: int = 2) -> dict:
    out = subprocess.run([sys.executable, "-c", STATE, address, str(want_nodes)], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def cluster():
    """A Ray cluster of two nodes on this machine: its head's address and the environment that reaches it."""
    # a short folder: Ray's sockets in it must fit a Unix socket's path (107 bytes)
    ray_dir = tempfile.mkdtemp(prefix="dribble-ray-", dir="/tmp" if os.path.isdir("/tmp") else None)
    token = Path(ray_dir) / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    # the nodes' environment is the workers': no thread variables, as on a cluster where nobody set them
    env = {**unthreaded_env(), "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0",
           "PYTHONUNBUFFERED": "1"}
    env.pop("RAY_ADDRESS", None)
    ports = free_ports(11)
    address = f"127.0.0.1:{ports[0]}"
    nodes: list = []
    try:
        start_node(["--head", f"--port={ports[0]}", f"--temp-dir={ray_dir}", "--include-dashboard=true",
                    "--dashboard-host=127.0.0.1", f"--dashboard-port={ports[1]}",
                    f"--ray-client-server-port={ports[2]}", *node_ports(ports[3:7])], Path(ray_dir) / "head.log",
                   env, nodes)
        start_node([f"--address={address}", *node_ports(ports[7:11])], Path(ray_dir) / "node.log", env, nodes)
        state = cluster_state(address, env)
        assert len(state["nodes"]) == 2, f"the second node did not join: {state}"
        yield address, env, state
    finally:
        stop_cluster(nodes, ray_dir)
        subprocess.run(["rm", "-rf", ray_dir], check=False)


@pytest.fixture(scope="module")
def ray_sweep(cluster, tmp_path_factory):
    """The sharded sweep on the cluster and the unsharded job: (sweep dir, its output, one job's dir)."""
    address, env, _ = cluster
    root = tmp_path_factory.mktemp("ray")
    # SPREAD: Ray gives the tasks to the nodes in turn, so both nodes run jobs
    out = run_sweep(root / "sweep", [f"runs={RUNS}", f"shards={SHARDS}", *SHORT, "hydra/launcher=ray",
                                     f"+hydra.launcher.ray.init.address={address}",
                                     "+hydra.launcher.ray.remote.scheduling_strategy=SPREAD", "hydra.verbose=dribble"],
                    env=env, timeout=300)
    run_app(dribble_command(), [f"runs={RUNS}", *SHORT, f"hydra.run.dir={root / 'one'}"], cwd=root)
    return root / "sweep", out, root / "one"


@pytest.mark.slow
@needs_ray
def test_a_sharded_sweep_on_a_ray_cluster_collects_as_the_unsharded_job(ray_sweep):
    sweep_dir, out, one_dir = ray_sweep
    assert f"Ray Launcher is launching {SHARDS} jobs" in out.stdout + out.stderr
    assert "Connecting to existing Ray cluster" in out.stdout + out.stderr
    jobs = pd.read_csv(sweep_dir / "jobs.csv")
    assert jobs["status"].tolist() == ["ok"] * SHARDS and sorted(jobs["shard"]) == list(range(SHARDS))
    assert set(jobs["configuration"]) == {0}
    assert_one_job_rows(pd.read_parquet(sweep_dir / "episodes.parquet"),
                        pd.read_parquet(one_dir / "episodes.parquet"))


@pytest.mark.slow
@needs_ray
def test_the_jobs_ran_as_ray_tasks_on_both_nodes(cluster, ray_sweep):
    address, env, before = cluster
    sweep_dir, _, _ = ray_sweep
    state = cluster_state(address, env)
    jobs = [t for t in state["tasks"] if t["name"] == "_run_job"]  # hydra-ray-launcher's task: one job each
    assert [t["state"] for t in jobs] == ["FINISHED"] * SHARDS, state["tasks"]
    assert {t["node"] for t in jobs} == set(before["nodes"]), "the jobs did not run on both nodes"
    for job in range(SHARDS):  # each job's log, from the Ray worker that ran it
        log = (sweep_dir / str(job) / "app.log").read_text()
        pids = re.findall(r"worker (\d+) threads: numba (\d+) of \d+", log)
        assert pids and pids[0][1] == "1", f"job {job}: {log[:500]}"  # numba on one thread in the worker
        assert int(pids[0][0]) in {t["pid"] for t in jobs}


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
