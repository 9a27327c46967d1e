"""The vehicle's in-place scan memory is the shared ``autonomy.remember`` / ``recall``,
bit for bit, over random scans, poses and FOV edges (NumPy only)."""

import math

import numpy as np
import pytest

from jaxnav import autonomy
from jaxnav.onboard.memory import ScanMemoryBuffer


@pytest.mark.parametrize("ticks", [1, 2, 4])
def test_the_buffer_is_the_shared_memory_bit_for_bit(ticks):
    rng = np.random.default_rng(ticks)
    beams, fov, max_range = 24, math.radians(120.0), 15.0
    buffer = ScanMemoryBuffer(ticks, beams, fov, max_range)
    shared = autonomy.empty_memory(ticks, beams, np, np.float64)
    position, heading = np.zeros(2), 0.0
    changed = 0
    for _ in range(40):
        ranges = rng.uniform(0.5, 20.0, beams)
        ranges[rng.uniform(size=beams) < 0.3] = max_range  # no echo
        position = position + rng.normal(0.0, 0.6, 2)
        heading = float(rng.uniform(-math.pi, math.pi)) if rng.uniform() < 0.2 else heading + rng.normal(0, 0.3)
        expected = autonomy.recall(shared, ranges, position, heading, fov, max_range, np)
        got = buffer.recall(ranges, position, heading)
        np.testing.assert_array_equal(got, expected)
        changed += int(np.any(expected < ranges))
        shared = autonomy.remember(shared, ranges, position, heading, fov, max_range, np)
        buffer.remember(ranges, position, heading)
        state = buffer.state()
        np.testing.assert_array_equal(state.points, shared.points)
        np.testing.assert_array_equal(state.valid, shared.valid)
    assert changed >= 10  # the memory really folded returns in
