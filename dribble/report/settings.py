"""What the report reads from a sweep's config; its defaults are the config's (``dribble.schema``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..schema import EvaluateConfig, FitnessConfig, ReportConfig


@dataclass
class Settings:
    """What the report reads from the sweep's config (``fitness``, ``evaluate.window``, ``report``)."""

    smooth: int = FitnessConfig.smooth  # moving-average window (episodes)
    thresholds: tuple[float, ...] = field(default_factory=lambda: tuple(FitnessConfig().thresholds))
    window: tuple[int, int] = field(default_factory=lambda: tuple(EvaluateConfig().window))
    band: str = ReportConfig.band  # the figures' spread: SD bars, a bootstrap-CI band or a 1-SD band
    experiment: str = ""  # the experiment that ran, named in the figures' titles
    t_max: str | float = FitnessConfig.t_max  # "compared" or seconds
    crossing: str = FitnessConfig.crossing  # after_peak | first
    smoother: str = ReportConfig.smoother  # rloess | moving
    span: float = ReportConfig.span  # rloess's span

    @property
    def look(self):
        """How the figures draw curves (:class:`dribble.figures.Look`)."""
        from ..figures import Look

        return Look(smoother=self.smoother, span=self.span, window=self.smooth, band=self.band)

    @classmethod
    def from_config(cls, cfg) -> "Settings":
        d = cls()
        fit, ev, rep = cfg.get("fitness") or {}, cfg.get("evaluate") or {}, cfg.get("report") or {}
        t_max = fit.get("t_max", d.t_max)
        return cls(smooth=int(fit.get("smooth", d.smooth)),
                   thresholds=tuple(float(t) for t in fit.get("thresholds", d.thresholds)),
                   window=tuple(int(w) for w in ev.get("window", d.window)),
                   band=str(rep.get("band", d.band)), experiment=str(cfg.get("experiment_name") or ""),
                   t_max=t_max if isinstance(t_max, str) else float(t_max),
                   crossing=str(fit.get("crossing", d.crossing)), smoother=str(rep.get("smoother", d.smoother)),
                   span=float(rep.get("span", d.span)))

    @classmethod
    def for_sweep(cls, sweep_dir: Path) -> "Settings":
        """The settings of the sweep's ``multirun.yaml`` (Hydra's basic sweeper writes it), else of its first
        job's config (other sweepers, e.g. Optuna's, write none), else the defaults."""
        from omegaconf import OmegaConf

        sweep_dir = Path(sweep_dir)
        jobs = sorted((p for p in sweep_dir.glob("*/.hydra/config.yaml") if p.parent.parent.name.isdigit()),
                      key=lambda p: int(p.parent.parent.name))
        for path in [sweep_dir / "multirun.yaml", *jobs[:1]]:
            if path.exists():
                return cls.from_config(OmegaConf.load(path))
        return cls()
