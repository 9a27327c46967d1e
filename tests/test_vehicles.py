"""Vehicle dynamics against closed-form steady states and symmetry."""

import math

import numpy as np
import pytest

from jaxnav import vehicles as V
from jaxnav.presets import get_preset

DT = 0.1


def run_vessel(params, command, steps, wind=(0.0, 0.0), current=(0.0, 0.0), state=None):
    state = state or V.initial_state(np.zeros(2), 0.0)
    wind, current = np.asarray(wind, float), np.asarray(current, float)
    track = []
    for _ in range(steps):
        state = V.vessel_step(params, state, np.asarray(command, float), wind, current, DT)
        track.append(state.pose)
    return state, np.array(track)


@pytest.mark.parametrize("name", ["wamv", "otter", "bream"])
def test_steady_surge_where_thrust_equals_damping(name):
    params = get_preset(name).params.dynamics
    thrust = 2 * params.max_thrust
    # In still air the hull's own motion makes a head wind: air drag cx u^2 adds to Xuu.
    d1, d2 = params.damping_linear[0], params.damping_quadratic[0] + params.wind_coefficients[0]
    u_closed = (-d1 + math.sqrt(d1 * d1 + 4 * d2 * thrust)) / (2 * d2)
    state, _ = run_vessel(params, [params.max_thrust, params.max_thrust], 900)
    assert abs(state.velocity[0] - u_closed) < 1e-6
    assert abs(state.velocity[1]) < 1e-9 and abs(state.velocity[2]) < 1e-9


def test_otter_design_speed_is_six_knots():
    # Fossen sized the Otter's surge damping so full thrust gives U_max = 6 knots.
    still_air = V.OTTER._replace(wind_coefficients=(0.0, 0.0, 0.0))
    state, _ = run_vessel(still_air, [V.OTTER.max_thrust] * 2, 600)
    assert abs(state.velocity[0] - 2 * V.OTTER.max_thrust / V.OTTER.damping_linear[0]) < 1e-6
    assert abs(state.velocity[0] - 6 * 0.5144) < 0.01


def test_wamv_steady_turn_closed_form():
    # WAM-V (x_g = 0, no added mass, linear sway/yaw damping): yaw N = 400 r gives r;
    # sway -m r u = 40 v gives v; surge X + m r v = 51.3 u + 72.4 u^2 gives u.
    p = V.WAMV
    t_left, t_right = 100.0, 200.0
    r = p.thruster_y * (t_right - t_left) / p.damping_linear[2]
    m = p.mass
    # Still air: cx u^2 air drag in surge, -cy v|v| in sway and the VRX yaw term 2 cn u v are
    # not negligible, so this closed form is checked with the wind coefficients zeroed.
    p = p._replace(wind_coefficients=(0.0, 0.0, 0.0))
    a, b, c = p.damping_quadratic[0], p.damping_linear[0] + m * m * r * r / p.damping_linear[1], -(t_left + t_right)
    u = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    v = -m * r * u / p.damping_linear[1]
    state, _ = run_vessel(p, [t_left, t_right], 1200)
    np.testing.assert_allclose(state.velocity, [u, v, r], atol=1e-6)
    # Pure differential thrust spins in place: u = v = 0.
    state, _ = run_vessel(p, [-100.0, 100.0], 600)
    np.testing.assert_allclose(state.velocity, [0.0, 0.0, 2 * 100.0 * p.thruster_y / 400.0], atol=1e-6)


@pytest.mark.parametrize("name", ["wamv", "otter", "bream"])
def test_mirrored_thrust_mirrors_path(name):
    p = get_preset(name).params.dynamics
    _, left = run_vessel(p, [0.3 * p.max_thrust, 0.8 * p.max_thrust], 300)
    _, right = run_vessel(p, [0.8 * p.max_thrust, 0.3 * p.max_thrust], 300)
    np.testing.assert_allclose(left[:, 0], right[:, 0], atol=1e-9)
    np.testing.assert_allclose(left[:, 1], -right[:, 1], atol=1e-9)
    np.testing.assert_allclose(left[:, 2], -right[:, 2], atol=1e-9)
    assert left[-1, 2] != 0.0


def test_wind_drift_direction_and_speed():
    # Beam wind toward -y on a WAM-V heading east: steady sway from 40 v = 0.5 w|w|, w = -5 - v.
    p = V.WAMV
    state, track = run_vessel(p, [0.0, 0.0], 900, wind=(0.0, -5.0))
    v_closed = -45.0 + math.sqrt(45.0**2 - 4 * 0.5 * 12.5)
    assert abs(state.velocity[1] - v_closed) < 1e-6
    assert track[-1, 1] < -20.0 and abs(track[-1, 0]) < 1e-6
    # Head wind pushes it backwards.
    _, track = run_vessel(p, [0.0, 0.0], 300, wind=(-5.0, 0.0))
    assert track[-1, 0] < -3.0 and abs(track[-1, 1]) < 1e-6


@pytest.mark.parametrize("name", ["wamv", "otter", "bream"])
def test_current_carries_zero_thrust_vessel(name):
    p = get_preset(name).params.dynamics
    current = np.array([0.4, -0.3])
    # Start at rest over ground: water-relative velocity is minus the current.
    start = V.VehicleState(pose=np.array([0.0, 0.0, 0.7]),
                           velocity=np.array([-(math.cos(0.7) * 0.4 - math.sin(0.7) * 0.3),
                                              -(-math.sin(0.7) * 0.4 - math.cos(0.7) * 0.3), 0.0]))
    # Air moving with the water, so that air drag does not hold the hull back.
    state, _ = run_vessel(p, [0.0, 0.0], 900, wind=current, current=current, state=start)
    np.testing.assert_allclose(V.ground_velocity(state, current), current, atol=1e-6)


@pytest.mark.parametrize("name", ["wamv", "otter", "bream"])
def test_no_blow_up_at_max_thrust_and_wind(name):
    p = get_preset(name).params.dynamics
    rng = np.random.default_rng(0)
    state = V.initial_state(np.zeros(2), 0.0)
    for k in range(3000):
        command = rng.choice([-p.max_reverse_thrust * 2, p.max_thrust * 2], size=2)
        wind = 20.0 * np.array([math.cos(k * 0.01), math.sin(k * 0.01)])
        state = V.vessel_step(p, state, command, wind, np.array([0.5, 0.5]), DT)
        assert np.all(np.isfinite(state.velocity))
    assert np.all(np.abs(state.velocity) < 20.0)


def _ground_speeds(params, steps=20):
    """Surge speeds (steps,) of the ground robot from rest under a 0.5 m/s command."""
    state, speeds = V.initial_state(np.zeros(2), 0.0), []
    for _ in range(steps):
        state = V.diff_drive_step(params, state, np.array([0.5, 0.0]), DT)
        speeds.append(state.velocity[0])
    return speeds


def test_ground_robot_tracks_commands_with_first_order_lag():
    p = V.AGV._replace(max_accel=100.0, max_yaw_accel=100.0)
    t = DT * np.arange(1, 21)
    np.testing.assert_allclose(_ground_speeds(p), 0.5 * (1 - np.exp(-t / p.tau_speed)), atol=1e-12)
    # Acceleration limit caps the rate.
    state = V.diff_drive_step(V.AGV, V.initial_state(np.zeros(2), 0.0), np.array([1.0, 0.0]), DT)
    assert abs(state.velocity[0] - V.AGV.max_accel * DT) < 1e-12
    # Saturation at the speed limit.
    for _ in range(100):
        state = V.diff_drive_step(V.AGV, state, np.array([5.0, 0.0]), DT)
    assert abs(state.velocity[0] - V.AGV.max_speed) < 1e-9


def test_ground_robot_steady_turn_is_a_circle_of_radius_v_over_omega():
    state = V.initial_state(np.zeros(2), 0.0)
    for _ in range(100):  # settle
        state = V.diff_drive_step(V.AGV, state, np.array([0.6, 0.4]), DT)
    x, y, yaw = state.pose
    centre = np.array([x - 1.5 * math.sin(yaw), y + 1.5 * math.cos(yaw)])  # left of the heading
    pts = []
    for _ in range(160):
        state = V.diff_drive_step(V.AGV, state, np.array([0.6, 0.4]), DT)
        pts.append(state.pose[:2])
    pts = np.array(pts)
    radii = np.linalg.norm(pts - centre, axis=1)
    np.testing.assert_allclose(radii, 0.6 / 0.4, atol=1e-6)


def test_jax_matches_numpy():
    import jax
    import jax.numpy as jnp

    state = V.initial_state(np.zeros(2), 0.3)
    cmd, wind, cur = np.array([120.0, 180.0]), np.array([1.0, -4.0]), np.array([0.2, 0.0])
    f = jax.jit(lambda s: V.vessel_step(V.WAMV, s, jnp.asarray(cmd, jnp.float32), jnp.asarray(wind, jnp.float32),
                                        jnp.asarray(cur, jnp.float32), DT))
    sj = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), state)
    sn = state
    for _ in range(50):
        sj, sn = f(sj), V.vessel_step(V.WAMV, sn, cmd, wind, cur, DT)
    np.testing.assert_allclose(sj.pose, sn.pose, atol=1e-3)


def test_dynamics_scale_multiplies_mass_damping_and_thrust_only():
    s = (1.2, 0.85, 0.9)
    p = V.with_dynamics_scale(V.VESSEL, V.BREAM, s)
    assert (p.mass, p.inertia_z) == (V.BREAM.mass * 1.2, V.BREAM.inertia_z * 1.2)
    assert p.added_mass == tuple(a * 1.2 for a in V.BREAM.added_mass)
    assert p.damping_linear == tuple(d * 0.85 for d in V.BREAM.damping_linear)
    assert p.damping_quadratic == tuple(d * 0.85 for d in V.BREAM.damping_quadratic)
    assert p.thrust_gain == 0.9
    unchanged = ("x_g", "thruster_x", "thruster_y", "max_thrust", "max_reverse_thrust", "wind_coefficients", "radius",
                 "half_length")
    assert all(getattr(p, f) == getattr(V.BREAM, f) for f in unchanged)
    g = V.with_dynamics_scale(V.DIFF_DRIVE, V.AGV, s)
    assert (g.tau_speed, g.tau_yaw) == (V.AGV.tau_speed * 1.2, V.AGV.tau_yaw * 1.2)
    assert g.max_accel == V.AGV.max_accel * 0.9 / 1.2 and g.max_yaw_accel == V.AGV.max_yaw_accel * 0.9 / 1.2
    assert (g.max_speed, g.max_yaw_rate, g.radius) == (V.AGV.max_speed, V.AGV.max_yaw_rate, V.AGV.radius)
    with pytest.raises(ValueError, match="unknown vehicle kind"):
        V.with_dynamics_scale("hovercraft", V.AGV, s)


@pytest.mark.parametrize("scale", [(1.0, 1.0, 1.0), (1.2, 0.8, 0.9), (0.8, 1.2, 1.2)])
def test_scaled_vessel_surge_follows_the_closed_form_first_order_response(scale):
    # Linear surge damping only, still air: (k_m (m + A11)) u' = k_t T - k_d Xu u, so
    # u(t) = k_t T / (k_d Xu) (1 - exp(-k_d Xu t / (k_m (m + A11)))). RK4 at 0.05 s: 1e-7 m/s.
    k_m, k_d, k_t = scale
    base = V.BREAM._replace(damping_quadratic=(0.0, 0.0, 0.0), wind_coefficients=(0.0, 0.0, 0.0))
    params = V.with_dynamics_scale(V.VESSEL, base, scale)
    thrust = 0.5 * base.max_thrust
    state = V.initial_state(np.zeros(2), 0.0)
    t = DT * np.arange(1, 41)
    speeds = []
    for _ in t:
        state = V.vessel_step(params, state, np.array([thrust, thrust]), np.zeros(2), np.zeros(2), DT)
        speeds.append(state.velocity[0])
    xu, m11 = base.damping_linear[0], base.mass + base.added_mass[0]
    closed = k_t * 2 * thrust / (k_d * xu) * (1 - np.exp(-k_d * xu * t / (k_m * m11)))
    np.testing.assert_allclose(speeds, closed, atol=1e-7)


def test_scaled_ground_robot_lag_and_acceleration_limit():
    # Time constants x k_m: the exact first-order response of the slower motor.
    k_m, k_t = 1.2, 0.9
    p = V.with_dynamics_scale(V.DIFF_DRIVE, V.AGV._replace(max_accel=100.0, max_yaw_accel=100.0), (k_m, 1.0, k_t))
    t = DT * np.arange(1, 21)
    np.testing.assert_allclose(_ground_speeds(p), 0.5 * (1 - np.exp(-t / (k_m * V.AGV.tau_speed))), atol=1e-12)
    # The acceleration limit x k_t / k_m caps the first step's rate.
    p = V.with_dynamics_scale(V.DIFF_DRIVE, V.AGV, (k_m, 1.0, k_t))
    state = V.diff_drive_step(p, V.initial_state(np.zeros(2), 0.0), np.array([1.0, 0.0]), DT)
    assert abs(state.velocity[0] - V.AGV.max_accel * k_t / k_m * DT) < 1e-12
