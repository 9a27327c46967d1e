"""How far each current estimate of the vessels' check is off on a WAM-V that turns as an
avoiding agent does.

    python benchmarks/results/lookahead/s46/current_filter_probe.py [SEED]

A NumPy WAM-V (``vehicles.vessel_step``, a PD loop on its heading) runs 600 s in a 0.39 m/s
current and no wind: a base course, left every 8-20 s for one of the agent's offsets
(+-40, +-80 deg) held 3-8 s, as the agent's temporary waypoints turn it. Every 0.5 s both
estimates read the velocity over ground and the compass: ``drift_estimate`` (the 20 s
average) and ``current_filter`` (the Kalman filter). Printed: each estimate's error on the
current and on the surge through the water the plans start from, mean and 95th percentile
over the readings after the first 60 s, on the straight stretches and in the turns (yaw
rate above 2 deg/s), and the hull's own sway there. Last, both estimates fed the readings
less the hull's own sway dead-reckoned at each reading from the model's sway balance
(m v' = -m u r - Yv v - Y|v|v |v| v; the IMU's yaw rate and the surge read less the
estimate's current), with the model's numbers exact (``obs``) and with the boat's mass 20 %
over and its sway damping 20 % under the simulator's (``obs-20%``).
"""
import math
import sys

import numpy as np

from jaxnav import lookahead as LA
from jaxnav.presets import get_preset
from jaxnav.vehicles import VehicleState, ground_velocity, vessel_step

rng = np.random.default_rng(int(sys.argv[1]) if len(sys.argv) > 1 else 0)
dynamics = get_preset("wamv").params.dynamics
current, wind = np.array([0.3, -0.25]), np.zeros(2)
state = VehicleState(pose=np.array([0.0, 0.0, 0.3]), velocity=np.zeros(3))
average = np.zeros(2)
estimate, covariance = LA.current_prior(np, np.float64)
observers = {"obs": (1.0, 1.0), "obs-20%": (1.2, 0.8)}  # (mass, sway damping) factors
seen = {name: [np.zeros(2), *LA.current_prior(np, np.float64), 0.0] for name in observers}


def sway_step(sway, surge, rate, dt, mass_factor, damping_factor):
    """The hull's sway through the water a reading later, from the model's sway balance
    (WAM-V: no added mass, no x_g), integrated in 10 steps."""
    m = dynamics.mass * mass_factor
    linear, quadratic = dynamics.damping_linear[1] * damping_factor, dynamics.damping_quadratic[1] * damping_factor
    for _ in range(10):
        sway = sway + (dt / 10) * (-m * surge * rate - linear * sway - quadratic * abs(sway) * sway) / m
    return sway
base, target, until, rows = 0.3, 0.3, 0.0, []
for step in range(6000):
    t = step * 0.1
    if t >= until:
        if target == base and t > 5.0:
            target, until = base + math.radians(rng.choice([-80, -40, 40, 80])), t + rng.uniform(3, 8)
        else:
            target, until = base, t + rng.uniform(8, 20)
    turn = 200.0 * math.remainder(target - state.pose[2], math.tau) - 100.0 * state.velocity[2]
    state = vessel_step(dynamics, state, np.array([150.0 - turn, 150.0 + turn]), wind, current, 0.1)
    if step % 5 == 4:
        ground, heading = ground_velocity(state, current), state.pose[2]
        average = LA.drift_estimate(average, ground, heading, 0.5)
        estimate, covariance = LA.current_filter(estimate, covariance, ground, heading, 0.5, np)
        across = np.array([-math.sin(heading), math.cos(heading)])
        errors = []
        for name, (mass_factor, damping_factor) in observers.items():
            avg, est, cov, sway = seen[name]
            surge_read = LA.water_velocity(ground, heading, est)[0]
            sway = sway_step(sway, surge_read, state.velocity[2], 0.5, mass_factor, damping_factor)
            own = sway * across  # the hull's own sway, ENU
            avg = LA.drift_estimate(avg, ground - own, heading, 0.5)
            est, cov = LA.current_filter(est, cov, ground - own, heading, 0.5, np)
            seen[name] = [avg, est, cov, sway]
            errors += [np.linalg.norm(avg - current), np.linalg.norm(est - current)]
        if t >= 60.0:
            surge = state.velocity[0]
            rows.append((abs(math.degrees(state.velocity[2])) > 2.0, abs(state.velocity[1]),
                         np.linalg.norm(average - current), np.linalg.norm(estimate - current),
                         abs(LA.water_velocity(ground, heading, average)[0] - surge),
                         abs(LA.water_velocity(ground, heading, estimate)[0] - surge), *errors))
rows = np.array(rows)
print(f"{'readings':>18s} {'n':>5s} {'|sway| m/s':>11s}   current error m/s: drift / filter"
      f"      surge error m/s: drift / filter   (mean, p95)")
for name, pick in (("all", np.ones(len(rows), bool)), ("straight", rows[:, 0] == 0), ("turning", rows[:, 0] == 1)):
    r = rows[pick]
    f = lambda c: f"{r[:, c].mean():.3f} {np.percentile(r[:, c], 95):.3f}"  # noqa: E731
    print(f"{name:>18s} {len(r):5d} {r[:, 1].mean():11.3f}   {f(2)} / {f(3)}      {f(4)} / {f(5)}")
print("current error m/s less the dead-reckoned sway, drift / filter (mean, p95):")
for i, name in enumerate(observers):
    print(f"{name:>18s} {rows[:, 6 + 2 * i].mean():.3f} {np.percentile(rows[:, 6 + 2 * i], 95):.3f} / "
          f"{rows[:, 7 + 2 * i].mean():.3f} {np.percentile(rows[:, 7 + 2 * i], 95):.3f}")
