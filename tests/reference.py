"""Independent references for the tests: shapely geometry for rays and distances."""

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union


def world_geometry(world):
    """Shapely geometry of the valid primitives of a (NumPy) World."""
    parts = []
    for c, r, ok in zip(np.asarray(world.circle_center), np.asarray(world.circle_radius), np.asarray(world.circle_valid)):
        if ok:
            # 4096 segments per quarter: the polygon is within r*(1-cos(pi/8192)) ~ 7e-8 r of the circle.
            parts.append(Point(float(c[0]), float(c[1])).buffer(float(r), quad_segs=4096))
    for a, b, ok in zip(np.asarray(world.seg_start), np.asarray(world.seg_end), np.asarray(world.seg_valid)):
        if ok:
            parts.append(LineString([tuple(map(float, a)), tuple(map(float, b))]))
    return unary_union(parts) if parts else None


def ray_range(geometry, origin, angle, max_range):
    """Distance along the ray to its first point in ``geometry`` (shapely intersection),
    part by part: the nearest point of the whole is the nearest over its parts, and one
    overlay with a union of 16k-vertex circles took ~90 ms a ray against ~2 ms for its parts."""
    if geometry is None:
        return max_range
    o = np.asarray(origin, float)
    end = o + max_range * np.array([np.cos(angle), np.sin(angle)])
    ray = LineString([tuple(o), tuple(end)])
    start = Point(*o)
    best = max_range
    for part in getattr(geometry, "geoms", [geometry]):
        if ray.intersects(part):
            hit = ray.intersection(part)
            if not hit.is_empty:
                best = min(best, start.distance(hit))
    return best


def ray_range_3d(world, origin, height, azimuth, depression, max_range):
    """The wave-pitched LiDAR's horizontal range, from explicit 3-D surfaces.

    A ray leaves (x, y, height) along (cos az cos e, sin az cos e, -sin e) (e: the
    depression, rad) and is followed by its slant length s. Candidates: the water plane
    z = 0, each circle's vertical cylinder wall and its top disc z = h_c, each segment's
    vertical rectangle [0, h_s]; the nearest s is returned as the horizontal s cos e,
    capped at ``max_range``. Written apart from ``jaxnav.lidar`` (which intersects in the
    horizontal plane and filters by a height band) so that the two can disagree.
    """
    o = np.array([origin[0], origin[1], height], float)
    u = np.array([np.cos(azimuth) * np.cos(depression), np.sin(azimuth) * np.cos(depression), -np.sin(depression)])
    best = np.inf
    if u[2] < 0:
        best = min(best, -height / u[2])
    for c, r, h, ok in zip(np.asarray(world.circle_center, float), np.asarray(world.circle_radius, float),
                           np.asarray(world.circle_height, float), np.asarray(world.circle_valid)):
        if not ok:
            continue
        rel = o[:2] - c
        if rel @ rel <= r * r and 0.0 <= height <= h:
            best = 0.0
            continue
        a, b, q = u[:2] @ u[:2], 2 * rel @ u[:2], rel @ rel - r * r
        disc = b * b - 4 * a * q
        if a > 0 and disc >= 0:
            for s in ((-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)):
                if s >= 0 and 0.0 <= o[2] + s * u[2] <= h:
                    best = min(best, s)
        if u[2] != 0:
            s = (h - height) / u[2]
            point = o[:2] + s * u[:2] - c
            if s >= 0 and point @ point <= r * r:
                best = min(best, s)
    for a0, a1, h, ok in zip(np.asarray(world.seg_start, float), np.asarray(world.seg_end, float),
                             np.asarray(world.seg_height, float), np.asarray(world.seg_valid)):
        if not ok:
            continue
        # The wall's plane: points a0 + w (a1 - a0) + z e_z; solve o + s u = that.
        m = np.array([[u[0], -(a1 - a0)[0]], [u[1], -(a1 - a0)[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        s, w = np.linalg.solve(m, (a0 - o[:2]))
        if s >= 0 and 0.0 <= w <= 1.0 and 0.0 <= o[2] + s * u[2] <= h:
            best = min(best, s)
    return min(best * np.cos(depression), max_range)
