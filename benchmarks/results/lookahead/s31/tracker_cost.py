"""What measuring the tracks' velocities on their returns costs the vehicle (NumPy): one
``tracking.track_step`` at the vessels' scale (0.6 m gap, circles to 5 m) with and without
``match_chains``, on the scans of a WAM-V passing four boxes and two buoys (``lidar.scan``,
BEAMS beams over 180 degrees, 15 m range), alternating, median and p99 in microseconds.

    python benchmarks/results/lookahead/s31/tracker_cost.py [BEAMS ...]
"""
import json
import math
import sys
import time

import numpy as np

from jaxnav import lidar
from jaxnav.tracking import empty_tracks, return_points, track_step
from jaxnav.world import pack_world


def world():
    boxes = []
    for cx, cy, h in ((8.0, 4.0, 1.5), (14.0, -3.0, 1.0), (20.0, 5.0, 2.0), (26.0, -2.0, 1.2)):
        c = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
        boxes += [c[i] + c[(i + 1) % 4] for i in range(4)]
    return pack_world([(11.0, 1.5, 0.5, 0.0, -0.3), (17.0, -1.0, 2.0, 0.0, 0.0)], boxes, 2, 16, np.float64)


def main():
    beam_counts = [int(b) for b in sys.argv[1:]] or [120, 360]
    rows = []
    for beams in beam_counts:
        params = lidar.LidarParams(max_range=15.0, fov=math.pi)
        offsets = np.asarray(lidar.beam_angles(beams, math.pi))
        scans = []
        for k in range(40):
            position = np.array([0.75 * k, 0.0])
            ranges = np.asarray(lidar.scan(world(), position, 0.0, params, beams))
            scans.append(return_points(ranges, position, 0.0, offsets, 15.0, np))
        times = {True: [], False: []}
        for _ in range(5):
            for chains in (False, True):
                tracks = empty_tracks(16, np, np.float64, beams=1)
                for points, valid in scans:
                    t0 = time.perf_counter()
                    tracks, _, _ = track_step(tracks, points, valid, 0.5, 3.0, 12, 0.01, np, 0.6, 5.0, chains)
                    times[chains].append(time.perf_counter() - t0)
        row = {"beams": beams}
        for chains, label in ((False, "centre"), (True, "chains")):
            us = np.asarray(times[chains]) * 1e6
            row[f"{label}_p50_us"], row[f"{label}_p99_us"] = round(float(np.median(us))), round(
                float(np.percentile(us, 99)))
        rows.append(row)
    print(json.dumps({"command": " ".join(["python"] + sys.argv), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
