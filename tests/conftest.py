"""Test-session settings: one persistent compilation cache for the whole session, in a
fresh temporary folder (never the user's cache, never a previous session's), shared by
the in-process tests and the CLI subprocesses they start (``jaxnav.compile_cache``).

Many tests compile the same programs (the tiny trainer config in-process and again
through ``python -m jaxnav.train``, the evaluator per vehicle); on 2 CPU cores compiling
is most of the suite's time.
"""

import os
import shutil
import tempfile

# LLVM at -O1 instead of -O3, without its expensive passes, and XLA:CPU's loop emitters
# instead of its fusion emitters: the suite's programs compile in about half the time
# (the tiny trainer's first chunk 31.6 s at the defaults, 19.3 s at -O1, 16.8-17.0 s with
# all three against 23.7-24.2 s at -O1 alone, alternating) and run about as fast at the
# tests' small shapes; results move by ~1e-6, within every test's tolerance. Set before
# any computation, and inherited by the CLI subprocesses the tests start. (XLA flags of
# jax 0.10; an XLA that no longer knows one refuses to start: drop that one here.)
TEST_XLA_FLAGS = ("--xla_backend_optimization_level=1 --xla_llvm_disable_expensive_passes=true "
                  "--xla_cpu_use_fusion_emitters=false")
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

# pytest-xdist workers inherit the controller's environment: one cache for all of them.
if "PYTEST_XDIST_WORKER" in os.environ and "JAXNAV_COMPILATION_CACHE" in os.environ:
    _CACHE = os.environ["JAXNAV_COMPILATION_CACHE"]
else:
    _CACHE = tempfile.mkdtemp(prefix="jaxnav-test-xla-")
    os.environ["JAXNAV_COMPILATION_CACHE"] = _CACHE

from jaxnav import compile_cache  # noqa: E402  (after the variable it reads)

compile_cache.enable()


def pytest_sessionfinish(session, exitstatus):
    if "PYTEST_XDIST_WORKER" not in os.environ:
        shutil.rmtree(_CACHE, ignore_errors=True)
