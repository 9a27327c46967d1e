"""Vehicle dynamics: a differential-drive ground robot and a Fossen 3-DOF surface vessel.

State (both kinds): ``pose`` (3,) = [x, y, yaw] in ENU metres/radians and ``velocity``
(3,) = [u, v, r] in the body frame (REP-103: x forward, y left, r CCW), metres/second
and rad/s. For the vessel the velocity is relative to the water (``nu_r``); the ground
velocity is ``nu_r`` plus the current. Written over an array namespace so the onboard
self-test can simulate a boat with NumPy alone.

Vessel model (Fossen 2021, Handbook of Marine Craft Hydrodynamics, Ch. 6 and 10):

    M nu_r' + C_RB(nu_r) nu_r + C_A(nu_r) nu_r + D(nu_r) nu_r = tau_thrust + tau_wind
    eta' = R(psi) nu_r + V_current

with M = M_RB + M_A, C_RB in its linear-velocity-independent parametrisation (which is
what lets the rigid-body terms be written in the relative velocity for a constant,
irrotational current: Fossen's Property 10.1), D linear + quadratic per axis, wind force
from the relative wind as in the VRX ``usv_wind_plugin``, and two fixed aft thrusters.
Integrated with RK4 substeps.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._xp import namespace, wrap_angle

DIFF_DRIVE = "diff_drive"
VESSEL = "vessel"


class VehicleState(NamedTuple):
    pose: object  # (3,) [x, y, yaw]  ENU m, rad
    velocity: object  # (3,) [u, v, r]  body frame m/s, rad/s (vessel: relative to water)


class DiffDriveParams(NamedTuple):
    """Ground robot. Commands are (v, omega) in m/s and rad/s."""

    max_speed: float = 1.0  # m/s
    max_reverse: float = 0.2  # m/s
    max_yaw_rate: float = 1.5  # rad/s
    max_accel: float = 1.0  # m/s^2
    max_yaw_accel: float = 4.0  # rad/s^2
    tau_speed: float = 0.2  # s, first-order motor lag on linear velocity
    tau_yaw: float = 0.15  # s, first-order motor lag on yaw rate
    radius: float = 0.3  # m, collision footprint: a disc about the body origin
    half_length: float = 0.0  # m, capsule spine half-length (0: a disc; see VesselParams)


class VesselParams(NamedTuple):
    """Surface vessel (3-DOF). Commands are (T_left, T_right) thrust in newtons."""

    mass: float  # kg, rigid body
    x_g: float  # m, centre of gravity ahead of the body origin
    inertia_z: float  # kg m^2, about the body origin
    added_mass: tuple  # (A11, A22, A23, A33): M_A = [[A11,0,0],[0,A22,A23],[0,A23,A33]]
    damping_linear: tuple  # (Xu, Yv, Nr) >= 0
    damping_quadratic: tuple  # (Xuu, Yvv, Nrr) >= 0
    thruster_x: float  # m, longitudinal position of both thrusters
    thruster_y: float  # m, lateral offset: left at +y, right at -y
    max_thrust: float  # N per thruster, forward
    max_reverse_thrust: float  # N per thruster, reverse (magnitude)
    wind_coefficients: tuple  # (cx, cy, cn) on relative wind squared (VRX)
    # Collision footprint: a capsule (stadium) of this radius around a spine of
    # +-half_length along the heading through the body origin, i.e. the hull's beam and
    # length (L = 2 (half_length + radius)). A disc circumscribing a 2:1 hull doubles
    # its width, so a vessel passing an obstacle abeam "collided" at twice the real gap.
    radius: float  # m, half the beam
    half_length: float = 0.0  # m
    # Force delivered per newton commanded (and of each limit): 1 is the model's thrusters;
    # domain randomisation (``with_dynamics_scale``) draws others.
    thrust_gain: float = 1.0


# WAM-V 16 numbers of the Virtual RobotX Gazebo-classic plugin (DESIGN.md). Added mass is
# zero there; the ASV keeps the plugin's numbers so the paper's tuning carries over.
WAMV = VesselParams(
    mass=180.0,
    x_g=0.0,
    inertia_z=446.0,
    added_mass=(0.0, 0.0, 0.0, 0.0),
    damping_linear=(51.3, 40.0, 400.0),
    damping_quadratic=(72.4, 0.0, 0.0),
    thruster_x=-2.37,
    thruster_y=1.03,
    max_thrust=250.0,
    max_reverse_thrust=100.0,
    wind_coefficients=(0.5, 0.5, 0.33),
    # WAM-V 16: 4.9 m long, 2.4 m beam.
    radius=1.2,
    half_length=1.25,
)

# Fossen's Otter USV (MSS toolbox otter.m): m = 55 kg hull + 25 kg payload, x_g = 0.153 m,
# total 3-DOF mass matrix [[85.5,0,0],[0,162.5,12.25],[0,12.25,42.65]] (DESIGN.md). The
# split of the yaw entry into rigid body (15.69) and added mass (26.96) follows otter.m's
# radius of gyration 0.25 L; linear damping from its time constants (T_sway = T_yaw = 1 s,
# surge from 24.4 g / U_max with U_max = 6 knots); quadratic yaw damping 10 Nr stands in
# for otter.m's cross-flow drag. Thrust 0.01108 n|n| (reverse 0.006445 n|n|) at
# |n| <= 104 rad/s gives 119.8 N forward and 69.7 N reverse per propeller.
OTTER = VesselParams(
    mass=80.0,
    x_g=12.25 / 80.0,
    inertia_z=15.69,
    added_mass=(5.5, 82.5, 0.0, 42.65 - 15.69),
    damping_linear=(24.4 * 9.81 / (6 * 0.5144), 162.5, 42.65),
    damping_quadratic=(0.0, 0.0, 426.5),
    thruster_x=-0.8,
    thruster_y=0.395,
    max_thrust=0.01108 * 104.0**2,
    max_reverse_thrust=0.006445 * 104.0**2,
    wind_coefficients=(0.06, 0.12, 0.05),
    # Otter: 2.0 m long, 1.08 m beam.
    radius=0.54,
    half_length=0.46,
)

# BREAM (Lambert et al. 2020): a COTS inflatable catamaran, about 2.9 m x 1.4 m, 100 kg
# payload capacity, two transom-clamped trolling motors. Our numbers: 110 kg loaded
# (hull, two 12 V AGM batteries, autonomy package), Iz from a radius of gyration of
# 0.3 L, added mass 10 % surge / 60 % sway / 40 % yaw, 55 lbf-class motors limited to
# 120 N forward / 80 N reverse, damping set for ~1.6 m/s at full thrust and a yaw
# time constant near 1.5 s, wind coefficients scaled by the hull's windage (~1/4 WAM-V).
BREAM = VesselParams(
    mass=110.0,
    x_g=0.0,
    inertia_z=110.0 * (0.3 * 2.9) ** 2,
    added_mass=(11.0, 66.0, 0.0, 0.4 * 110.0 * (0.3 * 2.9) ** 2),
    damping_linear=(30.0, 120.0, 80.0),
    damping_quadratic=(75.0, 60.0, 30.0),
    thruster_x=-1.3,
    thruster_y=0.55,
    max_thrust=120.0,
    max_reverse_thrust=80.0,
    wind_coefficients=(0.12, 0.25, 0.08),
    # 2.9 m x 1.4 m.
    radius=0.7,
    half_length=0.75,
)

AGV = DiffDriveParams()

def initial_state(position, heading, xp=np) -> VehicleState:
    position = xp.asarray(position)
    pose = xp.stack([position[0], position[1], xp.asarray(heading, dtype=position.dtype)])
    return VehicleState(pose=pose, velocity=xp.zeros_like(pose))


# ---------------------------------------------------------------- ground robot


def _lag(value, command, tau, max_rate, dt, xp):
    """Exact first-order step towards ``command`` with a rate limit."""
    alpha = 1.0 - xp.exp(-dt / tau)
    return value + xp.clip(alpha * (command - value), -max_rate * dt, max_rate * dt)


def diff_drive_step(params: DiffDriveParams, state: VehicleState, command, dt) -> VehicleState:
    """One step of a differential-drive robot. ``command`` (2,) = (v, omega)."""
    xp = namespace(state, command)
    v_cmd = xp.clip(command[0], -params.max_reverse, params.max_speed)
    w_cmd = xp.clip(command[1], -params.max_yaw_rate, params.max_yaw_rate)
    u0, r0 = state.velocity[0], state.velocity[2]
    u1 = _lag(u0, v_cmd, params.tau_speed, params.max_accel, dt, xp)
    r1 = _lag(r0, w_cmd, params.tau_yaw, params.max_yaw_accel, dt, xp)
    # Trapezoidal velocities along the arc: exact for a unicycle when u, r are constant.
    u, r = 0.5 * (u0 + u1), 0.5 * (r0 + r1)
    yaw0 = state.pose[2]
    yaw_mid = yaw0 + 0.5 * r * dt
    x = state.pose[0] + u * dt * xp.cos(yaw_mid) * _sinc(0.5 * r * dt, xp)
    y = state.pose[1] + u * dt * xp.sin(yaw_mid) * _sinc(0.5 * r * dt, xp)
    pose = xp.stack([x, y, wrap_angle(yaw0 + r * dt, xp)])
    return VehicleState(pose=pose, velocity=xp.stack([u1, xp.zeros_like(u1), r1]))


def _sinc(x, xp):
    """sin(x)/x with the removable singularity filled."""
    safe = xp.where(xp.abs(x) < 1e-6, 1.0, x)
    return xp.where(xp.abs(x) < 1e-6, 1.0 - x * x / 6.0, xp.sin(safe) / safe)


# ---------------------------------------------------------------- surface vessel


def mass_matrix(params: VesselParams, xp=np):
    """M = M_RB + M_A (3, 3)."""
    a11, a22, a23, a33 = params.added_mass
    m, mxg = params.mass, params.mass * params.x_g
    return xp.asarray(
        [[m + a11, 0.0, 0.0], [0.0, m + a22, mxg + a23], [0.0, mxg + a23, params.inertia_z + a33]]
    )


def thrust_forces(params: VesselParams, command, xp=None):
    """Saturated thrusts (T_left, T_right) -> generalised force tau (3,) = (X, Y, N)."""
    xp = xp or namespace(command)
    thrust = params.thrust_gain * xp.clip(command, -params.max_reverse_thrust, params.max_thrust)
    surge = thrust[0] + thrust[1]
    # Yaw moment N = x F_y - y F_x with the left thruster at +y: right-minus-left turns CCW.
    yaw = params.thruster_y * (thrust[1] - thrust[0])
    return xp.stack([surge, xp.zeros_like(surge), yaw])


def wind_forces(params: VesselParams, yaw, ground_velocity_body, wind_enu, xp):
    """VRX usv_wind_plugin: body-frame relative wind w -> (cx w_x|w_x|, cy w_y|w_y|, -2 cn w_x w_y)."""
    c, s = xp.cos(yaw), xp.sin(yaw)
    wind_u = c * wind_enu[0] + s * wind_enu[1]
    wind_v = -s * wind_enu[0] + c * wind_enu[1]
    rel_u = wind_u - ground_velocity_body[0]
    rel_v = wind_v - ground_velocity_body[1]
    cx, cy, cn = params.wind_coefficients
    return xp.stack([cx * rel_u * xp.abs(rel_u), cy * rel_v * xp.abs(rel_v), -2.0 * cn * rel_u * rel_v])


def vessel_derivatives(params: VesselParams, pose, nu_r, tau_thrust, wind_enu, current_enu, xp):
    """(eta', nu_r') of the 3-DOF model for thrust force tau_thrust (3,)."""
    u, v, r = nu_r[0], nu_r[1], nu_r[2]
    psi = pose[2]
    c, s = xp.cos(psi), xp.sin(psi)
    current_u = c * current_enu[0] + s * current_enu[1]
    current_v = -s * current_enu[0] + c * current_enu[1]
    ground_body = xp.stack([u + current_u, v + current_v])
    tau = tau_thrust + wind_forces(params, psi, ground_body, wind_enu, xp)

    m, mxg = params.mass, params.mass * params.x_g
    a11, a22, a23, _ = params.added_mass
    coriolis_rb = xp.stack([-m * r * v - mxg * r * r, m * r * u, mxg * r * u])
    coriolis_a = xp.stack([-(a22 * v + a23 * r) * r, a11 * u * r, (a22 * v + a23 * r) * u - a11 * u * v])
    lin = xp.asarray(params.damping_linear)
    quad = xp.asarray(params.damping_quadratic)
    if nu_r.ndim > 1:  # several vessels along the last axis (``lookahead``'s plans)
        lin, quad = lin.reshape((3,) + (1,) * (nu_r.ndim - 1)), quad.reshape((3,) + (1,) * (nu_r.ndim - 1))
    damping = lin * nu_r + quad * xp.abs(nu_r) * nu_r
    rhs = tau - coriolis_rb - coriolis_a - damping
    nu_dot = _solve_mass(params, rhs, xp)
    eta_dot = xp.stack([c * u - s * v + current_enu[0], s * u + c * v + current_enu[1], r])
    return eta_dot, nu_dot


def _solve_mass(params: VesselParams, rhs, xp):
    """M^-1 rhs. M is symmetric with surge decoupled: the 2x2 sway-yaw block is solved
    in closed form (cheaper than a general solve inside thousands of vmapped RK4 stages)."""
    a11, a22, a23, a33 = params.added_mass
    m11 = params.mass + a11
    m22 = params.mass + a22
    m23 = params.mass * params.x_g + a23
    m33 = params.inertia_z + a33
    det = m22 * m33 - m23 * m23
    return xp.stack([rhs[0] / m11, (m33 * rhs[1] - m23 * rhs[2]) / det, (m22 * rhs[2] - m23 * rhs[1]) / det])


def vessel_step(params: VesselParams, state: VehicleState, command, wind_enu, current_enu, dt, substeps: int = 2):
    """Advance the vessel ``dt`` seconds under thrusts ``command`` (2,) = (T_left, T_right)
    with RK4 (``substeps`` stages of dt/substeps; thrust held constant)."""
    xp = namespace(state, command, wind_enu, current_enu)
    tau = thrust_forces(params, command, xp)
    h = dt / substeps
    pose, nu = state.pose, state.velocity

    def f(p, n):
        return vessel_derivatives(params, p, n, tau, wind_enu, current_enu, xp)

    for _ in range(substeps):
        k1p, k1n = f(pose, nu)
        k2p, k2n = f(pose + 0.5 * h * k1p, nu + 0.5 * h * k1n)
        k3p, k3n = f(pose + 0.5 * h * k2p, nu + 0.5 * h * k2n)
        k4p, k4n = f(pose + h * k3p, nu + h * k3n)
        pose = pose + (h / 6.0) * (k1p + 2 * k2p + 2 * k3p + k4p)
        nu = nu + (h / 6.0) * (k1n + 2 * k2n + 2 * k3n + k4n)
    pose = xp.stack([pose[0], pose[1], wrap_angle(pose[2], xp)])
    return VehicleState(pose=pose, velocity=nu)


def ground_velocity(state: VehicleState, current_enu, xp=None):
    """Velocity over ground in ENU (2,) (what a GPS reports)."""
    xp = xp or namespace(state, current_enu)
    c, s = xp.cos(state.pose[2]), xp.sin(state.pose[2])
    u, v = state.velocity[0], state.velocity[1]
    return xp.stack([c * u - s * v + current_enu[0], s * u + c * v + current_enu[1]])


def random_dynamics_scale(key, spread):
    """(3,) multipliers (mass, damping, thrust) for ``with_dynamics_scale``, each uniform in
    [1 - spread, 1 + spread]: one draw for the trainer's fresh layouts and the evaluation's
    randomised episodes alike."""
    import jax  # the vehicle runtime imports this module with NumPy only

    return 1.0 + spread * jax.random.uniform(key, (3,), minval=-1.0, maxval=1.0)


def with_dynamics_scale(kind: str, params, scale):
    """The vehicle's numbers with its mass, damping and thrust each scaled: ``scale`` (3,)
    = (mass, damping, thrust) multipliers, 1 the model itself (domain randomisation, the
    moving-obstacle issue's +-20 %; what the autonomy stack's own numbers, tuned on the
    model, do not know).

    Vessel: mass, inertia and added mass x mass; linear and quadratic damping x damping;
    the force per newton commanded (and so each thruster's limit) x thrust. Ground robot
    (its speeds are commanded, so it has no damping to scale): the motor lags' time
    constants x mass, the acceleration limits x thrust / mass.
    """
    mass, damping, thrust = scale[0], scale[1], scale[2]
    if kind == DIFF_DRIVE:
        return params._replace(tau_speed=params.tau_speed * mass, tau_yaw=params.tau_yaw * mass,
                               max_accel=params.max_accel * thrust / mass,
                               max_yaw_accel=params.max_yaw_accel * thrust / mass)
    if kind == VESSEL:
        return params._replace(mass=params.mass * mass, inertia_z=params.inertia_z * mass,
                               added_mass=tuple(a * mass for a in params.added_mass),
                               damping_linear=tuple(d * damping for d in params.damping_linear),
                               damping_quadratic=tuple(d * damping for d in params.damping_quadratic),
                               thrust_gain=params.thrust_gain * thrust)
    raise ValueError(f"unknown vehicle kind {kind!r}")


def step(kind: str, params, state: VehicleState, command, wind_enu, current_enu, dt) -> VehicleState:
    """Dispatch on the static vehicle ``kind``: ground robots ignore wind and current."""
    if kind == DIFF_DRIVE:
        return diff_drive_step(params, state, command, dt)
    if kind == VESSEL:
        return vessel_step(params, state, command, wind_enu, current_enu, dt)
    raise ValueError(f"unknown vehicle kind {kind!r}")
