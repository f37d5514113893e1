"""The registry of claims: each claim of the paper one declared definition, evaluated in registration order.

A claim is a function of the report's inputs (:class:`ClaimInputs`) and of its own declaration
(:class:`ClaimSpec`), returning its :class:`.verdicts.Claim`, declared with what it checks::

    @claim("nash_fastest", statement="NASh learns faster dribbling than DL and CoSh",
           statistic="each run's final-window t_DP", test="one-sided permutation tests of Welch's t",
           tolerance="each p < 0.05")
    def nash_fastest(x: ClaimInputs, spec: ClaimSpec) -> Claim: ...

The built-in claims register when :mod:`.paper_claims` is imported, a package's claims when dribble
imports the package through the ``dribble.plugins`` entry-point group (as it does for every other
plugin, :func:`dribble.registry.load_plugins`), after the built-ins. A key is fixed by its declaration:
a definition that returns a claim under a key it did not declare (its ``key`` or one of its ``parts``)
is an error, so that the keys of claims.csv never depend on the data or the settings.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, TypeVar

import pandas as pd

from .configuration import FAMILY_ORDER, Configuration, best_of
from .fitness import Fitness
from .settings import Settings
from .verdicts import NOT_CHECKED, Claim

T = TypeVar("T")


class ClaimError(KeyError):
    """A key registered twice, or a claim returned under a key its definition did not declare."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(eq=False)
class ClaimInputs:
    """What a claim is judged on: the sweep's configurations, its Table 2 rows (per row), the training
    table, the report's settings and the fitness F of Figure 5's comparison (None without it), with the
    values several claims share, computed once."""

    configs: dict[str, Configuration]
    table: pd.DataFrame
    training: pd.DataFrame
    settings: Settings
    fit: Fitness | None = None
    _memo: dict = field(default_factory=dict, repr=False)

    @cached_property
    def tested(self) -> set[str]:
        """The labels of the methods with a Table 2 row."""
        return set(self.table["method"]) if len(self.table) else set()

    @cached_property
    def runs(self) -> dict[str, pd.DataFrame]:
        """Each trained method's run-level final-window values, by label."""
        return {c.label: c.run_level for c in self.configs.values() if c.trained}

    @cached_property
    def picks(self) -> dict[str, Configuration | None]:
        """Figure 5's method of each family (DL, CoSh, NASh), None when the sweep has none."""
        return {f: best_of(self.configs, f) for f in FAMILY_ORDER}

    @cached_property
    def labels(self) -> dict[str, str | None]:
        return {f: (c.label if c is not None else None) for f, c in self.picks.items()}

    def shared(self, compute: Callable[[ClaimInputs], T]) -> T:
        """``compute(self)``, once per report: a computation several claims rest on."""
        if compute not in self._memo:
            self._memo[compute] = compute(self)
        return self._memo[compute]


@dataclass(frozen=True)
class ClaimSpec:
    """A claim's declaration: its key, the paper's statement and value, the statistic, the test and the
    tolerance that decide it, and the function that judges it."""

    key: str
    statement: str  # the claim as the report words it (the paper's statement)
    evaluate: Callable[[ClaimInputs, ClaimSpec], Claim | list[Claim]]
    paper_value: Any = None  # the paper's number(s) the claim is checked against, None for an ordering
    statistic: str = ""
    test: str = ""
    tolerance: str = ""
    parts: tuple[str, ...] = ()  # further keys the definition may return (measurements beside the claim)
    origin: str = ""  # the function that judges it (module.name)

    @property
    def keys(self) -> tuple[str, ...]:
        return (self.key, *self.parts)

    def not_checked(self, why: str) -> Claim:
        """The claim when the sweep lacks what it needs (``why``)."""
        return Claim(self.statement, NOT_CHECKED, why, self.key)


_CLAIMS: dict[str, ClaimSpec] = {}


def claim(key: str, *, statement: str, paper_value: Any = None, statistic: str = "", test: str = "",
          tolerance: str = "", parts: tuple[str, ...] = ()) -> Callable:
    """Function decorator: register the function as the judge of claim ``key``, declared with the rest."""

    def decorator(fn: Callable) -> Callable:
        register_claim(ClaimSpec(key, statement, fn, paper_value, statistic, test, tolerance, tuple(parts),
                                 f"{fn.__module__}.{fn.__qualname__}"))
        return fn

    return decorator


def register_claim(spec: ClaimSpec) -> ClaimSpec:
    """Add ``spec`` after the claims registered so far; a key (or part) taken already is an error naming both."""
    taken = {k: s for s in _CLAIMS.values() for k in s.keys}
    for k in spec.keys:
        if k in taken or spec.keys.count(k) > 1:
            prev = taken.get(k, spec)
            raise ClaimError(f"claim key {k!r} is already declared by {prev.origin}; refusing {spec.origin}")
    _CLAIMS[spec.key] = spec
    return spec


def unregister_claim(key: str) -> None:
    """Remove a registered claim (tests only)."""
    _CLAIMS.pop(key, None)


def registered_claims() -> list[ClaimSpec]:
    """Every registered claim, in registration order (the built-ins first, then the plugin packages')."""
    from ..registry import load_plugins

    load_plugins()
    return list(_CLAIMS.values())


def evaluate_claims(inputs: ClaimInputs) -> list[Claim]:
    """Every registered claim judged on ``inputs``, in registration order."""
    out: list[Claim] = []
    for spec in registered_claims():
        result = spec.evaluate(inputs, spec)
        found = [result] if isinstance(result, Claim) else list(result)
        keys = [c.key for c in found]
        wrong = [k for k in keys if k not in spec.keys or keys.count(k) > 1]
        if wrong:
            raise ClaimError(f"claim {spec.key!r} ({spec.origin}) returned key {wrong[0]!r}: it declares "
                             f"{', '.join(spec.keys)}, each at most once")
        out += found
    return out
