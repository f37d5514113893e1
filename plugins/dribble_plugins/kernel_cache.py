"""Keep numba's disk cache of a kernel honest.

numba invalidates a cached kernel only when its own source file changes, but our kernels inline
``register_jitable`` code, overloads and module constants from other modules: the episode
protocol (``dribble.protocol``), the kernel's own package (the model, features, SARSA, selection,
sources, the learners' records) and the package of every plugin whose record the kernel is
compiled for, which brings that record's overloads (a third-party simulator, transfer or source).

So a kernel compiled with :func:`cached` keeps each compiled signature in files named by
:func:`kernel_digest`: a digest of every source file of those packages, the record types' found in
the signature itself. An edit of any of them changes the name, and the kernel is compiled afresh;
the files of the same packages' older digests are removed then. Every ``.py`` file of a package
counts, so no module of it can be left out, now or when one is added. The names also keep apart the signatures of
different packages: numba reads the types of every signature of an index file, and one whose
package is gone (an uninstalled plugin) would break the index of the others.
"""
from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

from numba import types
from numba.core.caching import FunctionCache, IndexDataCacheFile

import dribble.protocol

# framework modules every kernel compiles in: the episode protocol
COMPILED_IN = (Path(dribble.protocol.__file__).resolve(),)


def record_classes(arg_types) -> set[type]:
    """The record classes (``typing.NamedTuple``) of numba ``arg_types``, nested records included."""
    found, todo = set(), list(arg_types)
    while todo:
        t = todo.pop()
        if isinstance(t, types.BaseNamedTuple):
            found.add(t.instance_class)
        if isinstance(t, types.BaseTuple):
            todo.extend(t.types)
    return found


def package_root(module_file: str | Path) -> Path:
    """The folder of the top-level package of a module file (the file itself when in no package)."""
    module = Path(module_file).resolve()
    root = module.parent
    if not (root / "__init__.py").exists():
        return module
    while (root.parent / "__init__.py").exists():
        root = root.parent
    return root


def _files(root: Path) -> list[tuple[str, Path]]:
    """``(name, path)`` of the package's every ``.py`` file (or of the lone module)."""
    if not root.is_dir():
        return [(root.name, root)]
    files = [p for p in root.rglob("*.py") if "__pycache__" not in p.parts]
    return sorted((f"{root.name}/{p.relative_to(root).as_posix()}", p) for p in files)


def compiled_packages(module_file: str | Path, arg_types=()) -> list[Path]:
    """The package roots a kernel of ``module_file`` compiles in for arguments of ``arg_types``."""
    roots = {package_root(module_file)}
    for cls in record_classes(arg_types):
        try:
            roots.add(package_root(inspect.getfile(cls)))
        except TypeError:  # a class of no file (an interactive session's): nothing to hash
            pass
    return sorted(roots)


def kernel_digest(module_file: str | Path, arg_types=()) -> str:
    """sha256 over the names and contents of every source file of the kernel module's top-level
    package, of the record types' packages in ``arg_types`` and of the episode protocol."""
    h = hashlib.sha256()
    files = [f for root in compiled_packages(module_file, arg_types) for f in _files(root)]
    for name, path in files + [(f"dribble/{p.name}", p) for p in COMPILED_IN]:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


class RecordCache(FunctionCache):
    """numba's cache of one kernel, in files named by the packages compiled in for each signature
    (``<function>.<packages>-<digest>.nbi``, and its ``.nbc`` data files)."""

    def _use_files(self, sig):
        arg_types = getattr(sig, "args", sig)
        module = inspect.getfile(self._py_func)
        roots = compiled_packages(module, arg_types)
        packages = hashlib.sha256("\0".join(map(str, roots)).encode()).hexdigest()[:8]
        digest = kernel_digest(module, arg_types)[:16]
        base = self._impl.filename_base
        self._cache_file = IndexDataCacheFile(cache_path=self._cache_path, filename_base=f"{base}.{packages}-{digest}",
                                              source_stamp=self._impl.locator.get_source_stamp())
        return Path(module).stem, packages, digest

    def load_overload(self, sig, target_context):
        self._use_files(sig)
        return super().load_overload(sig, target_context)

    def save_overload(self, sig, data):
        stem, packages, digest = self._use_files(sig)
        try:  # the same packages' files of other digests, and any from before this naming, are stale
            for f in Path(self._cache_path).glob(f"{stem}.*.nb[ic]"):
                tag = f.name.split(".")[-3] if f.name.endswith(".nbc") else f.name.split(".")[-2]
                if (tag.startswith(f"{packages}-") and tag != f"{packages}-{digest}") or "-" not in tag:
                    f.unlink()
        except OSError:  # a read-only install: numba then caches in the user's cache folder
            pass
        super().save_overload(sig, data)


def cached(dispatcher):
    """``@cached`` above ``@njit(cache=True)``: the kernel's disk cache is a :class:`RecordCache`."""
    dispatcher._cache = RecordCache(dispatcher.py_func)
    return dispatcher
