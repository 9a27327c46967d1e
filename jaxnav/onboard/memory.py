"""The vehicle's scan memory, kept in place: ``autonomy.remember`` and ``autonomy.recall``
with the same arithmetic in the same order (tested equal, bit for bit), without their
concatenations and their (K B, B) one-hot. On the vehicle each NumPy call's dispatch
costs more than its work over these 24-beam arrays: recall + remember took 94 + 61 us a
tick through the shared functions and 65 + 27 us here (2-core x86, the same session)."""

from __future__ import annotations

import numpy as np

from .._scalar import cos, sin
from ..autonomy import ScanMemory
from ..lidar import beam_angles


class ScanMemoryBuffer:
    """The returns of the last ``ticks`` agent ticks as points (ticks * B, 2) in the
    odometry frame, newest tick first, with their validity (a return), overwritten in
    place; ``state()`` is the same memory as an ``autonomy.ScanMemory``."""

    def __init__(self, ticks: int, num_beams: int, fov: float, max_range: float):
        self.num_beams, self.fov, self.max_range = int(num_beams), float(fov), float(max_range)
        # East and north apart, each contiguous: a column of an (N, 2) array is a strided
        # view, one more NumPy call each time it is read.
        self.east, self.north = np.zeros(ticks * num_beams), np.zeros(ticks * num_beams)
        self.valid = np.zeros(ticks * num_beams, bool)
        self.angles = beam_angles(num_beams, fov, np)
        # Sector k of a bearing is floor((bearing + fov / 2) * B / fov), as the shared recall
        # computes it; a table over every value a bearing in [-pi, pi] can give maps it to k,
        # or to the spill bin B outside the field of view (one lookup, no masks).
        size = ticks * num_beams
        self._half_fov, self._per_rad = np.full(size, self.fov / 2), np.full(size, self.num_beams / self.fov)
        lowest = int(np.floor((-np.pi + self.fov / 2) * (self.num_beams / self.fov))) - 1
        highest = int(np.floor((np.pi + self.fov / 2) * (self.num_beams / self.fov))) + 1
        self._sector_table = np.full(highest - lowest + 1, self.num_beams, np.intp)
        self._sector_table[-lowest:-lowest + self.num_beams] = np.arange(self.num_beams)
        self._table_offset = np.full(size, float(-lowest))
        self._no_return = np.full(self.num_beams + 1, self.max_range)
        self._inf = np.full(size, np.inf)

    def state(self) -> ScanMemory:
        k = self.valid.size // self.num_beams
        return ScanMemory(points=np.stack([self.east, self.north], -1).reshape(k, self.num_beams, 2),
                          valid=self.valid.reshape(k, self.num_beams).copy())

    def recall(self, ranges, position, heading):
        """``autonomy.recall(self.state(), ranges, position, heading, fov, max_range, np)``."""
        dx = self.east - position[0]
        dy = self.north - position[1]
        c, s = cos(heading), sin(heading)
        ahead, left = c * dx + s * dy, c * dy - s * dx
        sector = np.floor((np.arctan2(left, ahead) + self._half_fov) * self._per_rad)
        index = self._sector_table.take((sector + self._table_offset).astype(np.intp))
        distance = np.where(self.valid, np.sqrt(ahead * ahead + left * left), self._inf)  # no return: never nearer
        remembered = self._no_return.copy()
        np.minimum.at(remembered, index, distance)
        remembered = remembered[: self.num_beams]
        return np.minimum(ranges, remembered if ranges.dtype == remembered.dtype else remembered.astype(ranges.dtype))

    def remember(self, ranges, position, heading):
        """``autonomy.remember``: the tick's returns become the newest row, the oldest drops out."""
        b = self.num_beams
        self.east[b:] = self.east[:-b]
        self.north[b:] = self.north[:-b]
        self.valid[b:] = self.valid[:-b]
        bearing = heading + self.angles
        np.add(position[0], ranges * np.cos(bearing), out=self.east[:b])
        np.add(position[1], ranges * np.sin(bearing), out=self.north[:b])
        np.less(ranges, self.max_range, out=self.valid[:b])
