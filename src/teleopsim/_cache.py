"""Where Numba keeps teleopsim's compiled kernels.

Numba's on-disk cache (``cache=True``) is keyed on each function's own source file: when a
kernel in another file changes, a cached caller (e.g. the batch loop calling the single-run
loop) would be loaded stale. teleopsim therefore caches into a directory named after a hash
of all its kernel sources and of the Numba version, so that any change to any kernel gives a
fresh cache. Setting ``NUMBA_CACHE_DIR`` yourself overrides this.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_KERNEL_FILES = (
    "models/_kernels.py",
    "models/_rigid_kernels.py",
    "channels/_kernels.py",
    "controllers/_kernels.py",
    "sim/_kernel.py",
    "sim/_metrics.py",
    "sim/batch.py",
)


def kernel_fingerprint() -> str:
    """A short hash of the kernel sources and the Numba version."""
    import numba

    root = Path(__file__).resolve().parent
    h = hashlib.sha256(numba.__version__.encode())
    for rel in _KERNEL_FILES:
        h.update((root / rel).read_bytes())
    return h.hexdigest()[:16]


def configure_cache() -> None:
    """Point Numba's cache at a directory keyed on :func:`kernel_fingerprint`.

    Must run before any kernel module is imported. Does nothing if ``NUMBA_CACHE_DIR`` is set.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    target = base / "teleopsim" / "numba" / kernel_fingerprint()
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home: keep Numba's default locations
        return
    numba.config.CACHE_DIR = str(target)
