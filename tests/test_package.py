"""Import hygiene: the onboard-facing modules never import JAX or brax."""

import subprocess
import sys

from tests.blocker import BLOCK


def test_core_math_imports_without_jax():
    modules = "jaxnav, jaxnav.geo, jaxnav.world, jaxnav.lidar, jaxnav.vehicles, jaxnav.scenarios, " \
        "jaxnav.ilos, jaxnav.pid, jaxnav.autonomy, jaxnav.presets, jaxnav.sim"
    code = BLOCK + f"import {modules}\nfrom jaxnav.scenarios import load_scenario\n" \
        "load_scenario('builtin:asv_lake').world(16, 16)\nprint('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_import_jaxnav_does_not_import_jax():
    out = subprocess.run([sys.executable, "-c", "import jaxnav, sys; print('jax' in sys.modules)"],
                         capture_output=True, text=True)
    assert out.stdout.strip() == "False"
