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
_warp_done = False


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


def configure_warp() -> None:
    """Quiet NVIDIA Warp (MuJoCo Warp, ``env.mjx_impl = "warp"``) and keep its compiled kernels
    beside JAX's programs (``$HRLJAX_CACHE_DIR/warp``), before Warp first initialises.

    Once per process (every MJX env built on Warp calls it): Warp resolves the folder when
    it initialises, to a subfolder named after its version, and setting it again afterwards
    sent the kernels built from then on to the unversioned folder (where Warp warns of
    "artifacts from a previous Warp version"). Where a kernel was kept then depended on
    what the process had built before its second env, and a process building them in
    another order compiled them again (about 90 s on two CPU cores)."""
    global _warp_done
    if _warp_done:
        return
    _warp_done = True
    import warp as wp

    if hasattr(wp, "LOG_WARNING"):  # Warp >= 1.20 has log levels, before it a quiet flag
        wp.config.log_level = wp.LOG_WARNING
    else:
        wp.config.quiet = True
    if not os.environ.get("HRLJAX_NO_CACHE"):
        path = cache_dir().parent / "warp"
        path.mkdir(parents=True, exist_ok=True)
        wp.config.kernel_cache_dir = str(path)
