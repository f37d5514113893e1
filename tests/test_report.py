"""Table 2, time to threshold and the report's choices, on small synthetic sweep tables."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from dribble import reference, report, stats
from dribble.report import claims_learning, verdicts
from dribble import thresholds as th

PLUGINS = {  # method -> (learner, transfer, q_init, source)
    "DL zeros": ("decentralized", "none", "zeros", "best"),
    "DL pessimistic": ("decentralized", "none", "pessimistic", "best"),
    "DL optimistic": ("decentralized", "none", "optimistic", "best"),
    "CoSh pessimistic": ("decentralized", "cosh", "pessimistic", "best"),
    "CoSh zeros": ("decentralized", "cosh", "zeros", "best"),
    "NASh optimistic": ("decentralized", "nash", "optimistic", "best"),
    "NASh zeros": ("decentralized", "nash", "zeros", "best"),
    "NASh optimistic (fast source)": ("decentralized", "nash", "optimistic", "fast"),
    "Best source": ("source_only", "none", "zeros", "best"),
    "Fast source": ("source_only", "none", "zeros", "fast"),
    "Slow source": ("source_only", "none", "zeros", "slow"),
    "RL-FLC": ("rl_flc", "none", "zeros", "best"),
}


def rows(method, job, phase="train", runs=2, episodes=10, t_dp=None, pct=None, rewards=(0.0, 0.0, 0.0),
         profile="original"):
    """A job's table: ``t_dp(run, episode)`` and ``pct(run, episode)`` give the measures."""
    learner, transfer, q, src = PLUGINS[method]
    t_dp = t_dp or (lambda r, e: 50.0)
    pct = pct or (lambda r, e: 5.0)
    out = []
    for run in range(runs):
        for e in range(1, episodes + 1):
            t, p = float(t_dp(run, e)), float(pct(run, e))
            out.append({"job": job, "method": method, "experiment": "x", "profile": profile,
                        "simulator": "kinematic", "learner": learner, "q_init": q, "transfer": transfer,
                        "source": src, "seed": 0, "run": run, "phase": phase, "noise": 0.1, "episode": e,
                        "t_dp": t, "pct_t_fs": p, "reward_x": rewards[0], "reward_y": rewards[1],
                        "reward_theta": rewards[2], "fitness": 0.5 * ((1 - t / 100) + p / 100),
                        "steps": int(t * 7.5), "termination": "goal"})
    return pd.DataFrame(out)


def test_reference_table2_is_the_papers_table():
    df = reference.table2()
    assert list(df.columns) == list(reference.TABLE2_COLUMNS)
    assert len(df) == 7
    nash = df.set_index("method").loc["NASh optimistic"]
    assert (nash["t_dp_s"], nash["pct_t_fs"]) == (47.49, 1.67)


def test_table2_is_mean_and_sd_over_the_inclusive_test_window():
    test = rows("NASh optimistic", 0, phase="test", runs=1, episodes=100, t_dp=lambda r, e: e, pct=lambda r, e: 2 * e)
    train = rows("NASh optimistic", 0, runs=1, episodes=5, t_dp=lambda r, e: 1000.0)  # never in Table 2
    configs = report.configurations(pd.concat([train, test]))
    table = report.table2(configs, (70, 100))
    assert list(table.columns) == ["method", "t_dp_s", "t_dp_sd", "pct_t_fs", "pct_t_fs_sd", "protocol"]
    assert table.iloc[0]["protocol"] == "test 70..100"
    window = np.arange(70, 101)  # 31 episodes, both ends included
    row = table.iloc[0]
    assert row["method"] == "NASh optimistic"
    assert row["t_dp_s"] == pytest.approx(window.mean())
    assert row["t_dp_sd"] == pytest.approx(window.std(ddof=1))
    assert row["pct_t_fs"] == pytest.approx(2 * window.mean())
    assert row["pct_t_fs_sd"] == pytest.approx(2 * window.std(ddof=1))


def test_per_row_table2_takes_a_learning_row_from_the_best_runs_final_window():
    # K = 10: the final window is episodes ceil(7.0) = 7..10; run 1 has the higher reward sum there
    train = rows("CoSh pessimistic", 0, runs=2, episodes=10, t_dp=lambda r, e: 40.0 + 10 * r + e,
                 pct=lambda r, e: 1.0 + r * e)
    train.loc[train["run"] == 1, "reward_x"] = 1.0
    # every run tested (evaluate.runs=all): the uniform row is the best run's (run 1's) test
    test = rows("CoSh pessimistic", 0, phase="test", runs=2, episodes=100, t_dp=lambda r, e: 10.0 + 89.0 * r)
    df = pd.concat([train, test]).assign(table2_row="learning")
    configs = report.configurations(df)
    per_row = report.table2(configs, (70, 100), per_row=True).iloc[0]
    late = np.arange(7, 11)
    assert per_row["protocol"] == "learning 7..10"
    assert per_row["t_dp_s"] == pytest.approx(50.0 + late.mean())  # run 1's mean
    assert per_row["t_dp_sd"] == pytest.approx(late.std(ddof=1))  # the mean of the two runs' equal SDs
    assert per_row["pct_t_fs"] == pytest.approx(1.0 + late.mean())
    assert per_row["pct_t_fs_sd"] == pytest.approx((0.0 + late.std(ddof=1)) / 2)
    uniform = report.table2(configs, (70, 100)).iloc[0]  # the uniform table still tests every row
    assert (uniform["t_dp_s"], uniform["protocol"]) == (99.0, "test 70..100")
    md = report.table2_markdown(report.table2(configs, (70, 100), per_row=True), reference.table2(), (70, 100),
                                report.table2(configs, (70, 100)))
    assert "learning 7..10" in md and "test 70..100" in md and "56.50 ± 5.07" in md


def test_table2_rows_follow_the_papers_order_and_names():
    parts = [rows(m, j, phase="test", runs=1, episodes=3) for j, m in
             enumerate(["Fast source", "NASh optimistic", "RL-FLC", "DL zeros", "NASh zeros"])]
    table = report.table2(report.configurations(pd.concat(parts)), (1, 3))
    assert list(table["method"]) == ["RL-FLC", "DL zeros", "NASh optimistic", "Fast source", "NASh zeros"]


def test_table2_markdown_puts_ours_beside_the_papers_with_the_difference():
    table = pd.DataFrame([{"method": "NASh optimistic", "t_dp_s": 50.0, "t_dp_sd": 1.0, "pct_t_fs": 2.0,
                           "pct_t_fs_sd": 0.5},
                          {"method": "Something new", "t_dp_s": 1.0, "t_dp_sd": 0.0, "pct_t_fs": 0.0,
                           "pct_t_fs_sd": 0.0}])
    text = report.table2_markdown(table, reference.table2(), (70, 100))
    nash = next(line for line in text.splitlines() if line.startswith("| NASh optimistic"))
    assert "50.00 ± 1.00" in nash and "47.49 ± 0.61" in nash and "+2.51" in nash and "+0.33" in nash
    new = next(line for line in text.splitlines() if line.startswith("| Something new"))
    assert new.count("—") == 4


def test_two_jobs_with_one_method_name_stay_apart():
    df = pd.concat([rows("DL zeros", 0), rows("DL zeros", 1, t_dp=lambda r, e: 10.0)])
    configs = report.configurations(df)
    assert list(configs) == ["DL zeros (job 0)", "DL zeros (job 1)"]
    assert configs["DL zeros (job 1)"].train["t_dp"].eq(10.0).all()


def test_two_jobs_with_one_method_name_are_named_by_what_differs():
    physics = rows("NASh optimistic", 1).assign(simulator="physics")
    configs = report.configurations(pd.concat([rows("NASh optimistic", 0), physics]))
    assert list(configs) == ["NASh optimistic (kinematic)", "NASh optimistic (physics)"]


def test_mean_curve_averages_runs_then_keeps_full_windows_only():
    df = rows("DL zeros", 0, runs=2, episodes=6, t_dp=lambda r, e: e + 10 * r)
    curve = th.mean_curve(df, "t_dp", smooth=3)
    # Mean over runs at episode e is e + 5; the 3-episode window first fills at episode 3.
    assert list(curve.index) == [3, 4, 5, 6]
    assert curve.loc[3] == pytest.approx((6 + 7 + 8) / 3)
    # Fewer episodes than the window: the window shrinks to all of them.
    assert list(th.mean_curve(df, "t_dp", smooth=50).index) == [6]


def test_ratio_is_nan_when_either_never_crossed():
    assert th.ratio(331, 1244) == pytest.approx(0.266, abs=1e-3)
    assert math.isnan(th.ratio(None, 100)) and math.isnan(th.ratio(100, None))


def test_settle_episode_is_where_the_curve_stays_near_its_last_value():
    curve = pd.Series([1.0, 0.6, 0.35, 0.31, 0.3, 0.3], index=range(1, 7))
    # range 0.7, band 10 % = 0.07 around 0.3: 0.35 is inside, 0.6 is not.
    assert th.settle_episode(curve, band=0.1) == 3
    still_moving = pd.Series([1.0, 0.9, 0.5, 0.1], index=range(1, 5))
    assert th.settle_episode(still_moving, band=0.1) == 4
    assert th.settle_episode(pd.Series([1.0], index=[1])) is None


def test_final_value_uses_episodes_from_seventy_percent_of_k():
    df = rows("DL zeros", 0, runs=2, episodes=10, t_dp=lambda r, e: 100.0 if e < 7 else 10.0 * (r + 1))
    assert th.final_value(df, "t_dp") == pytest.approx(15.0)
    assert th.final_spread(df, "t_dp") == pytest.approx(np.std([10.0, 20.0], ddof=1))


def test_difference_in_se_is_welch():
    a = rows("NASh optimistic", 0, runs=3, t_dp=lambda r, e: [50, 52, 54][r])
    b = rows("NASh optimistic (fast source)", 1, runs=3, t_dp=lambda r, e: [60, 62, 64][r])
    se = math.sqrt(4 / 3 + 4 / 3)
    assert th.difference_in_se(b, a, "t_dp") == pytest.approx(10 / se)


def test_figure5_takes_the_papers_pick_else_the_best_reward_sum():
    df = pd.concat([rows("NASh zeros", 0, rewards=(1, 1, 1)), rows("NASh optimistic", 1, rewards=(0, 0, 0)),
                    rows("DL pessimistic", 2, rewards=(0, 0, 0)), rows("DL optimistic", 3, rewards=(1, 0, 0))])
    configs = report.configurations(df)
    assert report.best_of(configs, "NASh").label == "NASh optimistic"  # the paper's, though it scores lower
    assert report.best_of(configs, "DL").label == "DL optimistic"      # no DL zeros: highest final reward sum
    assert report.best_of(configs, "CoSh") is None


def test_identical_initializations_are_reported_not_ranked():
    same = [rows(m, j, t_dp=lambda r, e: 40 + e) for j, m in enumerate(["DL pessimistic", "DL zeros", "DL optimistic"])]
    configs = report.configurations(pd.concat(same))
    claim = claims_learning.best_init_claim("best_init_dl", "DL zeros best", report.learned(configs, "DL"), "DL")
    assert claim.status == "fails by construction" and "identical" in claim.ours and "not tested" in claim.test
    assert report.identical_families(configs) == ["DL"]
    assert "Q + c" in "\n".join(report.invariance_markdown(configs))


def _inits(shift, sd, runs=6):
    """DL's three initializations, reward_x per run = base + shift (zeros only) + sd * noise."""
    rng = np.random.default_rng(7)
    parts = []
    for j, m in enumerate(["DL pessimistic", "DL zeros", "DL optimistic"]):
        df = rows(m, j, runs=runs, t_dp=lambda r, e, j=j: 40 + e + j)
        noise = dict(enumerate(rng.normal(0, 1, runs)))
        df["reward_x"] = (shift if m == "DL zeros" else 0.0) + sd * df["run"].map(noise)
        parts.append(df)
    return report.configurations(pd.concat(parts))


@pytest.mark.parametrize("shift, sd, status", [(1.0, 0.1, "reproduced"), (-1.0, 0.1, "contradicted"),
                                               (0.05, 1.0, "undecided")])
def test_initializations_are_ordered_by_a_permutation_test_on_run_level_reward_sums(shift, sd, status):
    claim = claims_learning.best_init_claim("best_init_dl", "DL zeros best", report.learned(_inits(shift, sd), "DL"),
                                            "DL")
    assert claim.status == status
    assert claim.n == 6 and claim.unit == report.RUNS and "Welch" in claim.test and "diff" in claim.ci
    if status == "undecided":
        assert claim.verdict == "undecided with 6 runs"
        assert claim.needed is not None and claim.needed > 6


def test_source_ordering_claim_checks_the_three_sources():
    parts = [rows("Fast source", 0, phase="test", runs=1, t_dp=lambda r, e: 41, pct=lambda r, e: 90),
             rows("Best source", 1, phase="test", runs=1, t_dp=lambda r, e: 70, pct=lambda r, e: 7),
             rows("Slow source", 2, phase="test", runs=1, t_dp=lambda r, e: 93, pct=lambda r, e: 0.5)]
    configs = report.configurations(pd.concat(parts))
    settings = report.Settings(window=(1, 10))
    table = report.table2(configs, settings.window)
    claims = report.claims(configs, table, report.training_table(configs, settings), settings)
    sources = next(c for c in claims if c.text.startswith("Sources"))
    assert sources.status == "reproduced" and sources.unit == report.EPISODES and sources.n == 10
    assert next(c for c in claims if c.key == "sources_slow").status == "reproduced"
    assert next(c for c in claims if c.text.startswith("D-RL")).status == "not checked"


def _table2_sweep(labels: dict[str, str]) -> pd.DataFrame:
    """Test rows of RL-FLC, DL zeros (trained) and the three sources, each method under ``labels[method]``."""
    spec = {"RL-FLC": (62, 14), "DL zeros": (58, 4), "Best source": (70, 7), "Slow source": (93, 0.5),
            "Fast source": (41, 90)}
    parts = []
    for job, (method, (t, p)) in enumerate(spec.items()):
        vary = (lambda r, e, t=t: t + e % 3), (lambda r, e, p=p: p + e % 2)
        parts.append(rows(method, job, phase="test", runs=1, t_dp=vary[0], pct=vary[1]))
        if method == "DL zeros":
            parts.append(rows(method, job))
    return pd.concat(parts).assign(method=lambda d: d["method"].map(lambda m: labels.get(m, m)))


def test_claims_and_table2_find_the_papers_rows_by_identity_not_by_label(tmp_path):
    # A label= override renames each row; the claims and Table 2 still know what each job ran.
    renamed = {"RL-FLC": "baseline", "DL zeros": "mine", "Best source": "controller A", "Slow source": "careful",
               "Fast source": "Slow source"}  # even the paper's name of another row
    verdicts = {}
    for labels in ({}, renamed):
        configs = report.configurations(_table2_sweep(labels))
        settings = report.Settings(window=(1, 10))
        table = report.table2(configs, settings.window)
        claims = report.claims(configs, table, report.training_table(configs, settings), settings)
        verdicts[bool(labels)] = {c.key: c.status for c in claims if c.key in ("drl_vs_rlflc", "sources_fast",
                                                                               "sources_slow")}
    assert verdicts[False] == verdicts[True] == {"drl_vs_rlflc": "reproduced", "sources_fast": "reproduced",
                                                 "sources_slow": "reproduced"}
    report.report(_table2_sweep(renamed), tmp_path, report.Settings(window=(1, 10)), figures=False)
    assert list(pd.read_csv(tmp_path / "table2.csv")["method"]) == ["baseline", "mine", "controller A", "careful",
                                                                     "Slow source"]
    md = (tmp_path / "table2.md").read_text().splitlines()
    assert "62.19 ± 3.30" in next(line for line in md if line.startswith("| baseline"))  # RL-FLC's row of the paper
    assert "41.55 ± 0.44" in next(line for line in md if line.startswith("| Slow source"))  # the fast source's


# F = 0.5 (1 - t/100) with no faults and t_max = 100 s: 0.5 while t_DP = 0, 0 once t_DP = 100.
MOVING_1 = dict(smoother="moving", smooth=1, t_max=100.0)


def test_threshold_claim_uses_each_methods_pick():
    def falls_at(k):
        return lambda r, e: 100 if e >= k else 0

    parts = [rows("NASh optimistic", 0, episodes=2000, t_dp=falls_at(3), pct=lambda r, e: 0),
             rows("DL zeros", 1, episodes=2000, t_dp=falls_at(9), pct=lambda r, e: 0),
             rows("CoSh pessimistic", 2, episodes=2000, t_dp=falls_at(6), pct=lambda r, e: 0)]
    configs = report.configurations(pd.concat(parts))
    settings = report.Settings(thresholds=(0.12, 0.25), **MOVING_1)
    fit = report.sweep_fitness(configs, settings)
    training = report.training_table(configs, settings, fit).set_index("method")
    assert training.loc["NASh optimistic", "reach_0.25"] == 3
    assert training.loc["DL zeros", "reach_0.25"] == 9
    claims = {c.key: c for c in report.claims(configs, pd.DataFrame(), training.reset_index(), settings, fit)}
    # Every run alike: each ratio of the mean curves' times is exact, its CI a point, and not the paper's
    assert claims["nash_over_dl"].ci.startswith("ratio of the mean curves' times (%) 33.3 [33.3, 33.3]")
    assert claims["nash_over_cosh"].ci.startswith("ratio of the mean curves' times (%) 50.0 [50.0, 50.0]")
    assert claims["nash_over_dl"].status == claims["nash_over_cosh"].status == "contradicted"
    # at the thresholds declared beside the paper's (whatever the training table's): measured, shown, not judged
    assert claims["nash_over_dl_0.2"].status == "information" and claims["nash_over_dl_0.2"].needed is None
    assert claims["nash_over_dl_0.2"].ci.startswith("ratio of the mean curves' times (%) 33.3 [33.3, 33.3]")
    assert not any(k.endswith("_0.25") for k in claims)


def test_threshold_claims_are_not_checked_on_short_runs():
    parts = [rows(m, j, episodes=100, t_dp=lambda r, e: e) for j, m in
             enumerate(["NASh optimistic", "DL zeros", "CoSh pessimistic"])]
    configs = report.configurations(pd.concat(parts))
    settings = report.Settings()
    fit = report.sweep_fitness(configs, settings)
    claims = {c.key: c for c in report.claims(configs, pd.DataFrame(), pd.DataFrame(), settings, fit)}
    for key in ("nash_reach", "nash_over_dl", "nash_over_cosh"):
        assert claims[key].status == "not checked" and "too few episodes" in claims[key].ours


def test_time_to_threshold_per_run_counts_the_runs_that_never_reach_it():
    # run r reaches F <= 0.25 at episode 3 + 2 r; run 3 never does
    t_dp = lambda r, e: 100 if (r < 3 and e >= 3 + 2 * r) else 0  # noqa: E731
    df = rows("NASh optimistic", 0, runs=4, episodes=12, t_dp=t_dp, pct=lambda r, e: 0)
    settings = report.Settings(thresholds=(0.25,), **MOVING_1)
    configs = report.configurations(df)
    fit = report.fitness(list(configs.values()), settings)
    assert list(fit.run_crossings("NASh optimistic", 0.25, "after_peak")) == [3.0, 5.0, 7.0, math.inf]
    training = report.training_table(configs, settings, fit).iloc[0]
    assert training["reach_runs_0.25"] == 3 and training["reach_median_0.25"] == 6.0
    assert training["reach_lo_0.25"] >= 3.0 and training["reach_hi_0.25"] == math.inf


def test_training_table_gives_runs_se_and_a_bootstrap_ci_of_each_mean():
    df = rows("DL zeros", 0, runs=8, episodes=10, t_dp=lambda r, e: 50.0 + r)
    r = report.training_table(report.configurations(df), report.Settings(smooth=3)).iloc[0]
    per_run = 50.0 + np.arange(8)
    assert r["runs"] == 8 and r["t_dp"] == pytest.approx(per_run.mean())
    assert r["t_dp_se"] == pytest.approx(per_run.std(ddof=1) / math.sqrt(8))
    assert r["t_dp_lo"] < per_run.mean() < r["t_dp_hi"]
    again = report.training_table(report.configurations(df), report.Settings(smooth=3)).iloc[0]
    assert (again["t_dp_lo"], again["t_dp_hi"]) == (r["t_dp_lo"], r["t_dp_hi"])  # seeded


@pytest.mark.parametrize("lo, hi, status", [(0.25, 0.28, "reproduced"), (0.10, 0.50, "undecided"),
                                            (0.30, 0.35, "contradicted"), (float("nan"), float("nan"), "undecided")])
def test_value_claims_hold_the_papers_value_against_the_ci(lo, hi, status):
    iv = stats.Interval(0.27, lo, hi, 5)
    claim = verdicts.value_claim("k", "text", iv, 0.266, 0.266 / 1.5, 0.266 * 1.5, report.RUNS, "ratio")
    assert claim.status == status


def test_report_writes_only_what_the_data_supports(tmp_path):
    df = pd.concat([rows("Fast source", 0, phase="test", runs=1), rows("Slow source", 1, phase="test", runs=1)])
    written = report.report(df, tmp_path, report.Settings(window=(1, 10)))
    assert set(written) == {"table2", "table2_per_row", "table2_runs", "table2_md", "summary", "claims"}
    assert not list(tmp_path.glob("fig*"))
    assert list(pd.read_csv(tmp_path / "table2.csv")["method"]) == ["Slow source", "Fast source"]


def test_report_draws_the_figures_of_the_methods_present(tmp_path):
    parts = [rows(m, j, runs=2, episodes=12, t_dp=lambda r, e: 10 + e + r) for j, m in
             enumerate(["DL pessimistic", "DL zeros", "CoSh pessimistic", "NASh optimistic",
                        "NASh optimistic (fast source)"])]
    written = report.report(pd.concat(parts), tmp_path, report.Settings(smooth=3))
    for name in ("fig2_dl", "fig3_transfer", "fig4_sources", "fig5_best"):
        assert (tmp_path / f"{name}.png").stat().st_size > 0 and (tmp_path / f"{name}.pdf").exists()
        assert name in written
    assert "table2" not in written  # no test rows
    summary = (tmp_path / "summary.md").read_text()
    assert "## Time to threshold" in summary and "| NASh optimistic |" in summary


def test_a_sweep_of_other_methods_gets_one_learning_curve(tmp_path):
    parts = [rows("RL-FLC", j, t_dp=lambda r, e, j=j: 10 + e + j) for j in range(8)]
    written = report.report(pd.concat(parts), tmp_path, report.Settings(smooth=3))
    assert "learning_curve" in written and (tmp_path / "learning_curve.png").stat().st_size > 0
    assert not list(tmp_path.glob("fig*"))


def test_without_figures_the_tables_are_still_written(tmp_path):
    parts = [rows("DL zeros", 0), rows("DL zeros", 0, phase="test", runs=1)]
    written = report.report(pd.concat(parts), tmp_path, report.Settings(window=(1, 10)), figures=False)
    assert set(written) == {"table2", "table2_per_row", "table2_runs", "table2_md", "summary", "claims"}
    assert not list(tmp_path.glob("*.png"))


def test_settings_come_from_the_sweeps_multirun_yaml(tmp_path):
    (tmp_path / "multirun.yaml").write_text(
        "store: ${hydra:runtime.cwd}/outputs/store\n"
        "fitness: {t_dp_max: 100.0, thresholds: [0.3, 0.4], smooth: 7}\n"
        "evaluate: {enabled: true, episodes: 10, window: [5, 10]}\n")
    s = report.Settings.for_sweep(tmp_path)
    assert (s.smooth, s.thresholds, s.window) == (7, (0.3, 0.4), (5, 10))
    assert report.Settings.for_sweep(tmp_path / "nowhere") == report.Settings()


def test_the_figures_import_seaborn_without_scipys_stats_and_cluster():
    """A job's worker draws its learning curve: seaborn comes without the 80 MB of scipy it takes for a
    KDE and clustermap, which no figure draws; scipy.stats imports as usual afterwards."""
    import subprocess
    import sys

    pytest.importorskip("scipy.stats")
    code = ("import sys, dribble.figures\n"
            "print(sorted(m for m in ('scipy.stats', 'scipy.cluster') if m in sys.modules))\n"
            "import scipy.stats\n"
            "print(scipy.stats.norm.cdf(0.0))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["[]", "0.5"]


# -- Table 2 over runs: every run tested, the best-of-5 procedure -------------------------------------
def _scored_runs(method, job, scores, test_t_dp, train_t_dp=None, test_pct=None, episodes=10):
    """A job whose run r has final-window reward sum ``scores[r]`` and test t_DP ``test_t_dp[r]`` (+ e % 3)."""
    n = len(scores)
    train = rows(method, job, runs=n, episodes=episodes, t_dp=train_t_dp)
    train["reward_x"] = train["run"].map(dict(enumerate(scores))).astype(float)
    test = rows(method, job, phase="test", runs=n, episodes=10, t_dp=lambda r, e: test_t_dp[r] + e % 3,
                pct=(lambda r, e: test_pct[r]) if test_pct is not None else None)
    return pd.concat([train, test])


def test_the_best_run_is_picked_by_the_reward_rule_and_its_test_rows_make_the_row():
    df = _scored_runs("DL zeros", 0, scores=[0.1, 0.9, 0.9, 0.3], test_t_dp=[10.0, 20.0, 30.0, 40.0])
    c = report.configurations(df)["DL zeros"]
    assert c.best_run == 1  # the highest reward sum, the lowest run of equal ones (as a job's max())
    assert set(c.best_test["run"]) == {1} and set(c.test["run"]) == {0, 1, 2, 3}
    row = report.table2({"DL zeros": c}, (1, 10)).iloc[0]
    assert row["t_dp_s"] == pytest.approx(20.0 + np.mean(np.arange(1, 11) % 3))


def test_best_of_5_is_the_best_of_each_random_group_of_5_runs():
    # The reward rule ranks the 7 runs as their test values do: a group's best is its highest run, so the
    # procedure gives run 6 in C(6,4)/C(7,5) = 15/21 of the groups, run 5 in 5/21, run 4 in 1/21, never a lower one.
    values = pd.DataFrame({"t_dp": np.arange(7.0) * 10, "pct_t_fs": np.arange(7.0), "score": np.arange(7.0)})
    dist = report.best_of_k(values)
    assert len(dist) == report.GROUPS
    assert set(dist["run"]) == {4, 5, 6} and dist["t_dp"].min() == 40.0 and dist["t_dp"].max() == 60.0
    share = dist["run"].value_counts(normalize=True)
    assert share[6] == pytest.approx(15 / 21, abs=0.035) and share[5] == pytest.approx(5 / 21, abs=0.03)
    # ranked the other way, each group's best is its lowest run: at most run 2
    reverse = report.best_of_k(values.assign(score=-values["score"]))
    assert set(reverse["run"]) == {0, 1, 2}
    # each group is 5 different runs, and its best is the best of those 5
    groups = report.best_of_groups(7)
    assert groups.shape == (report.GROUPS, 5) and all(len(set(g)) == 5 for g in groups)
    # with N <= 5 there is one group, every run: the best-of-N row itself
    few = report.best_of_k(values.iloc[:5].assign(score=[0.0, 3.0, 1.0, 3.0, 2.0]))
    assert list(few["run"]) == [1]
    untested = report.best_of_k(values.assign(t_dp=[np.nan] * 6 + [60.0]))  # evaluate.runs=best: the best alone
    assert untested["t_dp"].isna().any() and not untested["t_dp"].isna().all()


def test_table2_runs_gives_each_row_best_of_n_all_runs_and_the_best_of_5_distribution():
    # 8 runs; the reward rule picks run 7, an outlier (100 s); the other runs test at 50..56 s
    test_t_dp = [50.0, 51.0, 52.0, 53.0, 54.0, 55.0, 56.0, 100.0]
    df = _scored_runs("DL zeros", 0, scores=[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 5.0], test_t_dp=test_t_dp)
    configs = report.configurations(df)
    runs = report.table2_runs(configs, (1, 10))
    r = runs[(runs["table"] == "test") & (runs["measure"] == "t_dp")].iloc[0]
    shift = np.mean(np.arange(1, 11) % 3)
    assert r["best_run"] == 7 and r["best_of_n"] == pytest.approx(100.0 + shift) and r["paper"] == 58.08
    per_run = np.array(test_t_dp) + shift
    assert (r["runs"], r["tested"]) == (8, 8)
    assert r["all_runs_mean"] == pytest.approx(per_run.mean())
    assert r["all_runs_se"] == pytest.approx(per_run.std(ddof=1) / np.sqrt(8))
    iv = stats.bootstrap(per_run)
    assert (r["all_runs_lo"], r["all_runs_hi"]) == pytest.approx((iv.lo, iv.hi))
    # a group of 5 of 8 holds run 7 with probability 5/8: the best of 5 is then the outlier, else run 6 or lower
    assert r["best_of_5_groups"] == report.GROUPS and r["best_of_5_median"] == pytest.approx(100.0 + shift)
    assert r["best_of_5_hi"] == pytest.approx(100.0 + shift) and r["best_of_5_lo"] < 57.0
    # 58.08 s lies above every group whose best is not run 7 (3/8 of them) and below the rest
    assert r["paper_percentile"] == pytest.approx(100 * 3 / 8, abs=3.5)


def test_table2_md_shows_the_paper_best_of_n_all_runs_and_best_of_5(tmp_path):
    df = _scored_runs("DL zeros", 0, scores=list(np.linspace(0, 1, 8)), test_t_dp=list(np.linspace(50, 60, 8)))
    report.report(df, tmp_path, report.Settings(window=(1, 10)), figures=False)
    md = (tmp_path / "table2.md").read_text()
    header = ("| Method | protocol | N runs (with a row) | paper | best of N | all runs: mean ± SE [95 % CI] | "
              "best of 5: median [95 %] | paper's percentile in best of 5 |")
    assert md.count(header) == 4  # t_DP and %t_FS, in the per-row table and the uniform one
    line = next(x for x in md.splitlines() if x.startswith("| DL zeros | test 1..10 | 8 (8) | 58.08 |"))
    assert line.count("[") == 2 and "n/a" not in line
    runs = pd.read_csv(tmp_path / "table2_runs.csv")
    assert set(runs["table"]) == {"per_row", "test"} and set(runs["measure"]) == {"t_dp", "pct_t_fs"}
    assert list(pd.read_csv(tmp_path / "table2.csv").columns) == [*reference.TABLE2_COLUMNS, "protocol"]


def test_the_learning_rows_best_of_5_uses_each_groups_best_run_learning_window():
    # CoSh's per-row row is its best run's final training window: run r's is 40 + r s, its score r
    train_t_dp = lambda r, e: 40.0 + r  # noqa: E731
    df = _scored_runs("CoSh pessimistic", 0, scores=list(range(7)), test_t_dp=[99.0] * 7,
                      train_t_dp=train_t_dp).assign(table2_row="learning")
    runs = report.table2_runs(report.configurations(df), (1, 10))
    learning = runs[(runs["table"] == "per_row") & (runs["measure"] == "t_dp")].iloc[0]
    assert learning["protocol"] == "learning 7..10" and learning["best_of_n"] == 46.0
    assert learning["best_of_5_lo"] >= 44.0 and learning["best_of_5_hi"] == 46.0 and learning["all_runs_mean"] == 43.0
    test = runs[(runs["table"] == "test") & (runs["measure"] == "t_dp")].iloc[0]
    assert test["best_of_5_median"] == pytest.approx(99.0 + np.mean(np.arange(1, 11) % 3))


def test_a_table2_claim_the_best_of_5_procedure_decides_otherwise_than_the_best_of_n_row():
    # DL's reward rule picks an outlier of its 20 runs (100 s); its other runs test at 55..65 s. NASh tests at
    # 48 s. The best-of-N rows: NASh 52 % shorter, far from the paper's 18 % (contradicted by the episodes). The
    # best of 5 holds the outlier in a quarter of the groups; in the rest NASh is 13-26 % shorter: the paper's
    # 18 % is inside the central 95 % of the procedure's distribution, which reproduces it.
    rng = np.random.default_rng(3)
    dl_scores = list(rng.random(20))
    dl_scores[11] = 5.0
    dl_t_dp = list(np.linspace(55.0, 65.0, 20))
    dl_t_dp[11] = 100.0
    df = pd.concat([_scored_runs("DL zeros", 0, dl_scores, dl_t_dp),
                    _scored_runs("NASh optimistic", 1, list(rng.random(20)), [48.0] * 20)])
    configs = report.configurations(df)
    settings = report.Settings(window=(1, 10))
    table = report.table2(configs, settings.window, per_row=True)
    claim = next(c for c in report.claims(configs, table, pd.DataFrame(), settings)
                 if c.key == "nash_shorter_than_dl")
    assert claim.status == "reproduced" and claim.unit == report.RUNS and claim.n == 20
    assert "best of 5 median" in claim.ci and "(paper 18.0" in claim.ci
    # with 5 runs a method has one group, the best-of-N row itself: its test episodes decide, as before
    five = pd.concat([_scored_runs("DL zeros", 0, [0.1, 0.2, 0.3, 0.4, 5.0], [55.0, 58.0, 61.0, 64.0, 100.0]),
                      _scored_runs("NASh optimistic", 1, list(rng.random(5)), [48.0] * 5)])
    configs = report.configurations(five)
    table = report.table2(configs, settings.window, per_row=True)
    claim = next(c for c in report.claims(configs, table, pd.DataFrame(), settings)
                 if c.key == "nash_shorter_than_dl")
    assert claim.status == "contradicted" and claim.unit == report.EPISODES and claim.n == 10
    assert table.set_index("method").loc["DL zeros", "t_dp_s"] == pytest.approx(100.0 + np.mean(np.arange(1, 11) % 3))


def test_source_claims_read_one_tests_episodes_when_several_runs_of_a_source_are_tested():
    # a fixed controller's runs are the same controller: its claims keep the test episodes of its first run
    parts = [rows("Fast source", 0, phase="test", runs=3, t_dp=lambda r, e: 41 + 30 * r, pct=lambda r, e: 90),
             rows("Best source", 1, phase="test", runs=3, t_dp=lambda r, e: 70, pct=lambda r, e: 7),
             rows("Slow source", 2, phase="test", runs=3, t_dp=lambda r, e: 93, pct=lambda r, e: 0.5)]
    configs = report.configurations(pd.concat(parts))
    assert configs["Fast source"].best_run == 0 and len(configs["Fast source"].best_test) == 10
    settings = report.Settings(window=(1, 10))
    table = report.table2(configs, settings.window)
    assert table.set_index("method").loc["Fast source", "t_dp_s"] == 41.0  # run 0's, not the mean of 41, 71, 101
    claims = {c.key: c for c in report.claims(configs, table, report.training_table(configs, settings), settings)}
    assert claims["sources_fast"].status == "reproduced" and claims["sources_fast"].n == 10
