"""LiDAR agreement with shapely's exact geometry over random worlds (float64).

    python benchmarks/lidar_agreement.py [--worlds 50] [--json OUT]

Each world: 8 circles, enclosing walls, 3 boxes and a triangle (36 primitives); 48
beams over 120 or 270 degrees with 3 m or 15 m range from a random pose. Reports the
maximum and mean absolute range difference (m) and how many beams hit something.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from jaxnav import lidar  # noqa: E402
from tests.reference import ray_range, world_geometry  # noqa: E402
from tests.test_lidar import random_world  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--worlds", type=int, default=50)
    parser.add_argument("--json")
    args = parser.parse_args()
    rng = np.random.default_rng(123)
    errors, hits = [], 0
    for _ in range(args.worlds):
        world = random_world(rng)
        geom = world_geometry(world)
        params = lidar.LidarParams(max_range=float(rng.choice([3.0, 15.0])),
                                   fov=math.radians(float(rng.choice([120.0, 270.0]))))
        origin, heading = rng.uniform(-5, 5, 2), float(rng.uniform(-3, 3))
        got = lidar.scan(world, origin, heading, params, 48)
        angles = heading + lidar.beam_angles(48, params.fov)
        ref = np.array([ray_range(geom, origin, a, params.max_range) for a in angles])
        errors.append(np.abs(got - ref))
        hits += int(np.sum(ref < params.max_range))
    errors = np.concatenate(errors)
    out = {"beams": int(errors.size), "beams_hitting": hits, "max_abs_error_m": float(errors.max()),
           "mean_abs_error_m": float(errors.mean())}
    print(json.dumps(out))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
