"""One registry per plugin kind, filled through the ``dribble.plugins`` entry-point group.

A plugin is a class plus a typed config dataclass, registered under a short name::

    @register("transfer", "cosh", CoShConfig)
    class CoSh(Transfer): ...

Registration also stores the config in Hydra's ``ConfigStore`` under the kind's group, so the
plugin is selectable as ``transfer=cosh`` with no YAML file. Built-in plugins are found the same
way as a user's: the package named by an entry point in group ``dribble.plugins`` is imported,
and importing it runs its ``@register`` decorators. Discovery is lazy and per process, so it also
happens inside launcher worker processes (joblib, submitit), which never compose a config.
"""
from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Callable

KINDS = ("simulator", "learner", "q_init", "transfer", "source")
ENTRY_POINT_GROUP = "dribble.plugins"


class RegistryError(KeyError):
    """An unknown kind or name, or a name registered twice."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class Entry:
    kind: str
    name: str
    cls: type
    config_cls: type
    origin: str  # the module that registered it (shown by ``dribble-plugins``)
    package: str = ""  # the installed distribution whose entry point brought it in, with its version


@dataclass(frozen=True)
class Unavailable:
    """An entry point whose package failed to import: its plugins are unavailable, the others work."""

    entry_point: str  # its name in the dribble.plugins group
    value: str  # the module it names
    package: str  # the distribution and version, when known
    error: str  # the exception, one line
    plugins: tuple[tuple[str, str], ...] = ()  # (kind, name) its source registers, as far as can be read

    @property
    def line(self) -> str:
        origin = f"{self.value}, from {self.package}" if self.package else self.value
        return f"plugin package {self.entry_point!r} ({origin}) failed to load: {self.error}"


_REGISTRY: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
_UNAVAILABLE: dict[str, Unavailable] = {}
_loaded = False
_loading = ""  # the entry point being imported by load_plugins, credited to what it registers


def register(kind: str, name: str, config_cls: type) -> Callable[[type], type]:
    """Class decorator: register ``cls`` as plugin ``name`` of ``kind`` with its config schema."""
    if kind not in KINDS:
        raise RegistryError(f"unknown plugin kind {kind!r}; expected one of {', '.join(KINDS)}")
    if not dataclasses.is_dataclass(config_cls):
        raise TypeError(f"{kind} plugin {name!r}: config must be a dataclass, got {config_cls!r}")

    def decorator(cls: type) -> type:
        if name in _REGISTRY[kind]:
            prev = _REGISTRY[kind][name]
            raise RegistryError(
                f"{kind} plugin {name!r} is already registered by {prev.origin}; "
                f"refusing to overwrite it with {cls.__module__}.{cls.__qualname__}"
            )
        _REGISTRY[kind][name] = Entry(kind, name, cls, config_cls, f"{cls.__module__}.{cls.__qualname__}", _loading)
        _store_config(kind, name, config_cls)
        cls.plugin_name = name
        return cls

    return decorator


def _store_config(kind: str, name: str, config_cls: type) -> None:
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(group=kind, name=name, node=config_cls, provider="dribble")


def _forget_config(kind: str, name: str) -> None:
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().repo.get(kind, {}).pop(f"{name}.yaml", None)


def load_plugins() -> None:
    """Import every package advertised in the ``dribble.plugins`` entry-point group (once).

    A package that fails to import (a missing name, a syntax error, a name taken twice) is reported
    in one line on stderr and kept in :func:`unavailable`: what it registered before failing is
    withdrawn, and every other package and command goes on working.
    """
    global _loaded, _loading
    if _loaded:
        return
    _loaded = True
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        dist = getattr(ep, "dist", None)
        package = f"{dist.name} {dist.version}" if dist is not None else ""
        _loading = package or ep.value
        before = {kind: set(_REGISTRY[kind]) for kind in KINDS}
        try:
            ep.load()
        except Exception as e:
            registered = {(kind, name) for kind in KINDS for name in set(_REGISTRY[kind]) - before[kind]}
            for kind, name in registered:  # withdrawn, and from Hydra's ConfigStore: selecting one fails at once
                del _REGISTRY[kind][name]
                _forget_config(kind, name)
            error = " ".join(f"{type(e).__name__}: {e}".split())
            found = registered | _registered_in_source(ep.value.split(":")[0])
            bad = Unavailable(ep.name, ep.value, package, error, tuple(sorted(found)))
            _UNAVAILABLE[ep.name] = bad
            print(f"dribble: warning: {bad.line}; its plugins are unavailable", file=sys.stderr)
        finally:
            _loading = ""


def unavailable() -> list[Unavailable]:
    """The plugin packages that failed to load in this process."""
    load_plugins()
    return list(_UNAVAILABLE.values())


def unavailable_plugin(kind: str, name: str) -> Unavailable | None:
    """The failed package that provides plugin ``kind=name``, when its source shows it does."""
    return next((u for u in unavailable() if (kind, name) in u.plugins), None)


def unavailable_message(kind: str, name: str) -> str | None:
    """One line for a job that selects ``kind=name`` when a package that failed to load explains it:
    the package's own line when its source registers that name, else every failed package's line."""
    broken = unavailable_plugin(kind, name)
    if broken is not None:
        return f"{kind}={name}: {broken.line}"
    others = unavailable()
    if not others:
        return None
    return f"{kind}={name}: not a registered {kind} (known: {', '.join(names(kind))}); " + "; ".join(
        u.line for u in others)


def _registered_in_source(module: str) -> set[tuple[str, str]]:
    """``(kind, name)`` of each ``@register("kind", "name", ...)`` with literal arguments in the source
    of ``module`` (every file, for a package), read without importing it."""
    import ast
    import importlib.util
    from pathlib import Path

    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return set()
    if spec is None:
        return set()
    if spec.submodule_search_locations:
        files = [f for root in spec.submodule_search_locations for f in Path(root).rglob("*.py")]
    else:
        files = [Path(spec.origin)] if spec.origin and spec.origin.endswith(".py") else []
    found = set()
    for f in files:
        try:
            tree = ast.parse(f.read_bytes())
        except (SyntaxError, ValueError, OSError):
            continue
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and len(node.args) >= 2):
                continue
            fn = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            kind, name = node.args[:2]
            if fn == "register" and all(isinstance(a, ast.Constant) and isinstance(a.value, str) for a in (kind, name)):
                if kind.value in KINDS:
                    found.add((kind.value, name.value))
    return found


def get(kind: str, name: str) -> Entry:
    load_plugins()
    if kind not in KINDS:
        raise RegistryError(f"unknown plugin kind {kind!r}; expected one of {', '.join(KINDS)}")
    try:
        return _REGISTRY[kind][name]
    except KeyError:
        broken = unavailable_plugin(kind, name)
        if broken is not None:
            raise RegistryError(unavailable_message(kind, name)) from None
        known = ", ".join(sorted(_REGISTRY[kind])) or "(none)"
        raise RegistryError(f"unknown {kind} plugin {name!r}; known {kind} plugins: {known}") from None


def names(kind: str) -> list[str]:
    load_plugins()
    return sorted(_REGISTRY[kind])


def entries() -> list[Entry]:
    load_plugins()
    return [e for kind in KINDS for _, e in sorted(_REGISTRY[kind].items())]


def unregister(kind: str, name: str) -> None:
    """Remove a registration (tests only; Hydra's ConfigStore keeps the schema)."""
    _REGISTRY[kind].pop(name, None)


def describe(kinds: tuple[str, ...] = KINDS) -> str:
    """Every registered plugin of ``kinds``: kind=name, the class and package it comes from, and its
    config fields with defaults, nested configs as the dotted keys they are overridden with."""
    lines = []
    for e in entries():
        if e.kind not in kinds:
            continue
        lines.append(f"{e.kind}={e.name}  ({e.origin}{', from ' + e.package if e.package else ''})")
        lines += _field_lines(e.config_cls, prefix="")
    return "\n".join(lines)


def _field_lines(config_cls: type, prefix: str, defaults: Any = None) -> list[str]:
    lines = []
    for f in dataclasses.fields(config_cls):
        if f.name == "name" and not prefix:
            continue
        default: Any = f.default
        if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
            default = f.default_factory()  # type: ignore[misc]
        if defaults is not None:
            default = getattr(defaults, f.name)
        if dataclasses.is_dataclass(default):
            lines += _field_lines(type(default), f"{prefix}{f.name}.", default)
            continue
        doc = f.metadata.get("doc", "")
        lines.append(f"    {prefix}{f.name}: {_type_name(f.type)} = {default!r}" + (f"    # {doc}" if doc else ""))
    return lines


def _type_name(t: Any) -> str:
    return t if isinstance(t, str) else getattr(t, "__name__", repr(t))


USAGE = f"""usage: dribble-plugins [-h] [KIND ...]

Every registered plugin of the given kinds (default: all), with the class and package it comes from
and its config fields with their defaults, as the keys a job overrides (transfer.spread=1.5).

kinds: {', '.join(KINDS)}
options:
  -h, --help  show this help and exit"""


def main(argv: list[str] | None = None) -> int:
    """``dribble-plugins [KIND ...]``: list the registered plugins (of the given kinds) with their configs."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "-h" in args or "--help" in args:
        print(USAGE)
        return 0
    kinds = tuple(args) or KINDS
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        print(f"dribble-plugins: unknown kind {unknown[0]!r}; expected one of {', '.join(KINDS)} "
              "(dribble-plugins --help)", file=sys.stderr)
        return 2
    try:
        print(describe(kinds))
        broken = unavailable()
        if broken:
            print("\nunavailable:")
            for u in broken:
                shown = ", ".join(f"{k}={n}" for k, n in u.plugins if k in kinds)
                print(f"  {u.line}" + (f"  (provides {shown})" if shown else ""))
    except BrokenPipeError:  # piped into head
        sys.stderr.close()
    return 0


if __name__ == "__main__":
    # ``python -m dribble.registry`` runs this file as __main__, a second copy of the module; the
    # plugins register into ``dribble.registry``, so list that one.
    from dribble.registry import main as _main

    sys.exit(_main())
