"""Full-scale Table 2 against the paper: ``dribble experiment=table2`` in the original profile.

Deselected by default (pyproject's addopts); run with ``pytest -m regression``. The sweep trains
5 runs of 2000 episodes for each learning method into a fresh store (under two minutes on one core),
then every Table 2 row is held against the paper within the band declared for it below, and the
paper's claims our model reproduces are checked on the same sweep.

Results depend only on (seed, run), so a failure here means the model or the pipeline changed.
Rows our model is known not to reproduce are strict xfails: they document the gap, and turn into
failures the day the gap closes, so that the band is then tightened.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from dribble import reference, report
from dribble import thresholds as th
from dribble.results import load_table

pytestmark = pytest.mark.regression

# Bands: (t_DP relative tolerance, %t_FS tolerance in percentage points), with why. Each row is
# compared as the paper's was made (table2_per_row.csv: the test protocol, or for CoSh pessimistic
# its learning run's final window).
# - Fast, slow source: fixed linear controllers, nothing learned; only the test noise varies and
#   the mean over 31 test episodes has an SE of ~0.3 s (paper SD 0.44-1.33 s / 31 ** 0.5), so the
#   model's kinematics must match closely: 5 % on t_DP; faults within 3 points (fast, paper SD
#   1.77) and 1.5 points (slow, under 1 % in the paper).
# - NASh optimistic, RL-FLC: rows the original implementation's committed result files reproduce
#   (reference README), so a faithful model should land near them; the remaining spread is which
#   of 5 runs is best, which moves the tested policy by a few percent, and the test's own sampling:
#   7.5 % on t_DP; faults within 3 points for NASh (paper SD 4.1) and 4 points for RL-FLC, whose
#   test episodes spread more (paper SD 5.13, ours 5.5-5.9): two 31-episode means with those SDs
#   differ by an SE of 1.4 points, and the authors' own RL-FLC table tested in our simulator lands
#   2.7 points above the paper's row (README, Evaluating the authors' own tables).
# - DL zeros, CoSh pessimistic, Best source: rows no committed result file matches exactly
#   (reference README: "looser references"), and DL runs differ widely between runs (paper SD
#   6.6 s and 7.8 points for DL zeros): 20 % on t_DP and 8 points of faults, about one paper SD.
BANDS = {
    "Fast source": (0.05, 3.0),
    "Slow source": (0.05, 1.5),
    "NASh optimistic": (0.075, 3.0),
    "RL-FLC": (0.075, 4.0),
    "DL zeros": (0.20, 8.0),
    "CoSh pessimistic": (0.20, 8.0),
    "Best source": (0.20, 8.0),
}
# Known gaps, as strict xfails (none today, measured at seed 0, 5 runs: every row is inside its
# band since r_x's penalty, the walk limits, RL-FLC's test lookup and the ball-line goal follow the
# original; the Best source row is the one nearest its edge, at -14 % and -7.3 points).
KNOWN_GAPS: dict[tuple[str, str], str] = {}


def dribble(cwd: Path, *overrides: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("dribble")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "dribble"]
    return subprocess.run([*cmd, *overrides], cwd=cwd, env={**os.environ, "HYDRA_FULL_ERROR": "1"},
                          capture_output=True, text=True, timeout=3 * 3600)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("regression")
    out = tmp / "table2"
    proc = dribble(tmp, "experiment=table2", "profile=original", f"hydra.sweep.dir={out}", f"store={tmp / 'store'}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def ours(sweep) -> pd.DataFrame:
    return pd.read_csv(sweep / "table2_per_row.csv").set_index("method")


@pytest.fixture(scope="module")
def configs(sweep) -> dict:
    return report.configurations(load_table(sweep / "episodes.parquet"))


def table2_checks():
    out = []
    for method in BANDS:
        for column in ("t_dp_s", "pct_t_fs"):
            gap = KNOWN_GAPS.get((method, column))
            marks = [pytest.mark.xfail(strict=True, reason=gap)] if gap else []
            out.append(pytest.param(method, column, marks=marks, id=f"{method}-{column}"))
    return out


@pytest.mark.parametrize("method, column", table2_checks())
def test_table2_row_is_within_its_band(ours, method, column):
    paper = reference.table2().set_index("method").loc[method, column]
    value = ours.loc[method, column]
    rel, points = BANDS[method]
    tolerance = rel * paper if column == "t_dp_s" else points
    assert abs(value - paper) <= tolerance, f"{method} {column}: ours {value:.2f}, paper {paper:.2f} ± {tolerance:.2f}"


def test_table2_has_every_row_of_the_paper(ours):
    assert set(reference.table2()["method"]) <= set(ours.index)


# -- claims of section 6 the model reproduces -----------------------------------------------------
def test_nash_is_the_fastest_and_safest_learner(ours):
    t, f = ours["t_dp_s"], ours["pct_t_fs"]
    assert t["NASh optimistic"] < t["CoSh pessimistic"] < t["DL zeros"]
    assert f["NASh optimistic"] < min(f["CoSh pessimistic"], f["DL zeros"])


def test_nash_speedup_over_dl_and_cosh_is_near_the_papers(ours):
    t, paper = ours["t_dp_s"], reference.CLAIMS
    # Paper: 18 % and 15.9 % shorter; the report's declared tolerance is 10 points.
    shorter_than_dl = 100 * (1 - t["NASh optimistic"] / t["DL zeros"])
    shorter_than_cosh = 100 * (1 - t["NASh optimistic"] / t["CoSh pessimistic"])
    assert abs(shorter_than_dl - paper["nash_shorter_than_dl"]) <= report.SPEEDUP_POINTS
    assert abs(shorter_than_cosh - paper["nash_shorter_than_cosh"]) <= report.SPEEDUP_POINTS


def test_sources_trade_speed_for_ball_control(ours):
    src = ours.loc[["Best source", "Fast source", "Slow source"]]
    assert src["t_dp_s"].idxmin() == "Fast source" and src["pct_t_fs"].idxmax() == "Fast source"
    assert src["t_dp_s"].idxmax() == "Slow source"
    assert src.loc["Slow source", "pct_t_fs"] == src["pct_t_fs"].min()


def test_fitness_falls_as_learning_proceeds(configs):
    assert report.fitness_direction(configs, smooth=50) == "down"


def test_nash_settles_before_dl(configs):
    settle = {m: th.settle_episode(th.mean_curve(configs[m].train, "fitness", 50))
              for m in ("NASh optimistic", "DL zeros")}
    assert settle["NASh optimistic"] is not None and settle["DL zeros"] is not None
    assert settle["NASh optimistic"] < settle["DL zeros"]


def test_dl_beats_rl_flc(ours):
    # the paper: D-RL 9 % faster with 10.5 points fewer faults; ours at seed 0: 3.3 % and 8.0 points
    dl, flc = ours.loc["DL zeros"], ours.loc["RL-FLC"]
    assert dl["t_dp_s"] < flc["t_dp_s"] and dl["pct_t_fs"] < flc["pct_t_fs"]


def test_mean_rewards_of_figure5(configs):
    x = {m: th.final_value(configs[m].train, "reward_x") for m in ("DL zeros", "CoSh pessimistic", "NASh optimistic")}
    # NASh has the highest (the paper's claim); CoSh, not DL, the lowest (the claim's second half does not hold)
    assert max(x, key=x.get) == "NASh optimistic" and min(x, key=x.get) == "CoSh pessimistic"
    for method in ("CoSh pessimistic", "NASh optimistic"):  # transfer: y and theta rewards start high, end lower
        train = configs[method].train
        for col in ("reward_y", "reward_theta"):
            first = train[train["episode"] <= 5][col].mean()
            assert th.final_value(train, col) < first


def test_summary_reports_every_claim(sweep):
    text = (sweep / "summary.md").read_text()
    claims = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(claims) >= 10
    assert not any("not checked" in c for c in claims if "Sources" in c or "NASh's t_DP" in c)
