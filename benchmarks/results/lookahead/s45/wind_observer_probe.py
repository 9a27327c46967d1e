"""Can a vessel without a weather station tell the wind from the current by its own motion?

    python benchmarks/results/lookahead/s45/wind_observer_probe.py [GPS_VELOCITY_SIGMA]

A NumPy WAM-V (``vehicles.vessel_step``, the simulator's model) runs a scripted course in a
7.8 m/s wind and a 0.36 m/s current: straight legs at full thrust and turns by differential
thrust. From what the boat knows (GPS velocity over ground with white noise of the given sigma,
m/s, the heading, the yaw rate and its own thrust commands, at 10 Hz) a batch least-squares
observer fits the current and the wind (4 unknowns) to the one-step predictions of the same
model over 10 s windows (Gauss-Newton, finite-difference Jacobian). Printed per window: whether
the hull turned in it, the smallest singular value of the Jacobian (how well the window tells
the four apart) and the fitted wind's and current's errors. A feasibility probe: the model is
the simulator's exactly, which no boat's is.
"""
import math
import sys

import numpy as np

from jaxnav import vehicles

sigma = float(sys.argv[1]) if len(sys.argv) > 1 else 0.05
rng = np.random.default_rng(0)
P = vehicles.WAMV
wind, current, dt = np.array([6.0, -5.0]), np.array([0.3, -0.2]), 0.1
state = vehicles.initial_state(np.zeros(2), 0.0)
log = []
for k in range(1800):  # 180 s: legs of 25 s, turns of 5 s
    phase = (k // 50) % 6
    command = np.array([200.0, 200.0]) if phase not in (1, 4) else (
        np.array([60.0, 220.0]) if phase == 1 else np.array([220.0, 60.0]))
    g = vehicles.ground_velocity(state, current, np)
    log.append((g + rng.normal(0, sigma, 2), state.pose[2], state.velocity[2], command))
    state = vehicles.vessel_step(P, state, command, wind, current, dt)


def predicted(theta, window):
    """One-step predictions of (g_east, g_north, r) from each logged state, for theta = (c, w)."""
    c, w = theta[:2], theta[2:]
    out = []
    for g, yaw, r, command in window[:-1]:
        cs, sn = math.cos(yaw), math.sin(yaw)
        rel = g - c
        nu = np.array([cs * rel[0] + sn * rel[1], -sn * rel[0] + cs * rel[1], r])
        s = vehicles.vessel_step(P, vehicles.VehicleState(pose=np.array([0.0, 0.0, yaw]), velocity=nu),
                                 command, w, c, dt)
        out.append(np.concatenate([vehicles.ground_velocity(s, c, np), [s.velocity[2]]]))
    return np.array(out)


def observed(window):
    return np.array([np.concatenate([g, [r]]) for g, _, r, _ in window[1:]])


print("window_s  turned  min_singular  wind_error_m/s  current_error_m/s")
for start in range(0, 1800 - 100, 50):
    window = log[start:start + 100]
    theta = np.zeros(4)
    for _ in range(8):
        base = predicted(theta, window)
        jac = np.stack([(predicted(theta + e, window) - base).ravel() / 1e-4 for e in 1e-4 * np.eye(4)], 1)
        step = np.linalg.lstsq(jac, (observed(window) - base).ravel(), rcond=None)[0]
        theta = theta + step
    turned = any(((start + i) // 50) % 6 in (1, 4) for i in range(100))
    singular = np.linalg.svd(jac, compute_uv=False)[-1]
    print(f"{start * dt:6.0f}-{(start + 100) * dt:<4.0f} {str(turned):6s} {singular:12.3g} "
          f"{np.linalg.norm(theta[2:] - wind):14.3f} {np.linalg.norm(theta[:2] - current):17.3f}")
