"""``dribble-replay POLICY.npz``: one greedy episode of a stored policy, drawn and animated.

    dribble-replay outputs/.../policies/run_0.npz                 # PNG + GIF in the job's replays/
    dribble-replay run_0.npz --seed 3 --noise 0.15 -o replays/     # another episode, the test noise
    python -m dribble.replay run_0.npz --frames 60 --no-animation

The policy file holds the learned arrays and, in its metadata, the five plugin configs of the job
that trained it (``dribble.training.Training.run``); the plugins are rebuilt from those (so a policy of
an installed external plugin replays too), the tables loaded, and one episode run greedily
(eps = 0, no learning; beta = ``--beta``, 0 by default, so the learned policy acts alone). The
world and agent streams come from ``SeedSequence(seed)``: the same seed replays the same episode.

Writes ``STEM.png`` (the path of robot and ball toward the target, with the termination reason in
the title, and the observation and requested speeds over time) and ``STEM.gif`` (its frames drawn as
the adapters' ``rgb_array`` frames are, only what moves redrawn, and written by Pillow; also
``STEM.mp4`` when ffmpeg is installed), into the job's ``replays/`` folder for a job's policy
(``-o`` to choose); distances in metres throughout; titles name the run as its file and the
tables do (``run_0.npz`` is run 0). A replay already in the folder under the same name is never
replaced: the command refuses, naming the files, unless given ``--force`` (or another ``--out`` or
``--name``). The simulator must keep its world state in ``simulator.world`` and say where the robot
and the ball sit in it (``state_layout()``, both built-ins do); the field is drawn from its
``field_geometry()``. The episode is the one episode protocol (``dribble.protocol``), recorded
through its ``on_step`` hook.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError
from .interfaces import TERMINATIONS
from .results import ResultFileError, load_policy
from .runner import Plugins, generic_episodes, plugin_config

DRAWN = ("x", "y", "theta", "ball_x", "ball_y")  # what a replay needs of the simulator's state
REASONS = {
    "goal": "goal: the robot crossed the goal line",
    "ball_lost": "ball lost",
    "left_field": "left the field",
    "time_limit": "time limit",
    "running": "still running",
}


@dataclass
class Trajectory:
    """One episode, state by state (index 0 is the state of the first decision)."""

    robot: np.ndarray  # (T + 1, 3): x, y (mm), theta (deg)
    ball: np.ndarray  # (T + 1, 2): x, y (mm)
    obs: np.ndarray  # (T + 1, 3): observed rho (mm), gamma, phi (deg)
    speeds: np.ndarray  # (T, 3): requested vx, vy (mm/s), vtheta (deg/s)
    fault: np.ndarray  # (T,) ground-truth fault after each step
    termination: str
    dt: float
    report_speedup: float
    target: tuple[float, float]
    goal_x: float
    field_half_width: float
    thresholds: tuple[float, float, float]  # rho, gamma, phi fault thresholds

    @property
    def steps(self) -> int:
        return len(self.speeds)

    @property
    def t_dp(self) -> float:
        return self.steps * self.dt / self.report_speedup

    @property
    def pct_t_fs(self) -> float:
        return 100.0 * float(np.mean(self.fault)) if self.steps else 0.0


def rebuild(meta: dict[str, Any], noise: float | None = None) -> Plugins:
    """The job's five plugins from the configs stored in a policy's metadata (checked as a job's); with
    ``noise``, the simulator at that NOISE (NOISE is config: a built simulator is never changed)."""
    configs = meta.get("config")
    if not isinstance(configs, dict):
        raise ResultFileError("the policy's metadata has no plugin configs ('config')")
    built = {}
    for kind in ("simulator", "q_init", "transfer", "source"):
        node = configs.get(kind)
        if kind == "simulator" and noise is not None and isinstance(node, dict):
            node = {**node, "noise": noise}
        entry, cfg = plugin_config(kind, node)
        built[kind] = entry.cls(cfg)
    entry, cfg = plugin_config("learner", configs.get("learner"))
    learner = entry.cls(cfg, q_init=built["q_init"], transfer=built["transfer"], source=built["source"])
    return Plugins(built["simulator"], learner, built["q_init"], built["transfer"], built["source"])


def drawn_state(sim) -> tuple[list[int], list[int]]:
    """Where the robot's pose (x, y, theta) and the ball (x, y) sit in ``sim.world``; a simulator that
    keeps no world state, or does not say where they are (``state_layout()``), is refused."""
    layout = sim.state_layout() or {}
    if getattr(sim, "world", None) is None or any(k not in layout for k in DRAWN):
        raise ConfigError("simulator.name", sim.plugin_name, "a simulator that keeps its world state in `world` "
                          f"and names where {', '.join(DRAWN)} sit in it (state_layout()), so the episode can be drawn")
    return [layout[k] for k in ("x", "y", "theta")], [layout[k] for k in ("ball_x", "ball_y")]


class Recorder:
    """One episode of a simulator, state by state, as a :class:`Trajectory` draws it.

    Called as the protocol's ``on_step`` hook, ``recorder(simulator, action, obs, rewards, info)``
    (``action`` None: the reset, which starts a new episode); :meth:`trajectory` is the episode so far.
    A replay records its episode so, and the adapters' ``render_mode="rgb_array"`` their steps."""

    def __init__(self, sim):
        self.pose, self.where = drawn_state(sim)
        g = sim.field_geometry()
        self.setting = dict(dt=float(sim.dt), report_speedup=float(sim.report_speedup),
                            target=(float(g["target"][0]), float(g["target"][1])), goal_x=float(g["goal_x"]),
                            field_half_width=float(g["field_half_width"]),
                            thresholds=tuple(float(t) for t in g["thresholds"]))
        self.robot, self.ball, self.observed, self.speeds, self.fault, self.ends = [], [], [], [], [], []

    def __call__(self, simulator, action, obs, rewards, info) -> None:
        if action is None:
            for recorded in (self.robot, self.ball, self.observed, self.speeds, self.fault, self.ends):
                recorded.clear()
        else:
            self.speeds.append(np.array(action, dtype=float))
            self.fault.append(bool(info["fault"]))
            self.ends.append(info["termination"])
        self.robot.append(simulator.world[self.pose].copy())
        self.ball.append(simulator.world[self.where].copy())
        self.observed.append(np.array(obs))

    def trajectory(self) -> Trajectory:
        termination = self.ends[-1] if self.ends else "running"
        return Trajectory(
            robot=np.array(self.robot), ball=np.array(self.ball), obs=np.array(self.observed),
            speeds=np.array(self.speeds).reshape(-1, 3), fault=np.array(self.fault, dtype=bool),
            termination=termination if termination in TERMINATIONS else str(termination), **self.setting)


def run_episode(plugins: Plugins, arrays: dict[str, np.ndarray], seed: int = 0, beta: float = 0.0) -> Trajectory:
    """One greedy episode of the loaded policy (no learning), recorded step by step."""
    sim, learner = plugins.simulator, plugins.learner
    record = Recorder(sim)
    world_seq, agent_seq = np.random.SeedSequence(seed).spawn(2)
    sim.np_random = np.random.default_rng(world_seq)
    learner.begin_run(np.random.default_rng(agent_seq))
    learner.load_policy(arrays)
    generic_episodes(sim, learner, np.zeros(1), np.full(1, beta), False, on_step=record)
    return record.trajectory()


# -- drawing ---------------------------------------------------------------------------------

ROBOT_COLOR, BALL_COLOR, FAULT_COLOR, TARGET_COLOR = "#1f5fa8", "#e07b00", "#c62828", "#2e7d32"


def title(traj: Trajectory, label: str) -> str:
    reason = REASONS.get(traj.termination, traj.termination)
    return (f"{label}: {reason} after {traj.steps} steps\n"
            f"t_DP = {traj.t_dp:.1f} s, %t_FS = {traj.pct_t_fs:.1f}")


def _field(ax, traj: Trajectory) -> None:
    """Goal line, side lines (when in view) and the target, in metres."""
    w = traj.field_half_width / 1000.0
    ax.axvline(traj.goal_x / 1000.0, color="0.3", linewidth=1.2, linestyle=(0, (5, 3)))
    ax.annotate("goal line", (traj.goal_x / 1000.0, 1.0), xycoords=("data", "axes fraction"), xytext=(3, -12),
                textcoords="offset points", fontsize=8, color="0.3")
    for y in (-w, w):
        ax.axhline(y, color="0.3", linewidth=1.2)
    ax.plot(*np.divide(traj.target, 1000.0), marker="*", markersize=16, color=TARGET_COLOR, linestyle="none",
            label="target", zorder=5)


def _frame_path(ax, traj: Trajectory) -> tuple[float, float]:
    """Field axes fitted to the episode's path, to scale; returns the x limits."""
    (x0, x1), (y0, y1) = _path_limits(traj)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return x0, x1


def _path_limits(traj: Trajectory) -> tuple[tuple[float, float], tuple[float, float]]:
    xs = np.concatenate([traj.robot[:, 0], traj.ball[:, 0], [0.0, traj.target[0], traj.goal_x]]) / 1000.0
    ys = np.concatenate([traj.robot[:, 1], traj.ball[:, 1], [traj.target[1]]]) / 1000.0
    half = max(0.75, float(np.max(np.abs(ys))) + 0.4)
    half = min(half, traj.field_half_width / 1000.0 + 0.3)
    return (float(xs.min()) - 0.3, float(xs.max()) + 0.5), (-half, half)


def plot_trajectory(traj: Trajectory, path: Path, label: str = "") -> Path:
    """The episode as one figure: the top-down path, then the observation and speeds over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12.5, 6.9), constrained_layout=True)
    grid = fig.add_gridspec(2, 3, height_ratios=[0.9, 1.0])
    ax = fig.add_subplot(grid[0, :])
    _field(ax, traj)
    r, b = traj.robot / np.array([1000.0, 1000.0, 1.0]), traj.ball / 1000.0
    ax.plot(b[:, 0], b[:, 1], color=BALL_COLOR, linewidth=1.4, label="ball")
    ax.plot(r[:, 0], r[:, 1], color=ROBOT_COLOR, linewidth=1.8, label="robot")
    faults = np.nonzero(traj.fault)[0] + 1
    if len(faults):
        ax.plot(r[faults, 0], r[faults, 1], ".", color=FAULT_COLOR, markersize=3, label="fault (ball not under control)")
    every = max(1, traj.steps // 16)
    h = np.radians(r[::every, 2])
    ax.quiver(r[::every, 0], r[::every, 1], np.cos(h), np.sin(h), color="0.25", width=0.0018, scale=60,
              headwidth=4, alpha=0.8, zorder=4, label="heading")
    ax.plot(r[0, 0], r[0, 1], "o", color=ROBOT_COLOR, markersize=7, label="start")
    ax.plot(r[-1, 0], r[-1, 1], "X", color=ROBOT_COLOR, markersize=10, label="robot at the end")
    ax.plot(b[-1, 0], b[-1, 1], "o", color=BALL_COLOR, markersize=8, markeredgecolor="k", label="ball at the end")
    x0, x1 = _frame_path(ax, traj)
    ax.legend(loc="upper left", fontsize=8, ncol=4, framealpha=0.9)
    ax.set_title(title(traj, label), fontsize=12)
    _inset_if_small(ax, traj, r, b, (x1 - x0))

    from matplotlib.patches import Patch

    tick = traj.dt / traj.report_speedup  # reported seconds per step, so the time axis ends at t_DP
    t = np.arange(traj.steps + 1) * tick
    panels = [
        ("observed rho (m)", "distance to the ball", [(traj.obs[:, 0] / 1000.0, "rho", "k")],
         [traj.thresholds[0] / 1000.0]),
        ("observed angle (deg)", "ball and target angles", [(traj.obs[:, 1], "gamma", "#6a1b9a"),
                                                            (traj.obs[:, 2], "phi", "#00838f")],
         [-traj.thresholds[1], traj.thresholds[1]]),
    ]
    shade = Patch(color=FAULT_COLOR, alpha=0.15, label="fault steps")
    window = max(1, traj.steps // 80)  # a long episode is drawn as a moving average over the raw lines
    for j, (ylabel, name, series, lines) in enumerate(panels):
        a = fig.add_subplot(grid[1, j])
        handles = [_series(a, t, values, window, color, n) for values, n, color in series]
        for v in lines:
            thr = a.axhline(v, color=FAULT_COLOR, linewidth=0.8, linestyle=":", label="fault threshold")
        _shade_faults(a, t, traj.fault)
        a.set_title(name + (f" ({window}-step moving average)" if window > 1 else ""), fontsize=10)
        a.set_xlabel("time (s, t_DP scale)")
        a.set_ylabel(ylabel)
        a.legend(handles=handles + [thr, shade], fontsize=8, loc="upper right", framealpha=0.9)
    a = fig.add_subplot(grid[1, 2])
    turn = a.twinx()  # vx, vy in m/s (metres throughout) on the left, vtheta in deg/s on the right
    handles = [_series(a, t[:-1], traj.speeds[:, i] / 1000.0, window, color, name, step=True)
               for i, (name, color) in enumerate((("vx (m/s)", "#1565c0"), ("vy (m/s)", "#ef6c00")))]
    handles.append(_series(turn, t[:-1], traj.speeds[:, 2], window, "#2e7d32", "vtheta (deg/s)", step=True))
    a.set_title("requested speeds" + (f" ({window}-step moving average)" if window > 1 else ""), fontsize=10)
    a.set_xlabel("time (s, t_DP scale)")
    a.set_ylabel("vx, vy (m/s)")
    turn.set_ylabel("vtheta (deg/s)")
    a.legend(handles=handles, fontsize=8, loc="upper right", framealpha=0.9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _series(ax, t, values, window: int, color, name: str, step: bool = False):
    """One time series: the raw line, or for long episodes a faint raw line under its moving average."""
    draw = (lambda *a, **k: ax.step(*a, where="post", **k)) if step else ax.plot
    if window <= 1:
        return draw(t, values, color=color, linewidth=1.0, label=name)[0]
    draw(t, values, color=color, linewidth=0.5, alpha=0.2)
    kernel = np.ones(window) / window
    smooth = np.convolve(values, kernel, mode="valid")
    return ax.plot(t[window - 1:], smooth, color=color, linewidth=1.4, label=name)[0]


def _inset_if_small(ax, traj: Trajectory, r: np.ndarray, b: np.ndarray, view_width: float) -> None:
    """A close-up of the path when it covers little of the field view (a short or stalled episode)."""
    pts = np.vstack([r[:, :2], b])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float(max(hi - lo))
    if extent > 0.2 * view_width:
        return
    pad = max(0.05, 0.15 * extent)
    centre = (lo + hi) / 2.0
    half = extent / 2.0 + pad
    inset = ax.inset_axes([0.5, 0.06, 0.2, 0.76])  # right of the legend, left of the goal line
    inset.plot(b[:, 0], b[:, 1], color=BALL_COLOR, linewidth=1.2)
    inset.plot(r[:, 0], r[:, 1], color=ROBOT_COLOR, linewidth=1.4)
    faults = np.nonzero(traj.fault)[0] + 1
    if len(faults):
        inset.plot(r[faults, 0], r[faults, 1], ".", color=FAULT_COLOR, markersize=3)
    inset.plot(r[0, 0], r[0, 1], "o", color=ROBOT_COLOR, markersize=6)
    inset.plot(r[-1, 0], r[-1, 1], "X", color=ROBOT_COLOR, markersize=9)
    inset.plot(b[-1, 0], b[-1, 1], "o", color=BALL_COLOR, markersize=7, markeredgecolor="k")
    inset.set_xlim(centre[0] - half, centre[0] + half)
    inset.set_ylim(centre[1] - half, centre[1] + half)
    inset.set_aspect("equal")
    inset.tick_params(labelsize=7)
    inset.set_title(f"close-up ({2 * half:.2f} m across)", fontsize=8)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")


def _shade_faults(ax, t: np.ndarray, fault: np.ndarray) -> None:
    """Shade runs of fault steps (merged, so a long episode draws a few spans, not thousands);
    step n (1-based) spans t[n-1]..t[n]."""
    on = np.concatenate([[False], fault, [False]])
    starts = np.nonzero(on[1:] & ~on[:-1])[0]
    ends = np.nonzero(~on[1:] & on[:-1])[0]
    for s, e in zip(starts, ends):
        ax.axvspan(t[s], t[e], color=FAULT_COLOR, alpha=0.15, linewidth=0)


class EpisodeFigure:
    """The animation's figure: an overview of the field, with the paths so far, beside a close-up that
    follows the robot. :meth:`draw` sets it to the state after ``i`` steps of an episode; one figure draws
    every frame (a replay's GIF and MP4, and the adapters' ``render_mode="rgb_array"`` frames,
    :meth:`frame`).

    The overview is fitted to ``traj``'s whole path, once (a replay knows its episode); ``follow=True``
    refits it to the path so far at each :meth:`frame` (an episode still running). Built on matplotlib's
    Agg canvas without pyplot, so it changes no backend and needs no closing.
    """

    def __init__(self, traj: Trajectory, label: str = "", ball_radius: float = 32.5, dpi: float | None = None,
                 follow: bool = False):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Polygon

        self.label, self.follow = label, follow
        fig = Figure(figsize=(11.0, 4.3), dpi=dpi, constrained_layout=True)
        FigureCanvasAgg(fig)
        ax, zoom = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.3, 1.0]})
        _field(ax, traj)
        self.limits = _path_limits(traj)
        _frame_path(ax, traj)
        self.robot_trail, = ax.plot([], [], color=ROBOT_COLOR, linewidth=1.5, label="robot")
        self.ball_trail, = ax.plot([], [], color=BALL_COLOR, linewidth=1.2, label="ball")
        self.robot_dot, = ax.plot([], [], "o", color=ROBOT_COLOR, markersize=6)
        self.ball_dot, = ax.plot([], [], "o", color=BALL_COLOR, markersize=5, markeredgecolor="k")
        ax.legend(loc="upper left", fontsize=8)
        self.title = fig.suptitle(title(traj, label).replace("\n", ", "), fontsize=11)

        zoom.set_aspect("equal")
        zoom.set_xlabel("x (m)")  # metres, as the overview
        zoom.set_ylabel("y (m)")
        self.body = Polygon(np.zeros((3, 2)), closed=True, color=ROBOT_COLOR, alpha=0.85)
        self.ball = Circle((0.0, 0.0), ball_radius / 1000.0, color=BALL_COLOR, ec="k")
        zoom.add_patch(self.body)
        zoom.add_patch(self.ball)
        self.zoom_trail, = zoom.plot([], [], color=BALL_COLOR, linewidth=1.0, alpha=0.6)
        self.info = zoom.text(0.02, 0.98, "", transform=zoom.transAxes, va="top", fontsize=8, family="monospace")
        self.fig, self.ax, self.zoom = fig, ax, zoom
        self.background = None  # the overview without what frame() redraws, kept between frames

        self.draw(traj, 0)
        fig.canvas.draw()
        fig.set_layout_engine("none")  # lay out once: the frames then only redraw their artists

    def draw(self, traj: Trajectory, i: int):
        """The artists at the state after step ``i`` of ``traj`` (0: the first decision's)."""
        r, b = traj.robot[: i + 1], traj.ball[: i + 1]
        self.robot_trail.set_data(r[:, 0] / 1000.0, r[:, 1] / 1000.0)
        self.ball_trail.set_data(b[:, 0] / 1000.0, b[:, 1] / 1000.0)
        self.robot_dot.set_data([r[-1, 0] / 1000.0], [r[-1, 1] / 1000.0])
        self.ball_dot.set_data([b[-1, 0] / 1000.0], [b[-1, 1] / 1000.0])
        x, y, th = r[-1]
        c, s = math.cos(math.radians(th)), math.sin(math.radians(th))
        shape = np.array([[40.0, 0.0], [-80.0, 70.0], [-80.0, -70.0]])  # a wedge pointing along the heading
        self.body.set_xy(np.column_stack([x + c * shape[:, 0] - s * shape[:, 1],
                                          y + s * shape[:, 0] + c * shape[:, 1]]) / 1000.0)
        self.ball.center = (b[-1, 0] / 1000.0, b[-1, 1] / 1000.0)
        self.zoom_trail.set_data(b[max(0, i - 60):, 0] / 1000.0, b[max(0, i - 60):, 1] / 1000.0)
        # the close-up follows the robot, widening so the ball stays in view (within limits)
        half = min(3000.0, max(500.0, 1.3 * math.hypot(b[-1, 0] - x, b[-1, 1] - y) + 150.0))
        self.zoom.set_xlim((x - half) / 1000.0, (x + half) / 1000.0)
        self.zoom.set_ylim((y - half) / 1000.0, (y + half) / 1000.0)
        v = traj.speeds[min(i, traj.steps - 1)] if traj.steps else np.full(3, np.nan)  # nan: none requested yet
        o = traj.obs[i]
        fault = i > 0 and bool(traj.fault[i - 1])
        self.info.set_text(f"t = {i * traj.dt / traj.report_speedup:6.1f} s  step {i}\n"
                           f"rho {o[0] / 1000.0:5.3f} m  gamma {o[1]:6.1f}  phi {o[2]:6.1f} deg\n"
                           f"v = ({v[0] / 1000.0:6.3f}, {v[1] / 1000.0:6.3f}) m/s, {v[2]:5.1f} deg/s"
                           + ("\nFAULT" if fault else ""))
        self.info.set_color(FAULT_COLOR if fault else "k")
        return (self.robot_trail, self.ball_trail, self.robot_dot, self.ball_dot, self.body, self.ball,
                self.zoom_trail, self.info)

    def frame(self, traj: Trajectory, i: int | None = None) -> np.ndarray:
        """The state after step ``i`` of ``traj`` (default: its last) as an H x W x 3 uint8 image (titled
        with the episode so far; with ``follow``, the overview fitted to its path so far)."""
        if self.follow:
            limits = _path_limits(traj)
            if limits != self.limits:
                self.limits, self.background = limits, None
                self.ax.set_xlim(*limits[0])
                self.ax.set_ylim(*limits[1])
        self.title.set_text(title(traj, self.label).replace("\n", ", "))
        moving = self.draw(traj, traj.steps if i is None else i)[:4]  # the overview's; the close-up is redrawn whole
        # What lies over the paths in the overview (spines, labels, the target, the legend), drawn after
        # them as a full draw orders them by zorder; the rest of the overview is a background kept
        # between frames (redrawn when the overview is refitted), so the axes' text is drawn once.
        over = sorted((a for a in self.ax.get_children() if a.get_zorder() > max(m.get_zorder() for m in moving)
                       and a.get_visible()), key=lambda a: a.get_zorder())
        canvas = self.fig.canvas
        if self.background is None:
            drawn_later = [*moving, *over, self.zoom, self.title]
            for a in drawn_later:
                a.set_visible(False)
            canvas.draw()
            self.background = canvas.copy_from_bbox(self.fig.bbox)
            for a in drawn_later:
                a.set_visible(True)
        canvas.restore_region(self.background)
        for a in (*moving, *over):
            self.ax.draw_artist(a)
        self.fig.draw_artist(self.zoom)
        self.fig.draw_artist(self.title)
        return np.array(canvas.buffer_rgba())[:, :, :3]


def animate(traj: Trajectory, paths: list[Path], label: str = "", frames: int = 120, fps: int = 12,
            ball_radius: float = 32.5) -> list[Path]:
    """An overview of the field beside a close-up that follows the robot (:class:`EpisodeFigure`), saved
    to each of ``paths`` by its suffix: ``.gif`` (Pillow), ``.mp4`` (ffmpeg)."""
    from matplotlib import animation

    idx = np.unique(np.linspace(0, traj.steps, min(frames, traj.steps + 1)).round().astype(int))
    written = []
    for path in map(Path, paths):
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".mp4":
            figure = EpisodeFigure(traj, label, ball_radius)
            anim = animation.FuncAnimation(figure.fig, lambda n: figure.draw(traj, idx[n]), frames=len(idx),
                                           blit=False)
            anim.save(path, writer=animation.FFMpegWriter(fps=fps), dpi=100)
        else:  # each frame redraws only what moves (EpisodeFigure.frame): seconds, not a minute
            from PIL import Image

            figure = EpisodeFigure(traj, label, ball_radius, dpi=80)
            images = [Image.fromarray(figure.frame(traj, int(i))) for i in idx]
            images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(1000 / fps), loop=0)
        written.append(path)
    return written


# -- the command -----------------------------------------------------------------------------

class ReplayExists(ValueError):
    """A replay would overwrite files already written (without ``force``)."""

    def __init__(self, paths: list[Path]):
        self.paths = paths
        names = ", ".join(str(p) for p in paths)
        super().__init__(f"{names} already exist{'s' if len(paths) == 1 else ''}: pass --force to overwrite, "
                         "or choose another --out (or --name)")


def default_out(policy: Path) -> Path:
    """Where a replay goes without ``--out``: the job's ``replays/`` folder for a job's policy
    (``JOB_DIR/policies/run_R.npz``), else beside the policy (one from the store or elsewhere)."""
    policy = Path(policy)
    if policy.parent.name == "policies" and (policy.parent.parent / "job.json").exists():
        return policy.parent.parent / "replays"
    return policy.parent


def outputs(base: Path, stem: str, animation: bool = True) -> list[Path]:
    """The files a replay writes: STEM.png, and with the animation STEM.gif (and STEM.mp4 with ffmpeg)."""
    paths = [base / f"{stem}.png"]
    if animation:
        from matplotlib import animation as anim

        paths.append(base / f"{stem}.gif")
        if anim.writers.is_available("ffmpeg"):
            paths.append(base / f"{stem}.mp4")
    return paths


def _place(tmp: Path, path: Path, force: bool) -> None:
    """Move a finished file into place: over an existing one only with ``force``. Without it a hard
    link puts it there only if nothing is (another replay may have got there since the check)."""
    if force:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise ReplayExists([path]) from None
    except OSError:  # a file system without hard links: checked, then renamed
        if path.exists() or path.is_symlink():
            raise ReplayExists([path]) from None
        os.replace(tmp, path)


def _staging(path: Path) -> Path:
    """A temporary name beside ``path``, with its suffix (the writers go by it)."""
    return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")


def replay(policy: Path, seed: int = 0, noise: float | None = None, beta: float = 0.0, out: Path | None = None,
           stem: str | None = None, frames: int = 120, fps: int = 12, animation: bool = True,
           force: bool = False) -> tuple[Trajectory, list[Path]]:
    """Replay and draw one episode. Files already there are refused (:class:`ReplayExists`, before the
    episode is run) unless ``force``."""
    policy = Path(policy)
    base = Path(out) if out is not None else default_out(policy)
    stem = stem or f"{policy.stem}_replay_seed{seed}"
    targets = outputs(base, stem, animation)
    arrays, meta = load_policy(policy)
    existing = [p for p in targets if p.exists() or p.is_symlink()]
    if existing and not force:
        raise ReplayExists(existing)
    plugins = rebuild(meta, noise)
    traj = run_episode(plugins, arrays, seed=seed, beta=beta)
    label = f"{meta.get('method', plugins.learner.plugin_name)}, run {int(meta.get('run', 0))}, " \
            f"episode seed {seed}, NOISE {plugins.simulator.noise:g}"  # 0-based, as run_R.npz and the tables
    staged = [_staging(p) for p in targets]  # written in full, then moved into place
    try:
        plot_trajectory(traj, staged[0], label)
        if animation:
            radius = float(plugins.simulator.field_geometry().get("ball_radius", 32.5))
            animate(traj, staged[1:], label, frames=frames, fps=fps, ball_radius=radius)
        for tmp, path in zip(staged, targets):
            _place(tmp, path, force)
    finally:
        for tmp in staged:
            if tmp.exists():
                tmp.unlink()
    return traj, targets


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dribble-replay", description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, help="a stored policy (policies/run_R.npz of a job, or the store)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episode's world and agent streams (0)")
    parser.add_argument("--noise", type=float, default=None, help="NOISE level (default: the training config's)")
    parser.add_argument("--beta", type=float, default=0.0, help="sharing probability for transfer methods (0: the "
                        "learned policy alone)")
    parser.add_argument("-o", "--out", type=Path, default=None,
                        help="output folder (default: JOB_DIR/replays for a job's policy, else the policy's folder)")
    parser.add_argument("--name", default=None, help="file stem (default: POLICY_replay_seedS)")
    parser.add_argument("--frames", type=int, default=120, help="animation frames, spread over the episode (120)")
    parser.add_argument("--fps", type=int, default=12, help="animation frames per second (12)")
    parser.add_argument("--no-animation", action="store_true", help="only the PNG")
    parser.add_argument("--force", action="store_true", help="overwrite a replay already in --out under the same "
                        "name (without it the command refuses and writes nothing)")
    args = parser.parse_args(argv)
    for key, value, ok in (("--noise", args.noise, args.noise is None or (math.isfinite(args.noise) and args.noise >= 0)),
                           ("--beta", args.beta, math.isfinite(args.beta) and 0 <= args.beta <= 1),
                           ("--frames", args.frames, args.frames >= 2), ("--fps", args.fps, args.fps >= 1),
                           ("--seed", args.seed, args.seed >= 0)):
        if not ok:
            parser.error(f"{key}={value}: out of range")
    try:
        traj, written = replay(args.policy, seed=args.seed, noise=args.noise, beta=args.beta, out=args.out,
                               stem=args.name, frames=args.frames, fps=args.fps, animation=not args.no_animation,
                               force=args.force)
    except FileNotFoundError as e:
        print(f"dribble-replay: error: {e.filename or args.policy}: no such file", file=sys.stderr)
        return 1
    except (ResultFileError, ConfigError, ValueError) as e:
        print(f"dribble-replay: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # a folder it cannot write, a full disk: the file it was writing
        print(f"dribble-replay: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 1
    print(f"{REASONS.get(traj.termination, traj.termination)} after {traj.steps} steps "
          f"(t_DP {traj.t_dp:.1f} s, %t_FS {traj.pct_t_fs:.1f})")
    for p in written:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
