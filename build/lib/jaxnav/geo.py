"""Spherical-Earth geodesy (paper Eq. 8-10) and the ENU <-> latitude/longitude bridge.

Conventions (DESIGN.md): latitude/longitude in degrees, compass bearing in degrees
clockwise from north, spherical Earth of radius ``EARTH_RADIUS_M``. Every function is
elementwise over NumPy or JAX arrays (namespace picked from the arguments).

ENU <-> geodetic uses the azimuthal equidistant projection about the origin: a point
``d`` metres from the origin at compass bearing ``b`` is ``destination_point(origin, b,
d)``. It is exact on the sphere along rays from the origin, so a mission laid out in ENU
and flown in geodetic coordinates agrees to float precision near the origin and to
millimetres over the few kilometres of a mission.
"""

from __future__ import annotations

from ._xp import namespace, wrap_angle

EARTH_RADIUS_M = 6371008.8


def destination_point(lat_deg, lon_deg, bearing_deg, distance_m, radius_m=EARTH_RADIUS_M, xp=None):
    """Point reached from (lat, lon) after ``distance_m`` along the great circle whose
    initial compass bearing is ``bearing_deg`` (paper Eq. 9-10, Veness 2010).

    Returns (lat_deg, lon_deg), longitude normalised to [-180, 180).
    """
    xp = xp or namespace(lat_deg, lon_deg, bearing_deg, distance_m)
    lat1 = xp.radians(lat_deg)
    lon1 = xp.radians(lon_deg)
    phi = xp.radians(bearing_deg)
    delta = distance_m / radius_m
    sin_lat2 = xp.sin(lat1) * xp.cos(delta) + xp.cos(lat1) * xp.sin(delta) * xp.cos(phi)
    lat2 = xp.arcsin(xp.clip(sin_lat2, -1.0, 1.0))
    lon2 = lon1 + xp.arctan2(
        xp.sin(phi) * xp.sin(delta) * xp.cos(lat1),
        xp.cos(delta) - xp.sin(lat1) * xp.sin(lat2),
    )
    lon2_deg = xp.mod(xp.degrees(lon2) + 180.0, 360.0) - 180.0
    return xp.degrees(lat2), lon2_deg


def haversine_distance(lat1_deg, lon1_deg, lat2_deg, lon2_deg, radius_m=EARTH_RADIUS_M, xp=None):
    """Great-circle distance in metres between two points (haversine formula)."""
    xp = xp or namespace(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    lat1, lon1 = xp.radians(lat1_deg), xp.radians(lon1_deg)
    lat2, lon2 = xp.radians(lat2_deg), xp.radians(lon2_deg)
    a = xp.sin((lat2 - lat1) / 2) ** 2 + xp.cos(lat1) * xp.cos(lat2) * xp.sin((lon2 - lon1) / 2) ** 2
    return 2.0 * radius_m * xp.arcsin(xp.sqrt(xp.clip(a, 0.0, 1.0)))


def initial_bearing(lat1_deg, lon1_deg, lat2_deg, lon2_deg, xp=None):
    """Initial compass bearing (degrees in [0, 360)) of the great circle from 1 to 2."""
    xp = xp or namespace(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    lat1, lat2 = xp.radians(lat1_deg), xp.radians(lat2_deg)
    dlon = xp.radians(lon2_deg - lon1_deg)
    y = xp.sin(dlon) * xp.cos(lat2)
    x = xp.cos(lat1) * xp.sin(lat2) - xp.sin(lat1) * xp.cos(lat2) * xp.cos(dlon)
    return xp.mod(xp.degrees(xp.arctan2(y, x)), 360.0)


def enu_to_geodetic(east_m, north_m, origin_lat_deg, origin_lon_deg, xp=None):
    """ENU metres about an origin -> (lat_deg, lon_deg) (azimuthal equidistant)."""
    xp = xp or namespace(east_m, north_m, origin_lat_deg, origin_lon_deg)
    distance = xp.hypot(east_m, north_m)
    bearing = xp.degrees(xp.arctan2(east_m, north_m))
    return destination_point(origin_lat_deg, origin_lon_deg, bearing, distance, xp=xp)


def geodetic_to_enu(lat_deg, lon_deg, origin_lat_deg, origin_lon_deg, xp=None):
    """(lat_deg, lon_deg) -> ENU metres (east, north) about an origin."""
    xp = xp or namespace(lat_deg, lon_deg, origin_lat_deg, origin_lon_deg)
    distance = haversine_distance(origin_lat_deg, origin_lon_deg, lat_deg, lon_deg, xp=xp)
    bearing = xp.radians(initial_bearing(origin_lat_deg, origin_lon_deg, lat_deg, lon_deg, xp=xp))
    return distance * xp.sin(bearing), distance * xp.cos(bearing)


def compass_to_yaw(bearing_deg, xp=None):
    """Compass bearing (deg, clockwise from north) -> ENU yaw (rad, CCW from east) in (-pi, pi]."""
    xp = xp or namespace(bearing_deg)
    return wrap_angle(xp.radians(90.0 - bearing_deg), xp)


def yaw_to_compass(yaw_rad, xp=None):
    """ENU yaw (rad, CCW from east) -> compass bearing in degrees [0, 360)."""
    xp = xp or namespace(yaw_rad)
    return xp.mod(90.0 - xp.degrees(yaw_rad), 360.0)


def action_bearing(heading_bearing_deg, action, xp=None):
    """Paper Eq. 8 in our conventions: bearing of the temporary waypoint for ``action``.

    The paper writes phi = (3 - a) * 40 + Theta with a 1-based action index and a
    counter-clockwise heading. With 0-based actions HLT..HRT = +80..-80 degrees CCW
    (DESIGN.md) and a clockwise compass bearing, the offset is subtracted:
    bearing = heading - (2 - a) * 40.
    """
    xp = xp or namespace(heading_bearing_deg, action)
    offset_ccw = (2 - xp.asarray(action)) * 40.0
    return xp.mod(heading_bearing_deg - offset_ccw, 360.0)
