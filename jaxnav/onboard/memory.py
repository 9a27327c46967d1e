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
        self.points = np.zeros((ticks * num_beams, 2))
        self.valid = np.zeros(ticks * num_beams, bool)
        self.angles = beam_angles(num_beams, fov, np)
        self._half_fov, self._per_rad = self.fov / 2, self.num_beams / self.fov

    def state(self) -> ScanMemory:
        k = self.valid.size // self.num_beams
        return ScanMemory(points=self.points.reshape(k, self.num_beams, 2).copy(),
                          valid=self.valid.reshape(k, self.num_beams).copy())

    def recall(self, ranges, position, heading):
        """``autonomy.recall(self.state(), ranges, position, heading, fov, max_range, np)``."""
        dx = self.points[:, 0] - position[0]
        dy = self.points[:, 1] - position[1]
        c, s = cos(heading), sin(heading)
        ahead, left = c * dx + s * dy, c * dy - s * dx
        sector = np.floor((np.arctan2(left, ahead) + self._half_fov) * self._per_rad)
        keep = self.valid & (sector >= 0) & (sector < self.num_beams)
        remembered = np.full(self.num_beams, self.max_range)
        np.minimum.at(remembered, sector[keep].astype(np.intp), np.sqrt(ahead * ahead + left * left)[keep])
        return np.minimum(ranges, remembered.astype(ranges.dtype))

    def remember(self, ranges, position, heading):
        """``autonomy.remember``: the tick's returns become the newest row, the oldest drops out."""
        b = self.num_beams
        self.points[b:] = self.points[:-b]
        self.valid[b:] = self.valid[:-b]
        bearing = heading + self.angles
        self.points[:b, 0] = position[0] + ranges * np.cos(bearing)
        self.points[:b, 1] = position[1] + ranges * np.sin(bearing)
        self.valid[:b] = ranges < self.max_range
