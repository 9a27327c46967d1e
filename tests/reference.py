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
    """Distance along the ray to its first point in ``geometry`` (shapely intersection)."""
    if geometry is None:
        return max_range
    o = np.asarray(origin, float)
    end = o + max_range * np.array([np.cos(angle), np.sin(angle)])
    ray = LineString([tuple(o), tuple(end)])
    hit = ray.intersection(geometry)
    if hit.is_empty:
        return max_range
    return min(max_range, Point(*o).distance(hit))
