"""JAX's persistent compilation cache for the command-line tools.

Compiling dominates a short run on a CPU (a robustness suite compiles one program per
vehicle, ~15-25 s each on 2 cores); the second run of the same code on the same machine
loads them from disk instead. The CLIs switch it on; the library never does.

    JAXNAV_COMPILATION_CACHE=DIR   cache folder (default ``$XDG_CACHE_HOME/jaxnav/xla``,
                                   else ``~/.cache/jaxnav/xla``)
    JAXNAV_COMPILATION_CACHE=off   no cache
    JAX_COMPILATION_CACHE_DIR      JAX's own setting, if given, wins
"""

from __future__ import annotations

import os

ENV_VAR = "JAXNAV_COMPILATION_CACHE"
_OFF = ("0", "off", "false", "no", "none")


def default_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxnav", "xla")


def enable() -> str | None:
    """Switch the cache on (before the first compile) -> its folder, or None when off."""
    setting = os.environ.get(ENV_VAR, "").strip()
    if setting.lower() in _OFF:
        return None
    import jax  # imported by the CLIs' main() only, so --help and errors stay fast

    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    path = setting or default_dir()
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None  # an unwritable cache only costs the compile, as without one
    jax.config.update("jax_compilation_cache_dir", path)
    # Programs that compile in under a second are not worth a disk entry.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    return path
