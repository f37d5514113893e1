"""Cross-simulator evaluation: the same stored policies tested on several simulators, side by side."""
from __future__ import annotations

from pathlib import Path

import pandas as pd


def sim2sim_table(episodes: pd.DataFrame, window: tuple[int, int]) -> pd.DataFrame:
    """Mean and SD of t_DP and %t_FS over the test window, one row per (method, test simulator)."""
    test = episodes[(episodes["phase"] == "test") & episodes["episode"].between(*window)]
    if test.empty or test["simulator"].nunique() < 2:
        return pd.DataFrame()
    g = test.groupby(["method", "simulator"], observed=True, sort=False)
    out = g.agg(t_dp_s=("t_dp", "mean"), t_dp_sd=("t_dp", "std"), pct_t_fs=("pct_t_fs", "mean"),
                pct_t_fs_sd=("pct_t_fs", "std"), goal=("termination", lambda t: float((t.astype(str) == "goal").mean())),
                trained_on=("trained_on", "first"))
    return out.reset_index()


def sim2sim_markdown(table: pd.DataFrame, window: tuple[int, int]) -> str:
    sims = list(dict.fromkeys(table["simulator"]))
    head = ["Method", *(f"t_DP (s) {s}" for s in sims), *(f"%t_FS {s}" for s in sims), *(f"goal {s}" for s in sims)]
    lines = [f"# Cross-simulator evaluation (test episodes {window[0]}..{window[1]}; trained on "
             f"{', '.join(sorted(set(table['trained_on'])))})", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for method, rows in table.groupby("method", sort=False):
        by = rows.set_index("simulator")
        cell = lambda s, m, sd: f"{by.at[s, m]:.2f} ± {by.at[s, sd]:.2f}" if s in by.index else "-"  # noqa: E731
        cells = [cell(s, "t_dp_s", "t_dp_sd") for s in sims] + [cell(s, "pct_t_fs", "pct_t_fs_sd") for s in sims]
        cells += [f"{by.at[s, 'goal']:.0%}" if s in by.index else "-" for s in sims]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sim2sim_figure(table: pd.DataFrame, path: Path) -> None:
    import matplotlib.pyplot as plt

    from .figures import save, sns

    sns.set_theme(style="whitegrid", context="notebook")
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for ax, col, sd, label in ((axes[0], "t_dp_s", "t_dp_sd", "t_DP (s)"), (axes[1], "pct_t_fs", "pct_t_fs_sd", "%t_FS")):
        sns.barplot(data=table, x="method", y=col, hue="simulator", ax=ax, legend=ax is axes[0])
        ax.set_ylabel(label)
        ax.set_xlabel("")
        ax.tick_params(axis="x", rotation=30)
        for lab in ax.get_xticklabels():
            lab.set_ha("right")
    fig.suptitle("The same policies tested on each simulator (mean over the test window)")
    save(fig, path, pdf=True)
