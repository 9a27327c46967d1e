"""Broad phase for the batched environment: the few primitives near a vehicle.

A padded world holds 16 circle + 40 segment slots, but within reach of a vehicle's LiDAR
over one decision there are few: over 245k ground-robot decisions (random layouts and
actions) at most 3 circles and 12 segments lay within max_range + 1 m, on average 0.4
and 1.7 (WAM-V: at most 2 and 9 within 18 m). Casting the decision's scan and checking
its control steps' collisions against those alone is exact whenever every primitive in
that radius got a slot and the vehicle stayed within the margin; ``NavEnv`` checks both
and, if any env of a batch fails, runs the full world for the whole batch instead.

JAX only (bit operations on uint32); every function acts on one env (vmap it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._xp import dot2
from .world import World, point_segment_distance


def first_true(mask, k: int):
    """The first ``k`` True positions of ``mask`` (P,) bool, in order.

    Returns (index (k,) int32, in [0, P); slots past the last True hold P - 1,
    used (k,) bool, overflow () bool: more than k were True). The mask is packed into
    32-bit words and each slot takes the lowest set bit (x & -x, a population count
    for its position, x & (x - 1) to clear it): ~10 integer ops per slot, against a
    sort or k argmins over P (3.5-3.9 ms for 12 of 40 at 4096 envs, measured).
    """
    size = mask.shape[-1]
    bits = mask.astype(jnp.uint32)
    # Packed by an unrolled or of shifted bits (a reduction over the 32 would be its own
    # pass under vmap, measured 0.5 ms at 4096 envs).
    words = []
    for start in range(0, size, 32):
        word = jnp.uint32(0)
        for i in range(start, min(start + 32, size)):
            word = word | (bits[i] << jnp.uint32(i - start))
        words.append(word)
    index, used = [], []
    for _ in range(k):
        found = jnp.bool_(False)
        position = jnp.int32(size - 1)
        for w, word in enumerate(words):
            take = ~found & (word != 0)
            lowest = word & (~word + jnp.uint32(1))
            bit = jax.lax.population_count(lowest - jnp.uint32(1)).astype(jnp.int32)
            position = jnp.where(take, 32 * w + bit, position)
            words[w] = jnp.where(take, word & (word - jnp.uint32(1)), word)
            found = found | take
        index.append(position)
        used.append(found)
    overflow = jnp.bool_(False)
    for word in words:
        overflow = overflow | (word != 0)
    return jnp.stack(index), jnp.stack(used), overflow


def near_world(world: World, point, radius, horizon_s, max_circles: int, max_segments: int):
    """The primitives of ``world`` that can come within ``radius`` metres of ``point``
    (2,) during the next ``horizon_s`` seconds (moving circles drift at their velocity),
    packed into a World of ``max_circles`` + ``max_segments`` slots (the others masked).

    Returns (small world, complete () bool: every such primitive got a slot, source: the
    full world's slot of each small-world slot, ((max_circles,), (max_segments,)) int32),
    so per-slot draws over the full world (the scan's obstacle flicker) reach the same
    primitives in the small one.
    """
    offset = world.circle_center - point
    drift = jnp.sqrt(dot2(world.circle_velocity, world.circle_velocity)) * horizon_s
    to_circle = jnp.sqrt(dot2(offset, offset)) - world.circle_radius - drift
    near_c = world.circle_valid & (to_circle <= radius)
    seg_drift = jnp.sqrt(dot2(world.seg_velocity, world.seg_velocity)) * horizon_s
    near_s = world.seg_valid & (point_segment_distance(point, world.seg_start, world.seg_end) - seg_drift <= radius)
    ic, used_c, over_c = first_true(near_c, max_circles)
    is_, used_s, over_s = first_true(near_s, max_segments)
    small = World(
        circle_center=world.circle_center[ic], circle_radius=world.circle_radius[ic],
        circle_velocity=world.circle_velocity[ic], circle_valid=world.circle_valid[ic] & used_c,
        seg_start=world.seg_start[is_], seg_end=world.seg_end[is_], seg_valid=world.seg_valid[is_] & used_s,
        seg_velocity=world.seg_velocity[is_], circle_height=world.circle_height[ic],
        seg_height=world.seg_height[is_])
    return small, ~(over_c | over_s), (ic, is_)
