"""Keep numba's disk cache of a kernel module honest.

numba invalidates a cached kernel only when its own source file changes, but our kernels inline
``register_jitable`` code and module constants from other modules (the episode protocol, the
model, features, SARSA, selection, sources, the learners' records). A digest of every source file
of the kernel's whole package, and of the framework's episode protocol (``dribble.protocol``), is
kept beside the cache, so no module it compiles in can be left out, now or when one is added;
when any file changed, that module's cached kernels are removed before numba looks at them.
The files are listed by :func:`dribble.fingerprint.source_files`, as for the results' fingerprint.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import dribble.protocol
from dribble.fingerprint import source_files

# framework modules every kernel compiles in: the episode protocol
COMPILED_IN = (Path(dribble.protocol.__file__).resolve(),)

def kernel_digest(module_file: str) -> str:
    """sha256 over the names and contents of every source file of the kernel module's top-level package."""
    module = Path(module_file).resolve()
    root = module.parent
    while (root.parent / "__init__.py").exists():  # up to the top-level package
        root = root.parent
    files = source_files(root.name) if (root / "__init__.py").exists() else []
    files = (files or [(module.name, module)]) + [(f"dribble/{p.name}", p) for p in COMPILED_IN]
    h = hashlib.sha256()
    for name, path in files:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def drop_stale_cache(module_file: str) -> None:
    """Call at the top of a kernel module, before its ``@njit(cache=True)`` functions are defined."""
    module = Path(module_file).resolve()
    digest = kernel_digest(module_file)
    cache = module.parent / "__pycache__"
    stamp = cache / f"{module.stem}.kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for f in cache.glob(f"{module.stem}.*.nb[ic]"):
            f.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then caches in the user's cache folder
        pass
