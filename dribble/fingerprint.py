"""A fingerprint of the code that produces a job's numbers.

A stored run or a complete job may be reused only by the code that made it. The fingerprint
hashes the source files of the framework (the ``dribble`` package), of every plugin package a job
uses (built-in or external, found from the registered classes' modules) and, transitively, of
every other module those files import that is not an installed third-party distribution (a
project's own helper modules). Installed third-party distributions they import (numba, numpy,
pymunk, ...) count by name and version, and so does Python. Computed once per process and per
set of packages: the cost is hashing a few hundred kilobytes of source, once.

One mechanism serves the store, job completeness and the kernel cache
(``dribble_plugins.kernel_cache`` hashes every file of the packages compiled into a kernel likewise).
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import sys
import sysconfig
from importlib import metadata
from pathlib import Path
from typing import Iterable

# Installed distributions live here; their code counts by version, not by file.
_SITE = {Path(p).resolve() for p in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}}
_SITE |= {Path(p).resolve() for p in sys.path if p and Path(p).name in ("site-packages", "dist-packages")}
# The versions that always count, whether or not a hashed file imports them.
ALWAYS = ("numba", "numpy")


def source_files(top: str) -> list[tuple[str, Path]]:
    """``(name, path)`` of the ``.py`` files of top-level module or package ``top``, names relative to
    the package's folder (empty for a builtin or compiled module, or one that is not there)."""
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return []
    if spec is None:
        return []
    if spec.submodule_search_locations:  # a package: every file in it, so none can be forgotten
        files = {}
        for root in map(Path, spec.submodule_search_locations):
            for p in root.rglob("*.py"):
                if "__pycache__" not in p.parts:
                    files.setdefault(p.relative_to(root).as_posix(), p)
        return sorted(files.items())
    if spec.origin and spec.origin.endswith(".py"):
        return [(Path(spec.origin).name, Path(spec.origin))]
    return []


def _installed(path: Path) -> bool:
    return any(site == path or site in path.parents for site in _SITE)


def _imports(path: Path) -> set[str]:
    """Top-level names of the absolute imports of one source file."""
    try:
        tree = ast.parse(path.read_bytes(), filename=str(path))
    except (SyntaxError, ValueError, OSError):
        return set()
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@functools.lru_cache(maxsize=None)
def _distributions() -> dict[str, list[str]]:
    return metadata.packages_distributions()


def _version(top: str) -> str | None:
    for dist in _distributions().get(top, []):
        try:
            return f"{dist} {metadata.version(dist)}"
        except metadata.PackageNotFoundError:
            continue
    return None


@functools.lru_cache(maxsize=None)
def fingerprint_of(packages: frozenset[str]) -> dict:
    """``{"digest": hex, "sources": {package: digest}, "versions": [...], "python": ...}`` for ``packages``
    (top-level module names) and what their files import."""
    todo, seen = sorted(packages), set()
    sources: dict[str, str] = {}
    versions: set[str] = set()
    stdlib = set(sys.stdlib_module_names) | set(sys.builtin_module_names)
    while todo:
        top = todo.pop()
        if top in seen or top in stdlib or top == "__future__":
            continue
        seen.add(top)
        files = source_files(top)
        if top not in packages and (not files or _installed(files[0][1])):
            v = _version(top)  # a third-party distribution, or a module without source
            if v:
                versions.add(v)
            continue
        h = hashlib.sha256()
        for name, f in files:
            h.update(name.encode() + b"\0" + f.read_bytes() + b"\0")
            todo += sorted(_imports(f) - seen)
        v = _version(top)
        sources[top] = h.hexdigest()[:16] + (f" ({v})" if v else "")
    for name in ALWAYS:
        v = _version(name)
        if v:
            versions.add(v)
    python = sys.version.split()[0]
    blob = repr((sorted(sources.items()), sorted(versions), python)).encode()
    return {"digest": hashlib.sha256(blob).hexdigest()[:20], "sources": sources, "versions": sorted(versions),
            "python": python}


def plugin_packages(entries: Iterable) -> set[str]:
    """Top-level packages of the modules that define these registry entries' classes and configs."""
    tops = set()
    for entry in entries:
        for cls in (entry.cls, entry.config_cls):
            module = sys.modules.get(cls.__module__)
            name = getattr(module, "__name__", cls.__module__)
            tops.add(name.split(".")[0])
    return tops


def code_fingerprint(entries: Iterable = ()) -> dict:
    """The fingerprint of the framework and of the plugins behind ``entries`` (registry entries)."""
    return fingerprint_of(frozenset({"dribble", *plugin_packages(entries)}))


def clear_cache() -> None:
    """Forget computed fingerprints (after source files changed in this process; tests)."""
    fingerprint_of.cache_clear()
    _distributions.cache_clear()
