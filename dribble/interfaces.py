"""The five plugin kinds. Each is a small abstract class; plugins implement it in plain Python.

A plugin may also expose a ``kernel_spec()``: the named record (a ``typing.NamedTuple``) its
compiled kernel runs on, or None. :func:`has_kernel` is the one test for the fast path: a learner
whose transfer and source (and simulator, for whole compiled episodes) have a kernel runs compiled
(``Learner.compiled``); a plugin without one still works, driven step by step through these
methods by the episode protocol (``dribble.protocol``).

Each plugin also describes itself (``label``, ``describe()``): how tables and figures name it,
and, for the learner, the method the job's plugins make together (``Learner.describe_method``).

Observations are ``np.ndarray([rho, gamma, phi])`` (mm, degrees), speeds ``[vx, vy, vtheta]``
(mm/s, deg/s), rewards ``[r_x, r_y, r_theta]``, one per decentralized agent.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

# Termination reasons, in the order the simulator tests them; code 0 means "still running".
TERMINATIONS = ("running", "goal", "ball_lost", "left_field", "time_limit")
AGENTS = ("x", "y", "theta")
# the field of MODEL.md, for a simulator that does not say otherwise (``Simulator.field_geometry``)
FIELD_GEOMETRY = {"target": (8000.0, 0.0), "goal_x": 6000.0, "field_half_width": 3000.0,
                  "thresholds": (250.0, 15.0, 15.0), "ball_radius": 32.5}


class Plugin:
    plugin_name = "?"  # set by ``registry.register``
    label: str | None = None  # how a method's name writes this plugin; None: its registered name
    kernel_methods: tuple[str, ...] = ()  # the methods a kernel_spec() record stands for (has_kernel)

    def __init__(self, cfg: Any):
        self.cfg = cfg

    def kernel_spec(self) -> Any:
        """The named record of the compiled fast path, or None (the step-by-step path only).
        Read it only when :func:`has_kernel` says the record stands for this plugin."""
        return None

    def describe(self) -> dict[str, Any]:
        """What tables and reports need to know of this plugin: its name and its label."""
        return {"name": self.plugin_name, "label": self.plugin_name if self.label is None else self.label}


def has_kernel(plugin: Plugin) -> bool:
    """Whether ``plugin`` runs compiled: its ``kernel_spec()`` is a plugin's own (not the base class's
    None) and is defined by a class that also defines, itself or above it, every method of
    ``kernel_methods``, and it returns a record. A subclass that overrides one of those methods
    (a simulator changing ``step``, a transfer its ``select``) has none: it runs as written."""
    mro = type(plugin).__mro__
    owner = next(c for c in mro if "kernel_spec" in vars(c))
    if owner is Plugin:
        return False
    for method in plugin.kernel_methods:
        if not issubclass(owner, next(c for c in mro if method in vars(c))):
            return False
    return plugin.kernel_spec() is not None


class Simulator(Plugin, ABC):
    """A Gymnasium-style dribbling world.

    ``reset(seed=...)`` seeds ``self.np_random`` when a seed is given and otherwise continues its
    stream; ``step`` returns ``obs, rewards, terminated, truncated, info`` where ``info`` has
    ``fault`` (ground-truth fault state, for %t_FS) and ``termination`` (a name in TERMINATIONS).
    """

    kernel_methods = ("reset", "step")
    np_random: np.random.Generator
    dt: float = 0.2  # decision period Ts (s)
    report_speedup: float = 1.5  # t_DP = steps * dt / report_speedup

    @property
    @abstractmethod
    def noise(self) -> float:
        """NOISE, from the simulator's config: a simulator at another NOISE (the test protocol's) is
        built from its config with that value, never changed once built."""

    @abstractmethod
    def reset(self, *, seed: Any = None) -> tuple[np.ndarray, dict]: ...

    @abstractmethod
    def step(self, speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]: ...

    def state_layout(self) -> dict[str, int] | None:
        """Where ``x``, ``y``, ``theta``, ``ball_x``, ``ball_y`` (and any other quantity) sit in
        ``self.world``, for replays; None: the simulator keeps no such state."""
        return None

    def max_steps(self) -> int | None:
        """The number of steps after which the time limit truncates an episode (the step whose
        ``truncated`` is true), for tools that need it beforehand (``dribble.adapters``: Gymnasium's
        ``max_episode_steps``); None: the simulator has no such limit, or does not say."""
        return None

    def field_geometry(self) -> dict[str, Any]:
        """The field a replay draws: ``target`` (x, y), ``goal_x``, ``field_half_width`` (mm),
        the fault ``thresholds`` (rho mm, gamma and phi degrees) and ``ball_radius`` (mm)."""
        return dict(FIELD_GEOMETRY)


class QInit(Plugin, ABC):
    """Initial values of the action-value tables."""

    @abstractmethod
    def initial(self, shape: tuple[int, ...]) -> np.ndarray: ...


class Source(Plugin, ABC):
    """A knowledge source: a controller suggesting speeds for an observation.

    ``default``: the source a transfer takes unless told otherwise, left out of a method's name."""

    default = False
    kernel_methods = ("speeds",)

    def describe(self) -> dict[str, Any]:
        return {"name": self.plugin_name, "label": self.label or f"{self.plugin_name.capitalize()} source"}

    @abstractmethod
    def speeds(self, obs: np.ndarray) -> np.ndarray: ...


class Transfer(Plugin, ABC):
    """How one agent picks its action index, given its Q row, the source's index and beta."""

    uses_source = True
    kernel_methods = ("select",)

    @abstractmethod
    def select(
        self, q: np.ndarray, src: int, eps: float, beta: float, first: bool, rng: np.random.Generator
    ) -> int: ...


class Learner(Plugin, ABC):
    """Drives the three agents: picks speeds each step and learns from the rewards.

    Built by the runner as ``cls(cfg, q_init=..., transfer=..., source=...)`` with the job's other
    plugins. The runner calls ``begin_run`` once per run, then per episode ``begin_episode``, ``step``
    after every non-final transition and ``end_episode`` after the final one.
    """

    def __init__(self, cfg: Any, *, q_init: QInit, transfer: Transfer, source: Source):
        super().__init__(cfg)
        self.q_init, self.transfer, self.source = q_init, transfer, source

    @abstractmethod
    def begin_run(self, rng: np.random.Generator) -> None: ...

    @abstractmethod
    def begin_episode(self, obs: np.ndarray, eps: float, beta: float, learn: bool) -> np.ndarray: ...

    @abstractmethod
    def step(self, obs: np.ndarray, rewards: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def end_episode(self, obs: np.ndarray, rewards: np.ndarray, terminated: bool) -> None: ...

    @classmethod
    def action_grids(cls, cfg: Any) -> list[np.ndarray] | None:
        """The speeds (vx, vy, vtheta) this learner's agents choose among, from its config alone: what
        tools acting with its actions use (``dribble.adapters``). None: its actions are no such grids."""
        return None

    def trains(self) -> bool:
        """False for learners with nothing to learn (a source driving alone)."""
        return True

    @abstractmethod
    def policy(self) -> dict[str, np.ndarray]:
        """Arrays that reproduce the learned behaviour (stored as ``.npz``)."""

    @abstractmethod
    def load_policy(self, arrays: dict[str, np.ndarray]) -> None:
        """Take the arrays of :meth:`policy` (the test protocol, replays, the store); refuse ones that
        do not fit with a ``ValueError``."""

    def compiled(self, simulator: Simulator) -> Any:
        """A compiled trainer for this learner with these plugins, or None for the generic path.

        Built only from the ``kernel_spec()`` records of plugins :func:`has_kernel` accepts: an object
        with ``begin_run()`` and ``run(eps, beta, learn, rng) -> stats`` (``dribble.protocol.STATS``)."""
        return None

    # -- what the job's plugins make together --------------------------------------------------
    def method_base(self) -> str:
        """The method's name without its initialization: this learner's label and the transfer's."""
        return f"{self.describe()['label']} {self.transfer.describe()['label'] or 'DL'}"

    def method_label(self) -> str:
        """The method's name as the paper writes it: "DL zeros", "NASh optimistic", "Best source"."""
        label = f"{self.method_base()} {self.q_init.describe()['label']}"
        if self.transfer.uses_source and not self.source.default:
            label += f" ({self.source.plugin_name} source)"
        return label

    def method_family(self) -> str:
        """The group of methods this one is compared within (a figure's family): by default the learner."""
        return self.plugin_name

    def describe_method(self) -> dict[str, Any]:
        """The method's label and family, and the plugins' own descriptions (``job.json``, ``method``)."""
        plugins = {"learner": self, "transfer": self.transfer, "q_init": self.q_init, "source": self.source}
        return {"label": self.method_label(), "family": self.method_family(),
                "plugins": {kind: p.describe() for kind, p in plugins.items()}}
