"""Uniform replay: a device-resident ring buffer of transitions.

Written by hand rather than with flashbax's item buffer because sampling is the hot
loop of DQN over thousands of envs: on the 2-core CPU a 256-transition minibatch takes
~200 us from ``flashbax.make_item_buffer`` against ~15 us here (a ``randint`` and one
gather per field), and the trainer samples once per gradient step. Packing the fields
into one row per transition (one gather instead of five) was measured and not kept: a
gradient step at 1 M rows went from 317 to 295 us, lost in the chunk's noise.

Inserts write the N transitions of one iteration as one contiguous block
(``dynamic_update_slice``), so the capacity is rounded up to a multiple of N.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Replay(NamedTuple):
    data: dict  # field -> (capacity, ...) array
    position: jax.Array  # () int32 next write row
    size: jax.Array  # () int32 rows filled


def capacity_for(requested: int, block: int) -> int:
    return -(-max(requested, block) // block) * block


def init(item: dict, capacity: int) -> Replay:
    """item: one transition (field -> array without the batch axis)."""
    data = {k: jnp.zeros((capacity,) + jnp.shape(v), jnp.asarray(v).dtype) for k, v in item.items()}
    return Replay(data=data, position=jnp.int32(0), size=jnp.int32(0))


def add(replay: Replay, batch: dict) -> Replay:
    """batch: field -> (N, ...) with capacity % N == 0: overwrite the oldest N rows."""
    n = jax.tree.leaves(batch)[0].shape[0]
    capacity = jax.tree.leaves(replay.data)[0].shape[0]
    if capacity % n:
        raise ValueError(f"replay capacity {capacity} is not a multiple of the insert size {n}")
    data = {k: jax.lax.dynamic_update_slice_in_dim(replay.data[k], batch[k].astype(replay.data[k].dtype),
                                                   replay.position, 0) for k in replay.data}
    return Replay(data=data, position=(replay.position + n) % capacity, size=jnp.minimum(replay.size + n, capacity))


def add_masked(replay: Replay, batch: dict, valid) -> Replay:
    """batch: field -> (M, ...), valid: (M,) bool: write only the valid rows, packed in
    order after the newest ones (oldest overwritten). For a variable number of
    transitions per iteration (the trainer's agent-decision transitions)."""
    capacity = jax.tree.leaves(replay.data)[0].shape[0]
    offset = jnp.cumsum(valid.astype(jnp.int32)) - 1
    rows = jnp.where(valid, (replay.position + offset) % capacity, capacity)  # capacity: dropped
    data = {k: replay.data[k].at[rows].set(batch[k].astype(replay.data[k].dtype), mode="drop") for k in replay.data}
    count = jnp.sum(valid.astype(jnp.int32))
    return Replay(data=data, position=(replay.position + count) % capacity,
                  size=jnp.minimum(replay.size + count, capacity))


def sample(replay: Replay, key, batch_size: int) -> dict:
    """Uniform over the filled rows (with replacement): field -> (batch_size, ...)."""
    index = jax.random.randint(key, (batch_size,), 0, jnp.maximum(replay.size, 1))
    return {k: v[index] for k, v in replay.data.items()}
