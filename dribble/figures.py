"""Figures (seaborn): a job's learning curve, and the paper's figures 2-5 from a sweep's table.

Every curve is a trailing moving average within each run; the line is the mean over runs and
the band (``band``) either the 95 % bootstrap CI of that mean (``"ci"``, the default: it shows
whether two mean curves differ) or one SD over runs (``"sd"``: how far single runs spread); each
figure says which in its title. Which configurations go into which figure is decided by
:mod:`dribble.report`; the functions here only draw what they are given.
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def _import_seaborn():
    """seaborn without scipy's ``stats`` and ``cluster`` when they are not imported yet: seaborn takes
    them, if installed, only for its KDE (it falls back on its own copy) and ``clustermap``, which no
    figure here draws, and they weigh about 80 MB in every worker that draws a job's learning curve."""
    if "seaborn" in sys.modules:
        return sys.modules["seaborn"]
    spared = [m for m in ("scipy.stats", "scipy.cluster") if m not in sys.modules]
    sys.modules.update(dict.fromkeys(spared))  # None: an import of it raises ImportError
    try:
        import seaborn
    finally:
        for m in spared:
            del sys.modules[m]
    return seaborn


sns = _import_seaborn()

from . import stats  # noqa: E402

AXIS_LABELS = {
    "t_dp": "t_DP (s), episode length",
    "pct_t_fs": "%t_FS: % of steps out of\nthe dribbling zone (lower: better)",
    "reward_x": "mean reward, Agent_x",
    "reward_y": "mean reward, Agent_y",
    "reward_theta": "mean reward, Agent_θ",
    "fitness": "global fitness F",
}
BANDS = ("ci", "sd")
FIGURE_RESAMPLES = 500  # bootstrap resamples of the runs per band (enough for a drawn band; keeps figures fast)
# The band is cut at what a measure can take.
LIMITS = {"t_dp": (0.0, None), "pct_t_fs": (0.0, 100.0)}
# Overlapping lines (identical runs) stay visible when each series has its own dash pattern.
LINE_STYLES = ("-", "--", ":", "-.")


def smoothed(df: pd.DataFrame, columns, window: int, by=("method", "run")) -> pd.DataFrame:
    """Moving average over episodes within each (method, run)."""
    df = df.sort_values([*by, "episode"]).copy()
    for c in columns:
        df[c] = df.groupby(list(by), observed=True)[c].transform(lambda s: s.rolling(window, min_periods=1).mean())
    return df


def band(train: pd.DataFrame, column: str, window: int, kind: str = "ci") -> pd.DataFrame:
    """Per episode: the mean over runs of the runs' moving averages, and the band around it
    (``lo``, ``hi``): the 95 % percentile-bootstrap CI of that mean over runs (``"ci"``,
    :data:`FIGURE_RESAMPLES` resamples of whole runs, seeded) or mean +- one SD over runs (``"sd"``)."""
    if kind not in BANDS:
        raise ValueError(f"band={kind!r}: expected one of {BANDS}")
    per_run = train.pivot_table(index="episode", columns="run", values=column, aggfunc="mean").sort_index()
    per_run = per_run.rolling(window, min_periods=1).mean()
    mean = per_run.mean(axis=1)
    if kind == "sd":
        sd = per_run.std(axis=1, ddof=1).fillna(0.0)
        lo, hi = mean - sd, mean + sd
    else:
        lo, hi = stats.bootstrap_means(per_run.to_numpy().T, resamples=FIGURE_RESAMPLES)
    return pd.DataFrame({"mean": mean, "lo": np.asarray(lo), "hi": np.asarray(hi)}, index=per_run.index)


def band_caption(kind: str) -> str:
    return "band = 95 % bootstrap CI of the mean over runs" if kind == "ci" else "band = ± 1 SD over runs"


# Which way is better is not obvious for t_DP: an episode that loses the ball early is short.
T_DP_NOTE = ("t_DP is the time an episode lasts: it rises while a learner that starts from scratch stops "
             "losing the ball early, and falls once the goal is reached faster.")


def runs_caption(series) -> str:
    """"5 runs each" (or "2-5 runs each"): how many runs every mean curve averages."""
    counts = sorted({int(g["run"].nunique()) for g in series if len(g)})
    if not counts:
        return ""
    n = f"{counts[0]}" if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"
    return f"{n} run{'s' if counts[-1] > 1 else ''} each; "


def caption(series, window: int, kind: str) -> str:
    return f"({window}-episode moving average of {runs_caption(series)}{band_caption(kind)})"


def note_t_dp(fig, columns) -> None:
    if "t_dp" in columns:
        fig.text(0.5, -0.01, fit(T_DP_NOTE, fig, 8), ha="center", va="top", fontsize=8, color="0.35")


def fit(text: str, fig, fontsize: float) -> str:
    """``text`` wrapped, line by line, to the figure's width (about 1.6 characters per point of font per inch)."""
    import textwrap

    width = max(30, int(fig.get_figwidth() * 120 / fontsize))
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def draw_series(ax, train: pd.DataFrame, column: str, window: int, label: str, color, style: str = "-",
                kind: str = "ci") -> None:
    b = band(train, column, window, kind)
    lo, hi = LIMITS.get(column, (None, None))
    ax.plot(b.index, b["mean"], color=color, linestyle=style, linewidth=1.6, label=label)
    ax.fill_between(b.index, b["lo"].clip(lo, hi), b["hi"].clip(lo, hi), color=color, alpha=0.15, linewidth=0)


def curves(
    panels: list[tuple[str, dict[str, pd.DataFrame]]],
    columns: list[str],
    path: Path,
    title: str,
    window: int,
    colors: dict[str, object] | None = None,
    hlines: dict[str, list[tuple[float, str]]] | None = None,
    notes: dict[str, str] | None = None,
    band: str = "ci",
) -> Path:
    """A grid of learning curves: one row per measure in ``columns``, one column per panel.

    ``panels`` is [(panel title, {series label: training rows})]; ``hlines`` draws labelled
    reference lines on a measure's axes; ``notes`` writes a remark under a panel's title.
    """
    sns.set_theme(style="whitegrid", context="notebook")
    rows, cols = len(columns), len(panels)
    fig, axes = plt.subplots(rows, cols, figsize=(5.6 * cols + 0.4, 3.1 * rows + 0.9), squeeze=False,
                             sharex=True, sharey="row", constrained_layout=True)
    palette = sns.color_palette("tab10")
    for j, (panel, series) in enumerate(panels):
        for i, column in enumerate(columns):
            ax = axes[i][j]
            for n, (label, train) in enumerate(series.items()):
                color = (colors or {}).get(label, palette[n % len(palette)])
                draw_series(ax, train, column, window, label, color, LINE_STYLES[n % len(LINE_STYLES)], band)
            _reference_lines(ax, (hlines or {}).get(column, []))
            if j == 0:
                ax.set_ylabel(AXIS_LABELS.get(column, column))
            if i == rows - 1:
                ax.set_xlabel("episode")
            if i == 0:
                note = (notes or {}).get(panel)
                ax.set_title(panel + (f"\n{note}" if note else ""), fontsize=11)
        axes[0][j].legend(loc="best", fontsize=8, framealpha=0.85)
    fig.suptitle(fit(f"{title}\n{caption([t for _, sr in panels for t in sr.values()], window, band)}", fig, 12),
                 fontsize=12)
    note_t_dp(fig, columns)
    return save(fig, path, pdf=True)


def grid(
    series: dict[str, pd.DataFrame],
    columns: list[str],
    path: Path,
    title: str,
    window: int,
    colors: dict[str, object] | None = None,
    hlines: dict[str, list[tuple[float, str]]] | None = None,
    ncols: int = 2,
    band: str = "ci",
) -> Path:
    """One axes per measure in ``columns`` (``ncols`` to a row), every series on each."""
    sns.set_theme(style="whitegrid", context="notebook")
    nrows = -(-len(columns) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.6 * ncols + 0.4, 3.2 * nrows + 0.9), squeeze=False,
                             sharex=True, constrained_layout=True)
    palette = sns.color_palette("tab10")
    flat = [ax for row in axes for ax in row]
    for ax, column in zip(flat, columns):
        for n, (label, train) in enumerate(series.items()):
            color = (colors or {}).get(label, palette[n % len(palette)])
            draw_series(ax, train, column, window, label, color, LINE_STYLES[n % len(LINE_STYLES)], band)
        _reference_lines(ax, (hlines or {}).get(column, []))
        ax.set_ylabel(AXIS_LABELS.get(column, column))
        ax.set_xlabel("episode")
        ax.xaxis.set_tick_params(labelbottom=True)
    for ax in flat[len(columns):]:
        ax.set_visible(False)
    flat[0].legend(loc="best", fontsize=8, framealpha=0.85)
    fig.suptitle(fit(f"{title}\n{caption(series.values(), window, band)}", fig, 12), fontsize=12)
    note_t_dp(fig, columns)
    return save(fig, path, pdf=True)


def _reference_lines(ax, lines: list[tuple[float, str]]) -> None:
    for value, text in lines:
        ax.axhline(value, color="0.35", linewidth=0.9, linestyle=(0, (4, 3)))
        # Under the line: the curves approach a threshold from above.
        ax.annotate(text, (1.0, value), xycoords=("axes fraction", "data"), xytext=(-4, -3),
                    textcoords="offset points", ha="right", va="top", fontsize=8, color="0.3")


def learning_curve(episodes: pd.DataFrame, path: Path, title: str = "", window: int = 50, band: str = "ci") -> None:
    """t_DP and %t_FS against episode (moving average), a band over runs."""
    train = episodes[episodes["phase"] == "train"]
    if train.empty:
        return
    series = {m: g for m, g in train.groupby("method", sort=False)}
    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    palette = sns.color_palette("tab10" if len(series) <= 10 else "husl", len(series))
    for ax, col in zip(axes, ("t_dp", "pct_t_fs")):
        for n, (label, g) in enumerate(series.items()):
            draw_series(ax, g, col, window, label, palette[n], kind=band)
        ax.set_ylabel(AXIS_LABELS[col])
        ax.set_xlabel("episode")
    if len(series) <= 6:
        axes[0].legend(fontsize=8)
    else:  # many series: a legend beside the curves would hide them
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(series)), fontsize=8)
        fig.set_figheight(4 + 0.22 * -(-len(series) // 4))
    fig.suptitle(fit(f"{title}: learning curve {caption(series.values(), window, band)}", fig, 12))
    note_t_dp(fig, ("t_dp",))
    save(fig, path)


def save(fig, path: Path, pdf: bool = False) -> Path:
    """Write the figure (and its PDF) atomically, like the tables: a full disk leaves no truncated figure."""
    import io

    from .results import atomic_write_bytes

    path = Path(path)
    try:
        for target, kwargs in [(path, {"dpi": 120})] + ([(path.with_suffix(".pdf"), {})] if pdf else []):
            buf = io.BytesIO()
            fig.savefig(buf, format=target.suffix.lstrip("."), bbox_inches="tight", **kwargs)  # notes outside the axes
            atomic_write_bytes(target, buf.getvalue())
    finally:
        plt.close(fig)
    return path

