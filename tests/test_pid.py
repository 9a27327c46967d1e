"""Frontseat PID: saturation, anti-windup, derivative on measurement, rate limit, switching."""

import math

import numpy as np

from jaxnav import presets
from jaxnav.pid import PIDGains, allocate_thrust, frontseat_init, frontseat_step, pid_init, pid_step, select_gains
from jaxnav.vehicles import DIFF_DRIVE, VESSEL

G = PIDGains(kp=2.0, ki=1.0, kd=0.5, out_min=-1.0, out_max=1.0)


def test_proportional_integral_derivative_terms():
    out, s = pid_step(G, pid_init(0.0), 0.2, 0.0, 0.1)
    assert abs(out - (2.0 * 0.2 + 1.0 * 0.02)) < 1e-12
    out, s = pid_step(G, s, 0.2, 0.05, 0.1)  # measurement moved 0.05 in 0.1 s
    assert abs(out - (0.4 + 0.04 - 0.5 * 0.5)) < 1e-12


def test_derivative_on_measurement_has_no_setpoint_kick():
    _, s = pid_step(G._replace(ki=0.0), pid_init(0.0), 0.0, 0.0, 0.1)
    out, _ = pid_step(G._replace(ki=0.0, out_max=100), s, 5.0, 0.0, 0.1)  # setpoint jumps by 5
    assert abs(out - 10.0) < 1e-12


def test_saturation_and_anti_windup():
    s = pid_init(0.0)
    for _ in range(100):
        out, s = pid_step(G, s, 5.0, 0.0, 0.1)
    assert out == 1.0 and s.integral == 0.0  # never integrated while saturated
    out, s = pid_step(G, s, -0.1, 0.0, 0.1)  # the error reverses: output leaves saturation at once
    assert out < 0.0


def test_rate_limit():
    g = G._replace(rate_limit=2.0)
    out, s = pid_step(g, pid_init(0.0), 5.0, 0.0, 0.1)
    assert abs(out - 0.2) < 1e-12


def test_heading_measurement_difference_is_wrapped():
    _, s = pid_step(G, pid_init(math.pi - 0.01), 0.0, math.pi - 0.01, 0.1, angular=True)
    out, _ = pid_step(G._replace(ki=0.0), s, 0.0, -math.pi + 0.01, 0.1, angular=True)
    assert abs(out - (-0.5 * 0.02 / 0.1)) < 1e-9  # 0.02 rad across the seam, not 2 pi


def test_gain_switching_selects_the_aggressive_set():
    fs = presets.AGV.params.frontseat
    assert select_gains(True, fs.heading, fs.heading_avoid) == fs.heading_avoid
    assert select_gains(False, fs.heading, fs.heading_avoid) == fs.heading
    cmd_n, _ = frontseat_step(DIFF_DRIVE, fs, frontseat_init(0.0, 0.5), 0.2, 0.0, 0.5, 0.1, active=False)
    cmd_a, _ = frontseat_step(DIFF_DRIVE, fs, frontseat_init(0.0, 0.5), 0.2, 0.0, 0.5, 0.1, active=True)
    assert cmd_a[1] > cmd_n[1] > 0.0


def test_vessel_command_is_two_thrusts_within_limits():
    p = presets.WAMV.params.frontseat
    rng = np.random.default_rng(0)
    for surge, yaw in rng.uniform(-1000, 1000, (200, 2)):
        t = allocate_thrust(p, surge, yaw)
        assert -p.max_reverse_thrust - 1e-9 <= t.min() and t.max() <= p.max_thrust + 1e-9
    # Yaw has priority: full-scale yaw with full surge still turns.
    t = allocate_thrust(p, 1e4, 200.0)
    assert abs(p.thruster_y * (t[1] - t[0]) - 200.0) < 1e-9
    cmd, _ = frontseat_step(VESSEL, p, frontseat_init(0.0, 0.0), 0.5, 0.0, 0.0, 0.1)
    assert cmd[1] > cmd[0]  # turn left: right thruster pushes harder
