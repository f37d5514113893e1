"""The paper's figures 2-5 from a sweep's configurations, each drawn when the sweep holds what it
shows, and one learning curve of the configurations none of them shows."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from .. import reference
from .configuration import SOURCE_ORDER, Configuration, compared, identical_runs, learned
from .fitness import Fitness
from .settings import Settings

Q_COLORS = {"pessimistic": "tab:red", "zeros": "tab:blue", "optimistic": "tab:green"}
SOURCE_COLORS = {"best": "tab:blue", "fast": "tab:orange", "slow": "tab:purple"}
FAMILY_COLORS = {"DL": "tab:blue", "CoSh": "tab:orange", "NASh": "tab:green"}


def _colors(found: list[Configuration], key: str, palette: dict[str, str]) -> dict[str, str]:
    """A fixed colour per initialization (or source, or method) when each occurs once, so that
    figures read alike; with repeats, the default palette tells the configurations apart."""
    keys = [getattr(c, key) for c in found]
    if len(set(keys)) < len(keys):
        return {}
    return {c.label: palette[k] for c, k in zip(found, keys) if k in palette}


class Trains(Mapping):
    """{series label: training rows} of configurations, each read when a figure draws it (a configuration's
    rows at a time: :mod:`.rows`)."""

    def __init__(self, configs: dict[str, Configuration]):
        self._configs = configs

    def __getitem__(self, label: str) -> pd.DataFrame:
        return self._configs[label].train

    def __iter__(self):
        return iter(self._configs)

    def __len__(self) -> int:
        return len(self._configs)


def draw_figures(configs: dict[str, Configuration], out_dir: Path, settings: Settings,
                 fit: Fitness | None = None) -> tuple[list[Path], set]:
    """The paper's figures the sweep supports; returns them and the labels of the configurations drawn.
    ``fit``: the global fitness of the sweep's configurations (Figure 5's F panel)."""
    from .. import figures

    out, drawn, look = [], set(), settings.look
    identical = "identical runs for every Q initialization"
    ran = settings.experiment + ": " if settings.experiment else ""  # the figures name the experiment that ran

    dl = learned(configs, "DL")
    if dl:
        name = "Decentralized learners (DL)"
        note = identical if identical_runs(dl) else None
        out.append(figures.curves([(name, Trains({c.label: c for c in dl}))], ["t_dp", "pct_t_fs"],
                                  out_dir / "fig2_dl.png", f"{ran}Figure 2: learning evolution of the decentralized learners",
                                  look, _colors(dl, "q_init", Q_COLORS), notes={name: note}))
        drawn |= {c.label for c in dl}

    panels, colors, notes, shown = [], {}, {}, []
    for family, name in (("CoSh", "Control Sharing (CoSh)"), ("NASh", "Nearby Action Sharing (NASh)")):
        found = learned(configs, family)
        if found:
            shown.append(family)
            panels.append((name, Trains({c.label: c for c in found})))
            colors.update(_colors(found, "q_init", Q_COLORS))
            if identical_runs(found):
                notes[name] = identical
            drawn |= {c.label for c in found}
    if panels:
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig3_transfer.png",
                                  f"{ran}Figure 3: learning evolution of {' and '.join(shown)} (best source)", look, colors,
                                  notes=notes))

    panels, colors, shown = [], {}, []
    for family in ("CoSh", "NASh"):
        by_q: dict[str, list[Configuration]] = {}
        for c in learned(configs, family, source=None):
            by_q.setdefault(c.q_init, []).append(c)
        for q, group in by_q.items():
            sources = [c.source for c in group]
            if len(set(sources)) < 2:
                continue
            group.sort(key=lambda c: SOURCE_ORDER.index(c.source) if c.source in SOURCE_ORDER else 9)
            unique = len(set(sources)) == len(sources)
            names = {c.label: f"{c.source} source" if unique else c.label for c in group}
            panels.append((f"{family} {q}", Trains({names[c.label]: c for c in group})))
            shown.append(family)
            if unique:
                colors.update({names[c.label]: SOURCE_COLORS[c.source] for c in group if c.source in SOURCE_COLORS})
            drawn |= {c.label for c in group}
    if panels:
        families = " and ".join(dict.fromkeys(shown))
        out.append(figures.curves(panels, ["t_dp", "pct_t_fs"], out_dir / "fig4_sources.png",
                                  f"{ran}Figure 4: {families} transferring from sources of different quality", look, colors))

    picks = compared(configs)
    if len(picks) >= 2 and fit is not None:  # a comparison of methods
        t = reference.CLAIMS["threshold"]
        hlines = {"fitness": [(t, f"threshold F = {t:g}")]}
        f = {"curves": {c.label: fit.mean[c.label] for c in picks},
             "crossings": {c.label: fit.crossing(c.label, t, settings.crossing) for c in picks}, "threshold": t}
        out.append(figures.grid(Trains({c.label: c for c in picks}), ["reward_x", "reward_y", "reward_theta", "fitness"],
                                out_dir / "fig5_best.png",
                                f"{ran}Figure 5: the best setting of each method (mean reward per agent; global fitness F "
                                f"of the smoothed mean curves, t_max = {fit.t_max:.1f} s, each method's first episode "
                                f"at or after its highest F with F <= {t:g} marked)" if settings.crossing == "after_peak"
                                else f"{ran}Figure 5: the best setting of each method (mean reward per agent; global "
                                f"fitness F, t_max = {fit.t_max:.1f} s, each method's first episode with F <= {t:g} marked)",
                                look, _colors(picks, "family", FAMILY_COLORS), hlines, fitness=f))
        drawn |= {c.label for c in picks}
    return out, drawn


def draw(configs: dict[str, Configuration], out_dir: Path, settings: Settings,
         fit: Fitness | None = None) -> dict[str, Path]:
    """The paper's figures, plus one learning curve of everything when some configuration is in none."""
    from ..figures import learning_curve

    paths, drawn = draw_figures(configs, out_dir, settings, fit)
    written = {path.stem: path for path in paths}
    rest = [c.train.assign(method=c.label) for c in configs.values() if c.trained and c.label not in drawn]
    if rest:
        # Configurations none of the paper's figures shows (other learners, simulators), and only those:
        # a figure of every curve of a 17-job sweep cannot be read.
        title = f"{settings.experiment or out_dir.name}: configurations outside figures 2-5"
        learning_curve(pd.concat(rest), out_dir / "learning_curve.png", title=title, look=settings.look)
        written["learning_curve"] = out_dir / "learning_curve.png"
    return written
