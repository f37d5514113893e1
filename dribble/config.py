"""Typed configs with domain checks that name the key, the value and what was expected.

Every plugin config is a dataclass whose fields carry an optional ``check`` in their metadata::

    noise: float = field(0.05, check=nonneg, doc="actuation/perception noise level NOISE")

Two layers refuse a bad config before any work starts. Hydra's structured configs refuse unknown
keys and wrong types when it composes the config; :func:`validate` adds the value domains when a
job builds its plugins (a ``float`` field without a check must at least be finite, an ``int``
field an integer). Either way the user sees one line, ``key=value: expected ...``:
:class:`ConfigError` for our checks, :func:`error_line` for Hydra's and OmegaConf's errors.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import typing
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

Check = Callable[[Any], Optional[str]]  # returns what was expected, or None when the value is fine

# Keys that make Hydra's instantiate import and call code (``_target_: os.system``). Plugins are
# chosen by registered name only, so a plugin config carrying one is refused.
RESERVED_KEY = re.compile(r"^_[A-Za-z]\w*_$")


def printable(text: str) -> str:
    """``text`` with line breaks and other control characters escaped: a message stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ConfigError(ValueError):
    """A config value outside its domain: ``key=value: expected ...``."""

    def __init__(self, key: str, value: Any, expected: str):
        self.key, self.value, self.expected = key, value, expected
        super().__init__(printable(f"{key}={value!r}: expected {expected}"))


def field(default: Any = dataclasses.MISSING, *, check: Check | None = None, doc: str = "", factory: Any = None,
          when: str | None = None):
    """A config field with its domain ``check``; ``when`` names a boolean sibling field: the check
    applies only while it is true (the test protocol's values, when it runs)."""
    meta = {"check": check, "doc": doc, "when": when}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


# -- checks ------------------------------------------------------------------------------------

def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def positive(v: Any) -> str | None:
    return None if _number(v) and v > 0 else "a finite number > 0"


def nonneg(v: Any) -> str | None:
    return None if _number(v) and v >= 0 else "a finite number >= 0"


def unit_open_closed(v: Any) -> str | None:
    return None if _number(v) and 0 < v <= 1 else "a number in (0, 1]"


def unit_closed(v: Any) -> str | None:
    return None if _number(v) and 0 <= v <= 1 else "a number in [0, 1]"


def finite(v: Any) -> str | None:
    return None if _number(v) else "a finite number"


def integer(v: Any) -> str | None:
    return None if isinstance(v, int) and not isinstance(v, bool) else "an integer"


def positive_int(v: Any) -> str | None:
    return None if integer(v) is None and v > 0 else "an integer > 0"


def nonneg_int(v: Any) -> str | None:
    return None if integer(v) is None and v >= 0 else "an integer >= 0"


def one_of(*options: str) -> Check:
    def check(v: Any) -> str | None:
        return None if v in options else "one of " + ", ".join(options)

    return check


def length(n: int, item: Check = finite) -> Check:
    def check(v: Any) -> str | None:
        if not isinstance(v, (list, tuple)) or len(v) != n or any(item(x) for x in v):
            return f"a list of {n} values, each {item(None) or 'valid'}"
        return None

    return check


def _type_check(tp: Any) -> Check | None:
    """The check a field gets from its declared type alone (a NaN float is never meant)."""
    if tp is float:
        return finite
    if tp is int:
        return integer
    return None


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # an unresolvable annotation: fall back to no type checks
        return {}


def validate(obj: Any, prefix: str) -> None:
    """Check every field of a (nested) config dataclass; raise :class:`ConfigError` on the first bad one."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}" if prefix else f.name
        check = f.metadata.get("check") or _type_check(hints.get(f.name))
        if f.metadata.get("when") and not getattr(obj, f.metadata["when"]):
            check = None
        if check is not None:
            expected = check(value)
            if expected is not None:
                raise ConfigError(key, value, expected)
        if dataclasses.is_dataclass(value):
            validate(value, key)
    extra = getattr(obj, "check", None)
    if callable(extra):
        extra(prefix)


def check_declared(cls: type, value: Callable[[str], Any], prefix: str = "") -> None:
    """Hold the values of a composed config to the ``check`` each field of the dataclass ``cls``
    declares (nested dataclasses in turn), as :func:`validate` holds a plugin's config instance.
    ``value(dotted_key)`` reads a value (resolving interpolations); only declared checks apply, as
    Hydra's schema already fixed the types. Raises :class:`ConfigError` on the first bad value."""
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(hints.get(f.name)):
            check_declared(hints[f.name], value, key)
            continue
        check, when = f.metadata.get("check"), f.metadata.get("when")
        if check is None or (when and not value(f"{prefix}.{when}" if prefix else when)):
            continue
        v = value(key)
        expected = check(v)
        if expected is not None:
            raise ConfigError(key, v, expected)


def refuse_reserved_keys(node: Any, prefix: str, expected: str) -> None:
    """Refuse ``_target_`` (and Hydra's other instantiate keys) anywhere in a plain config tree.

    ``expected`` may name the offending key as ``{key}``.
    """
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        key = f"{prefix}.{k}" if isinstance(node, dict) else f"{prefix}[{k}]"
        if isinstance(k, str) and RESERVED_KEY.match(k):
            raise ConfigError(key, v, expected.format(key=k))
        refuse_reserved_keys(v, key, expected)


# -- Hydra's and OmegaConf's errors as one line -------------------------------------------------

def describe_type(tp: Any) -> str:
    """What a value of a declared type looks like, in words: ``a number``, ``a Grid (min, max, n)``."""
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        inner = " or ".join(describe_type(a) for a in args)
        return f"{inner} or null" if len(args) < len(typing.get_args(tp)) else inner
    if tp is float:
        return "a number"
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is str:
        return "a string"
    if tp is list or origin in (list, tuple, Sequence):
        return "a list like [a,b,c]"
    if tp is dict or origin is dict:
        return "a mapping like {a:1}"
    if dataclasses.is_dataclass(tp):
        return f"a {tp.__name__} ({', '.join(f.name for f in dataclasses.fields(tp))})"
    return "a value of its declared type"


def unknown_key(object_type: Any, key: str) -> str | None:
    """What was expected instead of ``key`` when the config dataclass has no such field, else None."""
    if not dataclasses.is_dataclass(object_type):
        return None
    known = [f.name for f in dataclasses.fields(object_type)]
    if key in known:
        return None
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"a key of {object_type.__name__}: one of {', '.join(known)}{hint}"


def from_omegaconf(e: Exception, prefix: str = "", value: Any = None) -> ConfigError | None:
    """An OmegaConf key or type error as a :class:`ConfigError` (None when it is neither)."""
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, ValidationError

    full_key = getattr(e, "full_key", "") or ""
    key = ".".join(k for k in (prefix, full_key) if k) or prefix or "?"
    object_type = getattr(e, "object_type", None)
    if isinstance(e, (ConfigKeyError, ConfigAttributeError)):
        expected = unknown_key(object_type, str(getattr(e, "key", full_key)))
        return None if expected is None else ConfigError(key, value, expected)
    if isinstance(e, ValidationError):
        declared = _hints(object_type).get(getattr(e, "key", None)) if dataclasses.is_dataclass(object_type) else None
        got = getattr(e, "value", None)
        if declared is None:  # a whole node of the wrong kind: OmegaConf names the value in its message
            return ConfigError(key, value if got is None else got, f"a value of the declared type ({_first_line(e)})")
        return ConfigError(key, value if got is None else got, describe_type(declared))
    return None


def _first_line(e: BaseException) -> str:
    return next((line.strip() for line in str(e).split("\n") if line.strip()), type(e).__name__)


def lookup(node: Any, dotted: str) -> Any:
    """The value at ``a.b.c`` in a plain config tree, or None."""
    for part in filter(None, dotted.split(".")):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _override_value(overrides: Sequence[str], key: str) -> Any:
    """The value the command line gave ``key`` (``+key=v``, ``++key=v`` or ``key=v``), else None."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    for o in overrides:
        k, sep, v = o.lstrip("+~").partition("=")
        if sep and k == key:
            try:
                return OverridesParser.create().parse_override(o).value()
            except Exception:  # not parseable on its own: show it as typed
                return v
    return None


def summarize(e: BaseException) -> str:
    """Hydra's message folded into one line: the details OmegaConf adds and search paths dropped."""
    parts = []
    for line in str(e).split("\n"):
        line = printable(line.strip())
        if line.startswith("Config search path"):
            break
        if line and not line.startswith(("full_key:", "object_type=", "reference_type=", "provider=")):
            parts.append(line)
    return " ".join(parts) or type(e).__name__


def error_line(e: BaseException, overrides: Sequence[str] = ()) -> str:
    """One line for a config error from us, Hydra or OmegaConf: ``key=value: expected ...``.

    ``overrides`` (the command line) supply the value when Hydra's error does not carry it.
    """
    from hydra.errors import MissingConfigException, OverrideParseException

    if isinstance(e, ConfigError):
        return str(e)
    if isinstance(e, OverrideParseException):
        return printable(f"{e.override}: expected an override key=value in Hydra's grammar ({_first_line(e)})")
    if isinstance(e, MissingConfigException) and e.missing_cfg_file and e.options:
        group, _, option = e.missing_cfg_file.rpartition("/")
        from . import registry

        if group in registry.KINDS and registry.unavailable_message(group, option):  # a plugin package failed to load
            return printable(registry.unavailable_message(group, option))
        if group:
            return str(ConfigError(group, option, "one of " + ", ".join(e.options)))
    cause = e.__cause__
    if cause is not None:
        err = from_omegaconf(cause)
        if err is not None:
            if err.value is None:
                err = ConfigError(err.key, _override_value(overrides, err.key), err.expected)
            return str(err)
        return f"{summarize(e)} ({summarize(cause)})"
    err = from_omegaconf(e)  # an OmegaConf error raised directly
    return str(err) if err is not None else summarize(e)


# -- shared config pieces -------------------------------------------------------------------------

@dataclass
class Grid:
    """An evenly spaced grid: ``n`` points from ``min`` to ``max`` inclusive."""

    min: float = 0.0
    max: float = 1.0
    n: int = 2

    def check(self, prefix: str) -> None:
        if integer(self.n) or self.n < 2:
            raise ConfigError(f"{prefix}.n", self.n, "an integer >= 2 (a grid needs at least two points)")
        for k in ("min", "max"):
            if finite(getattr(self, k)):
                raise ConfigError(f"{prefix}.{k}", getattr(self, k), "a finite number")
        if not self.max > self.min:
            raise ConfigError(f"{prefix}.max", self.max, f"a number > {prefix}.min={self.min}")

    @property
    def step(self) -> float:
        return (self.max - self.min) / (self.n - 1)


@dataclass
class PluginConfig:
    """Base of every plugin config: ``name`` selects the registered plugin."""

    name: str = "?"


def _positive_int(v: Any) -> str | None:
    return None if isinstance(v, int) and not isinstance(v, bool) and v > 0 else "an integer > 0"


@dataclass
class LearnerConfig(PluginConfig):
    """Base of every learner config: what the job needs of any learner, its exploration schedule
    eps_k = exp(-(k - eps_offset) kappa / K) over K = ``episodes`` training episodes (beta = eps)."""

    episodes: int = field(2000, check=_positive_int, doc="training episodes K per run")
    eps_kappa: float = field(23.965858, check=nonneg, doc="eps_k = exp(-(k - eps_offset) kappa / K); 8 ln 20")
    eps_offset: int = field(1, check=lambda v: None if v in (0, 1) else "0 or 1",
                            doc="1: the original's (k - 1); 0: the paper's k")


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted keys of a (nested) config's leaves; a list is one leaf, as text (one table cell, one param)."""
    if isinstance(node, dict):
        out: dict[str, Any] = {}
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: str(node) if isinstance(node, (list, tuple)) else node}
