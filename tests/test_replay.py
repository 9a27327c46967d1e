"""The replay ring buffer against a plain Python list model of it: writes, wrap-around,
masked (packed) inserts and uniform sampling of the filled rows only."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import replay as R


def _item():
    return {"obs": jnp.zeros(3, jnp.float32), "action": jnp.int32(0)}


def _rows(n, start):
    return {"obs": jnp.tile(jnp.arange(start, start + n, dtype=jnp.float32)[:, None], (1, 3)),
            "action": jnp.arange(start, start + n, dtype=jnp.int32)}


def test_capacity_rounds_up_to_whole_inserts():
    assert R.capacity_for(10, 4) == 12 and R.capacity_for(12, 4) == 12 and R.capacity_for(2, 4) == 4


def test_blocks_overwrite_the_oldest_rows_like_a_ring():
    buf = R.init(_item(), 8)
    model = []
    for start in range(0, 20, 4):
        buf = R.add(buf, _rows(4, start))
        model = (model + list(range(start, start + 4)))[-8:]
    assert int(buf.size) == 8 and int(buf.position) == 20 % 8
    assert sorted(np.asarray(buf.data["action"]).tolist()) == sorted(model)
    np.testing.assert_array_equal(np.asarray(buf.data["obs"])[:, 0], np.asarray(buf.data["action"]))
    with pytest.raises(ValueError, match="not a multiple of the insert size 3"):
        R.add(buf, _rows(3, 0))


def test_masked_inserts_pack_the_valid_rows_in_order():
    buf = R.init(_item(), 5)
    rng = np.random.default_rng(0)
    model, start = [], 0
    for _ in range(6):
        valid = rng.random(4) < 0.6
        buf = R.add_masked(buf, _rows(4, start), jnp.asarray(valid))
        model += [start + i for i in range(4) if valid[i]]
        start += 4
    written = np.asarray(buf.data["action"])
    position, size = int(buf.position), int(buf.size)
    assert size == min(len(model), 5) and position == len(model) % 5
    # The newest ``size`` rows, oldest first, end just before ``position``.
    newest = [written[(position - size + i) % 5] for i in range(size)]
    assert newest == model[-size:]


def test_sampling_draws_only_filled_rows_uniformly():
    buf = R.add(R.init(_item(), 64), _rows(8, 100))
    draws = np.concatenate([np.asarray(R.sample(buf, k, 256)["action"]) for k in jax.random.split(jax.random.key(0), 8)])
    assert set(draws.tolist()) == set(range(100, 108))
    counts = np.bincount(draws - 100, minlength=8)
    # 2048 draws over 8 rows: 256 expected each; 5 sigma of a binomial is ~75.
    assert counts.min() > 180 and counts.max() < 332
