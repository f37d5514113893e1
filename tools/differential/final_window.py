"""NASh's final learning window against the original's committed runs (issue 23, docs/differential.md).

The original's NASh learning runs, as committed: ``resultsFull_Learn_NASh-TD-RL-Qi5.mat`` (58ce140, the
commit that made the paper's NASh row) and the ``Qi-5``, ``Qi0`` and ``Qi20`` files of 1be3bf5, five runs
each, read from your own clone (never copied here). Each file's ``results.time`` is a run's episode
time, steps * 0.2 s, so t_DP = time / 1.5 (MODEL.md, Measures); ``results.faults`` is %t_FS.
dribble's runs come from a collected sweep's ``episodes.parquet`` (its training rows), one group per
sweep. (Q_INIT shifts every value of a table alike: with gamma = 1 and the terminal step bootstrapped,
the original's learning does not depend on it, nor does dribble's in the original profile; the four
files are 20 runs of one method, made by two commits' code.)

Per run, the mean over the final window (episodes 1400..2000 of 2000); then the mean over runs with its
standard error, Welch's z of dribble's mean against the original's, and a two-sided rank test (a
permutation test on midranks: runs' window means are heavy-tailed, a few runs never stop losing the ball).

    dribble -m method=nash_optimistic runs=100 shards=4 hydra/launcher=joblib hydra.launcher.n_jobs=2 \\
        hydra.sweep.dir=SWEEP
    python tools/differential/final_window.py --original ~/Thesis-DRL --sweep SWEEP
"""
from __future__ import annotations

import argparse
import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

# (commit, file, Q_INIT) of the original's committed NASh learning runs
ORIGINAL_RUNS = (
    ("58ce140", "resultsFull_Learn_NASh-TD-RL-Qi5.mat", 5.0),
    ("1be3bf5", "resultsFull_Learn_NASh-TD-RL-Qi-5.mat", -5.0),
    ("1be3bf5", "resultsFull_Learn_NASh-TD-RL-Qi0.mat", 0.0),
    ("1be3bf5", "resultsFull_Learn_NASh-TD-RL-Qi20.mat", 20.0),
)
SHORT = 20.0  # t_DP (s) under which a final-window episode counts as very short


def original_runs(clone: Path, first: int, last: int) -> pd.DataFrame:
    """One row per committed run: its Q_INIT, file, and final-window means of t_DP and %t_FS."""
    from scipy.io import loadmat
    rows = []
    for commit, name, q in ORIGINAL_RUNS:
        blob = subprocess.run(["git", "-C", str(clone), "show", f"{commit}:{name}"], check=True,
                              capture_output=True).stdout
        res = loadmat(io.BytesIO(blob), squeeze_me=True, struct_as_record=False)["results"]
        t_dp = np.asarray(res.time, dtype=float)[first - 1:last] / 1.5
        fs = np.asarray(res.faults, dtype=float)[first - 1:last]
        for r in range(t_dp.shape[1]):
            rows.append({"q_init_value": q, "source": f"{commit}:{name}", "run": r, "t_dp": t_dp[:, r].mean(),
                         "pct_t_fs": fs[:, r].mean(), "short": float((t_dp[:, r] < SHORT).mean())})
    return pd.DataFrame(rows)


def dribble_runs(sweep: Path, first: int, last: int) -> pd.DataFrame:
    """One row per run of the sweep's training rows: its final-window means."""
    table = pd.read_parquet(sweep / "episodes.parquet",
                            columns=["configuration", "seed", "run", "phase", "episode", "t_dp", "pct_t_fs"])
    win = table[(table.phase == "train") & table.episode.between(first, last)].copy()
    win["short"] = (win.t_dp < SHORT).astype(float)
    return (win.groupby(["configuration", "seed", "run"], observed=True)[["t_dp", "pct_t_fs", "short"]]
            .mean().reset_index())


def summary(runs: pd.DataFrame, label: str) -> dict:
    n = len(runs)
    out = {"group": label, "runs": n}
    for col in ("t_dp", "pct_t_fs", "short"):
        v = runs[col].to_numpy()
        out[col] = v.mean()
        out[col + "_se"] = v.std(ddof=1) / np.sqrt(n) if n > 1 else np.nan
    return out


def z(a: dict, b: dict, col: str) -> float:
    return (a[col] - b[col]) / np.hypot(a[col + "_se"], b[col + "_se"])


def rank_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p of a rank test of a against b (dribble.stats: permutations of the pooled midranks)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from dribble import stats
    ra, rb = stats.ranks(a, b)
    one = min(stats.permutation_test(ra, rb, alt, statistic="mean") for alt in ("less", "greater"))
    return min(1.0, 2.0 * one)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--original", required=True, type=Path, help="a clone of dleottau/Thesis-DRL")
    ap.add_argument("--sweep", required=True, type=Path, action="append",
                    help="a collected dribble sweep of one NASh configuration (repeat to compare several)")
    ap.add_argument("--window", type=int, nargs=2, default=(1400, 2000), metavar=("FIRST", "LAST"))
    a = ap.parse_args(argv)
    first, last = a.window
    orig = original_runs(a.original.expanduser(), first, last)
    at_58 = orig.source.str.startswith("58ce140")
    refs = [(orig[at_58], "original 58ce140 (Qi +5)"), (orig[~at_58], "original 1be3bf5 (Qi -5, 0, 20)"),
            (orig, "original, all")]
    ours = [(dribble_runs(s, first, last), f"dribble {s.name}") for s in a.sweep]
    groups = [summary(r, label) for r, label in refs + ours]
    print(f"final window, episodes {first}..{last}: per run the window's mean; mean +- SE over runs; "
          f"'short' = share of episodes with t_DP < {SHORT:g} s")
    print(f"{'group':36s} {'runs':>4s} {'t_DP (s)':>15s} {'%t_FS':>13s} {'short':>15s}")
    for g in groups:
        print(f"{g['group']:36s} {g['runs']:4d} {g['t_dp']:7.2f} +- {g['t_dp_se']:4.2f} "
              f"{g['pct_t_fs']:5.2f} +- {g['pct_t_fs_se']:4.2f} {g['short']:6.4f} +- {g['short_se']:6.4f}")
    print("dribble against the original: Welch's z (rank test's two-sided p)")
    for (runs, _), g in zip(ours, groups[len(refs):]):
        for (ref_runs, _), ref in zip(refs, groups[:len(refs)]):
            cells = [f"{col} {z(g, ref, col):+.2f} (p {rank_p(runs[col].to_numpy(), ref_runs[col].to_numpy()):.3f})"
                     for col in ("t_dp", "pct_t_fs", "short")]
            print(f"  {g['group']} vs {ref['group']}: " + ", ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main())
