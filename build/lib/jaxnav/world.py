"""The obstacle world: padded fixed-size primitive arrays with a validity mask.

Two primitive kinds cover every obstacle shape: circles (centre, radius, velocity) and
line segments (enclosing walls and the edges of boxes and polygons). Shapes are fixed at
construction so one compiled program serves every layout; unused slots are masked.
Functions are written over an array namespace (NumPy or JAX).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._xp import dense_over_primitives, dot2, namespace

FAR = 1e9  # distance reported by an empty (masked) primitive slot, metres
TALL = 1e6  # the height of an obstacle without one (a wall, a hull, a building), metres


class World(NamedTuple):
    """Obstacles of one environment. A NamedTuple is a JAX pytree without importing JAX.

    circle_center:   (C, 2) float, metres ENU
    circle_radius:   (C,)   float, metres
    circle_velocity: (C, 2) float, m/s ENU (moving obstacles drift each step)
    circle_valid:    (C,)   bool
    seg_start:       (S, 2) float, metres ENU
    seg_end:         (S, 2) float, metres ENU
    seg_valid:       (S,)   bool
    seg_velocity:    (S, 2) float, m/s ENU (the edges of a moving box or polygon drift together)
    circle_height:   (C,)   float, metres: top above the water or ground (``TALL``: no top)
    seg_height:      (S,)   float, metres: the same for segments (a wall is ``TALL``)

    Heights matter only to the wave-pitched LiDAR (``lidar.scan`` with an attitude): a
    beam passes over an obstacle lower than the beam where it gets there.
    """

    circle_center: object
    circle_radius: object
    circle_velocity: object
    circle_valid: object
    seg_start: object
    seg_end: object
    seg_valid: object
    seg_velocity: object
    circle_height: object
    seg_height: object

    @property
    def max_circles(self) -> int:
        return self.circle_radius.shape[-1]

    @property
    def max_segments(self) -> int:
        return self.seg_valid.shape[-1]


def empty_world(max_circles: int, max_segments: int, dtype=np.float32) -> World:
    """A world with no obstacles (all slots masked); at least one slot of each kind so
    that reductions over primitives are never over an empty axis."""
    c, s = max(int(max_circles), 1), max(int(max_segments), 1)
    return World(
        circle_center=np.zeros((c, 2), dtype),
        circle_radius=np.zeros((c,), dtype),
        circle_velocity=np.zeros((c, 2), dtype),
        circle_valid=np.zeros((c,), bool),
        seg_start=np.zeros((s, 2), dtype),
        seg_end=np.zeros((s, 2), dtype),
        seg_valid=np.zeros((s,), bool),
        seg_velocity=np.zeros((s, 2), dtype),
        circle_height=np.full((c,), TALL, dtype),
        seg_height=np.full((s,), TALL, dtype),
    )


def pack_world(circles, segments, max_circles: int, max_segments: int, dtype=np.float32, circle_heights=None,
               seg_heights=None) -> World:
    """Host-side: pad lists of primitives into a World.

    circles: sequence of (cx, cy, radius, vx, vy); segments: sequence of (x0, y0, x1, y1)
    or (x0, y0, x1, y1, vx, vy); circle_heights, seg_heights: one height (m, None = tall)
    per primitive, or None for all tall. Raises ValueError if there are more primitives
    than slots.
    """
    circles = np.asarray(circles, dtype=np.float64).reshape(-1, 5)
    # A segment without a velocity stands still.
    segments = np.asarray([tuple(s) if len(s) == 6 else tuple(s) + (0.0, 0.0) for s in segments],
                          np.float64).reshape(-1, 6)
    if len(circles) > max_circles:
        raise ValueError(f"world has {len(circles)} circles but only {max_circles} circle slots")
    if len(segments) > max_segments:
        raise ValueError(f"world has {len(segments)} segments but only {max_segments} segment slots")
    world = empty_world(max_circles, max_segments, dtype)
    nc, ns = len(circles), len(segments)
    world.circle_center[:nc] = circles[:, 0:2]
    world.circle_radius[:nc] = circles[:, 2]
    world.circle_velocity[:nc] = circles[:, 3:5]
    world.circle_valid[:nc] = True
    world.seg_start[:ns] = segments[:, 0:2]
    world.seg_end[:ns] = segments[:, 2:4]
    world.seg_valid[:ns] = True
    world.seg_velocity[:ns] = segments[:, 4:6]
    tall = lambda heights, n: [TALL if h is None else h for h in (heights if heights is not None else [None] * n)]
    world.circle_height[:nc] = tall(circle_heights, nc)
    world.seg_height[:ns] = tall(seg_heights, ns)
    return world


def advance(world: World, dt) -> World:
    """Move the moving obstacles (circles and segments) by their velocity over ``dt`` seconds."""
    drift = world.seg_velocity * dt
    return world._replace(circle_center=world.circle_center + world.circle_velocity * dt,
                          seg_start=world.seg_start + drift, seg_end=world.seg_end + drift)


def point_segment_distance(point, seg_start, seg_end):
    """Euclidean distance from ``point`` (..., 2) to segments (S, 2)-(S, 2) -> (S,)."""
    xp = namespace(point, seg_start, seg_end)
    edge = seg_end - seg_start
    rel = point - seg_start
    length_sq = dot2(edge, edge)
    t = xp.clip(dot2(rel, edge) / xp.maximum(length_sq, 1e-12), 0.0, 1.0)
    gap = rel - t[..., None] * edge
    return xp.sqrt(dot2(gap, gap))


def clearance(world: World, point):
    """Signed distance (m) from ``point`` (2,) to the nearest obstacle surface.

    Negative inside a circle; segments are zero-thickness so their distance is >= 0. A
    footprint of radius r collides when ``clearance <= r``. Checked every control step
    with speeds well under r / dt, so a vehicle cannot tunnel through a thin wall.
    """
    xp = namespace(world, point)
    offset = world.circle_center - point
    to_circle = xp.sqrt(dot2(offset, offset)) - world.circle_radius
    to_segment = point_segment_distance(point, world.seg_start, world.seg_end)
    return _nearest(world, to_circle, to_segment, xp)


def _nearest(world: World, to_circle, to_segment, xp):
    """The smallest of the per-primitive distances (C,) and (S,), masked slots excluded."""
    to_circle = xp.where(world.circle_valid, to_circle, FAR)
    to_segment = xp.where(world.seg_valid, to_segment, FAR)
    if dense_over_primitives(xp, to_circle.shape[-1] + to_segment.shape[-1]):
        return xp.minimum(xp.min(to_circle), xp.min(to_segment))
    # A running minimum over the primitives: under vmap XLA runs a reduction over a
    # short minor axis as its own pass (see ``lidar.cast_rays``); this fuses.
    values = [to_circle[i] for i in range(to_circle.shape[-1])] + [to_segment[i] for i in range(to_segment.shape[-1])]
    nearest = values[0]
    for value in values[1:]:
        nearest = xp.minimum(nearest, value)
    return nearest


def _cross2(o, p, q):
    """z of (p - o) x (q - o), broadcast over leading axes."""
    return (p[..., 0] - o[..., 0]) * (q[..., 1] - o[..., 1]) - (p[..., 1] - o[..., 1]) * (q[..., 0] - o[..., 0])


def segment_clearance(world: World, a, b):
    """Signed distance (m) from the segment ``a``-``b`` (2,) each to the nearest obstacle
    surface: the spine of a capsule footprint (a hull), which collides when this is <= its
    radius. Negative when the spine enters a circle; 0 when it crosses a segment.
    ``a == b`` gives ``clearance(world, a)``."""
    xp = namespace(world, a, b)
    to_circle = point_segment_distance(world.circle_center, a, b) - world.circle_radius
    s0, s1 = world.seg_start, world.seg_end
    ends = xp.minimum(xp.minimum(point_segment_distance(a, s0, s1), point_segment_distance(b, s0, s1)),
                      xp.minimum(point_segment_distance(s0, a, b), point_segment_distance(s1, a, b)))
    # Proper crossing: each segment's ends lie strictly on both sides of the other.
    crossing = ((_cross2(a, b, s0) * _cross2(a, b, s1) < 0.0) & (_cross2(s0, s1, a) * _cross2(s0, s1, b) < 0.0))
    return _nearest(world, to_circle, xp.where(crossing, 0.0, ends), xp)


def hull_spine(pose, half_length, xp=None):
    """Ends (stern, bow) (2,) each of a capsule footprint's spine: ``half_length`` metres
    either side of the body origin along the heading. pose: (3,) [x, y, yaw]."""
    xp = xp or namespace(pose)
    along = xp.stack([xp.cos(pose[2]), xp.sin(pose[2])]) * half_length
    return pose[:2] - along, pose[:2] + along


def footprint_clearance(world: World, pose, half_length: float, xp=None):
    """Signed distance (m) from the footprint's spine to the nearest obstacle surface; the
    footprint of radius r collides when this is <= r. A plain number 0 for ``half_length``
    is a disc about the body origin, computed as ``clearance``; anything else (an array
    under jit too) is a capsule."""
    if isinstance(half_length, (int, float)) and half_length == 0:
        return clearance(world, pose[:2])
    stern, bow = hull_spine(pose, half_length, xp)
    return segment_clearance(world, stern, bow)


def collides(world: World, point, footprint_radius):
    """True when a disc footprint at ``point`` touches any primitive."""
    return clearance(world, point) <= footprint_radius


def box_segments(center, size, yaw_rad):
    """Host-side: the 4 edges (x0, y0, x1, y1) of a box of ``size`` (length, width)."""
    cx, cy = center
    hx, hy = size[0] / 2.0, size[1] / 2.0
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]
    return polygon_segments(pts)


def polygon_segments(points):
    """Host-side: the closed ring of edges of a polygon given by its vertices."""
    pts = [tuple(map(float, p)) for p in points]
    return [(*pts[i], *pts[(i + 1) % len(pts)]) for i in range(len(pts))]


def bounds_segments(bounds):
    """Host-side: the 4 enclosing walls of [xmin, ymin, xmax, ymax]."""
    x0, y0, x1, y1 = map(float, bounds)
    return polygon_segments([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
