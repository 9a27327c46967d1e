"""Obstacles tracked from the LiDAR's returns: clusters, fitted circles, constant-velocity tracks.

The agent's observation holds scans, not motion; a check of its choice against moving
obstacles (``benchmarks/encounter_oracle.py --agent``) needs their velocities, which this
module estimates from the returns of successive decisions, as the vehicle would:

- ``return_points``: a scan's returns as ENU points from the pose the autonomy sees;
- ``scan_clusters``: runs of neighbouring returns closer than ``CLUSTER_GAP_M``;
- ``cluster_circles``: each cluster's circle by Kasa's algebraic least squares (a buoy's
  centre moves with it, whichever arc of it is seen), or its centroid where no circle fits;
- ``cluster_faces``: each cluster as at most two straight faces (a box or a triangle);
- ``track_step``: one decision of a gated nearest-neighbour tracker whose tracks are the
  constant-velocity least-squares (expanding-memory) filter of those centres;
- ``chain_displacement``: a track's displacement measured on its returns instead (ICP of
  this decision's returns against the last one's surfaces), which a centre sliding as the
  part in view changes does not fool (``track_step(..., match_chains=True)``; off by
  default, README session 31).

Written once over an array namespace, like the rest of the autonomy tier: the simulator
runs it under ``jax.numpy`` (jit and vmap friendly: fixed shapes, masks), the vehicle
under NumPy. Shapes: B returns per scan (any B), K track slots.
"""

from __future__ import annotations

from typing import NamedTuple

from ._xp import is_traced, namespace

CLUSTER_GAP_M = 0.3  # neighbouring returns nearer than this belong to one object
FIT_MAX_RADIUS_M = 1.5  # a fitted circle wider than this is a flat face: its centroid stands in
TRACK_GATE_M = 0.25  # beyond the prediction: the fit's jitter on a 0.1-0.5 m buoy seen by 24 beams
TRACK_COAST = 2  # decisions a track survives unseen (an occlusion, a flicker)


# ------------------------------------------------------------------ namespace helpers
# Segment reductions and scatters with dropped out-of-range indices: XLA's own ops under
# JAX (bit-identical to ``jax.ops``), their NumPy equivalents on the vehicle.

def _segment_sum(values, ids, count: int, xp):
    if is_traced(xp):
        import jax  # only reached under JAX: the vehicle never imports it
        return jax.ops.segment_sum(values, ids, count)
    if values.ndim == 1:  # bincount: ~20x faster than np.add.at at a scan's sizes
        return xp.bincount(ids, weights=values, minlength=count)[:count].astype(values.dtype)
    return xp.stack([_segment_sum(values[:, j], ids, count, xp) for j in range(values.shape[1])], -1)


def _segment_extreme(values, ids, count: int, xp, smallest: bool):
    if is_traced(xp):
        import jax
        return (jax.ops.segment_min if smallest else jax.ops.segment_max)(values, ids, count)
    fill = xp.inf if smallest else -xp.inf
    if xp.issubdtype(values.dtype, xp.integer):
        fill = xp.iinfo(values.dtype).max if smallest else xp.iinfo(values.dtype).min
    out = xp.full((count,) + values.shape[1:], fill, values.dtype)
    (xp.minimum if smallest else xp.maximum).at(out, ids, values)
    return out


def _set(array, index, values, xp):
    """``array`` with ``array[index] = values``, indices past the end dropped (a copy)."""
    if is_traced(xp):
        return array.at[index].set(values, mode="drop")
    out = array.copy()
    keep = index < array.shape[0]
    values = xp.broadcast_to(xp.asarray(values, array.dtype), index.shape + array.shape[1:])
    out[index[keep]] = values[keep]
    return out


def _norm(v, xp):
    return xp.linalg.norm(v, axis=-1)


# ------------------------------------------------------------------ clusters and circles

def return_points(ranges, position, heading, offsets, max_range, xp=None):
    """A scan's returns as ENU points (B, 2) m and which are returns (B,) bool (nearer than
    ``max_range``; NaN, no echo, is none). ranges (B,) m; position (2,) m and heading rad,
    the pose the autonomy sees; offsets (B,) rad, the beams' bearings from the bow."""
    xp = xp or namespace(ranges)
    valid = ranges < max_range
    bearing = heading + offsets
    # No return (inf, NaN) would make inf * 0 = NaN points: they sit at the sensor instead.
    points = position + xp.where(valid, ranges, 0.0)[:, None] * xp.stack([xp.cos(bearing), xp.sin(bearing)], -1)
    return points, valid


def _cluster_slots(cluster, xp) -> int:
    """Per-cluster array length for beam-ordered cluster ids (B,): under JAX one slot per
    beam (static shapes); under NumPy only the runs there are."""
    return cluster.shape[0] if is_traced(xp) else int(cluster[-1]) + 1


def scan_clusters(points, valid, xp=None, gap: float = CLUSTER_GAP_M):
    """Runs of neighbouring returns (B, 2) closer than ``gap`` (m), in beam order:
    each beam's cluster id (B,) int, the clusters' centroids (B, 2) m (indexed by id),
    which hold a return (B,) bool, and which touch the field of view's edge (B,) bool (an
    object cut by the edge: its centroid moves as it enters the view, not as it moves).
    Under NumPy the per-cluster arrays hold only the clusters there are (<= B)."""
    xp = xp or namespace(points, valid)
    joined = valid[1:] & valid[:-1] & (_norm(points[1:] - points[:-1], xp) < gap)
    cluster = xp.cumsum(xp.concatenate([xp.ones(1, bool), ~joined]).astype(xp.int32)) - 1
    runs = _cluster_slots(cluster, xp)
    count = _segment_sum(valid.astype(points.dtype), cluster, runs, xp)
    total = _segment_sum(xp.where(valid[:, None], points, 0.0), cluster, runs, xp)
    centroid = total / xp.maximum(count, 1.0)[:, None]
    edge = _set(_set(xp.zeros(runs, bool), cluster[:1], True, xp), cluster[-1:], True, xp)
    return cluster, centroid, count > 0, edge


def cluster_circles(points, valid, max_residual: float | None = None, xp=None, gap: float = CLUSTER_GAP_M,
                    max_radius: float = FIT_MAX_RADIUS_M):
    """``scan_clusters`` with each cluster's circle: (cluster id (B,), centre (B, 2) m,
    present (B,), edge (B,), radius (B,) m, fitted (B,) bool), all but the first indexed
    by cluster id.

    The circle is Kasa's: the least-squares solution of x^2 + y^2 = 2 a x + 2 b y + c over
    the cluster's returns (about its centroid, for conditioning), centre (a, b) and radius
    sqrt(c + a^2 + b^2). It stands where the cluster has three returns or more, the
    normal equations are well posed, the radius is at most ``max_radius`` (m) and, with
    ``max_residual`` (m), no return lies farther than that from the circle (a box's corner
    fits some circle too); elsewhere the centre is the centroid.
    """
    xp = xp or namespace(points, valid)
    cluster, centroid, present, edge = scan_clusters(points, valid, xp, gap)
    runs = centroid.shape[0]
    rel = xp.where(valid[:, None], points - centroid[cluster], 0.0)
    x, y = rel[:, 0], rel[:, 1]
    z = x * x + y * y
    w = valid.astype(points.dtype)
    total = lambda v: _segment_sum(v * w, cluster, runs, xp)  # noqa: E731
    # Normal equations of z = 2 a x + 2 b y + c in (a, b, c), per cluster.
    sxx, sxy, syy, sx, sy, n = total(x * x), total(x * y), total(y * y), total(x), total(y), total(xp.ones_like(x))
    sxz, syz, sz = total(x * z), total(y * z), total(z)
    normal = xp.stack([xp.stack([2 * sxx, 2 * sxy, sx], -1), xp.stack([2 * sxy, 2 * syy, sy], -1),
                       xp.stack([2 * sx, 2 * sy, n], -1)], -2)
    rhs = xp.stack([sxz, syz, sz], -1)
    well_posed = (n >= 3) & (xp.abs(xp.linalg.det(normal)) > 1e-9)
    eye = xp.eye(3, dtype=normal.dtype)
    solution = xp.linalg.solve(xp.where(well_posed[:, None, None], normal, eye), rhs[..., None])[..., 0]
    radius = xp.sqrt(xp.maximum(solution[:, 2] + solution[:, 0] ** 2 + solution[:, 1] ** 2, 0.0))
    fitted = well_posed & (radius <= max_radius)
    if max_residual is not None:
        off = xp.abs(_norm(rel - solution[cluster, :2], xp) - radius[cluster])
        worst = _segment_extreme(xp.where(valid, off, 0.0), cluster, runs, xp, smallest=False)
        fitted = fitted & (worst <= max_residual)
    centre = xp.where(fitted[:, None], centroid + solution[:, :2], centroid)
    return cluster, centre, present, edge, radius, fitted


FACE_CORNER_M = 0.02  # a return this far off its cluster's chord makes the chord two faces


def cluster_faces(points, valid, cluster, xp=None):
    """Each cluster (``scan_clusters``' ids ``cluster`` (B,) over returns ``points`` (B, 2),
    ``valid`` (B,)) as at most two faces, a convex polygon's most from one viewpoint: the
    chord from its first to its last return, split at the return farthest from it where
    that lies more than ``FACE_CORNER_M`` off (the corner between two faces).

    -> per cluster id (B,; under NumPy the clusters there are): (first face's start and
    end, second face's start and end, (B, 2) m each; whether each face is there (B,) bool:
    the first where the cluster has two returns or more, the second where it is split).
    """
    xp = xp or namespace(points, valid)
    beams = points.shape[0]
    runs = _cluster_slots(cluster, xp)
    index = xp.arange(beams)
    first = xp.clip(_segment_extreme(xp.where(valid, index, beams), cluster, runs, xp, smallest=True), 0, beams - 1)
    last = xp.clip(_segment_extreme(xp.where(valid, index, -1), cluster, runs, xp, smallest=False), 0, beams - 1)
    count = _segment_sum(valid.astype(points.dtype), cluster, runs, xp)
    a, b = points[first], points[last]
    chord = b[cluster] - a[cluster]
    rel = points - a[cluster]
    off = xp.abs(chord[:, 0] * rel[:, 1] - chord[:, 1] * rel[:, 0]) / xp.maximum(_norm(chord, xp), 1e-9)
    off = xp.where(valid, off, -1.0)
    worst = _segment_extreme(off, cluster, runs, xp, smallest=False)
    corner = xp.clip(_segment_extreme(xp.where(valid & (off >= worst[cluster]), index, beams), cluster, runs, xp,
                                      smallest=True), 0, beams - 1)
    c = points[corner]
    split = worst > FACE_CORNER_M
    usable = count >= 2
    return a, xp.where(split[:, None], c, b), c, b, usable, usable & split


# ------------------------------------------------------------------ tracks

class Tracks(NamedTuple):
    """Per track slot (K,): a constant-velocity track of one cluster's centre in ENU, and
    the last decision's returns with their tracks (P of them), which ``track_step`` matches
    the next decision's against (``chain_displacement``). A NamedTuple is a JAX pytree
    without importing JAX."""

    position: object  # (K, 2) m, at the last decision
    velocity: object  # (K, 2) m/s
    count: object  # (K,) int32 measurements taken (0: a free slot)
    missed: object  # (K,) int32 decisions since the last
    last_points: object  # (P, 2) m: the last decision's returns
    last_valid: object  # (P,) bool
    last_track: object  # (P,) int32: each one's track slot (K: none)


def empty_tracks(slots: int, xp, dtype=None, beams: int | None = None) -> Tracks:
    """``slots`` free track slots of float ``dtype`` (default float32), with room for a
    scan of ``beams`` returns (default ``slots``; under JAX the scan's B, under NumPy any)."""
    dtype = dtype or xp.float32
    beams = slots if beams is None else int(beams)
    return Tracks(xp.zeros((slots, 2), dtype), xp.zeros((slots, 2), dtype), xp.zeros(slots, xp.int32),
                  xp.zeros(slots, xp.int32), xp.zeros((beams, 2), dtype), xp.zeros(beams, bool),
                  xp.full(beams, slots, xp.int32))


OBSERVABLE_SHARE = 0.1  # a direction is measured where this share of the matches' normals lie along it
BIRTH_MATCHES = 2  # a new track's returns matched to the last scan's for its displacement to count


def _shift(values, step: int, fill, xp):
    """``values`` (P, ...) moved ``step`` places along the first axis (+1: element j holds
    j-1's), ``fill`` at the end left open."""
    pad = xp.full((abs(step),) + values.shape[1:], fill, values.dtype)
    return xp.concatenate([pad, values[:-step]]) if step > 0 else xp.concatenate([values[-step:], pad])


def chain_displacement(previous_points, previous_valid, previous_track, points, valid, track, predicted, fallback,
                       gate: float, xp=None, iterations: int = 2, trust_fallback=None, with_matches: bool = False):
    """Each track's displacement since the last decision (K, 2) m, measured on its returns:
    translation-only ICP of this decision's returns against the last decision's, each
    return (moved back by its own track's displacement) matched to the nearest one there
    and its residual taken along that one's normal (the chord through its neighbours on
    the same track; a lone return: point to point). The match may lie on another track's
    returns (a cluster that split or joined since).

    A cluster's centre moves as the part of it in view changes (a static box passed by
    slides its centroid along its face); a surface does not. Where the matched surfaces
    leave a direction unmeasured (one straight face: along it) that component is the
    ``fallback`` displacement's (K, 2), the centres' (what the tracker measured before),
    for the tracks ``trust_fallback`` (K,) bool (None: all) names, and none for the others
    (a face's centroid slides along it as its part in view changes: a static wall passed
    by reads static so); a track with no match takes the fallback whole.

    previous_points (P, 2), previous_valid (P,), previous_track (P,) int (K: none): the
    last decision's returns; points (B, 2), valid (B,), track (B,) int (K: none, or a track
    new at this decision): this one's; predicted (K, 2): the displacement the tracks
    predict (the starting guess); gate (m): a match farther than this (after the shift) is
    another surface, newly in view, and does not count. iterations: ICP passes.
    with_matches: also return each track's matched returns (K,) of the last pass."""
    xp = xp or namespace(points, previous_points)
    slots = predicted.shape[0]
    own = xp.minimum(track, slots - 1)
    dtype = points.dtype
    q = previous_points.astype(dtype)
    same_next = previous_valid[1:] & previous_valid[:-1] & (previous_track[1:] == previous_track[:-1])
    has_next = xp.concatenate([same_next, xp.zeros(1, bool)])
    has_prior = xp.concatenate([xp.zeros(1, bool), same_next])
    after = xp.where(has_next[:, None], _shift(q, -1, 0.0, xp), q)
    before = xp.where(has_prior[:, None], _shift(q, 1, 0.0, xp), q)
    tangent = after - before
    length = _norm(tangent, xp)
    on_chain = length > 1e-9
    normal = xp.stack([-tangent[:, 1], tangent[:, 0]], -1) / xp.maximum(length, 1e-9)[:, None]
    usable = valid & (track < slots)
    if not is_traced(xp):  # the vehicle: only the returns there are (a real scan has ~1,000 beams)
        rows, columns = xp.flatnonzero(usable), xp.flatnonzero(previous_valid)
        if rows.size == 0 or columns.size == 0:  # no match: the fallback whole
            return (fallback, xp.zeros(slots, dtype)) if with_matches else fallback
        points, own, usable = points[rows], own[rows], usable[rows]
        q, normal, on_chain, previous_valid = q[columns], normal[columns], on_chain[columns], previous_valid[columns]
        # |a - b|^2 as |a|^2 + |b|^2 - 2 a.b, one matrix product, about the last scan's mean
        # (float64, metres: no cancellation that matters): the (B, P, 2) differences cost
        # 28 ms a decision at 1,080 beams here, this 8 (README, session 32).
        origin = q.mean(axis=0)
        q_about = q - origin
        q_squared = xp.sum(q_about * q_about, -1)
    else:
        candidates = usable[:, None] & previous_valid[None, :]
    displacement = predicted
    for _ in range(iterations):
        # Each return against the whole last scan moved by its own track's displacement.
        back = points - displacement[own]
        if is_traced(xp):
            gaps = xp.sum((back[:, None, :] - q[None, :, :]) ** 2, -1)
            gaps = xp.where(candidates, gaps, xp.inf)
            nearest = xp.argmin(gaps, axis=1)
            closest = xp.min(gaps, axis=1)
        else:
            back_about = back - origin
            gaps = xp.sum(back_about * back_about, -1)[:, None] + q_squared[None, :] - 2.0 * (back_about @ q_about.T)
            nearest = xp.argmin(gaps, axis=1)
            closest = gaps[xp.arange(gaps.shape[0]), nearest]
        matched = usable & (closest <= gate * gate)
        residual = back - q[nearest]
        n = normal[nearest]
        line = on_chain[nearest]
        # Point to line: n n^T and n (n . r); point to point: I and r.
        nn = xp.where(line[:, None], xp.stack([n[:, 0] * n[:, 0], n[:, 0] * n[:, 1], n[:, 1] * n[:, 1]], -1),
                      xp.asarray([1.0, 0.0, 1.0], dtype))
        along = xp.sum(n * residual, -1)
        nr = xp.where(line[:, None], n * along[:, None], residual)
        weight = matched.astype(dtype)
        ids = xp.where(matched, own, slots)
        a = _segment_sum(nn * weight[:, None], ids, slots, xp)
        b = _segment_sum(nr * weight[:, None], ids, slots, xp)
        matches = _segment_sum(weight, ids, slots, xp)
        # The 2x2 symmetric system by its eigenvectors: only the directions it measures.
        half_trace, diff = 0.5 * (a[:, 0] + a[:, 2]), 0.5 * (a[:, 0] - a[:, 2])
        root = xp.sqrt(diff * diff + a[:, 1] * a[:, 1])
        big, small = half_trace + root, half_trace - root
        angle = 0.5 * xp.arctan2(2.0 * a[:, 1], a[:, 0] - a[:, 2])
        e1 = xp.stack([xp.cos(angle), xp.sin(angle)], -1)
        e2 = xp.stack([-e1[:, 1], e1[:, 0]], -1)
        floor = OBSERVABLE_SHARE * matches
        seen1 = (big > floor) & (matches > 0)
        seen2 = (small > floor) & (matches > 0)
        step1 = xp.where(seen1, xp.sum(e1 * b, -1) / xp.maximum(big, 1e-9), 0.0)
        step2 = xp.where(seen2, xp.sum(e2 * b, -1) / xp.maximum(small, 1e-9), 0.0)
        displacement = displacement + step1[:, None] * e1 + step2[:, None] * e2
    trusted = xp.ones(slots, bool) if trust_fallback is None else trust_fallback | (matches == 0)

    def unmeasured(e, seen):
        return xp.where(seen | ~trusted, 0.0, xp.sum(e * (fallback - displacement), -1))[:, None] * e

    displacement = displacement + unmeasured(e1, seen1) + unmeasured(e2, seen2)
    return (displacement, matches) if with_matches else displacement


def filter_gains(count, max_count: int, xp, dtype=None):
    """(alpha, beta) of the constant-velocity least-squares filter for a track's k-th
    measurement, k = min(count, max_count): alpha = 2(2k-1)/(k(k+1)), beta = 6/(k(k+1))
    (Kalata's expanding-memory gains; at k <= max_count the filter's estimate equals the
    least-squares line through all k measurements, beyond it a fading memory of about
    ``max_count`` decisions). count (K,) int -> two (K,) of ``dtype`` (default float32)."""
    k = xp.minimum(count, max_count).astype(dtype or xp.float32)
    return 2 * (2 * k - 1) / (k * (k + 1)), 6 / (k * (k + 1))


def _velocity_on_returns(tracks: Tracks, points, valid, cluster, track_of, hit, born, residual, trusted, period_s,
                         max_count: int, gap: float, xp):
    """``track_step``'s velocities (K, 2) m/s with match_chains: the tracks ``hit`` (K,)
    bool update the running mean of their displacements measured on the returns
    (``chain_displacement``), the tracks ``born`` (K,) bool this decision start from theirs
    where at least ``BIRTH_MATCHES`` of their returns matched the last scan's; the others
    keep their velocity. track_of (B,) int: each cluster's track (K: none); residual (K, 2)
    m: the centres' innovation; trusted (B,) bool: the clusters whose centre fills the
    directions their returns leave unmeasured. -> (velocity, born tracks measured (K,) bool)."""
    slots = tracks.count.shape[0]
    dtype = points.dtype
    expected = xp.where(born[:, None], 0.0, period_s * tracks.velocity)
    fallback = xp.where(born[:, None], 0.0, expected + residual)
    trust = _set(xp.zeros(slots, bool), track_of, trusted, xp) & ~born
    moved, matches = chain_displacement(tracks.last_points, tracks.last_valid, tracks.last_track, points, valid,
                                        track_of[cluster], expected, fallback, gap, xp, trust_fallback=trust,
                                        with_matches=True)
    # The mean of the k - 1 displacements of k measurements (the first sets it, gain 1).
    gain = 1.0 / xp.maximum(xp.minimum(tracks.count, max_count - 1), 1).astype(dtype)
    velocity = xp.where(hit[:, None], tracks.velocity + gain[:, None] * (moved / period_s - tracks.velocity),
                        tracks.velocity)
    measured = born & (matches >= BIRTH_MATCHES)
    return xp.where(measured[:, None], moved / period_s, velocity), measured


def track_step(tracks: Tracks, points, valid, period_s: float, max_speed: float, max_count: int,
               max_residual: float | None = None, xp=None, gap: float = CLUSTER_GAP_M,
               max_radius: float = FIT_MAX_RADIUS_M, match_chains: bool = False, trust_face_centres: bool = False,
               measure_births: bool = False):
    """One decision of the tracker over this decision's returns (B, 2) and their validity (B,).

    Every track is predicted ``period_s`` ahead; each cluster's centre (``cluster_circles``)
    is matched to the nearest prediction within ``TRACK_GATE_M + max_speed * period_s``, one
    cluster per track (the nearest keeps it); matched tracks are corrected with
    ``filter_gains`` and their speed capped at ``max_speed`` (m/s); each unmatched cluster
    starts a track in the first free slot; tracks unseen for more than ``TRACK_COAST``
    decisions are dropped. gap, max_radius: ``cluster_circles``'. match_chains: a matched
    track's velocity is the running mean (over up to ``max_count`` - 1 decisions) of its
    displacements measured on its returns (``chain_displacement``, matches within ``gap``)
    instead of the filter's update from its centre; trust_face_centres: a face's centre
    too fills the direction its returns leave unmeasured (else only a fitted circle's);
    measure_births (with match_chains): a new track whose returns match the last scan's
    (a cluster split off, a centre that jumped past the gate) starts with the displacement
    measured on them, its velocity reported at once.

    -> (new tracks, each return's velocity (B, 2) m/s: its cluster's track's, 0 until that
    track has two measurements; and per cluster, ``(cluster id (B,), velocity (B, 2), centre
    (B, 2), radius (B,), fitted circle (B,) bool)``, the last four indexed by cluster id).
    """
    xp = xp or namespace(points, valid, tracks.position)
    cluster, centre, present, _, radius, fitted = cluster_circles(points, valid, max_residual, xp, gap, max_radius)
    dtype = points.dtype
    slots = tracks.count.shape[0]
    alive = tracks.count > 0
    predicted = tracks.position + period_s * tracks.velocity
    distance = _norm(centre[:, None, :] - predicted[None, :, :], xp)
    distance = xp.where(present[:, None] & alive[None, :], distance, xp.inf)
    nearest = xp.argmin(distance, axis=1)
    best = xp.min(distance, axis=1)
    candidate = best <= TRACK_GATE_M + max_speed * period_s
    # One cluster per track: the nearest of those that chose it.
    claim = _segment_extreme(xp.where(candidate, best, xp.inf), nearest, slots, xp, smallest=True)
    matched = candidate & (best <= claim[nearest])
    track_of = xp.where(matched, nearest, slots)  # slots: none
    alpha, beta = filter_gains(tracks.count + 1, max_count, xp, dtype)
    residual = _set(xp.zeros((slots, 2), dtype), track_of, centre - predicted[xp.minimum(track_of, slots - 1)], xp)
    hit = _set(xp.zeros(slots, bool), track_of, True, xp)
    position = xp.where(hit[:, None], predicted + alpha[:, None] * residual, predicted)
    count = xp.where(hit, tracks.count + 1, tracks.count)
    missed = xp.where(hit, 0, tracks.missed + 1)
    keep = (count > 0) & (missed <= TRACK_COAST)
    count, missed = xp.where(keep, count, 0), xp.where(keep, missed, 0)
    # New tracks at the unmatched clusters, in the free slots in order.
    fresh = present & ~matched
    free = count == 0
    slot_of_rank = _set(xp.full(slots, slots, xp.int32), xp.where(free, xp.cumsum(free) - 1, slots),
                        xp.arange(slots, dtype=xp.int32), xp)
    rank = xp.cumsum(fresh) - 1
    new_slot = xp.where(fresh & (rank < slots), slot_of_rank[xp.minimum(rank, slots - 1)], slots)
    position = _set(position, new_slot, centre, xp)
    missed = _set(missed, new_slot, 0, xp).astype(xp.int32)
    born = _set(xp.zeros(slots, bool), new_slot, True, xp)
    if match_chains:
        measured_tracks = xp.where(matched, track_of, new_slot) if measure_births else track_of
        # A fitted circle's centre does not slide as the arc in view changes; a face's centroid does.
        velocity, born_measured = _velocity_on_returns(
            tracks, points, valid, cluster, measured_tracks, hit, born & measure_births, residual,
            (fitted | trust_face_centres) & present & matched, period_s, max_count, gap, xp)
    else:
        velocity = xp.where(hit[:, None], tracks.velocity + (beta / period_s)[:, None] * residual, tracks.velocity)
        born_measured = xp.zeros(slots, bool)
    velocity = xp.where(born[:, None] & ~born_measured[:, None], 0.0, velocity)
    speed = xp.linalg.norm(velocity, axis=-1, keepdims=True)
    velocity = velocity * xp.minimum(1.0, max_speed / xp.maximum(speed, 1e-9))
    # A track born on returns matched to the last scan's (a cluster split off, or its centre
    # jumped past the gate) has one displacement measured: two measurements' worth.
    count = _set(count, new_slot, 1, xp).astype(xp.int32) + born_measured.astype(xp.int32)
    track_of = xp.where(matched, track_of, new_slot)
    own = xp.minimum(track_of, slots - 1)
    cluster_velocity = xp.where(((track_of < slots) & (count[own] >= 2))[:, None], velocity[own], 0.0)
    returns_track = xp.where(valid, track_of[cluster], slots).astype(xp.int32)
    return (Tracks(position, velocity.astype(dtype), count, missed, points, valid, returns_track),
            cluster_velocity[cluster],
            (cluster, cluster_velocity, centre, radius, fitted & present))
