"""A station with zero errors against the exact wind, 8 WAM-V wind_current episodes: every metric bit for bit.

    python benchmarks/results/lookahead/s45/station_zero_errors.py   (output: station_zero_errors.txt)
"""
import numpy as np, time
from jaxnav import suite as S
from jaxnav.evaluator import CheckConfig, shared_evaluator
from jaxnav.policy_file import agent_period_steps, load_policy
w, m = load_policy("benchmarks/results/overlap/default_s22_policy.npz")
period = agent_period_steps(m)
cond = S.select("agv", ["asv:wind_current"])[0]
out = {}
for name, check in [("truth", CheckConfig(wind="truth")),
                    ("station0", CheckConfig(wind="station", wind_speed_error=0.0, wind_direction_error_deg=0.0, wind_reading_noise=0.0)),
                    ("station", CheckConfig(wind="station"))]:
    t = time.time()
    ev = shared_evaluator(cond.vehicle, 8, agent_period_steps=period, check=check)
    r = ev.rollout_procedural(w, 0, S.PROCEDURAL_CONTROL_STEPS, cond.lidar_noise, sizes=S.SUITE_SIZES, **cond.overrides)
    out[name] = {k: np.asarray(v) for k, v in r._asdict().items()}
    print(name, time.time() - t, out[name]["collided"].astype(int), out[name]["xte_sum"][:4], flush=True)
same = all(np.array_equal(out["truth"][k], out["station0"][k]) for k in out["truth"])
print("truth == station0 bit for bit:", same)
print("station differs:", not all(np.array_equal(out["truth"][k], out["station"][k]) for k in out["truth"]))
