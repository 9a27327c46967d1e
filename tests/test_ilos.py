"""Guidance against hand-computed cases and a closed-loop sideslip check."""

import math

import numpy as np
import pytest

from jaxnav import ilos
from jaxnav.ilos import ALOS, ILOS, LOS, WORLD_ILOS, GuidanceParams, Path
from jaxnav.scenarios import load_scenario

P = GuidanceParams(lookahead=2.0, kappa=0.5, gamma=0.01, switch_radius=1.0)
SQUARE = Path(points=np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]), count=np.int32(4))


def step(position, law=LOS, state=None, params=P, path=SQUARE, dt=0.1):
    state = state or ilos.initial_state()
    return ilos.guidance_step(params, state, np.asarray(position, float), path, dt, law)


def test_on_the_path_heads_along_it():
    psi, y_e, _ = step([3.0, 0.0])
    assert psi == 0.0 and y_e == 0.0


@pytest.mark.parametrize("y, sign", [(1.0, -1), (-1.0, 1)])
def test_left_and_right_of_the_path(y, sign):
    psi, y_e, _ = step([3.0, y])
    assert y_e == y  # positive to the left (north of an eastbound leg)
    assert abs(psi - sign * math.atan(1.0 / 2.0)) < 1e-12


def test_leg_switching_and_no_skipping():
    _, _, s = step([8.5, 0.0])  # 1.5 m left: still leg 1
    assert s.leg == 1
    psi, y_e, s = step([9.2, 0.0])  # 0.8 m left < R: switch to leg 2 (north)
    assert s.leg == 2
    # On leg 2 (northbound line x = 10) the vehicle at x = 9.2 is 0.8 m to its left.
    assert abs(y_e - 0.8) < 1e-12 and abs(psi - (math.pi / 2 - math.atan(0.4))) < 1e-12
    # A vehicle that jumps next to waypoint 3 still advances one leg per step.
    _, _, s = step([9.9, 9.9])
    assert s.leg == 2
    _, _, s = step([9.9, 9.9], state=s)
    assert s.leg == 3


def test_past_the_last_waypoint_is_done_and_keeps_the_last_leg():
    state = ilos.initial_state()._replace(leg=np.int32(3))
    psi, y_e, s = step([-2.0, 10.5], state=state)
    assert bool(s.done) and s.leg == 3
    assert abs(abs(psi) - (math.pi - math.atan(0.25))) < 1e-12  # still along the westbound leg


def test_looped_mission_closes_and_repeats():
    sc = load_scenario({"waypoints": [[0, 0], [10, 0], [10, 10]], "loop": True, "laps": 2})
    wps = sc.mission_waypoints()
    np.testing.assert_array_equal(wps, [[0, 0], [10, 0], [10, 10], [0, 0], [10, 0], [10, 10], [0, 0]])


def test_ilos_discretisation_by_hand():
    state = ilos.initial_state()._replace(y_int=np.float64(0.4))
    psi, y_e, new = step([3.0, 1.0], law=ILOS, state=state)
    shifted = 1.0 + 0.5 * 0.4
    assert abs(psi + math.atan(shifted / 2.0)) < 1e-12
    assert abs(new.y_int - (0.4 + 0.1 * 2.0 * 1.0 / (4.0 + shifted**2))) < 1e-12


def test_alos_discretisation_by_hand():
    state = ilos.initial_state()._replace(beta_hat=np.float64(0.05))
    psi, _, new = step([3.0, -1.5], law=ALOS, state=state)
    assert abs(psi - (-0.05 - math.atan(-1.5 / 2.0))) < 1e-12
    assert abs(new.beta_hat - (0.05 + 0.1 * 0.01 * 2.0 * -1.5 / math.sqrt(4.0 + 2.25))) < 1e-12


def test_world_frame_ilos_by_hand_and_its_drift_carried_into_a_perpendicular_leg():
    # Leg 1 runs +x (left normal +y): y_int = d . (0, 1).
    state = ilos.initial_state()._replace(drift=np.array([0.3, 0.4]))
    psi, y_e, new = step([3.0, 1.0], law=WORLD_ILOS, state=state)
    shifted = 1.0 + 0.5 * 0.4
    assert abs(psi + math.atan(shifted / 2.0)) < 1e-12
    increment = 0.1 * 2.0 * 1.0 / (4.0 + shifted**2)
    np.testing.assert_allclose(new.drift, [0.3, 0.4 + increment], atol=1e-12)  # moved along the normal only
    # Leg 2 runs +y (left normal -x): the same drift now reads y_int = -0.3.
    psi2, y_e2, new2 = step([10.0, 3.0], law=WORLD_ILOS, state=state._replace(leg=np.int32(2)))
    assert abs(y_e2) < 1e-12
    assert abs(psi2 - (math.pi / 2 - math.atan(0.5 * -0.3 / 2.0))) < 1e-12
    big = ilos.initial_state()._replace(drift=np.array([3e6, 4e6]))
    _, _, s = step([3.0, 1.0], law=WORLD_ILOS, state=big)
    assert abs(np.linalg.norm(s.drift) - P.max_integral) < 1e-9


def test_integrators_survive_a_leg_switch_and_are_clamped():
    state = ilos.initial_state()._replace(y_int=np.float64(3.0), beta_hat=np.float64(0.3))
    _, _, s = step([9.5, 0.0], law=ILOS, state=state)
    assert s.leg == 2 and abs(s.y_int - 3.0) < 0.1
    _, _, s = step([9.5, 0.0], law=ALOS, state=state)
    assert s.leg == 2 and abs(s.beta_hat - 0.3) < 0.01
    big = ilos.initial_state()._replace(y_int=np.float64(1e6))
    _, _, s = step([3.0, 1.0], law=ILOS, state=big)
    assert s.y_int == P.max_integral


def test_frozen_integrator_while_agent_in_command():
    _, _, s = ilos.guidance_step(P, ilos.initial_state(), np.array([3.0, 1.0]), SQUARE, 0.1, ILOS, integrate=False)
    assert s.y_int == 0.0


@pytest.mark.parametrize("law", [ILOS, ALOS, WORLD_ILOS])
def test_conditional_integration_band(law):
    """Outside the band the integrators hold (a recovery after an avoidance); inside it
    they advance exactly as without a band."""
    banded = P._replace(integral_band=0.5)
    for y, advances in [(0.4, True), (-0.5, True), (0.6, False), (-3.0, False)]:
        _, _, free = step([3.0, y], law)
        _, _, held = step([3.0, y], law, params=banded)
        integrators = lambda s: (float(s.y_int), float(s.beta_hat), float(s.drift[1]))
        assert any(v != 0.0 for v in integrators(free))
        assert integrators(held) == (integrators(free) if advances else (0.0, 0.0, 0.0)), (y, law)


def test_dynamic_lookahead():
    p = P._replace(lookahead=6.0, lookahead_min=2.0, lookahead_decay=0.5)
    assert abs(ilos.lookahead_distance(p, 0.0, np) - 6.0) < 1e-12
    assert abs(ilos.lookahead_distance(p, 2.0, np) - (4.0 * math.exp(-2.0) + 2.0)) < 1e-12


@pytest.mark.parametrize("law, removes", [(LOS, False), (ILOS, True), (ALOS, True), (WORLD_ILOS, True)])
def test_integral_action_removes_a_constant_sideslip(law, removes):
    # Kinematic vehicle with perfect heading tracking and a constant crab angle beta:
    # course = psi_d + beta. LOS settles at y_e = -Delta tan(beta); ILOS/ALOS reach 0.
    beta, speed, dt = 0.15, 1.0, 0.1
    path = Path(points=np.array([[0.0, 0.0], [5000.0, 0.0]]), count=np.int32(2))
    params = GuidanceParams(lookahead=4.0, kappa=1.0, gamma=0.05, switch_radius=1.0, max_integral=50.0)
    pos, state = np.array([0.0, 2.0]), ilos.initial_state()
    for _ in range(6000):
        psi, y_e, state = ilos.guidance_step(params, state, pos, path, dt, law)
        pos = pos + speed * dt * np.array([math.cos(psi + beta), math.sin(psi + beta)])
    if removes:
        assert abs(y_e) < 0.01
    else:
        assert abs(y_e - (4.0 * math.tan(beta))) < 0.01


def test_jax_and_numpy_agree():
    import jax
    import jax.numpy as jnp

    f = jax.jit(lambda s, p: ilos.guidance_step(P, s, p, SQUARE, 0.1, ILOS))
    s_j = ilos.initial_state(jnp)
    s_n = ilos.initial_state()
    rng = np.random.default_rng(0)
    for p in rng.uniform(-1, 11, (50, 2)):
        a_j = f(s_j, jnp.asarray(p, jnp.float32))
        a_n = ilos.guidance_step(P, s_n, p, SQUARE, 0.1, ILOS)
        assert abs(float(a_j[0]) - a_n[0]) < 1e-4 or abs(abs(float(a_j[0]) - a_n[0]) - 2 * math.pi) < 1e-4
        s_j, s_n = a_j[2], a_n[2]
        assert int(s_j.leg) == int(s_n.leg)
