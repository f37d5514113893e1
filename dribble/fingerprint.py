"""A fingerprint of the code that produces a job's numbers.

A stored run or a complete job may be reused only by the code that made it. The fingerprint
hashes the source file of every module a job imports: ``dribble.job`` and the modules of its plugins
(built-in or external, found from the registered classes' modules), followed through every import of
ours (inside functions too, with their parent packages; a project's own helper modules as well).
Installed third-party distributions count by name and version, those that a module of ours imports
when it is imported (numba, numpy, pymunk, pandas, ...); a library imported only inside a function
(gymnasium for the adapters, mlflow for a tracker) is optional and does not count, nor does a module
of ours the job never imports. Python's version counts. Computed once per process and per set of
roots: the cost is hashing a few hundred kilobytes of source, once. :func:`changes` says what
differs between two fingerprints, for the log of a job or run that is not reused.

One mechanism serves the store, job completeness and the kernel cache
(``dribble_plugins.kernel_cache`` hashes every file of the packages compiled into a kernel likewise).
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.machinery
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


@functools.lru_cache(maxsize=None)
def _version(top: str) -> str | None:
    for dist in _distributions().get(top, []):
        try:
            return f"{dist} {metadata.version(dist)}"
        except metadata.PackageNotFoundError:
            continue
    return None


# -- a job's fingerprint: the modules it imports ------------------------------------------------------
def _spec(name: str):
    """The spec of module ``name`` without importing anything: ``importlib.util.find_spec`` imports the
    parent packages of a name that is not imported yet (and a name ``from m import x`` gives, ``m.x``,
    can make it import ``m``), which can cost a job an optional library and most of a second."""
    module = sys.modules.get(name)
    if module is not None:
        return getattr(module, "__spec__", None)
    parent, _, last = name.rpartition(".")
    if parent:
        parent_spec = _spec(parent)
        if parent_spec is None or not parent_spec.submodule_search_locations:
            return None  # not a package: ``name`` is an attribute of a module, or nothing
        path = list(parent_spec.submodule_search_locations)
    else:
        path = None
    return importlib.machinery.PathFinder.find_spec(last, path)


def _module_file(name: str) -> Path | None:
    """The source file of module ``name`` (a package's ``__init__.py``), or None."""
    try:
        spec = _spec(name)
    except (ImportError, ValueError, AttributeError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def _module_imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """What module ``name`` imports: every module named anywhere in it (relative ones resolved), and the
    top-level names it imports when it is imported (outside functions: what it cannot run without)."""
    try:
        tree = ast.parse(path.read_bytes(), filename=str(path))
    except (SyntaxError, ValueError, OSError):
        return set(), set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    anywhere, at_import = set(), set()

    def visit(node: ast.AST, in_function: bool) -> None:
        named = []
        if isinstance(node, ast.Import):
            named = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1]) if node.level else ""
            target = ".".join(p for p in (base, node.module or "") if p)
            named = [target, *(f"{target}.{a.name}" for a in node.names)]
        anywhere.update(named)
        if not in_function:
            at_import.update(n.split(".")[0] for n in named if n)
        inner = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, False)
    return anywhere, at_import


@functools.lru_cache(maxsize=None)
def _own(top: str, packages: frozenset[str], stdlib: frozenset[str] = frozenset()) -> bool:
    """Whether top-level module ``top`` is code of ours, hashed by file: a package of ``packages``, or a
    local module that is no installed distribution (a project's helper). Installed ones count by version."""
    if top in packages:
        return True
    if top in stdlib:
        return False
    files = source_files(top)
    return bool(files) and not _installed(files[0][1])


@functools.lru_cache(maxsize=None)
def modules_fingerprint(roots: frozenset[str], packages: frozenset[str]) -> dict:
    """``{"digest", "sources": {module: digest}, "versions", "python"}`` of the modules of ``packages``
    (top-level names: the framework and the plugins' packages) that ``roots`` (module names) import,
    followed through every import, inside functions too, with their parent packages; and the versions
    of the installed distributions those modules import when they are imported (an optional library
    a function imports, such as gymnasium for the adapters or mlflow for a tracker, does not count)."""
    todo, seen, sources, versions = sorted(roots), set(), {}, set()
    stdlib = frozenset(sys.stdlib_module_names) | frozenset(sys.builtin_module_names) | {"__future__"}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _module_file(name)
        if path is None:
            continue
        sources[name] = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        anywhere, at_import = _module_imports(name, path)
        parents = [".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)]
        todo += sorted({m for m in (*anywhere, *parents) if _own(m.split(".")[0], packages, stdlib)} - seen)
        for top in at_import - stdlib:
            if not _own(top, packages, stdlib):
                v = _version(top)
                if v:
                    versions.add(v)
    for name in ALWAYS:
        v = _version(name)
        if v:
            versions.add(v)
    python = sys.version.split()[0]
    blob = repr((sorted(sources.items()), sorted(versions), python)).encode()
    return {"digest": hashlib.sha256(blob).hexdigest()[:20], "sources": dict(sorted(sources.items())),
            "versions": sorted(versions), "python": python}


def changes(old: dict | None, new: dict) -> str:
    """What differs between two fingerprints, one line: the modules edited, added or removed, the
    libraries whose versions changed, Python ("dribble_plugins.simulators.model edited; numba 0.60.0 -> 0.61.0")."""
    if not isinstance(old, dict) or not isinstance(old.get("sources"), dict):
        return "the earlier code's fingerprint does not say what it covered"
    parts = []
    a, b = old["sources"], new["sources"]
    edited = sorted(m for m in a.keys() & b.keys() if a[m] != b[m])
    for what, names in (("edited", edited), ("now imported", sorted(b.keys() - a.keys())),
                        ("no longer imported", sorted(a.keys() - b.keys()))):
        if names:
            parts.append(f"{', '.join(names[:5])}{' and more' if len(names) > 5 else ''} {what}")
    va = {v.rsplit(" ", 1)[0]: v.rsplit(" ", 1)[-1] for v in old.get("versions") or []}
    vb = {v.rsplit(" ", 1)[0]: v.rsplit(" ", 1)[-1] for v in new.get("versions") or []}
    for lib in sorted(va.keys() | vb.keys()):
        if va.get(lib) != vb.get(lib):
            parts.append(f"{lib} {va.get(lib, 'absent')} -> {vb.get(lib, 'absent')}")
    if old.get("python") != new.get("python"):
        parts.append(f"Python {old.get('python')} -> {new.get('python')}")
    return "; ".join(parts) or "the fingerprint's digest differs"


def plugin_packages(entries: Iterable) -> set[str]:
    """Top-level packages of the modules that define these registry entries' classes and configs."""
    tops = set()
    for entry in entries:
        for cls in (entry.cls, entry.config_cls):
            module = sys.modules.get(cls.__module__)
            name = getattr(module, "__name__", cls.__module__)
            tops.add(name.split(".")[0])
    return tops


def plugin_modules(entries: Iterable) -> set[str]:
    """The modules that define these registry entries' classes and configs."""
    return {cls.__module__ for entry in entries for cls in (entry.cls, entry.config_cls)}


def code_fingerprint(entries: Iterable = ()) -> dict:
    """The fingerprint of a job's code: ``dribble.job`` and the modules of the plugins behind ``entries``
    (registry entries), with everything of ours they import (:func:`modules_fingerprint`)."""
    entries = list(entries)
    return modules_fingerprint(frozenset({"dribble.job", *plugin_modules(entries)}),
                               frozenset({"dribble", *plugin_packages(entries)}))


def clear_cache() -> None:
    """Forget computed fingerprints (after source files changed in this process; tests)."""
    modules_fingerprint.cache_clear()
    _own.cache_clear()
    _distributions.cache_clear()
    _version.cache_clear()
