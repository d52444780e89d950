"""JAX's persistent compilation cache, on by default for every hrljax process.

Compiling one experiment's program takes seconds to a minute; the cache makes the
second run of the same program (a resumed sweep, a rerun with more seeds, the test
suite's subprocesses) skip it. Location: ``$HRLJAX_CACHE_DIR/jax`` or
``~/.cache/hrljax/jax``; set ``HRLJAX_NO_CACHE=1`` to turn it off.
"""

from __future__ import annotations

import os
from pathlib import Path

_done = False


def cache_dir() -> Path:
    return Path(os.environ.get("HRLJAX_CACHE_DIR", Path.home() / ".cache" / "hrljax")) / "jax"


def enable_compilation_cache() -> Path | None:
    global _done
    if os.environ.get("HRLJAX_NO_CACHE"):
        return None
    import jax

    path = Path(os.environ.get("JAX_COMPILATION_CACHE_DIR", cache_dir()))
    if not _done:
        path.mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", str(path))
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
        _done = True
    return path
