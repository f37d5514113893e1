"""Full-scale Table 2 against the paper: ``dribble experiment=table2`` in the original profile.

Deselected by default (pyproject's addopts); run with ``pytest -m regression``. The sweep trains
5 runs of 2000 episodes for each learning method into a fresh store (under two minutes on one core),
then every Table 2 row is held against the paper within the band declared for it below, and the
report's verdict on each claim of the paper is checked on the same sweep.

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


# == claims of section 6: the verdicts of the report (dribble.report.claims) ======================
# Kept apart from the Table 2 bands above. Measured at seed 0, 5 runs (so the Table 2 claims use the test
# episodes of each best run: one group of 5), experiment=table2 in the
# original profile, after r_x's penalty, the walk limits, RL-FLC's lookup, the ball-line goal and the
# trace cutoff followed the original; each verdict rests on the statistics the summary declares (permutation tests of
# Welch's t, bootstrap CIs, seed 0), so the same table gives the same verdicts. Re-derive this block
# together with the bands when the model changes.
EXPECTED_VERDICTS = {
    "dl_asymptote": "undecided",             # DL zeros' mean F settles at 1190 [1094, 1769]: holds 1500, wider than +-300
    # Time to threshold as the authors computed Figure 5 (rloess-smoothed mean curves, t_max compared = 69.8 s,
    # the first crossing after the peak): NASh's mean F levels off at 0.14-0.15 and never reaches 0.12 in 5 runs
    # (at 100 runs it does, at episode 957 [392, never]), while DL's reaches it at 1186 and CoSh's at 1030.
    "nash_reach": "contradicted",            # never [529, never] against the paper's 331
    "nash_over_dl": "undecided",             # never / 1186: the bootstrap's ratios are mostly never / never
    "nash_over_cosh": "contradicted",        # never [57.4 %, never] against 39.5 %
    "nash_shorter_than_dl": "reproduced",    # 18.0 % [12.6, 23.0]: holds 18 %, inside +-10 points
    "nash_shorter_than_cosh": "reproduced",  # 14.0 % [11.9, 17.5] against the learning row: holds 15.9 %
    "nash_fastest": "reproduced",            # over runs NASh's final t_DP is 9 s below DL's and CoSh's, p = 0.004
    "drl_vs_rlflc": "undecided",             # fewer faults (p < 0.001) but faster only by 2.1 s [-5.7, 1.0]
    "sources_fast": "reproduced",
    "sources_slow": "undecided",             # the slow and the best source both commit no faults
    "reward_x": "undecided",                 # NASh highest (p = 0.004), but CoSh, not DL, lowest
    "reward_y": "undecided",
    "reward_theta": "undecided",
    "transfer_rewards_fall": "reproduced",
}


@pytest.fixture(scope="module")
def verdicts(sweep) -> dict:
    table = pd.read_csv(sweep / "claims.csv")
    return dict(zip(table["key"], table["status"]))


@pytest.mark.parametrize("key", list(EXPECTED_VERDICTS))
def test_claim_verdict(verdicts, key):
    assert verdicts.get(key) == EXPECTED_VERDICTS[key]


def test_claims_needing_other_configurations_are_not_checked(verdicts):
    # experiment=table2 has one initialization per method and no transfer from the fast or slow source
    for key in ("best_init_dl", "best_init_cosh", "best_init_nash", "dl_init_tradeoff", "source_quality_cosh",
                "source_quality_nash"):
        assert verdicts[key] == "not checked"


def test_fitness_falls_as_learning_proceeds(configs):
    # F of Figure 5's methods, as the authors computed it, ends below where its curve peaks
    fit = report.sweep_fitness(configs, report.Settings())
    for c in report.compared(configs):
        f = fit.mean[c.label]
        assert f[-1] < f.max()


def test_summary_reports_every_claim_with_verdict_n_ci_and_test(sweep):
    text = (sweep / "summary.md").read_text()
    claims = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(claims) >= 14
    assert "| Claim | Verdict | N per group | Statistic [95 % CI] (paper) | Test |" in text
    assert sum("undecided with 5 runs" in c for c in claims) >= 3  # 5 runs do not decide several claims
