"""Geodesy against geographiclib's geodesic on a sphere of the same radius."""

import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

from jaxnav import geo

SPHERE = Geodesic(geo.EARTH_RADIUS_M, 0.0)
RNG = np.random.default_rng(0)
CASES = [(float(RNG.uniform(-70, 70)), float(RNG.uniform(-180, 180)), float(RNG.uniform(0, 360)),
          float(10 ** RNG.uniform(np.log10(2.0), 4.0))) for _ in range(200)]


def _lon_diff(a, b):
    return (a - b + 180.0) % 360.0 - 180.0


@pytest.mark.parametrize("lat, lon, bearing, dist", CASES[:50])
def test_destination_point_matches_geographiclib(lat, lon, bearing, dist):
    lat2, lon2 = geo.destination_point(lat, lon, bearing, dist)
    ref = SPHERE.Direct(lat, lon, bearing, dist)
    # Compare as ground distance: tolerance 1 mm over 2 m .. 10 km.
    err = SPHERE.Inverse(float(lat2), float(lon2), ref["lat2"], ref["lon2"])["s12"]
    assert err < 1e-3


def test_distance_and_bearing_match_geographiclib():
    lat1, lon1, bearing, dist = map(np.array, zip(*CASES))
    lat2, lon2 = geo.destination_point(lat1, lon1, bearing, dist)
    d = geo.haversine_distance(lat1, lon1, lat2, lon2)
    b = geo.initial_bearing(lat1, lon1, lat2, lon2)
    for i in range(len(CASES)):
        ref = SPHERE.Inverse(lat1[i], lon1[i], lat2[i], lon2[i])
        assert abs(d[i] - ref["s12"]) < 1e-3
        assert abs(_lon_diff(b[i], ref["azi1"])) < 1e-6


def test_enu_roundtrip_and_axes():
    east = RNG.uniform(-5000, 5000, 100)
    north = RNG.uniform(-5000, 5000, 100)
    lat, lon = geo.enu_to_geodetic(east, north, 40.43, -86.86)
    e2, n2 = geo.geodetic_to_enu(lat, lon, 40.43, -86.86)
    np.testing.assert_allclose(e2, east, atol=1e-3)
    np.testing.assert_allclose(n2, north, atol=1e-3)
    # 100 m east: same latitude to first order, longitude grows.
    lat_e, lon_e = geo.enu_to_geodetic(100.0, 0.0, 40.0, -86.0)
    assert lon_e > -86.0 and abs(lat_e - 40.0) < 1e-4
    lat_n, lon_n = geo.enu_to_geodetic(0.0, 100.0, 40.0, -86.0)
    assert abs(lat_n - (40.0 + np.degrees(100.0 / geo.EARTH_RADIUS_M))) < 1e-9 and abs(lon_n + 86.0) < 1e-12


def test_works_on_jax_arrays():
    import jax
    import jax.numpy as jnp

    f = jax.jit(lambda a, b: geo.destination_point(a, b, 45.0, 1000.0))
    lat_j, lon_j = f(jnp.float32(40.0), jnp.float32(-86.0))
    lat_n, lon_n = geo.destination_point(40.0, -86.0, 45.0, 1000.0)
    assert abs(float(lat_j) - lat_n) < 1e-4 and abs(float(lon_j) - lon_n) < 1e-4


def test_compass_yaw_conversions():
    for bearing, yaw in [(0.0, np.pi / 2), (90.0, 0.0), (180.0, -np.pi / 2), (270.0, np.pi)]:
        assert abs(geo.compass_to_yaw(bearing) - yaw) < 1e-12
        assert abs(geo.yaw_to_compass(yaw) - bearing) < 1e-9


@pytest.mark.parametrize("action, expected", [(0, 350.0), (1, 30.0), (2, 70.0), (3, 110.0), (4, 150.0)])
def test_action_bearing_left_is_counter_clockwise(action, expected):
    # Heading 70 deg compass: HLT (+80 CCW) points to 350 deg, HRT (-80) to 150 deg.
    assert abs(geo.action_bearing(70.0, action) - expected) < 1e-9
