"""The CLIs' persistent compilation cache: on by default, a folder of the user's choice, off on request."""

import os
import subprocess
import sys

SCRIPT = """
import jax
from jaxnav import compile_cache
print(compile_cache.enable(), jax.config.jax_compilation_cache_dir)
"""


def _run(env_value, tmp_path):
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    if env_value is None:
        env.pop("JAXNAV_COMPILATION_CACHE", None)
    else:
        env["JAXNAV_COMPILATION_CACHE"] = env_value
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_cache_default_folder_chosen_folder_and_off(tmp_path):
    default = str(tmp_path / "xdg" / "jaxnav" / "xla")
    assert _run(None, tmp_path) == [default, default] and os.path.isdir(default)
    chosen = str(tmp_path / "mine")
    assert _run(chosen, tmp_path) == [chosen, chosen]
    assert _run("off", tmp_path)[0] == "None"
