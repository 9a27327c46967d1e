"""Obstacle tracking (``jaxnav.tracking``) against independent references: returns of
circles cast analytically here, Kasa's fit against NumPy's least squares on the same
algebraic equations, the tracker's filter against the least-squares line through its
measurements, and the NumPy (vehicle) and JAX (simulator, jit + vmap) runs against each
other."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import tracking as T

BEAMS = 120  # a real LiDAR's resolution over the view (the agent samples 24)
FOV = math.radians(120.0)
MAX_RANGE = 10.0
OFFSETS = np.linspace(-FOV / 2, FOV / 2, BEAMS)


def cast_circles(centres, radii, position=(0.0, 0.0), heading=0.0):
    """Ranges (BEAMS,) from ``position`` to the nearest circle: the ray-circle
    intersection solved in closed form, inf where a beam hits nothing."""
    ranges = np.full(BEAMS, np.inf)
    for c, r in zip(np.asarray(centres, float), radii):
        rel = c - np.asarray(position, float)
        for i, a in enumerate(heading + OFFSETS):
            d = np.array([math.cos(a), math.sin(a)])
            along = d @ rel
            miss = rel - along * d
            disc = r * r - miss @ miss
            if along > 0 and disc >= 0:
                ranges[i] = min(ranges[i], along - math.sqrt(disc))
    return np.where(ranges < MAX_RANGE, ranges, MAX_RANGE)


def points_of(ranges, position=(0.0, 0.0), heading=0.0, xp=np):
    return T.return_points(xp.asarray(ranges), xp.asarray(position), heading, xp.asarray(OFFSETS), MAX_RANGE, xp)


def kasa_reference(points):
    """Centre and radius from NumPy's least squares on x^2 + y^2 = 2 a x + 2 b y + c."""
    design = np.c_[2 * points[:, 0], 2 * points[:, 1], np.ones(len(points))]
    (a, b, c), *_ = np.linalg.lstsq(design, (points ** 2).sum(1), rcond=None)
    return np.array([a, b]), math.sqrt(c + a * a + b * b)


def test_return_points_lie_on_the_circles_they_hit():
    centre, radius = np.array([4.0, 1.0]), 0.5
    points, valid = points_of(cast_circles([centre], [radius]))
    assert 3 <= valid.sum() < BEAMS
    np.testing.assert_allclose(np.linalg.norm(points[valid] - centre, axis=1), radius, atol=1e-9)


@pytest.mark.parametrize("xp,tol", [(np, 1e-9), (jnp, 2e-4)])
def test_a_circle_seen_on_one_side_is_fitted_exactly(xp, tol):
    """Two buoys and the arcs the LiDAR sees of them: two clusters, each fitted to the
    buoy's true centre and radius (float64 on the vehicle, float32 in the simulator)."""
    centres, radii = np.array([[4.0, 1.5], [6.0, -2.0]]), [0.5, 1.0]
    points, valid = points_of(cast_circles(centres, radii), xp=xp)
    if xp is jnp:
        points, valid = points.astype(jnp.float32), valid
    cluster, centre, present, edge, radius, fitted = map(np.asarray, T.cluster_circles(points, valid))
    ids = sorted({int(c) for c, v in zip(cluster, np.asarray(valid)) if v})
    assert len(ids) == 2 and present[ids].all() and fitted[ids].all() and not edge[ids].any()
    order = np.argsort(-centre[ids, 1])  # the buoy to the left (north) first
    np.testing.assert_allclose(centre[ids][order], centres, atol=tol * 10)
    np.testing.assert_allclose(radius[ids][order], radii, atol=tol * 10)


@pytest.mark.parametrize("xp,tol", [(np, 1e-9), (jnp, 1e-4)])
def test_kasa_fit_equals_least_squares_on_noisy_returns(xp, tol):
    rng = np.random.default_rng(0)
    ranges = cast_circles([[5.0, 0.0]], [1.2]) + np.where(cast_circles([[5.0, 0.0]], [1.2]) < MAX_RANGE,
                                                          rng.normal(0, 0.01, BEAMS), 0.0)
    points64, valid64 = points_of(ranges)
    want_centre, want_radius = kasa_reference(points64[valid64])
    points, valid = points_of(ranges, xp=xp)
    if xp is jnp:
        points = points.astype(jnp.float32)
    cluster, centre, _, _, radius, fitted = map(np.asarray, T.cluster_circles(points, valid))
    c = cluster[np.flatnonzero(valid64)[0]]
    assert fitted[c]
    np.testing.assert_allclose(centre[c], want_centre, atol=tol * 10)
    np.testing.assert_allclose(radius[c], want_radius, atol=tol * 10)


def test_a_flat_face_is_no_circle_and_the_residual_gate_refuses_a_corner():
    """A wall's returns fit no circle under FIT_MAX_RADIUS_M (its centroid stands in);
    returns off a circle by 5 cm are refused with ``max_residual`` 1 cm, kept without."""
    wall = np.full(BEAMS, MAX_RANGE)
    face = np.abs(OFFSETS) < 0.3
    wall[face] = 3.0 / np.cos(OFFSETS[face])  # the wall x = 3 m
    points, valid = points_of(wall)
    cluster, centre, present, _, radius, fitted = T.cluster_circles(points, valid)
    c = cluster[np.flatnonzero(valid)[0]]
    assert not fitted[c] and present[c]
    np.testing.assert_allclose(centre[c], points[valid].mean(0), atol=1e-12)

    ranges = cast_circles([[4.0, 0.0]], [0.6])
    hit = np.flatnonzero(ranges < MAX_RANGE)
    bumped = ranges.copy()
    bumped[hit[len(hit) // 2]] -= 0.05
    points, valid = points_of(bumped)
    c = T.cluster_circles(points, valid)[0][hit[0]]
    assert T.cluster_circles(points, valid)[5][c]
    assert not T.cluster_circles(points, valid, max_residual=0.01)[5][c]


def test_a_vessels_scale_fits_a_wide_buoy_and_joins_sparser_returns():
    """A 3 m buoy 8 m off: over ``FIT_MAX_RADIUS_M`` no circle stands (its faces would),
    with ``max_radius`` 5 m Kasa's fit gives its true centre and radius (1e-9 m); returns
    0.5 m apart are two objects at the default gap and one at a gap of 0.6 m."""
    ranges = cast_circles([[8.0, 0.5]], [3.0])
    points, valid = points_of(ranges)
    hit = np.flatnonzero(valid)
    c = T.cluster_circles(points, valid)[0][hit[len(hit) // 2]]  # the grazing first and last returns stand apart
    assert not T.cluster_circles(points, valid)[5][c]
    cluster, centre, _, _, radius, fitted = T.cluster_circles(points, valid, 0.01, max_radius=5.0)
    assert fitted[c]
    np.testing.assert_allclose(centre[c], [8.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(radius[c], 3.0, atol=1e-9)
    ranges = np.full(BEAMS, MAX_RANGE)
    ranges[20:24], ranges[24:27] = 3.0, 3.5
    narrow, wide = T.scan_clusters(*points_of(ranges))[0], T.scan_clusters(*points_of(ranges), gap=0.6)[0]
    assert narrow[23] != narrow[24] and wide[23] == wide[24]


def test_clusters_split_at_the_gap_and_mark_the_field_of_views_edges():
    ranges = np.full(BEAMS, MAX_RANGE)
    ranges[:3] = 2.0  # cut by the right edge of the view
    ranges[20:24] = 3.0
    ranges[24:27] = 3.5  # 0.5 m behind its neighbour: another object
    cluster, _, present, edge = T.scan_clusters(*points_of(ranges))
    ids = [cluster[0], cluster[20], cluster[24]]
    assert len(set(ids)) == 3 and present[ids].all()
    assert edge[ids[0]] and not edge[ids[1]] and not edge[ids[2]]


def cast_box(centre, half, yaw):
    """Ranges (BEAMS,) from the origin to a square box (its four edges), ray-segment
    intersections solved in closed form; and the box's corners (4, 2)."""
    c, s = math.cos(yaw), math.sin(yaw)
    corners = np.asarray(centre) + np.array([[c * x - s * y, s * x + c * y]
                                             for x, y in ((half, half), (-half, half), (-half, -half), (half, -half))])
    ranges = np.full(BEAMS, MAX_RANGE)
    for i, a in enumerate(OFFSETS):
        d = np.array([math.cos(a), math.sin(a)])
        for p0, p1 in zip(corners, np.roll(corners, -1, axis=0)):
            e = p1 - p0
            den = d[0] * -e[1] - d[1] * -e[0]
            if abs(den) < 1e-12:
                continue
            t = (p0[0] * -e[1] - p0[1] * -e[0]) / den  # along the beam
            u = (d[0] * p0[1] - d[1] * p0[0]) / den  # along the edge
            if t > 0 and 0 <= u <= 1:
                ranges[i] = min(ranges[i], t)
    return ranges, corners


def distance_to_edges(point, corners):
    best = np.inf
    for p0, p1 in zip(corners, np.roll(corners, -1, axis=0)):
        e = p1 - p0
        u = np.clip((point - p0) @ e / (e @ e), 0.0, 1.0)
        best = min(best, np.linalg.norm(point - (p0 + u * e)))
    return best


@pytest.mark.parametrize("xp", [np, jnp])
def test_a_box_is_one_face_seen_square_on_and_two_at_a_corner(xp):
    """A 1 m box 5 m ahead: square on, its returns make one face; turned 30 degrees, two
    faces meeting at the return nearest its corner (within one beam's spacing). Every
    face end lies on the box's edges."""
    for yaw, faces in ((0.0, 1), (math.radians(30.0), 2)):
        ranges, corners = cast_box([5.0, 0.3], 0.5, yaw)
        points, valid = points_of(ranges, xp=xp)
        if xp is jnp:
            points = points.astype(jnp.float32)
        cluster = T.scan_clusters(points, valid)[0]
        a, b, c, d, one, two = map(np.asarray, T.cluster_faces(points, valid, cluster))
        k = int(np.asarray(cluster)[np.flatnonzero(np.asarray(valid))[0]])
        assert len({int(x) for x, v in zip(np.asarray(cluster), np.asarray(valid)) if v}) == 1
        assert one[k] and two[k] == (faces == 2)
        ends = [a[k], b[k]] + ([c[k], d[k]] if faces == 2 else [])
        tol = 1e-9 if xp is np else 1e-5
        assert max(distance_to_edges(e, corners) for e in ends) < tol
        if faces == 2:
            nearest_corner = corners[np.argmin(np.linalg.norm(corners, axis=1))]
            assert np.linalg.norm(b[k] - nearest_corner) < 5.0 * math.radians(1.0) * 1.5
            np.testing.assert_array_equal(b[k], c[k])


def buoy_scans(decisions, velocity, start=(5.0, 1.0), radius=0.4, period=0.5, noise=0.0, seed=0):
    """The returns of a buoy drifting at ``velocity`` over ``decisions`` decisions."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(decisions):
        centre = np.asarray(start) + t * period * np.asarray(velocity)
        ranges = cast_circles([centre], [radius])
        out.append(np.where(ranges < MAX_RANGE, ranges + rng.normal(0, noise, BEAMS), MAX_RANGE))
    return out


def run_tracker(scans, xp, max_count=12, max_speed=5.0, period=0.5, slots=8, dtype=np.float64):
    tracks = T.empty_tracks(slots, xp, dtype)
    history = []
    for ranges in scans:
        points, valid = points_of(ranges, xp=xp)
        tracks, velocity, clusters = T.track_step(tracks, points.astype(dtype), valid, period, max_speed, max_count,
                                                  xp=xp)
        history.append((tracks, velocity, clusters, points, valid))
    return history


def test_a_drifting_buoys_track_is_exact_from_its_second_measurement():
    velocity = np.array([-0.3, 0.2])
    history = run_tracker(buoy_scans(5, velocity), np)
    for t, (tracks, per_return, _, _, valid) in enumerate(history):
        live = np.flatnonzero(tracks.count > 0)
        assert len(live) == 1 and tracks.count[live[0]] == t + 1
        if t == 0:
            assert np.all(per_return == 0.0)  # one measurement: no velocity yet
        else:
            np.testing.assert_allclose(tracks.velocity[live[0]], velocity, atol=1e-9)
            np.testing.assert_allclose(per_return[valid], np.broadcast_to(velocity, per_return[valid].shape),
                                       atol=1e-9)
            np.testing.assert_allclose(tracks.position[live[0]], [5.0, 1.0] + t * 0.5 * velocity, atol=1e-9)


def test_the_filter_is_the_least_squares_line_through_its_measurements():
    """Noisy returns (2 cm): while k <= max_count the track's position and velocity are the
    least-squares line through the k fitted centres, at the last decision."""
    period = 0.5
    history = run_tracker(buoy_scans(8, [0.25, -0.1], noise=0.02, period=period), np, max_count=12, period=period)
    centres = []
    for tracks, _, (cluster, _, centre, _, fitted), _, valid in history:
        c = cluster[np.flatnonzero(valid)[0]]
        assert fitted[c]
        centres.append(centre[c])
        k = len(centres)
        live = np.flatnonzero(tracks.count > 0)
        assert len(live) == 1
        if k >= 2:
            times = period * np.arange(k)
            slope, intercept = np.polyfit(times, np.array(centres), 1)
            np.testing.assert_allclose(tracks.velocity[live[0]], slope, atol=1e-9)
            np.testing.assert_allclose(tracks.position[live[0]], intercept + slope * times[-1], atol=1e-9)


def test_gains_are_kalatas_and_fade_beyond_max_count():
    alpha, beta = T.filter_gains(np.arange(1, 6), 3, np, np.float64)
    np.testing.assert_allclose(alpha, [1.0, 1.0, 5 / 6, 5 / 6, 5 / 6])
    np.testing.assert_allclose(beta, [3.0, 1.0, 0.5, 0.5, 0.5])


def test_an_unseen_track_coasts_then_is_dropped():
    seen = buoy_scans(3, [0.2, 0.0])
    empty = [np.full(BEAMS, MAX_RANGE)] * (T.TRACK_COAST + 1)
    history = run_tracker(seen + empty, np)
    counts = [int((h[0].count > 0).sum()) for h in history]
    assert counts == [1, 1, 1] + [1] * T.TRACK_COAST + [0]
    coasting = history[3][0]
    live = np.flatnonzero(coasting.count > 0)[0]
    np.testing.assert_allclose(coasting.position[live], history[2][0].position[live] + 0.5 * np.array([0.2, 0.0]),
                               atol=1e-9)


def test_two_buoys_keep_their_tracks_and_the_speed_cap_holds():
    period = 0.5
    scans = []
    for t in range(6):
        a = np.array([5.0, 2.0]) + t * period * np.array([0.0, -0.3])
        b = np.array([7.0, -2.5]) + t * period * np.array([0.0, 0.3])
        scans.append(cast_circles([a, b], [0.4, 0.5]))
    history = run_tracker(scans, np, period=period)
    tracks = history[-1][0]
    live = np.flatnonzero(tracks.count > 0)
    assert len(live) == 2 and np.all(tracks.count[live] == 6)
    np.testing.assert_allclose(sorted(tracks.velocity[live, 1]), [-0.3, 0.3], atol=1e-9)
    capped = run_tracker(scans, np, period=period, max_speed=0.1)[-1][0]
    assert np.all(np.linalg.norm(capped.velocity, axis=1) <= 0.1 + 1e-12)


def test_numpy_and_jit_vmapped_jax_track_alike():
    """Two episodes of 6 decisions (a drifting buoy, two crossing ones plus a wall face),
    under NumPy float64 one episode at a time and under jit(vmap) float32 together."""
    episodes = []
    for seed, velocities in ((0, [[-0.3, 0.2]]), (1, [[0.0, -0.3], [0.1, 0.3]])):
        rng = np.random.default_rng(seed)
        scans = []
        for t in range(6):
            centres = [np.array([4.5 + 2 * i, 1.5 - 3 * i]) + t * 0.5 * np.asarray(v) for i, v in enumerate(velocities)]
            ranges = cast_circles(centres, [0.4] * len(centres))
            ranges[-4:] = np.minimum(ranges[-4:], 8.0)  # a face at the left edge of the view
            scans.append(np.where(ranges < MAX_RANGE, ranges + rng.normal(0, 0.01, BEAMS), MAX_RANGE))
        episodes.append(scans)

    step = jax.jit(jax.vmap(lambda tr, p, v: T.track_step(tr, p, v, 0.5, 0.5, 12)))
    points_jax = jax.jit(jax.vmap(lambda r: T.return_points(r, jnp.zeros(2), 0.0, jnp.asarray(OFFSETS, jnp.float32),
                                                            MAX_RANGE)))
    tracks = jax.tree.map(lambda x: jnp.stack([x, x]), T.empty_tracks(8, jnp))
    wanted = [run_tracker(scans, np, max_speed=0.5) for scans in episodes]
    for t in range(6):
        ranges = jnp.asarray(np.stack([episodes[0][t], episodes[1][t]]), jnp.float32)
        points, valid = points_jax(ranges)
        tracks, per_return, clusters = step(tracks, points, valid)
        for e in range(2):
            want_tracks, want_velocity, want_clusters, _, _ = wanted[e][t]
            np.testing.assert_array_equal(np.asarray(tracks.count[e]), want_tracks.count)
            np.testing.assert_array_equal(np.asarray(clusters[0][e]), want_clusters[0])
            np.testing.assert_allclose(np.asarray(tracks.position[e]), want_tracks.position, atol=2e-4)
            np.testing.assert_allclose(np.asarray(tracks.velocity[e]), want_tracks.velocity, atol=2e-3)
            np.testing.assert_allclose(np.asarray(per_return[e]), want_velocity, atol=2e-3)


def test_the_vehicle_tracks_with_numpy_alone():
    """The tracker under NumPy with JAX blocked, as on the vehicle."""
    import subprocess
    import sys

    from tests.blocker import BLOCK

    code = BLOCK + (
        "import numpy as np\nfrom jaxnav import tracking as T\n"
        "tracks = T.empty_tracks(4, np, np.float64)\n"
        "for t in range(3):\n"
        "    points = np.array([[5.0 + 0.1 * t, y] for y in np.linspace(-0.2, 0.2, 9)])\n"
        "    tracks, velocity, _ = T.track_step(tracks, points, np.ones(9, bool), 0.5, 1.0, 12)\n"
        "print(round(float(tracks.velocity[0, 0]), 6))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "0.2"


def box_scans(positions, centres, half=0.75, yaw=0.3):
    """The returns (points (BEAMS, 2), valid) of a box seen from each of ``positions``
    (heading 0), the box's centre at each decision ``centres``."""
    scans = []
    for position, centre in zip(positions, centres):
        ranges, _ = cast_box(np.asarray(centre, float) - np.asarray(position, float), half, yaw)
        scans.append(points_of(ranges, position))
    return scans


def track_boxes(scans, match_chains, xp=np, dtype=np.float64, period=0.5):
    """The one track's velocity at the last decision, at the vessels' cluster gap."""
    tracks = T.empty_tracks(8, xp, dtype, beams=BEAMS)
    for points, valid in scans:
        tracks, _, _ = T.track_step(tracks, xp.asarray(points, dtype), xp.asarray(valid), period, 3.0, 12, xp=xp,
                                    gap=0.6, max_radius=5.0, match_chains=match_chains)
    live = np.flatnonzero(np.asarray(tracks.count) > 0)
    assert len(live) == 1
    return np.asarray(tracks.velocity)[live[0]]


def test_a_static_box_passed_by_reads_still_on_its_returns_not_on_its_centre():
    """The hull passes a box at 1.5 m/s: the part in view changes, so the cluster's centre
    slides (the centre tracker reads it moving), while its faces stay where they are."""
    positions = [(0.75 * t, 0.0) for t in range(4)]
    scans = box_scans(positions, [(5.0, 2.5)] * 4, half=1.5, yaw=0.0)
    assert np.linalg.norm(track_boxes(scans, match_chains=False)) > 0.1
    assert np.linalg.norm(track_boxes(scans, match_chains=True)) < 0.02


@pytest.mark.parametrize("velocity", [(-0.5, 0.0), (-0.35, 0.35), (0.0, 0.5)])
def test_a_moving_box_seen_at_a_corner_reads_its_velocity(velocity):
    """Head-on, oblique and crossing: seen on two faces, both components are measured."""
    period = 0.5
    centres = [np.array([6.0, 0.5]) + t * period * np.asarray(velocity) for t in range(5)]
    scans = box_scans([(0.0, 0.0)] * 5, centres, yaw=math.radians(40.0))
    np.testing.assert_allclose(track_boxes(scans, match_chains=True, period=period), velocity, atol=0.02)


def test_chain_displacement_falls_back_to_the_centre_along_a_single_face():
    """A face seen square on moving along itself: its returns cannot tell, so that
    component is the centre's; across it, the returns' own."""
    period = 0.5
    velocity = np.array([-0.2, 0.3])  # toward the hull and along the face
    centres = [np.array([5.0, 0.0]) + t * period * velocity for t in range(2)]
    (p0, v0), (p1, v1) = box_scans([(0.0, 0.0)] * 2, centres, half=0.5, yaw=0.0)
    track0, track1 = np.where(v0, 0, 8), np.where(v1, 0, 8)
    fallback = np.array([[0.05, 0.7]] + [[0.0, 0.0]] * 7)  # a made-up centre displacement
    moved = T.chain_displacement(p0, v0, track0, p1, v1, track1, np.zeros((8, 2)), fallback, 0.3, np)
    np.testing.assert_allclose(moved[0], [period * velocity[0], 0.7], atol=1e-9)
    # A face's centre is not trusted along it (it slides as the part in view changes): none there.
    untrusted = T.chain_displacement(p0, v0, track0, p1, v1, track1, np.zeros((8, 2)), fallback, 0.3, np,
                                     trust_fallback=np.zeros(8, bool))
    np.testing.assert_allclose(untrusted[0], [period * velocity[0], 0.0], atol=1e-9)
    # A track with no match at all takes the fallback whole, trusted or not.
    unmatched = T.chain_displacement(p0, v0, track0, p1 + [30.0, 0.0], v1, track1, np.zeros((8, 2)), fallback, 0.3,
                                     np, trust_fallback=np.zeros(8, bool))
    np.testing.assert_allclose(unmatched[0], fallback[0], atol=1e-12)


def test_chain_velocities_numpy_and_jit_jax_alike():
    period = 0.5
    centres = [np.array([6.0, 0.5]) + t * period * np.array([-0.35, 0.35]) for t in range(4)]
    scans = box_scans([(0.0, 0.0)] * 4, centres, yaw=math.radians(40.0))
    want = track_boxes(scans, True)
    step = jax.jit(lambda tr, p, v: T.track_step(tr, p, v, period, 3.0, 12, gap=0.6, max_radius=5.0,
                                                 match_chains=True))
    tracks = T.empty_tracks(8, jnp, jnp.float32, beams=BEAMS)
    for points, valid in scans:
        tracks, _, _ = step(tracks, jnp.asarray(points, jnp.float32), jnp.asarray(valid))
    live = np.flatnonzero(np.asarray(tracks.count) > 0)
    np.testing.assert_allclose(np.asarray(tracks.velocity)[live[0]], want, atol=2e-3)


def face_split_scans(period=0.5, speed=0.5):
    """A 6 m face 5 m ahead closing at ``speed``: whole in the first scan; in the second
    its middle 2 m hidden, so two clusters whose centres are 2 m off the old one's."""
    xs = np.linspace(-3.0, 3.0, 31)
    whole = np.stack([xs, np.full_like(xs, 5.0)], -1)
    split = whole - [0.0, speed * period]
    kept = np.abs(xs) > 1.05
    return [(whole, np.ones(31, bool)), (split, kept)]


@pytest.mark.parametrize("xp", [np, "jax"])
def test_a_track_born_on_matched_returns_starts_with_their_displacement(xp):
    """A face's middle hidden: its two halves' centres jump past the association gate and
    start new tracks. With measure_births their returns, matched to the last scan's, give
    both the face's closing speed at once; without, they read as still until measured."""
    period, speed = 0.5, 0.5
    got = {}
    for births in (False, True):
        step = functools.partial(T.track_step, period_s=period, max_speed=1.0, max_count=12, gap=0.6,
                                 max_radius=5.0, match_chains=True, measure_births=births)
        namespace, step = (jnp, jax.jit(step)) if xp == "jax" else (np, functools.partial(step, xp=np))
        tracks = T.empty_tracks(4, namespace, namespace.float32, beams=31)
        for points, valid in face_split_scans(period, speed):
            tracks, velocity, _ = step(tracks, namespace.asarray(points, namespace.float32), namespace.asarray(valid))
        velocity, valid = np.asarray(velocity), face_split_scans()[1][1]
        assert np.asarray(tracks.count).tolist() == [1, 1 + births, 1 + births, 0]  # the old one coasts
        got[births] = velocity[valid]
    np.testing.assert_allclose(got[False], 0.0)
    np.testing.assert_allclose(got[True], np.broadcast_to([0.0, -speed], got[True].shape), atol=1e-5)
