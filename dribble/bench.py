"""``python -m dribble.bench``: steps per second of the compiled and the reference paths, side by side.

Each case trains one run of a configuration twice from the same seed, once per path, on the same
episodes (the paths are bit-identical, so both see the same steps), and prints one line: steps
per second of each path, their ratio, and the process's peak memory so far. Compilation is done
before timing. A longer fast-path run of the full schedule gives the headline rate, once with
each trace update (``learner.trace_update``: eager, the update as written; lazy, deferred to a
running sum) for the learners that have both, side by side in the same process.

Then a floor: the same world under a stripped kernel that does only what a learning step must
(the world's decision period, three table lookups, three one-entry SARSA(0) updates; see
``dribble_plugins.learners.decentralized.floor``), and how close the full runs come to it.

    python -m dribble.bench                     # all cases
    python -m dribble.bench --case dl_original  # one case
    python -m dribble.bench --paper             # also the wall time of `dribble experiment=paper`
    python -m dribble.bench --scale             # 200 runs as one job, and as 2 shards on 2 workers
    python -m dribble.bench --collection SWEEP_DIR --copies 10   # a sweep's collection, and at 10x its runs
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = {
    # name: (overrides, reference-path episodes)
    "dl_original": (["simulator.noise=0.05"], 300),
    "nash_original": (["transfer=nash", "q_init=optimistic", "simulator.noise=0.1"], 60),
    "dl_paper": (["simulator.noise=0.05", "profile=paper"], 200),
    "nash_paper": (["transfer=nash", "q_init=optimistic", "simulator.noise=0.1", "profile=paper"], 40),
    # pymunk has no whole-episode kernel: "fast" is compiled agents stepping the Python world
    "physics_source": (["simulator=physics", "learner=source_only", "simulator.noise=0.1"], 20),
    "physics_nash": (["simulator=physics", "transfer=nash", "q_init=optimistic", "simulator.noise=0.1"], 20),
}


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from . import registry
    from .schema import CONF_DIR
    from .schema import store_schema

    registry.load_plugins()
    store_schema()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return hydra_compose("config", overrides=overrides)


def train(cfg, engine: str, episodes: int, chunk: int = 500) -> tuple[int, float]:
    """Steps and seconds of one run's first ``episodes`` episodes on ``engine``."""
    from .runner import build, choose_engine
    from .runner import train as train_run

    p = build(cfg)
    fast = choose_engine(p, engine)
    t0 = time.perf_counter()
    stats = train_run(p, fast, int(cfg.seed), 0, chunk, episodes)
    return int(stats[:, 0].sum()), time.perf_counter() - t0


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def full_run(cfg) -> tuple[int, float]:
    """Steps and seconds of the full schedule on the fast path (compiled before timing)."""
    train(cfg, "fast", 2)
    episodes = int(cfg.learner.episodes) if cfg.simulator.name == "kinematic" else 200
    return train(cfg, "fast", episodes)


def bench_case(name: str, full_rates: dict[str, float]) -> str:
    overrides, ref_episodes = CASES[name]
    cfg = compose(overrides)
    train(cfg, "fast", 2)  # compile (or load the cached kernels) before timing
    ref_steps, ref_s = train(cfg, "reference", ref_episodes)
    fast_steps, fast_s = train(cfg, "fast", ref_episodes)
    assert fast_steps == ref_steps, "the two paths diverged"
    both = "trace_update" in cfg.learner and cfg.simulator.name == "kinematic"  # eager, then lazy (the default)
    run_cfg = compose([*overrides, "learner.trace_update=eager"]) if both else cfg
    full_steps, full_s = full_run(run_cfg)
    ref_rate, fast_rate, full_rate = ref_steps / ref_s, fast_steps / fast_s, full_steps / full_s
    full_rates[name] = full_rate
    line = (f"{name:14s} fast {fast_rate:10,.0f} steps/s  reference {ref_rate:8,.0f} steps/s  "
            f"ratio {fast_rate / ref_rate:6.1f}x  (same {ref_steps:,} steps)  "
            f"full run {run_cfg.learner.get('trace_update', ''):5s} {full_rate:10,.0f} steps/s ({full_steps:,} steps)")
    if both:
        lazy_steps, lazy_s = full_run(compose([*overrides, "learner.trace_update=lazy"]))
        full_rates[name + "_lazy"] = lazy_steps / lazy_s  # the rates' ratio: with RBF the runs' steps differ
        lazy_rate = lazy_steps / lazy_s
        line += f"  lazy {lazy_rate:10,.0f} steps/s ({lazy_steps:,} steps, {lazy_rate / full_rate:4.2f}x)"
    return line + f"  peak {peak_mb():6.0f} MB"


def bench_floor(full_rates: dict[str, float]) -> str:
    """Steps per second of the stripped kernel on the original profile's world and tables."""
    from dribble_plugins.learners.decentralized.floor import run_floor

    from .runner import build
    from .schedules import epsilon
    from .seeding import run_streams

    cfg = compose(["simulator.noise=0.05"])
    p = build(cfg)
    L, lc = p.learner, cfg.learner
    eps = epsilon(lc.episodes, lc.eps_kappa, lc.eps_offset)

    def run(episodes):
        streams = run_streams(int(cfg.seed), 0)
        W = np.zeros_like(L.W)
        t0 = time.perf_counter()
        steps = run_floor(p.simulator.kernel_spec(), streams.world, L.fspec, W, L.grids, L.n_actions,
                          eps[:episodes], float(lc.alpha), float(lc.gamma))
        return steps, time.perf_counter() - t0

    run(2)  # compile or load
    steps, seconds = run(len(eps))
    rate = steps / seconds
    share = "".join(f", {k} at {v / rate:4.0%} of it" for k, v in full_rates.items() if k.startswith("dl_original"))
    return (f"{'floor':14s} {rate:10,.0f} steps/s ({steps:,} steps): the world's step, three table lookups and "
            f"three one-entry updates per step, nothing else{share}")


def bench_paper(extra: list[str]) -> str:
    """Wall time of ``dribble experiment=paper`` with the joblib launcher and two workers."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "dribble", "experiment=paper", "hydra/launcher=joblib",
               "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp}/sweep", f"store={tmp}/store", *extra]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        from .collect import job_dirs
        from .results import read_json

        peaks = [read_json(d / "job.json").get("peak_rss_mb", float("nan")) for d in job_dirs(Path(tmp) / "sweep")]
    return (f"experiment=paper {' '.join(extra) or '(original profile)'}: wall {wall:7.1f} s with 2 joblib workers, "
            f"peak memory per worker {np.nanmax(peaks):5.0f} MB")


def bench_scale(runs: int, workers: int, extra: list[str]) -> list[str]:
    """One configuration's ``runs`` runs as one job, then as ``workers`` shards on as many joblib workers:
    the two wall times, their ratio, and whether the pooled table is the one job's row for row."""
    import pandas as pd

    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        common = [f"runs={runs}", "store=null", "figures=false", *extra]
        one = [sys.executable, "-m", "dribble", *common, f"hydra.run.dir={tmp}/one"]
        sharded = [sys.executable, "-m", "dribble", "-m", *common, f"shards={workers}", "hydra/launcher=joblib",
                   f"hydra.launcher.n_jobs={workers}", f"hydra.sweep.dir={tmp}/sharded"]
        walls = []
        for what, cmd in ((f"{runs} runs as one job", one), (f"{runs} runs as {workers} shards on {workers} joblib "
                                                              "workers", sharded)):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
            lines.append(f"scale: {what}: wall {walls[-1]:7.1f} s")
        a = pd.read_parquet(f"{tmp}/one/episodes.parquet")
        b = pd.read_parquet(f"{tmp}/sharded/episodes.parquet").drop(columns=["job", "configuration", "shard"])
        text = {c: str for c in a.columns if not pd.api.types.is_numeric_dtype(a[c])}
        same = a.astype(text).equals(b.astype(text))
    lines.append(f"scale speed-up {walls[0] / walls[1]:.2f}x on {workers} workers; the pooled table "
                 + ("equals the one job's row for row" if same else "DIFFERS from the one job's"))
    if not same:
        raise SystemExit("\n".join(lines))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dribble.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=sorted(CASES), action="append", help="run only these cases")
    parser.add_argument("--paper", action="store_true", help="also time `dribble experiment=paper` (minutes)")
    parser.add_argument("--paper-profile", action="store_true", help="with --paper: also profile=paper")
    parser.add_argument("--scale", action="store_true",
                        help="only the scaling: one configuration's runs as one job and as shards on joblib workers")
    parser.add_argument("--runs", type=int, default=200, help="with --scale: the configuration's runs (200)")
    parser.add_argument("--workers", type=int, default=2, help="with --scale: shards and joblib workers (2)")
    parser.add_argument("--collection", metavar="SWEEP_DIR",
                        help="only the collection: wall time and peak memory of collecting this sweep "
                             "(dribble.bench_collection)")
    parser.add_argument("--copies", type=int, action="append", default=[],
                        help="with --collection: also with every job copied this many times under other seeds")
    parser.add_argument("--scratch", help="with --collection: where the copies are made (a temporary folder)")
    args = parser.parse_args(argv)
    if args.collection:
        from .bench_collection import main as collection

        return collection(args.collection, args.copies, args.scratch)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    if args.scale:
        for line in bench_scale(args.runs, args.workers, []):
            print(line, flush=True)
        return 0
    full_rates: dict[str, float] = {}
    for name in args.case or list(CASES):
        print(bench_case(name, full_rates), flush=True)
    print(bench_floor(full_rates), flush=True)
    if args.paper:
        print(bench_paper([]), flush=True)
        if args.paper_profile:
            print(bench_paper(["profile=paper"]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
