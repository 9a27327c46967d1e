"""Per-vehicle presets: everything physical and low-level (DESIGN.md "What a policy
carries"): dynamics, LiDAR range, safety threshold, temporary-waypoint distance D,
guidance and PID gains, cruise speed. An agent trained on one vehicle runs on another
with that vehicle's preset and unchanged weights (the paper's cross-domain experiment).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

from . import VEHICLE_DOMAIN, VEHICLES
from . import vehicles as V
from .autonomy import AutonomyParams
from .ilos import GuidanceParams
from .lidar import LidarParams
from .pid import FrontseatParams, PIDGains


class VehicleParams(NamedTuple):
    """Every tunable number of one vehicle's stack, one pytree (leaves can be vmapped:
    domain randomisation). ``sim.sim_step`` and ``autonomy.control_step`` take it whole."""

    dynamics: object  # vehicles.DiffDriveParams | vehicles.VesselParams
    lidar: LidarParams
    guidance: GuidanceParams
    frontseat: FrontseatParams
    autonomy: AutonomyParams


@dataclasses.dataclass(frozen=True)
class VehiclePreset:
    """A named vehicle: its static kind and its default numbers."""

    name: str
    kind: str  # vehicles.DIFF_DRIVE | vehicles.VESSEL (static)
    params: VehicleParams
    # Agent ticks of returns the scan keeps (``autonomy.recall``; static: a shape). The
    # vessels keep 2: a wave-pitched scan loses a low buoy for a tick or two (0.35 m
    # buoys, a 0.3 m LiDAR, 2 degrees of pitch: 9 of 1,000 missions collided without it,
    # 0 with it; benchmarks/results/sensors).
    scan_memory: int = 0

    @property
    def capsule(self) -> bool:
        """Static: the footprint is a hull capsule (a vessel), not a disc (the ground robot)."""
        return bool(self.params.dynamics.half_length)


def _vessel_frontseat(p: V.VesselParams, cruise, heading, heading_avoid, speed, slowdown=2.0):
    return FrontseatParams(
        heading=heading, heading_avoid=heading_avoid, speed=speed, cruise_speed=cruise, turn_slowdown=slowdown,
        # Feedforward: the thrust that holds ``cruise`` in still water and air.
        surge_linear=p.damping_linear[0], surge_quadratic=p.damping_quadratic[0] + p.wind_coefficients[0],
        thruster_y=p.thruster_y, max_thrust=p.max_thrust, max_reverse_thrust=p.max_reverse_thrust,
    )


def _max_yaw_moment(p: V.VesselParams):
    return p.thruster_y * (p.max_thrust + p.max_reverse_thrust)


def _heading_gains(p: V.VesselParams, kp, ki, kd, integral_limit):
    """Heading PID whose output (yaw moment, N m) saturates at what the thrusters can give."""
    return PIDGains(kp=kp, ki=ki, kd=kd, out_min=-_max_yaw_moment(p), out_max=_max_yaw_moment(p),
                    integral_limit=integral_limit)


AGV = VehiclePreset(name="agv", kind=V.DIFF_DRIVE, params=VehicleParams(
    dynamics=V.AGV,
    lidar=LidarParams(max_range=3.0),
    # Integrating only within 0.2 m of the leg: integrating the return after an avoidance
    # (~1 m off) wound the ILOS integrator up and the robot overshot to the far side of the
    # leg by up to 0.7 m (agv_arena mean XTE 0.55 -> 0.46 m with the same agent). A ground
    # robot has no drift for the integrator to learn, so nothing is lost on straight legs.
    guidance=GuidanceParams(lookahead=1.0, kappa=0.5, gamma=0.01, switch_radius=0.4, max_integral=5.0,
                            lookahead_min=0.6, integral_band=0.2),
    frontseat=FrontseatParams(
        heading=PIDGains(kp=3.0, ki=0.0, kd=0.05, out_min=-1.5, out_max=1.5, rate_limit=8.0),
        heading_avoid=PIDGains(kp=5.0, ki=0.0, kd=0.05, out_min=-1.5, out_max=1.5, rate_limit=12.0),
        speed=PIDGains(kp=0.5, ki=0.5, kd=0.0, out_min=-0.2, out_max=0.2, integral_limit=0.1),
        # Speed ~ cos(heading error) ** 1 (was ** 2): an avoiding robot turns by 40-80 deg
        # every agent tick, so with ** 2 it crawled past obstacles (0.15 m/s) and the
        # time-averaged XTE there grew (agv_arena 0.46 -> 0.38 m, same agent). ** 0.5 cut
        # it further (0.34 m) but retrained agents then collided on agv_arena (2 of 3 seeds).
        cruise_speed=0.5, turn_slowdown=1.0,
    ),
    # Threshold: 1.0 m left too little room to turn away from a 0.35 m box at 0.5 m/s and a
    # 2 Hz agent (scripted avoidance on agv_square / agv_arena); 1.5 m made agents swerve
    # wide (agv_arena 0.38-0.44 m mean XTE over seeds); 1.25 m with retrained agents gave
    # 0.30-0.33 m. release_ticks 1: keep the agent's last waypoint one more tick after the
    # gate closes. Without it, retrained agents collided on agv_arena in most checkpoints of
    # 3 seeds (the triangle leaves the 120 deg scan while abeam, the leg's LOS turns the
    # robot back into its corner); with it, 0 collisions in 39 checkpoints x 4 missions.
    # The vessels keep 0: they did not collide without it and their XTE grew with it.
    # Where the nearest return closed 0.2 m/s (0.4 cruise) faster than the robot's own motion
    # explains, 3 ticks instead: the default agent's head-on collisions 110 -> 7 of 1,000,
    # static layouts' XTE unchanged (README, "A release for obstacles that close"). The
    # vessels keep it off: on the WAM-V it cut crossing 541 -> 286 but raised the XTE.
    autonomy=AutonomyParams(safety_threshold=1.25, waypoint_distance=2.0, max_range=3.0, temp_lookahead=0.8,
                            release_ticks=1.0, closing_speed=0.2, closing_release_ticks=3.0),
))

# The vessels' GPS filter (``autonomy.blend_fix``), chosen from the error budget, not a
# sweep: against white fix noise sigma at 2 Hz the estimate keeps 0.35 sigma per axis
# (0.5 m of a 1.5 m GPS), while dead reckoning off by e m/s (a GPS Doppler velocity's
# ~0.1 m/s; the speed along the heading misses a 0.25 m/s current) adds about 2 e m.
VESSEL_FIX_TIME_CONSTANT_S = 2.0

_W = V.WAMV
WAMV = VehiclePreset(name="wamv", kind=V.VESSEL, scan_memory=2, params=VehicleParams(
    dynamics=_W,
    # LiDAR heights (the wave-pitched scan; the ground robot keeps the level, ideal plane):
    # BREAM 0.3 m as in the paper; the WAM-V's 2-D LiDAR on its payload tray 1.0 m up
    # (VRX's WAM-V carries its sensors on a tray about a metre above the water); the
    # Otter's on its 0.5 m mast.
    lidar=LidarParams(max_range=15.0, mount_height=1.0),
    # Tuned with Fossen's ILOS on the 5 m/s wind run: exploratory vmapped sweeps (kp 300..2500,
    # kd 50..600, kappa 0.05..0.5, Delta 2.5..7, switch radius 1..6, turn slowdown 3..10), then
    # the 972-loop grid that `benchmarks/path_following.py --sweep ilos` reruns. A short
    # lookahead and a stiff, lightly damped heading loop remove the slow ~26 s weave that the
    # old Delta 6 / kp 400 / kd 300 preset left (0.79 -> 0.37 m mean after the first leg).
    # Delta 2.5 scored lower still but touched the 3 m max target; Delta 3 keeps a margin, and
    # holds <= 0.50 m mean in 5-8 m/s wind from any direction, <= 0.46 m with a 0.3 m/s current
    # on top (max 4.0 m there; --robustness).
    guidance=GuidanceParams(lookahead=3.0, kappa=0.15, gamma=0.005, switch_radius=2.0, max_integral=40.0,
                            lookahead_min=2.0),
    frontseat=_vessel_frontseat(
        _W, cruise=1.5, slowdown=3.0,
        heading=_heading_gains(_W, 1500.0, 10.0, 100.0, 60.0),
        # The avoidance set is stiffer still (the paper's PID switching). On asv_course with the
        # ground-trained agent (safety threshold 10 m), avoid gains from kp 400 to 3000 moved the
        # mean XTE by about 0.1 m (3.41-3.55 m): the excursion is the agent's choice of offsets.
        heading_avoid=_heading_gains(_W, 3000.0, 10.0, 300.0, 60.0),
        speed=PIDGains(kp=150.0, ki=30.0, kd=0.0, out_min=-200.0, out_max=200.0, integral_limit=100.0),
    ),
    autonomy=AutonomyParams(safety_threshold=10.0, waypoint_distance=5.0, max_range=15.0, temp_lookahead=4.0,
                            fix_time_constant=VESSEL_FIX_TIME_CONSTANT_S),
))

# Small vessels (Otter, BREAM) share guidance, speed loop and autonomy numbers; they differ
# in dynamics, cruise speed and heading gains.
_SMALL_VESSEL_GUIDANCE = GuidanceParams(lookahead=5.0, kappa=0.5, gamma=0.004, switch_radius=2.5, max_integral=30.0,
                                        lookahead_min=3.0)
_SMALL_VESSEL_SPEED = PIDGains(kp=80.0, ki=20.0, kd=0.0, out_min=-80.0, out_max=80.0, integral_limit=40.0)
_SMALL_VESSEL_AUTONOMY = AutonomyParams(safety_threshold=7.0, waypoint_distance=3.0, max_range=15.0,
                                        temp_lookahead=2.5, fix_time_constant=VESSEL_FIX_TIME_CONSTANT_S)

_O = V.OTTER
OTTER = VehiclePreset(name="otter", kind=V.VESSEL, scan_memory=2, params=VehicleParams(
    dynamics=_O, lidar=LidarParams(max_range=15.0, mount_height=0.5), guidance=_SMALL_VESSEL_GUIDANCE,
    frontseat=_vessel_frontseat(_O, cruise=1.5, heading=_heading_gains(_O, 60.0, 2.0, 40.0, 10.0),
                                heading_avoid=_heading_gains(_O, 100.0, 2.0, 50.0, 10.0), speed=_SMALL_VESSEL_SPEED),
    autonomy=_SMALL_VESSEL_AUTONOMY,
))

_B = V.BREAM
BREAM = VehiclePreset(name="bream", kind=V.VESSEL, scan_memory=2, params=VehicleParams(
    dynamics=_B, lidar=LidarParams(max_range=15.0, mount_height=0.3), guidance=_SMALL_VESSEL_GUIDANCE,
    frontseat=_vessel_frontseat(_B, cruise=1.2, heading=_heading_gains(_B, 120.0, 4.0, 100.0, 20.0),
                                heading_avoid=_heading_gains(_B, 200.0, 4.0, 120.0, 20.0), speed=_SMALL_VESSEL_SPEED),
    autonomy=_SMALL_VESSEL_AUTONOMY,
))

VEHICLE_PRESETS = {p.name: p for p in (AGV, WAMV, OTTER, BREAM)}
assert tuple(VEHICLE_PRESETS) == VEHICLES, "jaxnav.VEHICLES and the presets must name the same vehicles"


def domain_of(vehicle: str) -> str:
    """'agv' for the ground robot, 'asv' for a vessel, 'both' for a '+'-joined mix."""
    return "both" if "+" in vehicle else VEHICLE_DOMAIN.get(vehicle, "asv")


def get_preset(name: str) -> VehiclePreset:
    if name not in VEHICLE_PRESETS:
        raise ValueError(f"unknown vehicle {name!r}; choose one of {sorted(VEHICLE_PRESETS)}")
    return VEHICLE_PRESETS[name]
