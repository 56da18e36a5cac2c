"""JAX runtime set-up shared by the CLI, tests and benchmarks (called explicitly, never at import).

- ``set_host_device_count(n)``: split the CPU into ``n`` XLA host devices (must run before JAX
  initialises its backends); the env batch shards over them.
- ``enable_compilation_cache(path)``: JAX's persistent compilation cache, so a second process
  with the same shapes skips the 15-45 s XLA compiles of the MJX step.
"""

from __future__ import annotations

import os
from pathlib import Path

DEFAULT_CACHE_DIR = Path(os.environ.get("ATSD3_JAX_CACHE", Path.home() / ".cache" / "atsd3_jax" / "jax"))


def set_host_device_count(n: int) -> None:
    """Ask XLA:CPU for ``n`` host devices; a no-op once JAX has started its CPU backend."""
    flags = os.environ.get("XLA_FLAGS", "")
    key = "--xla_force_host_platform_device_count"
    parts = [f for f in flags.split() if not f.startswith(key)]
    parts.append(f"{key}={int(n)}")
    os.environ["XLA_FLAGS"] = " ".join(parts)


def enable_compilation_cache(path: str | Path | None = None, min_compile_time_s: float = 1.0) -> Path:
    """Turn on JAX's persistent compilation cache at ``path`` (default ``~/.cache/atsd3_jax/jax``)."""
    import jax

    cache = Path(path) if path is not None else DEFAULT_CACHE_DIR
    cache.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(cache))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_compile_time_s)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return cache


def program_cache_dir() -> Path | None:
    """Where exported programs live (``atsd3_jax.training.program_cache``): ``programs/`` inside the
    compilation cache, once ``enable_compilation_cache`` has turned it on; None otherwise, or with
    ``ATSD3_JAX_PROGRAM_CACHE=off``."""
    import jax

    directory = jax.config.jax_compilation_cache_dir
    if not directory or os.environ.get("ATSD3_JAX_PROGRAM_CACHE", "").lower() == "off":
        return None
    return Path(directory) / "programs"


def start_jax(devices: int = 1, cache: bool = True):
    """Set up a fresh process: ``devices`` XLA host devices (if > 1), the compilation cache; returns ``jax``."""
    if devices > 1:
        set_host_device_count(devices)
    import jax

    if cache:
        enable_compilation_cache()
    return jax
