"""WAM-V env throughput with RK4 at one substep instead of two (a monkeypatch of
``vehicles.vessel_step``), for alternating runs against the shipped two:

    python benchmarks/results/sensors/rk_substeps.py base; python benchmarks/results/sensors/rk_substeps.py rk1
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))

import jaxnav.vehicles as V  # noqa: E402

variant = sys.argv[1]
if variant == "rk1":
    shipped = V.vessel_step
    V.vessel_step = lambda *a, **k: shipped(*a, **{**k, "substeps": 1})

import benchmarks.env_throughput as E  # noqa: E402

row = E.bench("wamv", 4096, 20)
print(variant, f"{row['control_steps_per_s']:,.0f} control steps/s")
