"""Vehicle presets: one VehicleParams pytree per vehicle, names defined once, unknown
names refused with the choices, and the params vmappable as a pytree."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxnav import VEHICLES, presets
from jaxnav.presets import VehicleParams, domain_of, get_preset


def test_every_vehicle_has_one_params_pytree():
    assert tuple(presets.VEHICLE_PRESETS) == VEHICLES
    for name in VEHICLES:
        preset = get_preset(name)
        assert isinstance(preset.params, VehicleParams) and preset.name == name
        # The LiDAR range the observation is normalised by is the sensor's own.
        assert preset.params.autonomy.max_range == preset.params.lidar.max_range
        assert preset.capsule == (preset.kind == "vessel")
    assert [domain_of(v) for v in ("agv", "wamv", "otter", "bream", "agv+wamv")] == ["agv", "asv", "asv", "asv",
                                                                                      "both"]


def test_unknown_vehicle_names_the_choices():
    with pytest.raises(ValueError, match=r"unknown vehicle 'boat'; choose one of \['agv', 'bream', 'otter', 'wamv'\]"):
        get_preset("boat")


def test_params_vmap_as_one_pytree():
    params = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), get_preset("wamv").params)
    scaled = jax.vmap(lambda s: jax.tree.map(lambda x: x * s, params))(jnp.array([0.8, 1.0, 1.2]))
    assert scaled.dynamics.mass.shape == (3,)
    np.testing.assert_allclose(scaled.dynamics.mass, 180.0 * np.array([0.8, 1.0, 1.2]), rtol=1e-6)
