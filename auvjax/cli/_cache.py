"""The persistent compilation cache of the command line.

Compiling the closed loop takes most of a short run (``auvjax simulate`` of the paper:
about 7 s of XLA compilation); JAX can keep compiled programs on disk and reuse them
when the same program is compiled again, by a later run. The command line turns that
cache on, in the user's cache directory:

- ``$JAX_COMPILATION_CACHE_DIR`` if set: JAX's own setting, left to JAX;
- else ``$AUVJAX_CACHE_DIR`` if set: the directory to use; empty, ``0``, ``off``,
  ``no``, ``false`` or ``none`` turn the cache off;
- else ``$XDG_CACHE_HOME/auvjax/jax``, ``$XDG_CACHE_HOME`` defaulting to ``~/.cache``.

Programs that compile in under ``$AUVJAX_CACHE_MIN_COMPILE_S`` seconds are not stored;
the default 0 stores every program, the figures' small ones too, so that a second run
loads rather than compiles them. The Python API leaves JAX's settings alone: a library
does not write to the user's disk unasked.
"""

from __future__ import annotations

import os
from typing import Mapping, Optional

import jax

__all__ = ["cache_dir", "enable_compile_cache", "CACHE_HELP"]

_OFF = ("", "0", "off", "no", "false", "none")

#: The paragraph of ``auvjax --help`` that describes the cache.
CACHE_HELP = (
    "compilation cache: compiled programs are kept in $AUVJAX_CACHE_DIR, default "
    "$XDG_CACHE_HOME/auvjax/jax (~/.cache/auvjax/jax), so that a second run of the same "
    "command skips most of the compilation. AUVJAX_CACHE_DIR=off (or empty, 0) disables "
    "it; an explicit JAX_COMPILATION_CACHE_DIR takes precedence. The cache may be deleted at "
    "any time.")


def cache_dir(env: Optional[Mapping[str, str]] = None) -> Optional[str]:
    """The directory of the command line's compilation cache, from ``env`` (default
    ``os.environ``): a path, or None when the cache is off or left to JAX (see the
    module docstring for the order)."""
    env = os.environ if env is None else env
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return None  # JAX reads it itself
    if "AUVJAX_CACHE_DIR" in env:
        value = env["AUVJAX_CACHE_DIR"].strip()
        return None if value.lower() in _OFF else os.path.expanduser(value)
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "auvjax", "jax")


def enable_compile_cache(env: Optional[Mapping[str, str]] = None) -> Optional[str]:
    """Point JAX's persistent compilation cache at :func:`cache_dir` (before the first
    compilation). Returns the directory, or None when nothing was changed. A directory
    that cannot be created leaves the cache off (a cache must never stop a run)."""
    env = os.environ if env is None else env
    path = cache_dir(env)
    if path is None:
        return None
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    min_s = env.get("AUVJAX_CACHE_MIN_COMPILE_S", "0")
    try:
        min_s = max(0.0, float(min_s))
    except ValueError:
        raise ValueError(f"AUVJAX_CACHE_MIN_COMPILE_S must be a number of seconds, got "
                         f"{min_s!r}") from None
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_s)
    return path
