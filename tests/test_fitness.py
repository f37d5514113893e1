"""The global fitness F and its time to threshold as the authors computed Figure 5 (MODEL.md,
Fitness and figures): t_max over the curves compared, the first episode at or after the peak."""
from __future__ import annotations

import numpy as np
import pytest

import dribble
from dribble import thresholds as th


def rising_then_falling(n=400, low_until=20, peak=80, cross=200):
    """t_DP and %t_FS curves whose F starts low (long, source-driven episodes), rises to a peak and
    then falls: F = 0.5 (1 - t / t_max) with no faults and t between 20 and 100."""
    e = np.arange(1, n + 1)
    t = np.where(e <= low_until, 100.0, np.interp(e, [low_until, peak, cross, n], [100.0, 20.0, 76.0, 90.0]))
    return t, np.zeros(n)


def test_after_peak_skips_the_low_start_that_first_counts():
    t, pct = rising_then_falling()
    f = th.fitness(t, pct, 100.0)
    assert f[0] == 0.0  # below any threshold at episode 1
    first = dribble.time_to_threshold({"m": (t, pct)}, 0.12, crossing="first")["m"]
    after = dribble.time_to_threshold({"m": (t, pct)}, 0.12)["m"]
    assert first == 1
    peak = int(np.argmax(f)) + 1
    expected = peak + int(np.argmax(f[peak - 1:] <= 0.12))
    assert after == expected and after > peak and f[after - 1] <= 0.12 < f[after - 2]


def test_t_max_is_the_largest_t_over_the_curves_compared():
    t, pct = rising_then_falling()
    slow = (t * 1.2, pct)  # its largest t sets t_max for both
    both = dribble.time_to_threshold({"a": (t, pct), "b": slow}, 0.2)
    alone = dribble.time_to_threshold({"a": (t, pct)}, 0.2, t_max=1.2 * t.max())
    assert both["a"] == alone["a"]
    assert dribble.time_to_threshold({"a": (t, pct)}, 0.2)["a"] < both["a"]  # its own, smaller t_max: earlier
    # F sees t / t_max only: any unit of time gives the same episodes
    assert dribble.time_to_threshold({"a": (t / 1.5, pct), "b": (slow[0] / 1.5, pct)}, 0.2) == both


def test_never_reaching_is_none_and_the_rules_are_checked():
    t, pct = rising_then_falling()
    assert dribble.time_to_threshold({"m": (t, pct)}, -1.0) == {"m": None}
    with pytest.raises(ValueError, match="crossing"):
        dribble.time_to_threshold({"m": (t, pct)}, crossing="last")
    with pytest.raises(ValueError, match="t_max"):
        dribble.time_to_threshold({"m": (t, pct)}, t_max="largest")
    with pytest.raises(ValueError, match="curves\\['m'\\]"):
        dribble.time_to_threshold({"m": (t, pct[:-1])})


def test_smooth_applies_the_authors_smoother_first():
    from dribble.smoothing import rloess

    rng = np.random.default_rng(0)
    t, pct = rising_then_falling(n=2000, low_until=100, peak=400, cross=1000)
    noisy = (t + rng.normal(0, 8, t.shape), np.clip(pct + rng.normal(0, 2, t.shape), 0, None))
    smoothed = (rloess(noisy[0]), rloess(noisy[1]))
    assert (dribble.time_to_threshold({"m": noisy}, 0.12, smooth=True)
            == dribble.time_to_threshold({"m": smoothed}, 0.12))


def test_crossings_of_many_curves_at_once():
    f = np.array([[0.1, 0.5, 0.3, 0.1], [0.6, 0.5, 0.4, 0.3], [0.0, 0.0, 0.0, 0.0]])
    assert list(th.crossings(f, 0.2)) == [4.0, np.inf, 1.0]  # a flat curve peaks at its first episode
    assert list(th.crossings(f, 0.2, "first")) == [1.0, np.inf, 1.0]


def test_episodes_without_a_value_neither_peak_nor_cross():
    # a moving average's first, incomplete windows are NaN: not a crossing at episode 1, not the peak
    f = np.array([[np.nan, np.nan, 0.5, 0.3, 0.1]])
    assert list(th.crossings(f, 0.2, "first")) == [5.0]
    assert list(th.crossings(f, 0.2, "after_peak")) == [5.0]
    from dribble.report import Fitness  # as the report reads a moving-average curve

    assert Fitness(100.0, {"m": f[0]}).crossing("m", 0.2, "first") == 5


def _runs_table(runs=4, episodes=6, seed=0):
    rng = np.random.default_rng(seed)
    import pandas as pd

    return pd.DataFrame({"run": np.repeat(np.arange(runs), episodes),
                         "episode": np.tile(np.arange(1, episodes + 1), runs), "t_dp": rng.random(runs * episodes) * 100})


def _pivot(train, index, columns):
    return train.pivot(index=index, columns=columns, values="t_dp").sort_index().sort_index(axis=1)


def test_curves_of_a_complete_grid_are_the_pivots_frames_values_and_layout():
    train = _runs_table()
    assert th.grid(train) is not None
    for got, want in ((th.run_curves(train, "t_dp"), _pivot(train, "run", "episode")),
                      (th.episode_curves(train, "t_dp"), _pivot(train, "episode", "run"))):
        a, b = got.to_numpy(), want.to_numpy()
        assert got.index.equals(want.index) and got.columns.equals(want.columns)
        assert (got.index.name, got.columns.name) == (want.index.name, want.columns.name)
        assert a.tobytes() == b.tobytes() and a.flags.c_contiguous == b.flags.c_contiguous
        # the reductions the report and figures make read the same bits
        assert got.mean(axis=0).to_numpy().tobytes() == want.mean(axis=0).to_numpy().tobytes()
        assert np.nanstd(a.T, axis=0, ddof=1).tobytes() == np.nanstd(b.T, axis=0, ddof=1).tobytes()


def test_curves_of_rows_out_of_order_or_incomplete_are_pivoted():
    train = _runs_table()
    shuffled = train.sample(frac=1.0, random_state=1)
    assert th.grid(shuffled) is None
    assert th.run_curves(shuffled, "t_dp").equals(_pivot(train, "run", "episode"))
    missing = train.drop(index=[7])  # run 1, episode 2
    assert th.grid(missing) is None
    curves = th.run_curves(missing, "t_dp")
    assert curves.shape == (4, 6) and np.isnan(curves.loc[1, 2]) and np.isfinite(curves.drop(index=1)).all().all()
    skipped_run = train[train["run"] != 2].assign(run=lambda d: d["run"].replace({3: 5}))
    assert th.grid(skipped_run) is not None and list(th.run_curves(skipped_run, "t_dp").index) == [0, 1, 5]


def test_run_crossings_of_a_threshold_not_computed_name_it():
    from dribble.report.fitness import Fitness

    fit = Fitness(100.0, {"m": np.zeros(3)}, {"m": {(0.12, "after_peak"): np.array([2.0, np.inf])}})
    assert list(fit.run_crossings("m", 0.12, "after_peak")) == [2.0, np.inf]
    with pytest.raises(ValueError, match=r"threshold=0\.3.*not computed.*0\.12"):
        fit.run_crossings("m", 0.3, "after_peak")


def test_identical_runs_are_found_by_their_digest_in_any_row_order():
    from types import SimpleNamespace

    from dribble.report.configuration import identical_runs

    def config(train):
        return SimpleNamespace(runs_digest=th.runs_digest(train))

    base = _runs_table().assign(pct_t_fs=1.0, reward_x=0.5, reward_y=0.25, reward_theta=0.0)
    same = base.sample(frac=1.0, random_state=2)
    changed = base.copy()
    changed.loc[5, "reward_y"] = np.nextafter(0.25, 1.0)
    with_nan = base.copy()
    with_nan.loc[3, "t_dp"] = np.nan
    assert identical_runs([config(base), config(same)])
    assert th.curves_identical([base, same])
    assert not identical_runs([config(base), config(changed)]) and not th.curves_identical([base, changed])
    assert not identical_runs([config(base)]), "one configuration is not identical runs"
    assert not identical_runs([config(with_nan), config(with_nan.copy())])
    assert not th.curves_identical([with_nan, with_nan])
    assert not identical_runs([config(base), config(base.iloc[:-6])])  # a run fewer
